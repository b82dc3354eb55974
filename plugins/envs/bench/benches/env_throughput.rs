//! Env steps per second through the plugin ABI (one instance, and batched N = 100 through
//! `step_batch`), beside raw `mj_step` throughput on the same MuJoCo model, for AntMaze, Kitchen
//! and Sawyer. Each figure runs for a fixed wall time; the ratios compare numbers from the same
//! run (the machine is shared and noisy).
//!
//! Run: `make bench` (release plugins first), or
//! `cargo build --release --workspace && cargo bench -p augur-env-bench --bench env_throughput`.

#[path = "../../../../benches/support/env_rates.rs"]
mod env_rates;
use augur::plugin_host::{EnvInstance, Registry};
use augur_plugin::Rng;
use mujoco_rs::prelude::MjData;
use serde_json::{Value, json};
use std::time::{Duration, Instant};

const WINDOW: Duration = Duration::from_millis(1500);
const BATCH: usize = 100;

struct Case {
    id: &'static str,
    file: &'static str,
    frame_skip: usize,
    model: fn(&str, &Value) -> augur_plugin::Result<mujoco_rs::prelude::MjModel>,
}

fn plugin_dir() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf()
}

/// Physics steps per second of bare `mj_step` with random controls.
fn raw_mj_step(case: &Case) -> f64 {
    let model = (case.model)(case.id, &json!({})).unwrap();
    let mut data = MjData::new(&model);
    let mut rng = Rng::new(0);
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < WINDOW {
        for c in data.ctrl_mut().iter_mut() {
            *c = rng.uniform(-1.0, 1.0);
        }
        for _ in 0..case.frame_skip {
            data.step();
        }
        steps += case.frame_skip as u64;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn main() {
    let cases = [
        Case {
            id: "antmaze-large-play-v2",
            file: "libaugur_env_antmaze.so",
            frame_skip: augur_env_antmaze::FRAME_SKIP,
            model: augur_env_antmaze::load_model,
        },
        Case {
            id: "kitchen-mixed-v0",
            file: "libaugur_env_kitchen.so",
            frame_skip: augur_env_kitchen::FRAME_SKIP,
            model: augur_env_kitchen::load_model,
        },
        Case {
            id: "sawyer-reach-v0",
            file: "libaugur_env_sawyer.so",
            frame_skip: augur_env_sawyer::FRAME_SKIP,
            model: augur_env_sawyer::load_model,
        },
    ];
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("env_throughput: {:.1} s per figure, batch N = {BATCH}, {cores} cores", WINDOW.as_secs_f64());
    println!(
        "{:<24} {:>14} {:>16} {:>16} {:>12} {:>12}",
        "env", "raw mj_step/s", "raw env-equiv/s", "plugin single/s", "single/raw", "batched/s"
    );
    for case in &cases {
        let path = plugin_dir().join(case.file);
        assert!(path.is_file(), "{} is missing: build the release workspace first", path.display());
        let reg = Registry::from_files(&[path]).unwrap();
        let factory = reg.env(case.id).unwrap();
        let raw = raw_mj_step(case);
        let raw_env = raw / case.frame_skip as f64;
        let mut env = EnvInstance::create(factory, &json!({})).unwrap();
        let one = env_rates::single(&mut env, WINDOW);
        let mut envs: Vec<EnvInstance> =
            (0..BATCH).map(|_| EnvInstance::create(factory, &json!({})).unwrap()).collect();
        let many = env_rates::batched(&mut envs, WINDOW);
        println!(
            "{:<24} {:>14.0} {:>16.0} {:>16.0} {:>12.3} {:>12.0}",
            case.id,
            raw,
            raw_env,
            one,
            one / raw_env,
            many
        );
    }
    println!("raw env-equiv = raw mj_step/s ÷ frame skip; single/raw = plugin single-instance steps/s over that;");
    println!("batched/s = env steps/s summed over the {BATCH} instances (step_batch splits them over the cores).");
}

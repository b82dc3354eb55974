//! Env steps per second through the plugin ABI (one instance, and batched N = 100 through
//! `step_batch`), beside raw `mj_step` throughput on the same MuJoCo model, for AntMaze, Kitchen
//! and Sawyer. Each figure runs for a fixed wall time; the ratios compare numbers from the same
//! run (the machine is shared and noisy).
//!
//! Run: `make bench` (release plugins first), or
//! `cargo build --release --workspace && cargo bench --bench env_throughput`.

use augur::plugin_host::{EnvInstance, Registry, StepOutcome};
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

fn random_actions(rng: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.uniform(-1.0, 1.0) as f32).collect()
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

fn single(env: &mut EnvInstance) -> f64 {
    let (od, ad) = (env.spec().observation.dim, env.spec().action.dim);
    let mut rng = Rng::new(1);
    let mut obs = vec![0.0; od];
    env.reset_into(0, &Value::Null, &mut obs).unwrap();
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < WINDOW {
        let a = random_actions(&mut rng, ad);
        let s = env.step_into(&a, &mut obs).unwrap();
        steps += 1;
        if s.terminated || s.truncated {
            env.reset_into(steps, &Value::Null, &mut obs).unwrap();
        }
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn batched(envs: &mut [EnvInstance]) -> f64 {
    let n = envs.len();
    let (od, ad) = (envs[0].spec().observation.dim, envs[0].spec().action.dim);
    let mut rng = Rng::new(2);
    let mut obs = vec![0.0; n * od];
    let mut results = vec![StepOutcome::default(); n];
    for (i, e) in envs.iter_mut().enumerate() {
        e.reset(i as u64, &Value::Null).unwrap();
    }
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < WINDOW {
        let a = random_actions(&mut rng, n * ad);
        EnvInstance::step_batch(envs, &a, &mut obs, &mut results).unwrap();
        steps += n as u64;
        for (i, r) in results.iter().enumerate() {
            if r.terminated || r.truncated {
                envs[i].reset(steps + i as u64, &Value::Null).unwrap();
            }
        }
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
        let one = single(&mut env);
        let mut envs: Vec<EnvInstance> =
            (0..BATCH).map(|_| EnvInstance::create(factory, &json!({})).unwrap()).collect();
        let many = batched(&mut envs);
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

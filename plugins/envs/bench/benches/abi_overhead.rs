//! Env step overhead through the plugin ABI versus calling the same Rust env directly.
//!
//! Both sides step `mujoco-pointmass-v0` with the same actions; rounds alternate between them
//! so machine noise hits both alike, and the result is the median of per-round time ratios
//! (ABI / direct). Target (issue: foundation): under 1.05 for a MuJoCo env.
//!
//! Run: `make bench` (builds the release plugin first), or
//! `cargo build --release -p augur-env-mujoco-pointmass && cargo bench -p augur-env-bench --bench abi_overhead`.

use augur::plugin_host::{EnvInstance, Registry};
use augur_env_mujoco_pointmass::PointMassEnv;
use augur_plugin::Env;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;

const STEPS_PER_ROUND: usize = 20_000;
const ROUNDS: usize = 15;

fn actions() -> Vec<[f32; 2]> {
    let mut rng = augur_plugin::Rng::new(1);
    (0..STEPS_PER_ROUND).map(|_| [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32]).collect()
}

fn plugin_file() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let p = profile_dir.join("libaugur_env_mujoco_pointmass.so");
    assert!(p.is_file(), "{} is missing: run `cargo build --release -p augur-env-mujoco-pointmass` first", p.display());
    p
}

fn main() {
    let acts = actions();
    let mut direct = PointMassEnv::new(&json!({})).unwrap();
    let reg = Registry::from_files(&[plugin_file()]).unwrap();
    let mut via_abi = EnvInstance::create(reg.env("mujoco-pointmass-v0").unwrap(), &json!({})).unwrap();
    let mut obs = [0.0f32; 4];
    let null = serde_json::Value::Null;

    let mut run_direct = || {
        direct.reset(0, &null, &mut obs).unwrap();
        let t = Instant::now();
        for a in &acts {
            let s = direct.step(a, &mut obs).unwrap();
            if s.terminated || s.truncated {
                direct.reset(0, &null, &mut obs).unwrap();
            }
        }
        black_box(obs);
        t.elapsed().as_secs_f64()
    };
    let mut obs2 = [0.0f32; 4];
    let mut run_abi = || {
        via_abi.reset_into(0, &null, &mut obs2).unwrap();
        let t = Instant::now();
        for a in &acts {
            let s = via_abi.step_into(a, &mut obs2).unwrap();
            if s.terminated || s.truncated {
                via_abi.reset_into(0, &null, &mut obs2).unwrap();
            }
        }
        black_box(obs2);
        t.elapsed().as_secs_f64()
    };

    // Warm up both paths (page faults, caches, model compilation).
    run_direct();
    run_abi();
    let mut ratios = Vec::new();
    let (mut td, mut ta) = (Vec::new(), Vec::new());
    for round in 0..ROUNDS {
        // Alternate which side goes first, so drift does not favour one.
        let (d, a) = if round % 2 == 0 {
            let d = run_direct();
            (d, run_abi())
        } else {
            let a = run_abi();
            (run_direct(), a)
        };
        td.push(d);
        ta.push(a);
        ratios.push(a / d);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        v[v.len() / 2]
    };
    let per_step = |s: f64| s / STEPS_PER_ROUND as f64 * 1e9;
    let (md, ma, mr) = (median(&mut td), median(&mut ta), median(&mut ratios));
    println!("abi_overhead: mujoco-pointmass-v0, {ROUNDS} rounds x {STEPS_PER_ROUND} steps");
    println!("  direct Rust call : {:8.0} ns/step (median)", per_step(md));
    println!("  through the ABI  : {:8.0} ns/step (median)", per_step(ma));
    println!(
        "  ratio ABI/direct : {mr:.4} (median of per-round ratios; min {:.4}, max {:.4})",
        ratios[0],
        ratios[ratios.len() - 1]
    );
    println!("  target < 1.05    : {}", if mr < 1.05 { "met" } else { "NOT met" });
}

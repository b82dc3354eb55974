//! What plugin isolation costs: the same plugins in-process and in a plugin process
//! (`--isolation plugin`), measured in alternating rounds of one run (the machine is shared and
//! noisy), as ratios. Cases: AntMaze and Sawyer env steps (one instance, and batched N = 100),
//! PCDT act latency for one context at the paper config (hidden 256, k 10, L 100, 4 layers), and
//! a PCDT training step (policy phase, batch 64, hidden 128).
//! Targets (issue "faults contained"): < 10 % on AntMaze stepping, < 15 % on act latency.
//!
//! Run: `cargo build --release --workspace && cargo bench --bench isolation_overhead`
//! (`ROUNDS=n` to change the number of rounds).

#[path = "support/env_rates.rs"]
mod env_rates;
use augur::plugin_host::validate::synthetic_fields;
use augur::plugin_host::{EnvFactory, EnvInstance, Isolation, ModelFactory, ModelInstance, load_plugin_as};
use serde_json::json;
use std::hint::black_box;
use std::time::{Duration, Instant};

const WINDOW: Duration = Duration::from_millis(1200);
const BATCH: usize = 100;

fn plugin_dir() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf()
}

/// The factory `id` of `file`, loaded in-process and isolated.
fn env_pair(file: &str, id: &str) -> (EnvFactory, EnvFactory) {
    let path = plugin_dir().join(file);
    assert!(path.is_file(), "{} is missing: cargo build --release --workspace", path.display());
    let get = |mode| load_plugin_as(&path, mode).unwrap().envs.into_iter().find(|f| f.id == id).unwrap();
    (get(Isolation::None), get(Isolation::Plugin))
}

fn model_pair(file: &str, id: &str) -> (ModelFactory, ModelFactory) {
    let path = plugin_dir().join(file);
    let get = |mode| load_plugin_as(&path, mode).unwrap().models.into_iter().find(|f| f.id == id).unwrap();
    (get(Isolation::None), get(Isolation::Plugin))
}

/// Median milliseconds of one `act` call.
fn act_latency(model: &mut ModelInstance, context: &[(String, augur_plugin::Tensor)]) -> f64 {
    let mut times = Vec::new();
    let start = Instant::now();
    while start.elapsed() < WINDOW || times.len() < 20 {
        let t = Instant::now();
        black_box(model.act(context, 1).unwrap());
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    times[times.len() / 2]
}

/// Training steps per second.
fn train_rate(model: &mut ModelInstance, phase: &str, batch: &[(String, augur_plugin::Tensor)]) -> f64 {
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < WINDOW || steps < 3 {
        black_box(model.train_step(phase, batch).unwrap());
        steps += 1;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Runs `measure(in_process)` and `measure(isolated)` in alternating order for each round and
/// prints the medians and the median per-round ratio (isolated / in-process).
fn compare(name: &str, unit: &str, higher_is_better: bool, rounds: usize, mut measure: impl FnMut(bool) -> f64) {
    measure(false);
    measure(true);
    let (mut a, mut b, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..rounds {
        let (x, y) = if r % 2 == 0 {
            let x = measure(false);
            (x, measure(true))
        } else {
            let y = measure(true);
            (measure(false), y)
        };
        a.push(x);
        b.push(y);
        ratios.push(y / x);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|p, q| p.partial_cmp(q).unwrap());
        v[v.len() / 2]
    };
    let (ma, mb, mr) = (median(&mut a), median(&mut b), median(&mut ratios));
    let cost = if higher_is_better { 1.0 / mr - 1.0 } else { mr - 1.0 };
    println!(
        "{name:<36} in-process {ma:>10.2} {unit:<8} isolated {mb:>10.2} {unit:<8} ratio {mr:.3}  cost {:+.1} %",
        cost * 100.0
    );
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    println!("isolation_overhead: {rounds} alternating rounds of {:.1} s per side", WINDOW.as_secs_f64());
    for (file, id) in [("libaugur_env_antmaze.so", "antmaze-umaze-v2"), ("libaugur_env_sawyer.so", "sawyer-reach-v0")] {
        let (local, iso) = env_pair(file, id);
        let mut a = EnvInstance::create(&local, &json!({})).unwrap();
        let mut b = EnvInstance::create(&iso, &json!({})).unwrap();
        compare(&format!("{id} step (1 instance)"), "steps/s", true, rounds, |isolated| {
            env_rates::single(if isolated { &mut b } else { &mut a }, WINDOW)
        });
        let mut la: Vec<EnvInstance> = (0..BATCH).map(|_| EnvInstance::create(&local, &json!({})).unwrap()).collect();
        let mut lb: Vec<EnvInstance> = (0..BATCH).map(|_| EnvInstance::create(&iso, &json!({})).unwrap()).collect();
        compare(&format!("{id} step_batch (N = {BATCH})"), "steps/s", true, rounds, |isolated| {
            env_rates::batched(if isolated { &mut lb } else { &mut la }, WINDOW)
        });
    }
    let (local, iso) = model_pair("libaugur_model_pcdt.so", "pcdt");
    let paper = json!({"observation_dim": 29, "action_dim": 8, "goal_dim": 2, "hidden": 256, "k": 10, "L": 100,
        "encoder_layers": 4, "decoder_layers": 4, "policy_layers": 4});
    let mut a = ModelInstance::create(&local, &paper).unwrap();
    let mut b = ModelInstance::create(&iso, &paper).unwrap();
    let d = a.description().clone();
    let context = synthetic_fields(&d.context, 1, &d, 3).unwrap();
    compare("pcdt act (1 context, paper config)", "ms", false, rounds, |isolated| {
        act_latency(if isolated { &mut b } else { &mut a }, &context)
    });
    let small = json!({"observation_dim": 29, "action_dim": 8, "goal_dim": 2, "hidden": 128, "k": 10, "L": 30,
        "encoder_layers": 2, "decoder_layers": 2, "policy_layers": 2});
    let mut a = ModelInstance::create(&local, &small).unwrap();
    let mut b = ModelInstance::create(&iso, &small).unwrap();
    let d = a.description().clone();
    let phase = d.phases.last().unwrap().clone();
    let batch = synthetic_fields(&phase.fields, 64, &d, 4).unwrap();
    compare(&format!("pcdt train_step ({}, batch 64)", phase.name), "steps/s", true, rounds, |isolated| {
        train_rate(if isolated { &mut b } else { &mut a }, &phase.name, &batch)
    });
}

//! Evaluation at simulator speed? 100 parallel AntMaze episodes evaluated with PCDT (the
//! product's `evaluate`: batched act over all episodes, then `step_batch`) against the same env
//! steps with random actions and no model (the simulation alone), in alternating rounds of one
//! run, as the ratio eval time / simulation time. Target (issue "speed"): ≤ 2 at the paper size.
//!
//! Cases: PCDT at the paper size (hidden 256, k 10, L 100, 4 policy layers) and at the CPU
//! recipe size (hidden 64). Episodes are cut at `STEPS` steps (env config `max_steps`), so one
//! round is 100 × STEPS env steps; the model is untrained (the cost does not depend on the
//! weights). Also prints what one batched act over the 100 contexts costs per env step.
//!
//! Run: `cargo build --release --workspace && cargo bench --bench eval_speed`
//! (`ROUNDS=n`, `STEPS=n` to change the rounds (3) and the episode length (40)).

#[path = "support/env_rates.rs"]
#[allow(dead_code)] // only batched_steps is used here
mod env_rates;
use augur::plugin_host::{EnvFactory, EnvInstance, ModelFactory, load_plugin};
use augur::rollout::{EvalOptions, eval_projection, evaluate, model_goal_dim};
use serde_json::json;
use std::time::Instant;

const EPISODES: usize = 100;
const ENV: &str = "antmaze-umaze-v2";

fn plugin_dir() -> std::path::PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf()
}

fn factories() -> (EnvFactory, ModelFactory) {
    let load = |file: &str| {
        let path = plugin_dir().join(file);
        assert!(path.is_file(), "{} is missing: cargo build --release --workspace", path.display());
        load_plugin(&path).unwrap()
    };
    let env = load("libaugur_env_antmaze.so").envs.into_iter().find(|f| f.id == ENV).unwrap();
    let model = load("libaugur_model_pcdt.so").models.into_iter().find(|f| f.id == "pcdt").unwrap();
    (env, model)
}

fn env_var(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let (rounds, steps) = (env_var("ROUNDS", 3).max(1), env_var("STEPS", 40).max(2));
    let (env_f, model_f) = factories();
    let env_config = json!({ "max_steps": steps });
    let mut envs: Vec<EnvInstance> = (0..EPISODES).map(|_| EnvInstance::create(&env_f, &env_config).unwrap()).collect();
    let spec = envs[0].spec().clone();
    println!(
        "{EPISODES} parallel {ENV} episodes of {steps} steps ({} env steps a round), {rounds} rounds, {} threads",
        EPISODES * steps,
        candle_core_threads()
    );
    println!("case                 eval s   sim s   eval / sim   env steps/s (eval)   act per step");
    for (name, hidden) in [("pcdt paper (h 256)", 256), ("pcdt recipe (h 64)", 64)] {
        let goal_dim = model_goal_dim(&spec);
        let config = json!({
            "observation_dim": spec.observation.dim, "action_dim": spec.action.dim, "goal_dim": goal_dim,
            "k": 10, "L": 100, "hidden": hidden,
        });
        let mut model = augur::core::presets::create_model(&model_f, &spec, &config).unwrap();
        let goal = eval_projection(&spec, goal_dim, None).unwrap();
        let opts = EvalOptions { episodes: EPISODES, goal, ..Default::default() };
        let (mut eval_t, mut sim_t) = (Vec::new(), Vec::new());
        for r in 0..rounds {
            let mut eval = |envs: &mut [EnvInstance]| {
                let t = Instant::now();
                let report = evaluate(&mut model, envs, &opts, |_, _| true).unwrap();
                assert_eq!(report.episodes.len(), EPISODES);
                // Every episode runs to the step limit (an untrained model rarely reaches a goal),
                // so the simulation below takes as many env steps.
                let taken: u32 = report.episodes.iter().map(|e| e.length).sum();
                assert!(taken as usize >= EPISODES * steps * 9 / 10, "only {taken} env steps");
                t.elapsed().as_secs_f64()
            };
            // The same env steps (reset, then `steps` batched steps), random actions, no model.
            let sim = |envs: &mut [EnvInstance]| {
                let t = Instant::now();
                env_rates::batched_steps(envs, steps);
                t.elapsed().as_secs_f64()
            };
            if r % 2 == 0 {
                eval_t.push(eval(&mut envs));
                sim_t.push(sim(&mut envs));
            } else {
                sim_t.push(sim(&mut envs));
                eval_t.push(eval(&mut envs));
            }
        }
        let (e, s) = (median(eval_t), median(sim_t));
        println!(
            "{name:<20} {e:>6.2} {s:>7.2} {:>11.1}× {:>16.0} {:>12.1} ms",
            e / s,
            (EPISODES * steps) as f64 / e,
            (e - s).max(0.0) / steps as f64 * 1e3
        );
    }
}

fn candle_core_threads() -> String {
    std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into())
}

//! Env steps per second through the plugin host, shared by the env benches: one instance, and N
//! instances stepped together through `step_batch`, each for a fixed wall time with random
//! actions in [-1, 1].

use augur::plugin_host::{EnvInstance, StepOutcome};
use augur_plugin::Rng;
use serde_json::Value;
use std::time::{Duration, Instant};

fn random_actions(rng: &mut Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.uniform(-1.0, 1.0) as f32).collect()
}

/// Steps per second of one instance over `window`.
pub fn single(env: &mut EnvInstance, window: Duration) -> f64 {
    let (od, ad) = (env.spec().observation.dim, env.spec().action.dim);
    let mut rng = Rng::new(1);
    let mut obs = vec![0.0; od];
    env.reset_into(0, &Value::Null, &mut obs).unwrap();
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed() < window {
        let a = random_actions(&mut rng, ad);
        let s = env.step_into(&a, &mut obs).unwrap();
        steps += 1;
        if s.terminated || s.truncated {
            env.reset_into(steps, &Value::Null, &mut obs).unwrap();
        }
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Env steps per second (summed over instances) of `envs` stepped together over `window`.
pub fn batched(envs: &mut [EnvInstance], window: Duration) -> f64 {
    // The clock starts after the resets, at the first check.
    let mut start = None;
    let steps = step_together(envs, 2, || start.get_or_insert_with(Instant::now).elapsed() < window);
    steps as f64 / start.map_or(f64::NAN, |s| s.elapsed().as_secs_f64())
}

/// Resets `envs` and steps them together `steps` times with random actions (episodes that end
/// early are reset); returns the env steps taken.
#[allow(dead_code)] // used by eval_speed, not by every bench that includes this file
pub fn batched_steps(envs: &mut [EnvInstance], steps: usize) -> u64 {
    let mut batches = 0;
    step_together(envs, 3, || {
        batches += 1;
        batches <= steps
    })
}

/// Resets `envs`, then steps them together with random actions from `Rng::new(seed)` while
/// `more()` says so (episodes that end early are reset); returns the env steps taken.
fn step_together(envs: &mut [EnvInstance], seed: u64, mut more: impl FnMut() -> bool) -> u64 {
    let n = envs.len();
    let (od, ad) = (envs[0].spec().observation.dim, envs[0].spec().action.dim);
    let mut rng = Rng::new(seed);
    let mut obs = vec![0.0; n * od];
    let mut results = vec![StepOutcome::default(); n];
    for (i, e) in envs.iter_mut().enumerate() {
        e.reset(i as u64, &Value::Null).unwrap();
    }
    let mut steps = 0u64;
    while more() {
        let a = random_actions(&mut rng, n * ad);
        EnvInstance::step_batch(envs, &a, &mut obs, &mut results).unwrap();
        for (i, r) in results.iter().enumerate() {
            if r.terminated || r.truncated {
                envs[i].reset(steps + i as u64, &Value::Null).unwrap();
            }
        }
        steps += n as u64;
    }
    steps
}

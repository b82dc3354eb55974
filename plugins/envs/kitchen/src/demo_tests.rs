use super::demo::*;
use crate::*;
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{Env, Rng};

pub(crate) struct Outcome {
    pub completed: Vec<&'static str>,
    pub records: Vec<SubtaskRecord>,
    pub steps: u32,
    pub done_at: Vec<(&'static str, u32)>,
}

pub(crate) fn run(env_id: &str, tasks: &[&str], seed: u64, demo_cfg: Value, verbose: bool) -> Outcome {
    let mut env = KitchenEnv::new(env_id, &json!({})).unwrap();
    let mut demo = Demonstrator::new(&demo_cfg).unwrap();
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut obs = [0f32; OBS_DIM];
    env.reset(seed, &json!({"tasks": tasks}), &mut obs).unwrap();
    demo.begin_episode(tasks, &obs, &mut rng).unwrap();
    let mut done_at = vec![];
    let mut steps = 0;
    loop {
        let a = demo.action(&obs, &mut rng);
        let s = env.step(&a, &mut obs).unwrap();
        steps += 1;
        for t in env.completed_tasks() {
            if !done_at.iter().any(|(n, _)| *n == t) {
                done_at.push((t, steps));
            }
        }
        if verbose {
            let r = |v: &[f32]| v.iter().map(|v| (v*1000.0).round()/1000.0).collect::<Vec<_>>();
            println!("{steps:3} {:?} {} q {:?} obj {:?} | {:?} {:?}", demo.current_subtask(), demo.debug_line(), r(&obs[..9]), r(&obs[11..13]), r(&obs[17..23]), r(&obs[23..30]));
        }
        if s.terminated || s.truncated || demo.finished() {
            break;
        }
    }
    Outcome { completed: env.completed_tasks(), records: demo.records().to_vec(), steps, done_at }
}

#[test]
#[ignore]
fn probe() {
    let task = std::env::var("TASK").unwrap_or("light switch".into());
    let n: u64 = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let noise: f64 = std::env::var("NOISE").ok().and_then(|s| s.parse().ok()).unwrap_or(0.1);
    let tasks: Vec<&str> = task.split(',').collect();
    let mut ok = 0;
    for seed in 0..n {
        let o = run("kitchen-complete-v0", &tasks, seed, json!({"action_noise": noise}), n == 1);
        println!("seed {seed} completed {:?} at {:?} steps {} records {:?}", o.completed, o.done_at, o.steps, o.records);
        if o.completed.len() == tasks.len() { ok += 1; }
    }
    println!("{ok}/{n}");
}

#[test]
#[ignore]
fn probe_door() {
    let mut env = KitchenEnv::new("kitchen-complete-v0", &json!({"obs_noise": false})).unwrap();
    for ang in [-0.1, -0.2, -0.3, -0.6, -1.0] {
        let mut q = D4RL_INIT_QPOS;
        q[22] = ang;
        env.set_qpos(&q).unwrap();
        let mut obs = [0f32; OBS_DIM];
        for _ in 0..5 { env.step(&[0.0; 9], &mut obs).unwrap(); }
        println!("set {ang} -> {}", env.qpos()[22]);
    }
}

#[test]
#[ignore]
fn probe_seed() {
    let task = std::env::var("TASK").unwrap_or("light switch".into());
    let seed: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let tasks: Vec<&str> = task.split(',').collect();
    let o = run("kitchen-complete-v0", &tasks, seed, json!({}), true);
    println!("seed {seed} completed {:?} at {:?} steps {} records {:?}", o.completed, o.done_at, o.steps, o.records);
}

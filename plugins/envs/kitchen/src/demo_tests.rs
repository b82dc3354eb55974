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
        if verbose && std::env::var("ACTIONS").is_ok() {
            println!("   action {:?}", a.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>());
        }
        let s = env.step(&a, &mut obs).unwrap();
        steps += 1;
        for t in env.completed_tasks() {
            if !done_at.iter().any(|(n, _)| *n == t) {
                done_at.push((t, steps));
            }
        }
        if verbose && std::env::var("CONTACTS").is_ok() {
            let m = env.data.model();
            let door = m.name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, "microdoorroot").unwrap() as i32;
            let name = |b: i32| m.id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, b as usize);
            for c in env.data.contact() {
                let b = [m.geom_bodyid()[c.geom[0] as usize], m.geom_bodyid()[c.geom[1] as usize]];
                if b.contains(&door) || std::env::var("CONTACTS").unwrap() == "all" {
                    println!(
                        "   contact {:?}/{} {:?}/{} dist {:.4}",
                        name(b[0]),
                        c.geom[0],
                        name(b[1]),
                        c.geom[1],
                        c.dist
                    );
                }
            }
        }
        if verbose {
            let r = |v: &[f32]| v.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>();
            println!(
                "{steps:3} {:?} {} q {:?} obj {:?} | {:?} {:?}",
                demo.current_subtask(),
                demo.debug_line(),
                r(&obs[..9]),
                r(&obs[11..13]),
                r(&obs[17..23]),
                r(&obs[23..30])
            );
        }
        if s.terminated || s.truncated || demo.finished() {
            break;
        }
    }
    if std::env::var("WAYPOINTS").is_ok() {
        println!("  waypoint steps: {:?}", demo.waypoint_log());
    }
    Outcome { completed: env.completed_tasks(), records: demo.records().to_vec(), steps, done_at }
}

#[test]
#[ignore]
fn probe() {
    let task = std::env::var("TASK").unwrap_or("light switch".into());
    let n: u64 = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let noise: f64 = std::env::var("NOISE").ok().and_then(|s| s.parse().ok()).unwrap_or(0.1);
    let speed: f64 = std::env::var("SPEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let tasks: Vec<&str> = task.split(',').collect();
    let first: u64 = std::env::var("SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut ok = 0;
    for seed in first..first + n {
        let o = run("kitchen-complete-v0", &tasks, seed, json!({"action_noise": noise, "speed": speed}), n == 1);
        println!(
            "seed {seed} completed {:?} at {:?} steps {} records {:?}",
            o.completed, o.done_at, o.steps, o.records
        );
        if o.completed.len() == tasks.len() {
            ok += 1;
        }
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
        for _ in 0..5 {
            env.step(&[0.0; 9], &mut obs).unwrap();
        }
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

fn success_count(task: &str, seeds: std::ops::Range<u64>) -> (usize, Vec<u32>) {
    let mut ok = 0;
    let mut steps = vec![];
    for seed in seeds {
        let o = run("kitchen-complete-v0", &[task], seed, json!({"action_noise": 0.1}), false);
        if o.completed == [task] {
            ok += 1;
            steps.push(o.done_at[0].1);
        }
    }
    (ok, steps)
}

/// Light switch, slide cabinet and kettle from the D4RL reset pose with N(0, 0.1²) action noise
/// and D4RL observation noise: ≥ 6 of 8 (75 %). Measured 10/10 each over seeds 0..10.
#[test]
fn light_slide_kettle_succeed_from_reset() {
    for task in ["light switch", "slide cabinet", "kettle"] {
        let (ok, steps) = success_count(task, 0..8);
        assert!(ok >= 6, "{task}: {ok}/8 successes (steps {steps:?})");
        assert!(steps.iter().all(|&s| s < 100), "{task}: steps {steps:?}");
    }
}

/// Bottom burner: ≥ 8 of 10 (measured 9/10 over seeds 0..10, 82–111 steps; deterministic).
#[test]
fn bottom_burner_succeeds_in_80_percent() {
    let (ok, steps) = success_count("bottom burner", 0..10);
    assert!(ok >= 8, "bottom burner: {ok}/10 successes (steps {steps:?})");
}

/// The bar for the microwave (≥ 70 %): the grasp–pull–release ratchet. Measured 10/10
/// over seeds 0..10, 71–113 steps.
#[test]
fn microwave_succeeds_in_70_percent() {
    let (ok, steps) = success_count("microwave", 0..10);
    assert!(ok >= 7, "microwave: {ok}/10 successes (steps {steps:?})");
}

/// The hinge cabinet (the right door to within 0.3 of 1.45 rad): a grasp-and-pull ratchet of
/// about two pulls. Measured 20/20 over seeds 0..20 at speed 1 (119–159 steps) and at the
/// collection's speed 3 (106–138 steps); the left door stays shut.
#[test]
fn hinge_cabinet_opens_from_reset() {
    let (ok, steps) = success_count("hinge cabinet", 0..6);
    assert!(ok >= 5, "hinge cabinet: {ok}/6 successes (steps {steps:?})");
    assert!(steps.iter().all(|&s| s < 200), "hinge cabinet: steps {steps:?}");
}

/// After the hinge cabinet the hand leaves the open door unyawed, so the next subtask beside it
/// (the slide cabinet) is reached: measured 7/8 at speed 3 (it was 1/8 before the retreat).
#[test]
fn slide_cabinet_follows_the_open_hinge_door() {
    let tasks = ["hinge cabinet", "slide cabinet"];
    let mut both = 0;
    for seed in 0..4 {
        let o = run("kitchen-complete-v0", &tasks, seed, json!({"speed": 3.0}), false);
        both += usize::from(o.completed.len() == 2);
    }
    assert!(both >= 3, "hinge then slide: both done in {both}/4");
}

/// The D4RL order (microwave, kettle, light switch, slide cabinet) in one 280-step episode.
/// Measured 2, 1, 3, 3, 3 tasks for seeds 0..5 (seeds 0..10: 3 tasks in 7).
#[test]
fn d4rl_order_episode_completes_several_tasks() {
    let tasks = ["microwave", "kettle", "light switch", "slide cabinet"];
    let mut total = 0;
    let mut per_seed = vec![];
    for seed in 0..5 {
        let o = run("kitchen-complete-v0", &tasks, seed, json!({}), false);
        assert!(o.steps <= MAX_STEPS);
        assert!(o.completed.contains(&"microwave"), "seed {seed}: {:?}", o.completed);
        total += o.completed.len();
        per_seed.push(o.completed.len());
    }
    assert!(total >= 10, "completed per seed {per_seed:?}");
}

/// Multi-task episodes in one 280-step episode: the complete/partial set and the mixed set, in
/// an order that puts the microwave last. Measured 3, 3, 2 tasks (seeds 0..3) for both.
#[test]
fn multi_task_episodes_complete_several_tasks() {
    for (id, tasks) in [
        ("kitchen-complete-v0", ["kettle", "light switch", "slide cabinet", "microwave"]),
        ("kitchen-mixed-v0", ["kettle", "bottom burner", "light switch", "microwave"]),
    ] {
        for seed in 0..2 {
            let o = run(id, &tasks, seed, json!({}), false);
            assert!(o.steps <= MAX_STEPS);
            assert!(
                o.completed.len() >= 2,
                "{id} seed {seed}: completed {:?} at {:?}, records {:?}",
                o.completed,
                o.done_at,
                o.records
            );
            assert!(o.completed.contains(&"kettle"), "{id} seed {seed}: {:?}", o.completed);
            // records follow the requested order
            let names: Vec<_> = o.records.iter().map(|r| r.name).collect();
            assert_eq!(names[..], tasks[..names.len()]);
        }
    }
}

fn actions(seed: u64, noise: f64, n: usize) -> Vec<u32> {
    let mut env = KitchenEnv::new("kitchen-mixed-v0", &json!({})).unwrap();
    let mut demo = Demonstrator::new(&json!({"action_noise": noise})).unwrap();
    let mut rng = Rng::new(seed);
    let mut obs = [0f32; OBS_DIM];
    env.reset(seed, &json!({}), &mut obs).unwrap();
    demo.begin_episode(&MIXED_TASKS, &obs, &mut rng).unwrap();
    assert_eq!(demo.current_subtask(), Some("microwave"));
    let mut out = vec![];
    for _ in 0..n {
        let a = demo.action(&obs, &mut rng);
        assert!(a.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
        out.extend(a.iter().map(|v| v.to_bits()));
        env.step(&a, &mut obs).unwrap();
    }
    out
}

#[test]
fn deterministic_given_the_seed() {
    assert_eq!(actions(3, 0.1, 30), actions(3, 0.1, 30));
    assert_ne!(actions(3, 0.1, 30), actions(4, 0.1, 30));
    // without action noise the env's observation noise (seeded) still differs per seed
    assert_eq!(actions(5, 0.0, 10), actions(5, 0.0, 10));
}

#[test]
fn config_and_task_names_are_validated() {
    let err = |v: Value| Demonstrator::new(&v).err().expect("error").to_string();
    assert!(err(json!({"noise": 1})).contains("unknown demonstrator config key 'noise'"));
    assert!(err(json!({"action_noise": -1})).contains("'action_noise' must be a number"));
    assert!(err(json!({"speed": 0})).contains("'speed' must be > 0"));
    assert!(err(json!([])).contains("must be a JSON object"));
    let mut d = Demonstrator::new(&json!({"action_noise": 0.0, "subtask_budget": 50})).unwrap();
    assert_eq!(d.config().subtask_budget, 50);
    let obs = [0f32; OBS_DIM];
    let mut rng = Rng::new(0);
    let e = d.begin_episode(&["toaster"], &obs, &mut rng).unwrap_err().to_string();
    assert!(e.contains("unknown kitchen task 'toaster'"), "{e}");
    assert!(d.begin_episode(&["slide_cabinet", "light-switch"], &obs, &mut rng).is_ok());
    assert_eq!(d.current_subtask(), Some("slide cabinet"));
    assert!(!d.finished());
}

/// An element already at its goal is skipped.
#[test]
fn completed_elements_are_skipped() {
    let mut env = KitchenEnv::new("kitchen-complete-v0", &json!({"obs_noise": false})).unwrap();
    let mut q = D4RL_INIT_QPOS;
    q[19] = 0.37; // slide cabinet open
    env.set_qpos(&q).unwrap();
    let mut obs = [0f32; OBS_DIM];
    env.observation(&mut obs).unwrap();
    assert!(element_done(&obs, 3));
    let mut d = Demonstrator::new(&json!({})).unwrap();
    let mut rng = Rng::new(1);
    d.begin_episode(&["slide cabinet", "light switch"], &obs, &mut rng).unwrap();
    assert_eq!(d.current_subtask(), Some("light switch"));
    assert!(d.records()[0].skipped);
}

#[test]
#[ignore]
fn probe_micro_from() {
    let ang: f64 = std::env::var("ANG").ok().and_then(|s| s.parse().ok()).unwrap_or(-0.2);
    let n: u64 = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    for seed in 0..n {
        let mut env = KitchenEnv::new("kitchen-complete-v0", &json!({})).unwrap();
        let mut demo = Demonstrator::new(&json!({"action_noise": 0.1})).unwrap();
        let mut rng = Rng::new(seed ^ 0x5eed);
        let mut obs = [0f32; OBS_DIM];
        env.reset(seed, &json!({"tasks": ["microwave"]}), &mut obs).unwrap();
        let mut q = env.qpos().to_vec();
        q[22] = ang;
        env.set_qpos(&q).unwrap();
        env.observation(&mut obs).unwrap();
        demo.begin_episode(&["microwave"], &obs, &mut rng).unwrap();
        let mut min = 0.0f64;
        let mut steps = 0;
        loop {
            let a = demo.action(&obs, &mut rng);
            let s = env.step(&a, &mut obs).unwrap();
            steps += 1;
            min = min.min(env.qpos()[22]);
            if n == 1 {
                println!("{steps} {} door {:.3}", demo.debug_line(), env.qpos()[22]);
            }
            if s.terminated || s.truncated || demo.finished() {
                break;
            }
        }
        println!("seed {seed} from {ang}: min door {min:.3} final {:.3} steps {steps}", env.qpos()[22]);
    }
}

/// Probe: 4-task orders at several demonstrator speeds, with D4RL observation noise; prints how
/// many episodes finish all 4 within 280 steps and when each task completes.
/// `SPEEDS=1,1.5 SEEDS=6 cargo test --release -p augur-env-kitchen probe_orders -- --ignored --nocapture`
#[test]
#[ignore]
fn probe_orders() {
    let speeds: Vec<f64> =
        std::env::var("SPEEDS").unwrap_or("1".into()).split(',').map(|s| s.parse().unwrap()).collect();
    let seeds: u64 = std::env::var("SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(6);
    let budget: u64 = std::env::var("BUDGET").ok().and_then(|s| s.parse().ok()).unwrap_or(120);
    let orders = std::env::var("ORDERS").unwrap_or("microwave,kettle,light switch,slide cabinet".into());
    for order in orders.split(';') {
        let tasks: Vec<&str> = order.split(',').collect();
        for &speed in &speeds {
            let mut full = 0;
            let mut lens = vec![];
            for seed in 0..seeds {
                let cfg = json!({"action_noise": 0.1, "speed": speed, "subtask_budget": budget});
                let o = run("kitchen-complete-v0", &tasks, seed, cfg, false);
                if o.completed.len() == 4 {
                    full += 1;
                }
                if std::env::var("RECORDS").is_ok() {
                    println!(
                        "  seed {seed}: done {:?}; {:?}",
                        o.done_at,
                        o.records.iter().map(|r| (r.name, r.start_step, r.steps, r.timed_out)).collect::<Vec<_>>()
                    );
                }
                lens.push((o.completed.len(), o.done_at.iter().map(|d| d.1).collect::<Vec<_>>()));
            }
            println!("{order} speed {speed}: {full}/{seeds} all 4 in 280; {lens:?}");
        }
    }
}

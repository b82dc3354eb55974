use super::*;
use augur_plugin::abi::*;

fn env_with(id: &str, config: Value) -> KitchenEnv {
    KitchenEnv::new(id, &config).expect("env builds")
}

fn env(id: &str) -> KitchenEnv {
    env_with(id, json!({}))
}

fn reset(e: &mut KitchenEnv, seed: u64, options: Value) -> [f32; OBS_DIM] {
    let mut obs = [0.0f32; OBS_DIM];
    e.reset(seed, &options, &mut obs).expect("reset");
    obs
}

fn step(e: &mut KitchenEnv, action: [f32; ACT_DIM]) -> ([f32; OBS_DIM], Step) {
    let mut obs = [0.0f32; OBS_DIM];
    let s = e.step(&action, &mut obs).expect("step");
    (obs, s)
}

const ZERO: [f32; ACT_DIM] = [0.0; ACT_DIM];

/// A fixed, varied action sequence (no RNG involved).
fn action(t: usize) -> [f32; ACT_DIM] {
    let mut a = [0.0f32; ACT_DIM];
    for (i, v) in a.iter_mut().enumerate() {
        *v = (0.37 * t as f32 + 1.3 * i as f32).sin() * 1.2;
    }
    a
}

fn bits(o: &[f32]) -> Vec<u32> {
    o.iter().map(|v| v.to_bits()).collect()
}

fn element(name: &str) -> usize {
    element_index(name).unwrap()
}

/// `qpos` with element `i` moved to its default goal.
fn at_goal(mut qpos: [f64; 30], i: usize) -> [f64; 30] {
    let e = &ELEMENTS[i];
    for (&k, &v) in e.indices.iter().zip(e.goal) {
        qpos[k] = v;
    }
    qpos
}

fn current_qpos(e: &KitchenEnv) -> [f64; 30] {
    e.qpos().try_into().unwrap()
}

#[test]
fn model_and_spec_match_the_reference() {
    let e = env("kitchen-complete-v0");
    let m = e.model();
    let f = m.ffi();
    assert_eq!((f.nq, f.nv, f.nu, f.nmocap), (30, 29, 9, 0));
    assert_eq!(f.opt.timestep, TIMESTEP);
    // Position servos with the gains of D4RL's `franka_config.xml`: gain kp, bias (0, -kp, 0).
    let kp = [870.0, 870.0, 870.0, 870.0, 120.0, 120.0, 120.0, 500.0, 500.0];
    for (i, &kp) in kp.iter().enumerate() {
        assert_eq!(m.actuator_gainprm()[i][0], kp, "actuator {i}");
        assert_eq!(&m.actuator_biasprm()[i][..3], &[0.0, -kp, 0.0], "actuator {i}");
    }
    for id in ENV_IDS {
        let spec = env(id).spec();
        spec.check().unwrap();
        assert_eq!(spec.id, id);
        assert_eq!((spec.observation.dim, spec.action.dim, spec.goal.dim), (60, 9, 30));
        assert!((spec.dt - 0.08).abs() < 1e-12);
        assert_eq!(spec.max_steps, 280);
        assert!(spec.position_indices.is_empty());
        assert!(spec.state && spec.render_text);
        assert_eq!(spec.success.kind, "tasks_completed");
        assert_eq!(spec.success.threshold, Some(0.3));
        assert_eq!((spec.action.low(0), spec.action.high(8)), (-1.0, 1.0));
        assert_eq!(spec.extra["threshold"], json!(0.3));
        assert_eq!(spec.extra["elements"].as_array().unwrap().len(), 7);
        assert_eq!(spec.extra["frame_skip"], json!(40));
        let text = augur_plugin::serde_json::to_string(&spec).unwrap();
        assert_eq!(EnvSpec::parse(&text).unwrap(), spec);
    }
    assert_eq!(env("kitchen-partial-v0").spec().extra["tasks"], json!(COMPLETE_TASKS));
    assert_eq!(env("kitchen-mixed-v0").spec().extra["tasks"], json!(MIXED_TASKS));
    assert!(KitchenEnv::new("kitchen-v9", &json!({})).is_err());

    // load_model gives the same model the env steps.
    let raw = load_model("kitchen-mixed-v0", &json!({})).unwrap();
    assert_eq!(raw.ffi().nq, 30);
    assert_eq!(raw.state_size(MJ_STATE_SPEC), e.model().state_size(MJ_STATE_SPEC));
    assert!(load_model("nope", &json!({})).is_err());
}

/// The hard-coded bounds and noise amplitudes equal the vendored `franka_config.xml`.
#[test]
fn constants_match_the_vendored_franka_config() {
    let dir = augur_mujoco::assets::find(&json!({}), "kitchen_franka").unwrap();
    let text = std::fs::read_to_string(dir.join("franka_assets/franka_config.xml")).unwrap();
    let attr = |line: &str, name: &str| -> Vec<f64> {
        let start = line.find(&format!("{name}='")).unwrap() + name.len() + 2;
        let end = start + line[start..].find('\'').unwrap();
        line[start..end].split_whitespace().map(|v| v.parse().unwrap()).collect()
    };
    for i in 0..30 {
        let line = text.lines().find(|l| l.trim_start().starts_with(&format!("<qpos{i} "))).unwrap();
        assert_eq!(attr(line, "pos_noise_amp"), vec![POS_NOISE_AMP[i]], "qpos{i}");
        if i < 9 {
            assert_eq!(attr(line, "pos_bound"), ROBOT_POS_BOUNDS[i].to_vec(), "qpos{i}");
            assert_eq!(attr(line, "vel_bound"), vec![-VELOCITY_LIMIT, VELOCITY_LIMIT], "qpos{i}");
        }
    }
}

#[test]
fn reset_observation_and_goal_layout() {
    let mut e = env_with("kitchen-complete-v0", json!({"obs_noise": false}));
    let obs = reset(&mut e, 3, json!({}));
    for i in 0..30 {
        assert_eq!(obs[i], D4RL_INIT_QPOS[i] as f32, "obs[{i}]");
        assert_eq!(e.qpos()[i], D4RL_INIT_QPOS[i]);
    }
    // complete/partial: light obs[47:49], slide obs[49], microwave obs[52], kettle obs[53:60].
    let mut want = [0.0f32; 30];
    want[17] = -0.69;
    want[18] = -0.05;
    want[19] = 0.37;
    want[22] = -0.75;
    for (k, v) in [-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06].into_iter().enumerate() {
        want[23 + k] = v;
    }
    assert_eq!(&obs[30..], &want);
    let mut g = [0.0f32; 30];
    e.goal(&mut g).unwrap();
    assert_eq!(g, want);

    // With noise (the default), every qpos entry is perturbed within 0.1 × its amplitude.
    let mut n = env("kitchen-complete-v0");
    let obs = reset(&mut n, 3, json!({}));
    let mut moved = 0;
    for i in 0..30 {
        let d = (obs[i] as f64 - D4RL_INIT_QPOS[i]).abs();
        assert!(d <= ROBOT_NOISE_RATIO * POS_NOISE_AMP[i] + 1e-6, "obs[{i}] off by {d}");
        moved += (d > 0.0) as usize;
    }
    assert!(moved >= 28, "only {moved} entries carry noise");
    assert_eq!(&obs[30..], &want, "the goal part is noise-free");
    let robot_only = reset(&mut env_with("kitchen-complete-v0", json!({"obs_noise": "robot"})), 3, json!({}));
    assert!((0..9).all(|i| robot_only[i] != D4RL_INIT_QPOS[i] as f32));
    assert!((9..30).all(|i| robot_only[i] == D4RL_INIT_QPOS[i] as f32));

    // The keyframe reset is available too.
    let mut k = env_with("kitchen-complete-v0", json!({"obs_noise": false, "init_qpos": "keyframe"}));
    let obs = reset(&mut k, 0, json!({}));
    assert_eq!(obs[0], 0.16);
    assert_eq!(obs[7], 0.0);
}

#[test]
fn each_element_at_its_goal_completes_exactly_that_task_once() {
    let all: Vec<&str> = ELEMENTS.iter().map(|e| e.name).collect();
    let mut e = env("kitchen-complete-v0");
    for (i, element) in ELEMENTS.iter().enumerate() {
        reset(&mut e, 10 + i as u64, json!({ "tasks": all }));
        assert_eq!(e.tasks().len(), 7);
        for (j, other) in ELEMENTS.iter().enumerate().take(7) {
            assert!(e.element_distance(j) >= BONUS_THRESH, "{} starts complete", other.name);
        }
        let q = at_goal(current_qpos(&e), i);
        e.set_qpos(&q).unwrap();
        let (_, s) = step(&mut e, ZERO);
        assert_eq!(s.reward, 1.0, "{}", element.name);
        assert!(!s.terminated && !s.truncated);
        assert_eq!(e.completed_tasks(), vec![ELEMENTS[i].name]);
        for _ in 0..3 {
            let (_, s) = step(&mut e, ZERO);
            assert_eq!(s.reward, 0.0, "{} counted twice", ELEMENTS[i].name);
            assert!(!s.terminated);
        }
        assert_eq!(e.completed_tasks(), vec![ELEMENTS[i].name]);
        assert!(e.element_distance(i) < BONUS_THRESH, "{} stayed at its goal", ELEMENTS[i].name);
    }
}

#[test]
fn inactive_elements_give_no_reward_and_mixed_differs() {
    let slide = element("slide cabinet");
    let burner = element("bottom burner");
    let mut complete = env("kitchen-complete-v0");
    let mut mixed = env("kitchen-mixed-v0");
    let oc = reset(&mut complete, 1, json!({}));
    let om = reset(&mut mixed, 1, json!({}));
    // mixed: bottom burner at obs[41:43], nothing at obs[49]; complete the other way round.
    assert_eq!((om[41], om[42], om[49]), (-0.88, -0.01, 0.0));
    assert_eq!((oc[41], oc[42], oc[49]), (0.0, 0.0, 0.37));
    assert_eq!(&om[47..49], &oc[47..49]);
    assert_eq!(&om[52..60], &oc[52..60]);
    assert_eq!(mixed.tasks().names(), MIXED_TASKS.to_vec());

    // The slide cabinet scores in complete but not in mixed; the bottom burner the reverse.
    let q = at_goal(current_qpos(&mixed), slide);
    mixed.set_qpos(&q).unwrap();
    assert_eq!(step(&mut mixed, ZERO).1.reward, 0.0);
    let q = at_goal(current_qpos(&mixed), burner);
    mixed.set_qpos(&q).unwrap();
    assert_eq!(step(&mut mixed, ZERO).1.reward, 1.0);
    assert_eq!(mixed.completed_tasks(), vec!["bottom burner"]);

    let q = at_goal(current_qpos(&complete), burner);
    complete.set_qpos(&q).unwrap();
    assert_eq!(step(&mut complete, ZERO).1.reward, 0.0);
    let q = at_goal(current_qpos(&complete), slide);
    complete.set_qpos(&q).unwrap();
    assert_eq!(step(&mut complete, ZERO).1.reward, 1.0);
    assert_eq!(complete.completed_tasks(), vec!["slide cabinet"]);
}

#[test]
fn all_four_tasks_terminate_with_return_four() {
    for id in ENV_IDS {
        let mut e = env(id);
        reset(&mut e, 2, json!({}));
        let tasks: Vec<usize> = e.tasks().iter().collect();
        let mut total = 0.0;
        // Two tasks first, then the other two.
        let q = at_goal(at_goal(current_qpos(&e), tasks[0]), tasks[1]);
        e.set_qpos(&q).unwrap();
        let (_, s) = step(&mut e, ZERO);
        assert_eq!(s.reward, 2.0, "{id}");
        assert!(!s.terminated && s.info.is_none());
        total += s.reward;
        let q = at_goal(at_goal(current_qpos(&e), tasks[2]), tasks[3]);
        e.set_qpos(&q).unwrap();
        let (_, s) = step(&mut e, ZERO);
        total += s.reward;
        assert!(s.terminated && !s.truncated, "{id}");
        assert_eq!(total, 4.0);
        let info = s.info.unwrap();
        assert_eq!(info["success"], json!(true));
        assert_eq!(info["tasks_completed"], json!(4));
        assert_eq!(info["score"], json!(100.0));
        assert_eq!(e.score(), 100.0);
    }
    // All four on one step: reward 4.
    let mut e = env("kitchen-mixed-v0");
    reset(&mut e, 0, json!({}));
    let mut q = current_qpos(&e);
    for i in e.tasks().iter() {
        q = at_goal(q, i);
    }
    e.set_qpos(&q).unwrap();
    let (_, s) = step(&mut e, ZERO);
    assert_eq!(s.reward, 4.0);
    assert!(s.terminated);
}

#[test]
fn random_actions_stay_finite_and_episodes_truncate_at_280() {
    let mut e = env("kitchen-partial-v0");
    reset(&mut e, 7, json!({}));
    let mut rng = Rng::new(99);
    let mut total = 0.0;
    for t in 1..=280u32 {
        let mut a = [0.0f32; ACT_DIM];
        for v in &mut a {
            *v = rng.uniform(-1.0, 1.0) as f32;
        }
        let (o, s) = step(&mut e, a);
        assert!(o.iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND), "step {t}: {o:?}");
        assert!(e.qpos().iter().all(|v| v.is_finite()));
        total += s.reward;
        if s.terminated {
            panic!("random actions solved the kitchen at step {t}");
        }
        assert_eq!(s.truncated, t == 280, "step {t}");
        assert_eq!(s.info.is_some(), t == 280, "step {t}");
        if t == 280 {
            let info = s.info.unwrap();
            assert_eq!(info["tasks_completed"].as_f64().unwrap(), total);
            assert_eq!(info["success"], json!(false));
        }
    }
    assert_eq!(e.steps(), 280);
    // A shorter limit from the config.
    let mut short = env_with("kitchen-partial-v0", json!({"max_steps": 3}));
    assert_eq!(short.spec().max_steps, 3);
    assert!(!step(&mut short, ZERO).1.truncated);
    assert!(!step(&mut short, ZERO).1.truncated);
    assert!(step(&mut short, ZERO).1.truncated);
}

#[test]
fn zero_action_keeps_the_arm_near_its_start_and_actions_move_it() {
    let mut e = env("kitchen-complete-v0");
    reset(&mut e, 5, json!({}));
    for _ in 0..5 {
        step(&mut e, ZERO);
    }
    // Gravity sag (the target is the last observed pose) plus ±0.01 noise: small after 0.4 s.
    for (i, &init) in D4RL_INIT_QPOS.iter().enumerate().take(7) {
        let d = (e.qpos()[i] - init).abs();
        assert!(d < 0.12, "joint {i} moved {d} under zero action");
    }
    for i in 7..9 {
        assert!(e.qpos()[i] > -1e-3 && e.qpos()[i] < 0.041, "finger {i} at {}", e.qpos()[i]);
    }
    // Full +1 on joint 1 asks for 2 rad/s; the servo (kp 870, damping 100) lags behind a target
    // integrated from the observed pose, so it covers about 0.07 rad per step (0.33 measured).
    reset(&mut e, 5, json!({}));
    let mut a = ZERO;
    a[0] = 1.0;
    for _ in 0..5 {
        step(&mut e, a);
    }
    let moved = e.qpos()[0] - D4RL_INIT_QPOS[0];
    assert!(moved > 0.2 && moved < 0.8, "joint 1 moved {moved}");
    // Out-of-range actions are clipped: 5.0 behaves exactly as 1.0.
    let mut x = env("kitchen-complete-v0");
    let mut y = env("kitchen-complete-v0");
    reset(&mut x, 8, json!({}));
    reset(&mut y, 8, json!({}));
    let mut big = action(0);
    big[2] = 5.0;
    big[3] = -7.0;
    let mut clipped = big;
    clipped[2] = 1.0;
    clipped[3] = -1.0;
    assert_eq!(bits(&step(&mut x, big).0), bits(&step(&mut y, clipped).0));
}

#[test]
fn same_seed_same_trajectory_and_seeds_change_the_noise() {
    let run = |seed: u64| -> Vec<Vec<u32>> {
        let mut e = env("kitchen-mixed-v0");
        let mut out = vec![bits(&reset(&mut e, seed, json!({})))];
        for t in 0..15 {
            out.push(bits(&step(&mut e, action(t)).0));
        }
        out
    };
    assert_eq!(run(4), run(4));
    assert_ne!(run(4)[0], run(5)[0]);
    // Without noise, the seed does not matter.
    let quiet = |seed: u64| {
        let mut e = env_with("kitchen-mixed-v0", json!({"obs_noise": false}));
        reset(&mut e, seed, json!({}));
        bits(&step(&mut e, action(1)).0)
    };
    assert_eq!(quiet(1), quiet(2));
}

#[test]
fn state_round_trip_replays_bit_for_bit() {
    let mut e = env("kitchen-complete-v0");
    reset(&mut e, 11, json!({"tasks": ["microwave", "hinge cabinet", "kettle"]}));
    for t in 0..4 {
        step(&mut e, action(t));
    }
    let q = at_goal(current_qpos(&e), element("microwave"));
    e.set_qpos(&q).unwrap();
    assert_eq!(step(&mut e, action(4)).1.reward, 1.0);
    e.set_goal(&{
        let mut g = [0.0f32; 30];
        e.goal(&mut g).unwrap();
        g[20] = 0.5;
        g
    })
    .unwrap();
    let saved = e.state().unwrap();
    let at_save = e.steps();
    let run = |e: &mut KitchenEnv| -> Vec<(Vec<u32>, Step)> {
        (5..40)
            .map(|t| {
                let (o, s) = step(e, action(t));
                (bits(&o), s)
            })
            .collect()
    };
    let first = run(&mut e);
    e.set_state(&saved).unwrap();
    assert_eq!(e.steps(), at_save);
    assert_eq!(e.state().unwrap(), saved);
    assert_eq!(e.completed_tasks(), vec!["microwave"]);
    assert_eq!(run(&mut e), first);

    // Into another instance (another id, another task set, another seed).
    let mut other = env("kitchen-mixed-v0");
    reset(&mut other, 999, json!({}));
    step(&mut other, action(0));
    other.set_state(&saved).unwrap();
    assert_eq!(other.tasks().names(), vec!["microwave", "hinge cabinet", "kettle"]);
    let mut g = [0.0f32; 30];
    other.goal(&mut g).unwrap();
    assert_eq!(g[20], 0.5);
    assert_eq!(run(&mut other), first);
}

#[test]
fn set_state_rejects_garbage() {
    let mut e = env("kitchen-complete-v0");
    reset(&mut e, 4, json!({}));
    step(&mut e, action(0));
    let good = e.state().unwrap();
    let mut garbage: Vec<Vec<u8>> = vec![vec![], vec![0u8; 3], vec![0xAB; good.len()], good[..good.len() - 1].to_vec()];
    let mut longer = good.clone();
    longer.push(0);
    garbage.push(longer);
    // magic, version, task count (offset 12), first task index (16), completed mask (32).
    for (offset, value) in [(0usize, b'X'), (4, 2), (12, 0), (12, 9), (16, 7), (16, 3), (32, 0x01)] {
        let mut g = good.clone();
        g[offset] = value;
        garbage.push(g);
    }
    let mut nan = good.clone();
    let n = nan.len();
    nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    garbage.push(nan);
    // goal[0] (after the 36-byte prefix and the goal's length) set to 100.
    let mut bad_goal = good.clone();
    bad_goal[40..48].copy_from_slice(&100.0f64.to_le_bytes());
    garbage.push(bad_goal);
    let mut pseudo = 0x1234_5678u32;
    garbage.push(
        (0..good.len())
            .map(|_| {
                pseudo = pseudo.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (pseudo >> 24) as u8
            })
            .collect(),
    );
    for (k, g) in garbage.iter().enumerate() {
        assert!(matches!(e.set_state(g), Err(Error::InvalidArgument(_))), "garbage {k} ({} bytes) accepted", g.len());
        assert_eq!(e.state().unwrap(), good, "a rejected state leaves the env alone");
    }
    e.set_state(&good).unwrap();
}

#[test]
fn reset_options_and_config_are_validated() {
    let mut e = env("kitchen-complete-v0");
    let mut obs = [0.0f32; OBS_DIM];
    reset(&mut e, 1, json!({}));
    step(&mut e, action(0));
    let before = e.state().unwrap();
    let cases = [
        (json!({"tasks": ["microwave", "toaster"]}), "toaster"),
        (json!({"tasks": []}), "empty"),
        (json!({"tasks": ["kettle", "kettle"]}), "twice"),
        (json!({"tasks": "kettle"}), "array"),
        (json!({"tasks": [3]}), "task name"),
        (json!({"speed": 1}), "speed"),
        (json!({"goal": [0.0, 0.0, 0.0]}), "goal"),
        (json!({"goal": "far"}), "goal"),
        (json!({"goal": vec![9.0; 30]}), "goal"),
    ];
    for (options, key) in cases {
        match e.reset(1, &options, &mut obs) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains(key), "{msg}"),
            other => panic!("{options}: {other:?}"),
        }
    }
    match e.reset(1, &json!({"tasks": ["toaster"]}), &mut obs) {
        Err(Error::InvalidArgument(msg)) => {
            assert!(ELEMENTS.iter().all(|el| msg.contains(el.name)), "{msg}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(e.state().unwrap(), before, "a rejected reset leaves the env alone");
    assert!(matches!(e.reset(1, &json!([1]), &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.reset(1, &json!({}), &mut [0.0; 59]), Err(Error::InvalidArgument(_))));

    // A goal of the caller's replaces the tasks' goal vector for the episode.
    let mut g = vec![0.0f32; 30];
    g[22] = -0.5;
    let obs = reset(&mut e, 1, json!({ "goal": g }));
    assert_eq!(obs[30..].to_vec(), g);
    let mut out = [0.0f32; 30];
    e.goal(&mut out).unwrap();
    assert_eq!(out.to_vec(), g);

    // A one-task episode: hinge cabinet only, names may use underscores.
    let obs = reset(&mut e, 1, json!({"tasks": ["hinge_cabinet"]}));
    assert_eq!((obs[50], obs[51]), (0.0, 1.45));
    assert_eq!(obs[30..].iter().filter(|v| **v != 0.0).count(), 1);
    let q = at_goal(current_qpos(&e), element("hinge cabinet"));
    e.set_qpos(&q).unwrap();
    let (_, s) = step(&mut e, ZERO);
    assert!(s.terminated && s.reward == 1.0);
    // The next plain reset goes back to the default tasks.
    reset(&mut e, 1, json!({}));
    assert_eq!(e.tasks().names(), COMPLETE_TASKS.to_vec());

    // Config.
    for (config, key) in [
        (json!({"nope": 1}), "nope"),
        (json!({"obs_noise": 1}), "obs_noise"),
        (json!({"tasks": ["oven"]}), "oven"),
        (json!({"max_steps": 0}), "max_steps"),
        (json!({"init_qpos": "zero"}), "init_qpos"),
        (json!({"assets_dir": 3}), "assets_dir"),
    ] {
        match KitchenEnv::new("kitchen-mixed-v0", &config) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains(key), "{msg}"),
            Err(other) => panic!("{config}: {other:?}"),
            Ok(_) => panic!("{config} accepted"),
        }
    }
    let custom = env_with("kitchen-mixed-v0", json!({"tasks": ["top burner", "microwave"]}));
    assert_eq!(custom.tasks().names(), vec!["top burner", "microwave"]);
    assert_eq!(custom.spec().extra["tasks"], json!(["top burner", "microwave"]));
    assert!(KitchenEnv::new("kitchen-mixed-v0", &json!([1])).is_err());
}

#[test]
fn set_goal_moves_the_targets_and_bad_inputs_are_rejected() {
    let mut e = env("kitchen-complete-v0");
    reset(&mut e, 0, json!({}));
    let mut g = [0.0f32; 30];
    e.goal(&mut g).unwrap();
    // Ask for the microwave as it is now (closed): completes on the next step.
    g[22] = 0.0;
    e.set_goal(&g).unwrap();
    let (o, s) = step(&mut e, ZERO);
    assert_eq!(o[52], 0.0);
    assert_eq!(s.reward, 1.0);
    assert_eq!(e.completed_tasks(), vec!["microwave"]);

    let mut obs = [0.0f32; OBS_DIM];
    assert!(matches!(e.set_goal(&[0.0; 29]), Err(Error::InvalidArgument(_))));
    let mut bad = g;
    bad[3] = 9.0;
    assert!(matches!(e.set_goal(&bad), Err(Error::InvalidArgument(_))));
    bad[3] = f32::NAN;
    assert!(matches!(e.set_goal(&bad), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.goal(&mut [0.0; 31]), Err(Error::InvalidArgument(_))));
    let steps = e.steps();
    assert!(matches!(e.step(&[0.0; 8], &mut obs), Err(Error::InvalidArgument(_))));
    let mut nan = ZERO;
    nan[4] = f32::INFINITY;
    assert!(matches!(e.step(&nan, &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&ZERO, &mut [0.0; 61]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_qpos(&[f64::NAN; 30]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_qpos(&[0.0; 29]), Err(Error::InvalidArgument(_))));
    assert_eq!(e.steps(), steps, "rejected steps do not count");
}

use augur_plugin::testing::assert_fits as lines_fit;

#[test]
fn render_text_shows_tasks_and_fits_any_size() {
    let mut e = env("kitchen-mixed-v0");
    reset(&mut e, 0, json!({}));
    let q = at_goal(current_qpos(&e), element("kettle"));
    e.set_qpos(&q).unwrap();
    step(&mut e, ZERO);
    let text = e.render_text(80, 12, &[]).unwrap();
    lines_fit(&text, 80, 12);
    let lines: Vec<&str> = text.split('\n').collect();
    assert!(
        lines[0].contains("kitchen-mixed-v0") && lines[0].contains("t 1/280") && lines[0].contains("return 1"),
        "{text}"
    );
    for name in MIXED_TASKS {
        assert!(text.contains(name), "{name} missing:\n{text}");
    }
    let kettle = lines.iter().find(|l| l.contains("kettle")).unwrap();
    assert!(kettle.starts_with("[x]") && kettle.contains("done") && kettle.contains("[#"), "{kettle}");
    let micro = lines.iter().find(|l| l.contains("microwave")).unwrap();
    assert!(micro.starts_with("[ ]") && micro.contains("d=0.7"), "{micro}");
    assert!(text.contains("arm  +") || text.contains("arm  -"));
    assert!(text.contains("grip "));
    for (c, r) in [(0, 0), (0, 5), (5, 0), (1, 1), (2, 2), (7, 3), (40, 12), (200, 50), (u32::MAX, 3), (3, u32::MAX)] {
        let t = e.render_text(c, r, &[]).unwrap();
        lines_fit(&t, c.min(4096) as usize, r.min(4096) as usize);
        if c == 0 || r == 0 {
            assert!(t.chars().all(|ch| ch == '\n'));
        }
    }
    assert_eq!(e.render_text(1, 1, &[]).unwrap(), "k");
    let overlay = [AugurOverlayPoint { x: f32::NAN, y: 0.0, z: 0.0, kind: AugurOverlayKind::CURSOR }];
    lines_fit(&e.render_text(40, 12, &overlay).unwrap(), 40, 12);
}

/// The exported entry point works end to end through the C ABI.
#[test]
fn abi_entry_point_offers_all_three_envs() {
    use augur_plugin::testing::{EnvClient, env_ids};
    assert_eq!(unsafe { &*augur_plugin_entry() }.abi_major, AUGUR_ABI_MAJOR);
    assert_eq!(env_ids(augur_plugin_entry), ENV_IDS.to_vec());
    let mut env = EnvClient::create(augur_plugin_entry, ENV_IDS[2], "{}").unwrap();
    assert_eq!(env.spec.id, "kitchen-mixed-v0");
    let (_, info) = env.reset(1, r#"{"tasks":["kettle"]}"#).unwrap();
    assert!(info.contains("kettle"));
    let bad = env.reset(1, r#"{"tasks":["toaster"]}"#).unwrap_err();
    assert_eq!(bad.status, AugurStatus::INVALID_ARGUMENT);
    let (_, res, _) = env.step(&ZERO).unwrap();
    assert_eq!((res.reward, res.terminated, res.truncated), (0.0, 0, 0));
    let bad_cfg = EnvClient::create(augur_plugin_entry, ENV_IDS[2], r#"{"tasks": ["oven"]}"#).err().unwrap();
    assert_eq!(bad_cfg.status, AugurStatus::INVALID_ARGUMENT);
}

use super::*;
use augur_plugin::abi::*;

fn env() -> SawyerEnv {
    SawyerEnv::new(ENV_ID, &json!({})).expect("env builds")
}

fn env_with(config: Value) -> SawyerEnv {
    SawyerEnv::new(ENV_ID, &config).expect("env builds")
}

fn reset(env: &mut SawyerEnv, seed: u64, options: Value) -> [f32; 6] {
    let mut obs = [0.0f32; 6];
    env.reset(seed, &options, &mut obs).expect("reset");
    obs
}

fn step(env: &mut SawyerEnv, action: [f32; 3]) -> ([f32; 6], Step) {
    let mut obs = [0.0f32; 6];
    let s = env.step(&action, &mut obs).expect("step");
    (obs, s)
}

fn goal_of(env: &SawyerEnv) -> [f32; 3] {
    let mut g = [0.0; 3];
    env.goal(&mut g).unwrap();
    g
}

/// A fixed, varied action sequence (deterministic, no RNG involved).
fn action(t: usize) -> [f32; 3] {
    let t = t as f32;
    [(0.37 * t).sin() * 1.3, (0.21 * t + 1.0).cos(), (0.53 * t + 2.0).sin() * 0.8]
}

fn bits(o: &[f32; 6]) -> [u32; 6] {
    o.map(f32::to_bits)
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The proportional controller of the acceptance test: clip(k · (goal − ee) / scale).
fn p_action(ee: [f64; 3], goal: [f32; 3], k: f64) -> [f32; 3] {
    [0, 1, 2].map(|i| (k * (goal[i] as f64 - ee[i]) / ACTION_SCALE).clamp(-1.0, 1.0) as f32)
}

/// Runs a full episode with the proportional controller; returns the first rewarded step
/// (1-based), the final distance and the end-of-episode info.
fn run_p_controller(e: &mut SawyerEnv, k: f64) -> (Option<u32>, f64, Value) {
    let goal = goal_of(e);
    let mut first = None;
    for t in 1..=20u32 {
        let (_, s) = step(e, p_action(e.ee_position(), goal, k));
        assert!(!s.terminated);
        if s.reward == 1.0 && first.is_none() {
            first = Some(t);
        }
        if t < 20 {
            assert!(!s.truncated && s.info.is_none(), "step {t}");
        } else {
            assert!(s.truncated);
            return (first, e.distance(), s.info.expect("info at the end of the episode"));
        }
    }
    unreachable!()
}

fn region_corners() -> Vec<[f64; 3]> {
    let mut v = Vec::new();
    for x in [GOAL_LOW[0], GOAL_HIGH[0]] {
        for y in [GOAL_LOW[1], GOAL_HIGH[1]] {
            for z in [GOAL_LOW[2], GOAL_HIGH[2]] {
                v.push([x, y, z]);
            }
        }
    }
    v
}

#[test]
fn model_loads_with_the_intended_layout() {
    let e = env();
    let m = e.model().ffi();
    assert_eq!((m.nq, m.nv, m.nu, m.nmocap, m.neq), (9, 9, 2, 1, 1), "7 arm joints + 2 fingers; the puck is gone");
    assert_eq!(m.opt.timestep, 0.0025);
    assert!(e.model().name_to_id(MjtObjBase::mjOBJ_BODY, "obj").is_none());
    for body in ["hand", "mocap", "right_l6", "tablelink"] {
        assert!(e.model().name_to_id(MjtObjBase::mjOBJ_BODY, body).is_some(), "{body}");
    }
    // The benchmark's model is the same one.
    let raw = load_model(ENV_ID, &json!({})).unwrap();
    assert_eq!((raw.ffi().nq, raw.ffi().nbody, raw.ffi().ngeom), (m.nq, m.nbody, m.ngeom));
    assert_eq!(raw.eq_data()[0][..11], e.model().eq_data()[0][..11]);
    assert_eq!(raw.eq_data()[0][..7], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert!(load_model("other", &json!({})).is_err());

    let spec = e.spec();
    spec.check().expect("spec is consistent");
    assert_eq!(spec.id, ENV_ID);
    assert!((spec.dt - 0.05).abs() < 1e-12);
    assert_eq!(spec.max_steps, 20);
    assert_eq!((spec.observation.dim, spec.action.dim, spec.goal.dim), (6, 3, 3));
    assert_eq!(spec.position_indices, vec![0, 1, 2]);
    assert!(spec.state && spec.render_text);
    assert_eq!(spec.success.kind, "goal_distance");
    assert_eq!(spec.success.threshold, Some(0.05));
    assert!(spec.success.score.contains("× 100"));
    assert_eq!((spec.action.low(2), spec.action.high(0)), (-1.0, 1.0));
    assert_eq!(spec.observation.high(3), f32::INFINITY);
    assert!(spec.goal.contains(&GOAL_LOW.map(|v| v as f32)) && spec.goal.contains(&GOAL_HIGH.map(|v| v as f32)));
    assert_eq!(spec.extra["action_scale"], json!(ACTION_SCALE));
    assert_eq!(spec.extra["goal_region"]["low"], json!(GOAL_LOW));
    assert_eq!(spec.extra["hand_init"], json!(HAND_INIT));
    // The spec survives the JSON round trip the ABI does (extra's long decimals may lose an ulp).
    let text = augur_plugin::serde_json::to_string(&spec).unwrap();
    let back = EnvSpec::parse(&text).unwrap();
    assert_eq!(EnvSpec { extra: Value::Null, ..back.clone() }, EnvSpec { extra: Value::Null, ..spec.clone() });
    assert_eq!(back.extra["workspace"], spec.extra["workspace"]);

    // The initial end effector sits just below hand_init (finger tips ~4.9 cm under the hand).
    let ee = e.shared().initial_ee();
    assert!(dist3(ee, [0.0, 0.6, 0.151]) < 0.01, "{ee:?}");
    let off = e.shared().ee_offset();
    assert!(off[0].abs() < 0.01 && off[1].abs() < 0.01 && (off[2] + 0.049).abs() < 0.005, "{off:?}");
}

#[test]
fn config_is_checked() {
    assert!(SawyerEnv::new(ENV_ID, &Value::Null).is_ok());
    assert_eq!(env_with(json!({"max_steps": 7})).spec().max_steps, 7);
    for bad in [
        json!({"max_steps": 0}),
        json!({"max_steps": "x"}),
        json!({"frame_skip": 3}),
        json!({"assets_dir": 3}),
        json!([1]),
    ] {
        assert!(matches!(SawyerEnv::new(ENV_ID, &bad), Err(Error::InvalidArgument(_))), "{bad}");
    }
    assert!(matches!(SawyerEnv::new("sawyer-reach-v9", &json!({})), Err(Error::InvalidArgument(_))));
    match SawyerEnv::new(ENV_ID, &json!({"assets_dir": "/nonexistent/augur"})) {
        Err(Error::Failed(msg)) => assert!(msg.contains("metaworld"), "{msg}"),
        Err(e) => panic!("{e:?}"),
        Ok(_) => {
            // $AUGUR_ASSETS_DIR or the build's own assets were found instead: also fine.
        }
    }
}

#[test]
fn reset_starts_at_rest_at_the_initial_position_with_goals_in_the_region() {
    let mut e = env();
    let init = e.shared().initial_ee();
    let mut goals = Vec::new();
    for seed in 0..50 {
        let o = reset(&mut e, seed, json!({}));
        assert_eq!(&o[3..], &[0.0; 3], "seed {seed}: at rest");
        assert_eq!(e.ee_position(), init, "seed {seed}: fixed initial position");
        assert_eq!(e.mocap_position(), HAND_INIT);
        assert_eq!(e.steps(), 0);
        let g = goal_of(&e);
        for k in 0..3 {
            assert!(g[k] as f64 >= GOAL_LOW[k] && g[k] as f64 <= GOAL_HIGH[k], "seed {seed}: {g:?}");
        }
        goals.push(g);
    }
    goals.sort_by(|a, b| a.partial_cmp(b).unwrap());
    goals.dedup();
    assert_eq!(goals.len(), 50, "every seed draws its own goal");
    // The samples spread over the region.
    for k in 0..3 {
        let (lo, hi) = goals.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), g| (l.min(g[k]), h.max(g[k])));
        assert!(hi - lo > 0.6 * (GOAL_HIGH[k] - GOAL_LOW[k]) as f32, "axis {k}: {lo}..{hi}");
    }
    // Fixing the goal keeps the start; the info reports both.
    let info = e.reset(3, &json!({"goal": [0.05, 0.85, 0.1]}), &mut [0.0; 6]).unwrap();
    assert_eq!(goal_of(&e), [0.05, 0.85, 0.1]);
    assert_eq!(info["goal"], json!([0.05f32, 0.85f32, 0.1f32]));
    assert_eq!(info["success"], json!(false));
    assert!((info["distance"].as_f64().unwrap() - e.distance()).abs() < 1e-12);
}

#[test]
fn proportional_controller_reaches_every_goal_within_20_steps() {
    let mut e = env();
    let mut goals: Vec<Option<[f64; 3]>> = region_corners().into_iter().map(Some).collect();
    goals.push(Some([0.0, 0.85, 0.175]));
    goals.extend((0..8).map(|_| None)); // seeds' own goals
    let mut worst = 0;
    for (i, g) in goals.iter().enumerate() {
        for k in [1.0, 0.5] {
            let options = match g {
                Some(g) => json!({ "goal": g }),
                None => json!({}),
            };
            reset(&mut e, 100 + i as u64, options);
            let goal = goal_of(&e);
            let (first, final_d, info) = run_p_controller(&mut e, k);
            let first = first.unwrap_or_else(|| panic!("goal {goal:?} (k {k}) not reached; final distance {final_d}"));
            worst = worst.max(first);
            assert_eq!(info["success"], json!(true));
            assert!(final_d < 0.01, "goal {goal:?} (k {k}): settles on the goal, final distance {final_d}");
            assert!((info["distance"].as_f64().unwrap() - final_d).abs() < 1e-12);
        }
    }
    assert!(worst <= 10, "slowest reach took {worst} steps");
}

#[test]
fn zero_action_keeps_the_end_effector_still() {
    let mut e = env();
    for options in [
        json!({}),
        json!({"start": [0.15, 0.7, 0.1]}),
        json!({"start": WORKSPACE_LOW}),
        json!({"start": WORKSPACE_HIGH}),
    ] {
        let o0 = reset(&mut e, 1, options.clone());
        let p0 = e.ee_position();
        let m0 = e.mocap_position();
        for t in 0..40 {
            let (o, _) = step(&mut e, [0.0; 3]);
            let v = [o[3] as f64, o[4] as f64, o[5] as f64];
            assert!(norm(v) < 0.01, "{options}: step {t} moves at {v:?} m/s");
            assert!(
                dist3(e.ee_position(), p0) < 0.003,
                "{options}: step {t} drifted to {:?} from {p0:?}",
                e.ee_position()
            );
        }
        assert_eq!(e.mocap_position(), m0, "zero action leaves the mocap alone");
        assert_eq!(&o0[3..], &[0.0; 3]);
    }
}

#[test]
fn start_option_places_the_end_effector() {
    let mut e = env();
    let mut starts = vec![[0.0, 0.6, 0.25], [-0.2, 0.5, 0.05], [0.1, 0.85, 0.3]];
    for x in [WORKSPACE_LOW[0], WORKSPACE_HIGH[0]] {
        for y in [WORKSPACE_LOW[1], WORKSPACE_HIGH[1]] {
            for z in [WORKSPACE_LOW[2], WORKSPACE_HIGH[2]] {
                starts.push([x, y, z]);
            }
        }
    }
    for s in starts {
        let o = reset(&mut e, 2, json!({ "start": s, "goal": [0.0, 0.85, 0.175] }));
        assert!(dist3(e.ee_position(), s) < 0.006, "start {s:?}: ee at {:?}", e.ee_position());
        assert_eq!(&o[3..], &[0.0; 3]);
        assert!((0..3).all(|k| (o[k] as f64 - e.ee_position()[k]).abs() < 1e-6));
        // From there the proportional controller still reaches the goal.
        let (first, _, _) = run_p_controller(&mut e, 1.0);
        assert!(first.is_some(), "from start {s:?}");
    }
}

#[test]
fn random_actions_stay_finite_and_inside_the_workspace() {
    let mut e = env_with(json!({"max_steps": 1000}));
    let spec = e.spec();
    let (mlo, mhi) = e.shared().mocap_box();
    let mut rng = Rng::new(77);
    let mut excursion = f64::NEG_INFINITY;
    for episode in 0..3u64 {
        reset(&mut e, episode, json!({}));
        for t in 0..150 {
            // Mostly full-scale pushes (often past ±1, which clips), held for a few steps so
            // the arm is driven into the box's faces and corners.
            let a = [0; 3].map(|_| rng.uniform(-2.0, 2.0) as f32);
            for _ in 0..(1 + t % 4) {
                let (o, s) = step(&mut e, a);
                assert!(o.iter().all(|v| v.is_finite()), "{o:?}");
                assert!(spec.observation.contains(&o), "episode {episode} step {t}: {o:?}");
                assert!(!s.terminated);
                let m = e.mocap_position();
                assert!((0..3).all(|k| m[k] >= mlo[k] && m[k] <= mhi[k]), "mocap {m:?}");
                let p = e.ee_position();
                for k in 0..3 {
                    excursion = excursion.max(WORKSPACE_LOW[k] - p[k]).max(p[k] - WORKSPACE_HIGH[k]);
                    assert!(
                        p[k] >= WORKSPACE_LOW[k] - 0.04 && p[k] <= WORKSPACE_HIGH[k] + 0.04,
                        "episode {episode} step {t}: ee {p:?} left the workspace"
                    );
                }
                assert!(norm(e.ee_velocity()) < 3.0, "speed {:?}", e.ee_velocity());
            }
        }
    }
    // The mocap never leaves its box; the finger tips (4.9 cm below the softly welded hand) swing
    // a little past the workspace under full-speed random motion, about 3 cm at most.
    assert!(excursion > 0.0 && excursion < 0.04, "largest excursion beyond the workspace box: {excursion} m");
}

#[test]
fn actions_are_clipped_and_move_the_end_effector_their_way() {
    let (mut a, mut b) = (env(), env());
    reset(&mut a, 3, json!({}));
    reset(&mut b, 3, json!({}));
    for _ in 0..3 {
        assert_eq!(bits(&step(&mut a, [5.0, -7.0, 1.5]).0), bits(&step(&mut b, [1.0, -1.0, 1.0]).0));
    }
    // One unit of +y moves the mocap 5 cm and, after the step, the end effector follows.
    let mut e = env();
    let o0 = reset(&mut e, 0, json!({}));
    let (o, _) = step(&mut e, [0.0, 1.0, 0.0]);
    assert!((e.mocap_position()[1] - (HAND_INIT[1] + ACTION_SCALE)).abs() < 1e-12);
    assert!(o[1] - o0[1] > 0.03, "moved {}", o[1] - o0[1]);
    assert!(o[4] > 0.6, "vy {}", o[4]);
    let (o2, _) = step(&mut e, [0.0, 0.0, 0.0]);
    assert!((o2[4] as f64 - (o2[1] - o[1]) as f64 / 0.05).abs() < 1e-3, "velocity is the finite difference");
}

#[test]
fn episodes_truncate_at_20_steps_without_terminating() {
    let mut e = env();
    reset(&mut e, 5, json!({"goal": [0.0, 0.85, 0.2]}));
    let goal = goal_of(&e);
    let mut rewards = 0.0;
    for t in 1..=20u32 {
        let a = p_action(e.ee_position(), goal, 1.0);
        let (_, s) = step(&mut e, a);
        assert!(!s.terminated, "reaching the goal does not end the episode");
        assert_eq!(s.truncated, t == 20, "step {t}");
        assert_eq!(s.info.is_some(), t == 20);
        assert_eq!(s.reward, if e.distance() < GOAL_THRESHOLD { 1.0 } else { 0.0 });
        rewards += s.reward;
        if t == 20 {
            let info = s.info.unwrap();
            assert_eq!(info["success"], json!(true));
            assert_eq!(info["steps"], json!(20));
        }
    }
    assert!(rewards >= 10.0, "stays on the goal once there ({rewards} rewarded steps)");
    assert_eq!(e.steps(), 20);

    // Standing still never succeeds.
    reset(&mut e, 5, json!({"goal": [0.0, 0.85, 0.2]}));
    for t in 1..=20u32 {
        let (_, s) = step(&mut e, [0.0; 3]);
        assert_eq!(s.reward, 0.0);
        if t == 20 {
            assert_eq!(s.info.unwrap()["success"], json!(false));
        }
    }
    assert!(!e.reached());
}

#[test]
fn set_goal_moves_the_target() {
    let mut e = env();
    reset(&mut e, 0, json!({"goal": [0.1, 0.9, 0.3]}));
    let p = e.ee_position();
    e.set_goal(&[p[0] as f32, p[1] as f32, (p[2] + 0.02) as f32]).unwrap();
    let (_, s) = step(&mut e, [0.0; 3]);
    assert_eq!(s.reward, 1.0);
    assert!(e.reached());
}

#[test]
fn same_seed_gives_identical_trajectories() {
    let (mut a, mut b) = (env(), env());
    assert_eq!(bits(&reset(&mut a, 42, json!({}))), bits(&reset(&mut b, 42, json!({}))));
    assert_eq!(goal_of(&a), goal_of(&b));
    for t in 0..40 {
        let (oa, sa) = step(&mut a, action(t));
        let (ob, sb) = step(&mut b, action(t));
        assert_eq!(bits(&oa), bits(&ob), "step {t}");
        assert_eq!(sa, sb);
    }
    // Resetting the same instance again replays the same episode, start option included.
    let run = |e: &mut SawyerEnv, options: Value| {
        let mut v = vec![bits(&reset(e, 42, options))];
        for t in 0..20 {
            v.push(bits(&step(e, action(t)).0));
        }
        v
    };
    let first = run(&mut a, json!({}));
    assert_eq!(run(&mut a, json!({})), first);
    assert_eq!(run(&mut b, json!({})), first);
    let s1 = run(&mut a, json!({"start": [0.1, 0.7, 0.2]}));
    assert_eq!(run(&mut b, json!({"start": [0.1, 0.7, 0.2]})), s1);
    assert_ne!(s1, first);
}

#[test]
fn state_round_trip_replays_bit_for_bit() {
    let mut e = env();
    reset(&mut e, 11, json!({}));
    for t in 0..7 {
        step(&mut e, action(t));
    }
    let saved = e.state().unwrap();
    let (mocap, ee, vel, goal, steps) = (e.mocap_position(), e.ee_position(), e.ee_velocity(), goal_of(&e), e.steps());
    let run = |e: &mut SawyerEnv| -> Vec<([u32; 6], Step)> {
        (7..25)
            .map(|t| {
                let (o, s) = step(e, action(t));
                (bits(&o), s)
            })
            .collect()
    };
    let first = run(&mut e);
    assert!(first.iter().any(|(_, s)| s.truncated));
    e.set_state(&saved).unwrap();
    assert_eq!(e.state().unwrap(), saved);
    assert_eq!(
        (e.mocap_position(), e.ee_position(), e.ee_velocity(), goal_of(&e), e.steps()),
        (mocap, ee, vel, goal, steps)
    );
    assert_eq!(run(&mut e), first);

    // Into a fresh instance that was somewhere else entirely.
    let mut other = env();
    reset(&mut other, 999, json!({"start": [-0.2, 0.5, 0.3]}));
    step(&mut other, [1.0, 1.0, -1.0]);
    other.set_state(&saved).unwrap();
    assert_eq!(
        (other.mocap_position(), other.ee_position(), other.ee_velocity(), goal_of(&other)),
        (mocap, ee, vel, goal)
    );
    assert_eq!(run(&mut other), first);

    // The reached flag travels too.
    let mut e = env();
    reset(&mut e, 0, json!({"goal": [0.0, 0.75, 0.15]}));
    let goal = goal_of(&e);
    for _ in 0..6 {
        let a = p_action(e.ee_position(), goal, 1.0);
        step(&mut e, a);
    }
    assert!(e.reached());
    let saved = e.state().unwrap();
    let mut other = env();
    other.set_state(&saved).unwrap();
    assert!(other.reached());
}

#[test]
fn set_state_rejects_garbage() {
    let mut e = env();
    reset(&mut e, 4, json!({}));
    step(&mut e, [0.3, 0.2, 0.1]);
    let good = e.state().unwrap();
    let mut garbage: Vec<Vec<u8>> = vec![vec![], vec![0u8; 3], vec![0xAB; good.len()], good[..good.len() - 1].to_vec()];
    let mut longer = good.clone();
    longer.push(0);
    garbage.push(longer);
    // magic, version, the reached bool (offset 12), the goal's length prefix (offset 45).
    for (offset, value) in [(0usize, b'X'), (4, 2), (12, 7), (45, 4)] {
        let mut g = good.clone();
        g[offset] = value;
        garbage.push(g);
    }
    let mut nan = good.clone();
    let n = nan.len();
    nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    garbage.push(nan);
    let mut bad_goal = good.clone();
    bad_goal[49..53].copy_from_slice(&7.0f32.to_le_bytes());
    garbage.push(bad_goal);
    let mut bad_spec = good.clone();
    let spec_at = 8 + 4 + 1 + 32 + (4 + 12) + 2 * (4 + 24);
    assert_eq!(u32::from_le_bytes(good[spec_at..spec_at + 4].try_into().unwrap()), MJ_STATE_SPEC);
    bad_spec[spec_at] ^= 1;
    garbage.push(bad_spec);
    let mut pseudo = 0x1234_5678u32;
    garbage.push(
        (0..good.len())
            .map(|_| {
                pseudo = pseudo.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (pseudo >> 24) as u8
            })
            .collect(),
    );
    for g in &garbage {
        assert!(matches!(e.set_state(g), Err(Error::InvalidArgument(_))), "accepted {} bytes", g.len());
        assert_eq!(e.state().unwrap(), good, "a rejected state leaves the env alone");
    }
    e.set_state(&good).unwrap();
}

#[test]
fn bad_goals_starts_and_actions_give_clear_errors() {
    let mut e = env();
    reset(&mut e, 1, json!({}));
    step(&mut e, [0.5, 0.5, 0.5]);
    let before = e.state().unwrap();
    let mut obs = [0.0; 6];
    let cases = [
        (json!({"goal": [0.1, 0.8]}), "goal"),
        (json!({"goal": "x"}), "goal"),
        (json!({"goal": [0.1, "y", 0.2]}), "goal"),
        (json!({"goal": [0.0, 0.85, 0.6]}), "goal"),
        (json!({"goal": [0.0, 0.2, 0.2]}), "goal"),
        (json!({"goal": null}), "goal"),
        (json!({"start": [0.0, 0.6, 0.2, 0.0]}), "start"),
        (json!({"start": [0.0, 0.6, 0.0]}), "start"),
        (json!({"start": [1.0, 0.6, 0.2]}), "start"),
        (json!({"start": [0.0, 0.6, 0.2], "speed": 1}), "speed"),
    ];
    for (options, key) in cases {
        match e.reset(1, &options, &mut obs) {
            Err(Error::InvalidArgument(msg)) => {
                assert!(msg.contains(key), "{msg}");
                if key != "speed" {
                    assert!(msg.contains("workspace"), "{msg}");
                }
            }
            other => panic!("{options}: {other:?}"),
        }
    }
    assert!(matches!(e.reset(1, &json!([1, 2]), &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.reset(1, &json!({}), &mut [0.0; 5]), Err(Error::InvalidArgument(_))));
    assert_eq!(e.state().unwrap(), before, "a rejected reset leaves the env alone");

    for g in [[0.0, 0.85, 0.5], [f32::NAN, 0.85, 0.2], [0.0, f32::INFINITY, 0.2], [-0.3, 0.85, 0.2]] {
        match e.set_goal(&g) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains("workspace"), "{msg}"),
            other => panic!("{g:?}: {other:?}"),
        }
    }
    assert!(matches!(e.set_goal(&[0.0, 0.8]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.goal(&mut [0.0; 2]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[0.0, 0.0], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[0.0, f32::NAN, 0.0], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[0.0; 3], &mut [0.0; 7]), Err(Error::InvalidArgument(_))));
    assert_eq!(e.state().unwrap(), before, "rejected calls change nothing");
    // Goals at the workspace's faces are fine.
    e.set_goal(&WORKSPACE_LOW.map(|v| v as f32)).unwrap();
    e.set_goal(&WORKSPACE_HIGH.map(|v| v as f32)).unwrap();
}

use augur_plugin::testing::assert_fits as lines_fit;

fn find(text: &str, ch: char) -> Vec<(usize, usize)> {
    text.split('\n')
        .enumerate()
        .flat_map(|(r, l)| l.chars().enumerate().filter(move |(_, c)| *c == ch).map(move |(c, _)| (r, c)))
        .collect()
}

#[test]
fn render_text_draws_both_views_within_bounds() {
    let mut e = env();
    reset(&mut e, 0, json!({"goal": [0.1, 0.9, 0.3]}));
    // Wide: side by side. The EE (near y 0.6, z 0.15) is below-left of the goal in both views.
    let text = e.render_text(100, 30, &[]).unwrap();
    lines_fit(&text, 100, 30);
    let lines: Vec<&str> = text.split('\n').collect();
    assert_eq!(lines.len(), 30);
    assert!(text.contains("top x-y") && text.contains("side y-z"));
    assert!(lines[29].starts_with("step 0/20") && lines[29].contains("dist"), "{}", lines[29]);
    let by_col = |mut v: Vec<(usize, usize)>| {
        v.sort_by_key(|p| p.1);
        v
    };
    let ats = by_col(find(&text, '@'));
    let gs = by_col(find(&text, 'G'));
    assert_eq!((ats.len(), gs.len()), (2, 2), "\n{text}");
    assert!(ats[0].1 < 50 && ats[1].1 >= 50, "one per panel: {ats:?}");
    for (a, g) in ats.iter().zip(&gs) {
        assert!(a.0 > g.0, "goal is higher up (+y in the top view, +z in the side view): {a:?} {g:?}\n{text}");
    }
    assert!(text.contains('o'), "the goal's radius shows at this size\n{text}");
    assert!(text.contains('_'), "table top in the side view");

    // Tall and narrow: stacked.
    let text = e.render_text(40, 40, &[]).unwrap();
    lines_fit(&text, 40, 40);
    let ats = find(&text, '@');
    assert_eq!(ats.len(), 2, "\n{text}");
    assert!(ats[0].0 < 20 && ats[1].0 >= 19, "stacked: {ats:?}\n{text}");

    // Overlays land in both views at the right axes.
    let pt = |x: f32, y: f32, z: f32, kind| AugurOverlayPoint { x, y, z, kind };
    let overlay = [
        pt(-0.2, 0.5, 0.05, AugurOverlayKind::TRAIL),
        pt(0.2, 0.7, 0.25, AugurOverlayKind::PREDICTED),
        pt(-0.2, 0.85, 0.3, AugurOverlayKind::GOAL),
        pt(0.0, 0.5, 0.33, AugurOverlayKind::CURSOR),
        pt(0.0, f32::NAN, 0.2, AugurOverlayKind::TRAIL),
        pt(9.0, 9.0, 9.0, AugurOverlayKind::PREDICTED),
        pt(0.2, 0.45, 0.3, AugurOverlayKind(9)),
    ];
    let plain = e.render_text(100, 30, &[]).unwrap();
    let text = e.render_text(100, 30, &overlay).unwrap();
    lines_fit(&text, 100, 30);
    for (ch, n) in [('*', 2), ('.', 2), ('g', 2), ('?', 2), ('@', 0), ('G', 0)] {
        assert_eq!(text.matches(ch).count() - plain.matches(ch).count(), n, "{ch} in\n{text}");
    }
    assert_eq!(text.matches('+').count(), plain.matches('+').count() + 2, "two cursors\n{text}");
    // Top view: the trail point (x -0.2) is left of the predicted one (x 0.2) and lower (y 0.5
    // < 0.7). Side view: the trail (y 0.5, z 0.05) is left of and lower than the predicted one
    // (y 0.7, z 0.25).
    let in_panel = |ch: char, right: bool| -> (usize, usize) {
        let v: Vec<_> = find(&text, ch).into_iter().filter(|&(r, c)| r < 29 && (c >= 50) == right).collect();
        assert_eq!(v.len(), 1, "{ch} in panel {right}\n{text}");
        v[0]
    };
    for right in [false, true] {
        let (star, dot) = (in_panel('*', right), in_panel('.', right));
        assert!(star.1 < dot.1 && star.0 > dot.0, "panel {right}: {star:?} {dot:?}\n{text}");
    }

    // Every size fits, tiny ones included.
    for (c, r) in [
        (0, 0),
        (0, 5),
        (5, 0),
        (1, 1),
        (2, 2),
        (1, 7),
        (7, 1),
        (3, 3),
        (6, 4),
        (10, 5),
        (40, 12),
        (80, 24),
        (200, 50),
        (13, 40),
    ] {
        let t = e.render_text(c, r, &overlay).unwrap();
        lines_fit(&t, c as usize, r as usize);
        if c == 0 || r == 0 {
            assert!(t.is_empty());
        } else {
            let last = t.split('\n').next_back().unwrap();
            assert!(last.starts_with("step") || "step".starts_with(last), "{c}x{r}: status line {t:?}");
        }
        if c >= 40 && r >= 12 {
            assert_eq!(find(&t, '@').len(), 2, "{c}x{r}:\n{t}");
            assert!(t.contains('G'), "{c}x{r}:\n{t}");
        }
    }
    let t = e.render_text(u32::MAX, 3, &[]).unwrap();
    assert!(t.contains("step"));
}

/// The exported entry point works end to end through the C ABI, as the host will call it.
#[test]
fn abi_entry_point_creates_a_working_env() {
    use augur_plugin::testing::{EnvClient, env_ids};
    assert_eq!(unsafe { &*augur_plugin_entry() }.abi_major, AUGUR_ABI_MAJOR);
    assert_eq!(env_ids(augur_plugin_entry), [ENV_ID]);
    let mut env = EnvClient::create(augur_plugin_entry, ENV_ID, "{}").unwrap();
    let s = &env.spec;
    assert_eq!((s.observation.dim, s.action.dim, s.goal.dim), (6, 3, 3));
    let (_, info) = env.reset(1, r#"{"goal":[0.0,0.7,0.15]}"#).unwrap();
    assert!(info.contains("distance"));
    let state = env.state().unwrap();
    let act = [0.0f32, 1.0, 0.0];
    let first: Vec<_> = (0..4).map(|_| env.step(&act).unwrap()).collect();
    assert!(first.iter().any(|(_, r, _)| r.reward == 1.0), "passes through the goal 10 cm ahead");
    env.set_state(&state).unwrap();
    let bits = |o: &[f32]| o.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for (o, r, _) in &first {
        let (obs, res, _) = env.step(&act).unwrap();
        assert_eq!((bits(&obs), res), (bits(o), *r));
    }
    assert_eq!(env.set_state(&[1, 2, 3]).unwrap_err().status, AugurStatus::INVALID_ARGUMENT);
    assert_eq!(env.reset(1, r#"{"goal":[0.0,0.7]}"#).unwrap_err().status, AugurStatus::INVALID_ARGUMENT);
    assert!(env.render(0, 0, &[]).unwrap().is_empty());
    assert!(env.render(60, 16, &[]).unwrap().contains('@'));
}

use super::*;
use augur_plugin::abi::*;

fn env() -> PointMassEnv {
    PointMassEnv::new(&json!({})).expect("env builds")
}

fn reset(env: &mut PointMassEnv, seed: u64, options: Value) -> [f32; 4] {
    let mut obs = [0.0f32; 4];
    env.reset(seed, &options, &mut obs).expect("reset");
    obs
}

fn step(env: &mut PointMassEnv, action: [f32; 2]) -> ([f32; 4], Step) {
    let mut obs = [0.0f32; 4];
    let s = env.step(&action, &mut obs).expect("step");
    (obs, s)
}

/// A fixed, varied action sequence (deterministic, no RNG involved).
fn action(t: usize) -> [f32; 2] {
    let t = t as f32;
    [(0.37 * t).sin() * 1.3, (0.21 * t + 1.0).cos()]
}

fn bits(o: &[f32; 4]) -> [u32; 4] {
    o.map(f32::to_bits)
}

#[test]
fn model_loads_with_the_intended_layout() {
    let e = env();
    let m = e.model().ffi();
    assert_eq!((m.nq, m.nv, m.nu), (2, 2, 2));
    assert_eq!(m.opt.timestep, 0.01);
    let spec = e.spec();
    spec.check().expect("spec is consistent");
    assert_eq!(spec.id, ENV_ID);
    assert!((spec.dt - 0.05).abs() < 1e-12);
    assert_eq!(spec.max_steps, 200);
    assert_eq!((spec.observation.dim, spec.action.dim, spec.goal.dim), (4, 2, 2));
    assert_eq!(spec.position_indices, vec![0, 1]);
    assert!(spec.state && spec.render_text);
    assert_eq!(spec.success.kind, "goal_distance");
    assert_eq!(spec.success.threshold, Some(0.1));
    assert_eq!((spec.observation.low(0), spec.observation.high(1)), (-1.0, 1.0));
    assert_eq!(spec.observation.high(2), f32::INFINITY);
    assert_eq!((spec.action.low(1), spec.action.high(0)), (-1.0, 1.0));
    // The spec survives the JSON round trip the ABI does.
    let text = augur_plugin::serde_json::to_string(&spec).unwrap();
    assert_eq!(EnvSpec::parse(&text).unwrap(), spec);
}

#[test]
fn config_is_checked() {
    assert!(PointMassEnv::new(&Value::Null).is_ok());
    let e = PointMassEnv::new(&json!({"max_steps": 7})).unwrap();
    assert_eq!(e.spec().max_steps, 7);
    for bad in [json!({"max_steps": 0}), json!({"max_steps": "x"}), json!({"frame_skip": 3}), json!([1])] {
        assert!(matches!(PointMassEnv::new(&bad), Err(Error::InvalidArgument(_))), "{bad}");
    }
    assert!(create("other-env", &json!({})).is_err());
}

#[test]
fn same_seed_gives_identical_observation_sequences() {
    let (mut a, mut b) = (env(), env());
    assert_eq!(bits(&reset(&mut a, 42, json!({}))), bits(&reset(&mut b, 42, json!({}))));
    let (mut ga, mut gb) = ([0.0; 2], [0.0; 2]);
    a.goal(&mut ga).unwrap();
    b.goal(&mut gb).unwrap();
    assert_eq!(ga, gb);
    for t in 0..150 {
        let (oa, sa) = step(&mut a, action(t));
        let (ob, sb) = step(&mut b, action(t));
        assert_eq!(bits(&oa), bits(&ob), "step {t}");
        assert_eq!(sa, sb);
    }
    // Resetting the same instance again replays the same episode.
    let first = reset(&mut a, 42, json!({}));
    let mut replay = vec![first];
    for t in 0..20 {
        replay.push(step(&mut a, action(t)).0);
    }
    let mut again = vec![reset(&mut a, 42, json!({}))];
    for t in 0..20 {
        again.push(step(&mut a, action(t)).0);
    }
    assert_eq!(replay.iter().map(bits).collect::<Vec<_>>(), again.iter().map(bits).collect::<Vec<_>>());
}

#[test]
fn different_seeds_differ_and_samples_stay_in_range() {
    let mut e = env();
    let o1 = reset(&mut e, 1, json!({}));
    let mut g1 = [0.0; 2];
    e.goal(&mut g1).unwrap();
    let o2 = reset(&mut e, 2, json!({}));
    let mut g2 = [0.0; 2];
    e.goal(&mut g2).unwrap();
    assert_ne!(o1[..2], o2[..2]);
    assert_ne!(g1, g2);
    for seed in 0..200 {
        let o = reset(&mut e, seed, json!({}));
        let mut g = [0.0; 2];
        e.goal(&mut g).unwrap();
        assert!(o[..2].iter().chain(&g).all(|v| v.abs() <= 0.8), "seed {seed}: {o:?} {g:?}");
        assert_eq!(&o[2..], &[0.0, 0.0], "starts at rest");
        assert!(e.distance() >= MIN_START_GOAL_DISTANCE - 1e-6, "seed {seed}");
    }
}

#[test]
fn pushing_plus_x_increases_x() {
    let mut e = env();
    let o0 = reset(&mut e, 3, json!({"start": [-0.5, 0.0], "goal": [0.0, 0.9]}));
    let mut last = o0;
    for t in 0..20 {
        let (o, s) = step(&mut e, [1.0, 0.0]);
        assert!(o[0] > last[0], "x grows at step {t}");
        assert!(o[2] > 0.0);
        assert!((o[1] - o0[1]).abs() < 1e-6, "y stays put");
        assert!(!s.terminated && !s.truncated && s.info.is_none());
        last = o;
    }
    // One second of full thrust covers most of a metre (terminal speed 1.5 m/s, tau 0.25 s).
    assert!(last[0] - o0[0] > 0.8, "moved {}", last[0] - o0[0]);
    // Actions are clipped to the control range: 5.0 acts like 1.0.
    let mut a = env();
    let mut b = env();
    reset(&mut a, 3, json!({"start": [0.0, 0.0], "goal": [0.9, 0.9]}));
    reset(&mut b, 3, json!({"start": [0.0, 0.0], "goal": [0.9, 0.9]}));
    for _ in 0..5 {
        assert_eq!(bits(&step(&mut a, [5.0, -7.0]).0), bits(&step(&mut b, [1.0, -1.0]).0));
    }
}

#[test]
fn walls_hold_the_mass_inside_the_arena() {
    let dirs = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]];
    for dir in dirs {
        let mut e = env();
        reset(&mut e, 0, json!({"start": [0.0, 0.0], "goal": [-0.9 * dir[0] as f64, -0.9 * dir[1] as f64 + 0.01]}));
        let mut max_abs = 0.0f32;
        for _ in 0..200 {
            let (o, _) = step(&mut e, dir);
            max_abs = max_abs.max(o[0].abs()).max(o[1].abs());
        }
        let [x, y] = e.position();
        assert!(max_abs < 0.96, "{dir:?}: reached {max_abs}");
        for (p, d) in [(x, dir[0]), (y, dir[1])] {
            if d != 0.0 {
                // Pressed against the wall: the centre sits one radius from the inner face.
                assert!((p.abs() - START_LIMIT).abs() < 0.01, "{dir:?}: {p}");
            }
        }
    }
}

#[test]
fn reaching_the_goal_rewards_and_terminates() {
    let mut e = env();
    let o = reset(&mut e, 0, json!({"start": [0.0, 0.0], "goal": [0.3, 0.0]}));
    assert_eq!(&o[..2], &[0.0, 0.0]);
    let mut g = [0.0; 2];
    e.goal(&mut g).unwrap();
    assert_eq!(g, [0.3, 0.0]);
    let mut done = None;
    for t in 0..40 {
        let (o, s) = step(&mut e, [1.0, 0.0]);
        if s.terminated {
            done = Some((t, o, s));
            break;
        }
        assert_eq!(s.reward, 0.0);
        assert!(s.info.is_none());
    }
    let (t, o, s) = done.expect("reaches the goal");
    assert!(t < 10, "took {t} steps");
    assert_eq!(s.reward, 1.0);
    assert!(!s.truncated);
    assert!(((o[0] - 0.3).hypot(o[1])) <= 0.1);
    let info = s.info.expect("terminal step has info");
    assert_eq!(info["success"], json!(true));
    assert!(info["distance"].as_f64().unwrap() <= 0.1);

    // A start already at the goal succeeds on the first step.
    let info = e.reset(0, &json!({"start": [0.5, 0.5], "goal": [0.52, 0.5]}), &mut [0.0; 4]).unwrap();
    assert_eq!(info["success"], json!(true));
    let (_, s) = step(&mut e, [0.0, 0.0]);
    assert!(s.terminated && s.reward == 1.0);

    // set_goal moves the target mid-episode.
    reset(&mut e, 0, json!({"start": [-0.5, -0.5], "goal": [0.9, 0.9]}));
    e.set_goal(&[-0.5, -0.45]).unwrap();
    let (_, s) = step(&mut e, [0.0, 0.0]);
    assert!(s.terminated);
}

#[test]
fn episodes_truncate_at_max_steps() {
    let mut e = env();
    reset(&mut e, 5, json!({"start": [-0.5, 0.0], "goal": [0.5, 0.0]}));
    for t in 1..=200u32 {
        let (_, s) = step(&mut e, [0.0, 0.0]);
        assert!(!s.terminated);
        assert_eq!(s.truncated, t == 200, "step {t}");
        assert_eq!(s.info.is_some(), t == 200);
        if t == 200 {
            let info = s.info.unwrap();
            assert_eq!(info["success"], json!(false));
            assert!((info["distance"].as_f64().unwrap() - 1.0).abs() < 1e-9);
        }
    }
    assert_eq!(e.steps(), 200);
}

#[test]
fn reset_options_are_validated() {
    let mut e = env();
    let mut obs = [0.0; 4];
    let cases = [
        (json!({"goal": [0.1]}), "goal"),
        (json!({"goal": "x"}), "goal"),
        (json!({"goal": [0.1, "y"]}), "goal"),
        (json!({"goal": [2.0, 0.0]}), "goal"),
        (json!({"start": [0.0, 0.0, 0.0]}), "start"),
        (json!({"start": [0.99, 0.0]}), "start"),
        (json!({"start": null}), "start"),
        (json!({"speed": 1}), "speed"),
    ];
    let before = e.state().unwrap();
    for (options, key) in cases {
        match e.reset(1, &options, &mut obs) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains(key), "{msg}"),
            other => panic!("{options}: {other:?}"),
        }
    }
    assert_eq!(e.state().unwrap(), before, "a rejected reset leaves the env alone");
    assert!(matches!(e.reset(1, &json!([1, 2]), &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.reset(1, &json!({}), &mut [0.0; 3]), Err(Error::InvalidArgument(_))));
    // Fixing only the goal still samples the start from the seed.
    let a = reset(&mut e, 9, json!({"goal": [0.0, 0.0]}));
    let b = reset(&mut e, 9, json!({}));
    assert_eq!(a, b);
}

#[test]
fn bad_actions_and_goals_are_rejected() {
    let mut e = env();
    let mut obs = [0.0; 4];
    assert!(matches!(e.step(&[0.0], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[f32::NAN, 0.0], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[0.0, 0.0], &mut [0.0; 5]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[0.0, 1.5]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[f32::INFINITY, 0.0]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[0.0]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.goal(&mut [0.0; 3]), Err(Error::InvalidArgument(_))));
    assert_eq!(e.steps(), 0, "rejected steps do not count");
}

#[test]
fn state_round_trip_replays_bit_for_bit() {
    let mut e = env();
    reset(&mut e, 11, json!({}));
    // Run into a wall first so contacts and the warm start are part of the saved state.
    for t in 0..60 {
        step(&mut e, if t < 40 { [1.0, 0.3] } else { action(t) });
    }
    let saved = e.state().unwrap();
    assert_eq!(saved.len(), STATE_HEADER_LEN + 8 * e.model().state_size(MJ_STATE_SPEC));
    let steps_at_save = e.steps();
    let run = |e: &mut PointMassEnv| -> Vec<([u32; 4], Step)> {
        (60..200)
            .map(|t| {
                let (o, s) = step(e, action(t));
                (bits(&o), s)
            })
            .collect()
    };
    let first = run(&mut e);
    assert_ne!(e.steps(), steps_at_save);
    e.set_state(&saved).unwrap();
    assert_eq!(e.steps(), steps_at_save);
    assert_eq!(e.state().unwrap(), saved);
    assert_eq!(run(&mut e), first);
    assert!(first.last().unwrap().1.truncated || first.iter().any(|(_, s)| s.terminated));

    // Restoring into a different instance (same config) works too, goal included.
    let mut other = env();
    reset(&mut other, 999, json!({}));
    other.set_state(&saved).unwrap();
    let (mut g1, mut g2) = ([0.0; 2], [0.0; 2]);
    e.set_state(&saved).unwrap();
    e.goal(&mut g1).unwrap();
    other.goal(&mut g2).unwrap();
    assert_eq!(g1, g2);
    assert_eq!(run(&mut other), first);
}

#[test]
fn set_state_rejects_garbage() {
    let mut e = env();
    reset(&mut e, 4, json!({}));
    let good = e.state().unwrap();
    let mut garbage: Vec<Vec<u8>> = vec![vec![], vec![0u8; 3], vec![0xAB; good.len()], good[..good.len() - 1].to_vec()];
    let mut longer = good.clone();
    longer.push(0);
    garbage.push(longer);
    for (offset, value) in [(0usize, b'X'), (4, 2), (8, 1), (12, 0)] {
        let mut g = good.clone();
        g[offset] = value;
        garbage.push(g);
    }
    let mut nan = good.clone();
    let n = nan.len();
    nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    garbage.push(nan);
    let mut bad_goal = good.clone();
    bad_goal[52..56].copy_from_slice(&7.0f32.to_le_bytes());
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
    for g in &garbage {
        assert!(matches!(e.set_state(g), Err(Error::InvalidArgument(_))), "accepted {} bytes", g.len());
        assert_eq!(e.state().unwrap(), good, "a rejected state leaves the env alone");
    }
    e.set_state(&good).unwrap();
}

use augur_plugin::testing::assert_fits as lines_fit;

#[test]
fn render_text_draws_the_scene_within_bounds() {
    let mut e = env();
    reset(&mut e, 0, json!({"start": [-0.5, -0.5], "goal": [0.5, 0.5]}));
    let text = e.render_text(40, 20, &[]).unwrap();
    lines_fit(&text, 40, 20);
    let lines: Vec<&str> = text.split('\n').collect();
    assert_eq!(lines.len(), 20);
    assert!(lines.iter().all(|l| l.len() == 40));
    assert_eq!(text.matches('@').count(), 1);
    assert_eq!(text.matches('G').count(), 1);
    assert!(lines[0].chars().all(|c| c == '#') && lines[19].chars().all(|c| c == '#'));
    assert!(lines.iter().all(|l| l.starts_with('#') && l.ends_with('#')));
    // +y is up, +x is right: the agent (bottom left) and goal (top right).
    let (ar, ac) = lines.iter().enumerate().find_map(|(r, l)| l.find('@').map(|c| (r, c))).unwrap();
    let (gr, gc) = lines.iter().enumerate().find_map(|(r, l)| l.find('G').map(|c| (r, c))).unwrap();
    assert!(ar > gr && ac < gc, "agent at {ar},{ac}, goal at {gr},{gc}");

    let overlay = [
        AugurOverlayPoint { x: 0.0, y: 0.0, z: 0.0, kind: AugurOverlayKind::PREDICTED },
        AugurOverlayPoint { x: -0.9, y: 0.9, z: 0.0, kind: AugurOverlayKind::TRAIL },
        AugurOverlayPoint { x: 0.9, y: -0.9, z: 0.0, kind: AugurOverlayKind::GOAL },
        AugurOverlayPoint { x: 0.3, y: -0.2, z: 0.0, kind: AugurOverlayKind::CURSOR },
        AugurOverlayPoint { x: 5.0, y: 0.0, z: 0.0, kind: AugurOverlayKind::CURSOR },
        AugurOverlayPoint { x: f32::NAN, y: 0.0, z: 0.0, kind: AugurOverlayKind::TRAIL },
        AugurOverlayPoint { x: -0.5, y: -0.5, z: 0.0, kind: AugurOverlayKind::TRAIL },
    ];
    let text = e.render_text(40, 20, &overlay).unwrap();
    lines_fit(&text, 40, 20);
    for (ch, n) in [('.', 1), ('*', 1), ('g', 1), ('+', 1), ('@', 1), ('G', 1)] {
        assert_eq!(text.matches(ch).count(), n, "{ch} in\n{text}");
    }

    // Tiny and degenerate sizes never panic and never overflow.
    for (c, r) in [(0, 0), (0, 5), (5, 0), (1, 1), (2, 2), (1, 7), (7, 1), (3, 3), (2, 9)] {
        let t = e.render_text(c, r, &overlay).unwrap();
        lines_fit(&t, c as usize, r as usize);
        if c == 0 || r == 0 {
            assert!(t.is_empty());
        } else {
            assert!(t.contains('@') || t.contains('+'), "{c}x{r}: {t:?}");
        }
    }
    let t = e.render_text(2, 2, &[]).unwrap();
    assert_eq!(t.len(), 5);
    assert!(t.contains('@') && t.contains('G'), "{t:?}");
    assert_eq!(e.render_text(1, 1, &[]).unwrap(), "@");
    let t = e.render_text(u32::MAX, 2, &[]).unwrap();
    assert!(t.contains('@'));
}

/// The exported entry point works end to end through the C ABI, as the host will call it.
#[test]
fn abi_entry_point_creates_a_working_env() {
    use augur_plugin::testing::{EnvClient, env_ids};
    let desc = unsafe { &*augur_plugin_entry() };
    assert_eq!(desc.abi_major, AUGUR_ABI_MAJOR);
    assert_eq!(desc.model_factory_count, 0);
    assert_eq!(env_ids(augur_plugin_entry), [ENV_ID]);

    let mut env = EnvClient::create(augur_plugin_entry, ENV_ID, "{}").unwrap();
    assert_eq!(env.spec.observation.dim, 4);
    let (_, info) = env.reset(1, r#"{"start":[0.0,0.0],"goal":[0.2,0.0]}"#).unwrap();
    assert!(info.contains("distance"));
    let state = env.state().unwrap();

    let act = [1.0f32, 0.0];
    let mut first = Vec::new();
    let mut last_info = String::new();
    for _ in 0..5 {
        let (obs, res, info) = env.step(&act).unwrap();
        first.push((obs, res));
        last_info = info;
        if res.terminated == 1 {
            break;
        }
    }
    assert_eq!(first.last().unwrap().1.terminated, 1);
    assert!(last_info.contains("\"success\":true"));

    env.set_state(&state).unwrap();
    for (o, r) in &first {
        let (obs, res, _) = env.step(&act).unwrap();
        assert_eq!((bits_of(&obs), res), (bits_of(o), *r));
    }
    assert_eq!(env.set_state(&[1, 2, 3]).unwrap_err().status, AugurStatus::INVALID_ARGUMENT);

    assert!(env.render(0, 0, &[]).unwrap().is_empty());
    assert!(env.render(20, 10, &[]).unwrap().contains('@'));

    // Batch stepping two instances through step_batch.
    let other = EnvClient::create(augur_plugin_entry, ENV_ID, "").unwrap();
    let mut envs = [env, other];
    EnvClient::step_batch(&mut envs, &[0.5, 0.5, -0.5, -0.5]).unwrap();

    let bad = EnvClient::create(augur_plugin_entry, ENV_ID, r#"{"nope": 1}"#).err().unwrap();
    assert_eq!(bad.status, AugurStatus::INVALID_ARGUMENT);
}

fn bits_of(o: &[f32]) -> Vec<u32> {
    o.iter().map(|v| v.to_bits()).collect()
}

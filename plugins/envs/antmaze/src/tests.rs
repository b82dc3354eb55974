use super::*;
use augur_plugin::abi::*;
use mujoco_rs::prelude::MjtObjBase as MjtObj;

fn env(id: &str) -> AntMazeEnv {
    AntMazeEnv::new(id, &json!({})).expect("env builds")
}

fn reset(e: &mut AntMazeEnv, seed: u64, options: Value) -> [f32; OBS_DIM] {
    let mut obs = [0.0f32; OBS_DIM];
    e.reset(seed, &options, &mut obs).expect("reset");
    obs
}

fn step(e: &mut AntMazeEnv, a: [f32; ACT_DIM]) -> ([f32; OBS_DIM], Step) {
    let mut obs = [0.0f32; OBS_DIM];
    let s = e.step(&a, &mut obs).expect("step");
    (obs, s)
}

fn bits(o: &[f32]) -> Vec<u32> {
    o.iter().map(|v| v.to_bits()).collect()
}

fn random_action(rng: &mut Rng) -> [f32; ACT_DIM] {
    std::array::from_fn(|_| rng.uniform(-1.0, 1.0) as f32)
}

/// A fixed, varied action sequence (no RNG).
fn action(t: usize) -> [f32; ACT_DIM] {
    std::array::from_fn(|k| ((0.3 + 0.07 * k as f32) * t as f32 + k as f32).sin())
}

fn goal_of(e: &AntMazeEnv) -> [f32; 2] {
    let mut g = [0.0; 2];
    e.goal(&mut g).unwrap();
    g
}

#[test]
fn model_matches_the_d4rl_ant_and_maze_layout() {
    for (id, ngeom) in [("antmaze-umaze-v2", 32), ("antmaze-medium-play-v2", 52), ("antmaze-large-diverse-v2", 76)] {
        let e = env(id);
        let m = e.model();
        let f = m.ffi();
        assert_eq!((f.nq, f.nv, f.nu), (15, 14, 8), "{id}");
        assert_eq!(f.ngeom, ngeom, "{id}: geom count of the D4RL ant and maze");
        assert_eq!(f.opt.timestep, 0.02);
        assert_eq!(f.opt.integrator, 1, "RK4");
        for (k, name) in model::ACTUATOR_NAMES.iter().enumerate() {
            assert_eq!(m.id_to_name(MjtObj::mjOBJ_ACTUATOR, k), Some(*name));
        }
        let gear = m.actuator_gear();
        let range = m.actuator_ctrlrange();
        for k in 0..8 {
            assert_eq!(gear[k][0], 1.0);
            assert_eq!(range[k], [-30.0, 30.0]);
        }
        // qpos order: root (7) then hip_1, ankle_1, ..., hip_4, ankle_4.
        for (k, name) in model::JOINT_NAMES.iter().enumerate() {
            let j = m.name_to_id(MjtObj::mjOBJ_JOINT, name).unwrap();
            assert_eq!(m.jnt_qposadr()[j] as usize, 7 + k, "{name}");
        }
        let jr = m.jnt_range();
        let deg = std::f64::consts::PI / 180.0;
        let hip = m.name_to_id(MjtObj::mjOBJ_JOINT, "hip_1").unwrap();
        let ank2 = m.name_to_id(MjtObj::mjOBJ_JOINT, "ankle_2").unwrap();
        assert!((jr[hip][0] + 30.0 * deg).abs() < 1e-9 && (jr[hip][1] - 30.0 * deg).abs() < 1e-9);
        assert!((jr[ank2][0] + 70.0 * deg).abs() < 1e-9 && (jr[ank2][1] + 30.0 * deg).abs() < 1e-9);
        // Walls from the grid: block_i_j at (4j − 4, 4i − 4, 1) with half-size (2, 2, 1).
        let b = m.name_to_id(MjtObj::mjOBJ_GEOM, "block_0_2").unwrap();
        assert_eq!(m.geom_pos()[b], [4.0, -4.0, 1.0]);
        assert_eq!(m.geom_size()[b], [2.0, 2.0, 1.0]);

        let spec = e.spec();
        spec.check().unwrap();
        assert_eq!(spec.id, id);
        assert_eq!((spec.observation.dim, spec.action.dim, spec.goal.dim), (29, 8, 2));
        assert!((spec.dt - 0.1).abs() < 1e-12);
        assert_eq!(spec.max_steps, if id.contains("umaze") { 700 } else { 1000 });
        assert_eq!(spec.position_indices, vec![0, 1]);
        assert!(spec.state && spec.render_text);
        assert_eq!(spec.success.kind, "goal_distance");
        assert_eq!(spec.success.threshold, Some(0.5));
        assert_eq!(spec.extra["maze"], json!(e.maze().to_strings()));
        assert_eq!(spec.extra["cell_size"], json!(4.0));
        let text = augur_plugin::serde_json::to_string(&spec).unwrap();
        assert_eq!(EnvSpec::parse(&text).unwrap(), spec);
    }
    for id in ENV_IDS {
        assert!(AntMazeEnv::new(id, &Value::Null).is_ok(), "{id}");
    }
    assert!(matches!(AntMazeEnv::new("antmaze-huge-v2", &json!({})), Err(Error::InvalidArgument(_))));
    // load_model gives the same model the env steps.
    let m = load_model("antmaze-large-play-v2", &json!({})).unwrap();
    assert_eq!(m.ffi().ngeom, 76);
}

#[test]
fn ant_settles_upright_under_zero_action() {
    let mut e = env("antmaze-umaze-v2");
    for seed in 0..3 {
        reset(&mut e, seed, json!({}));
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..100 {
            step(&mut e, [0.0; 8]);
            zmin = zmin.min(e.torso_z());
            zmax = zmax.max(e.torso_z());
        }
        assert!(zmin > 0.3 && zmax < 1.0, "seed {seed}: torso z in [{zmin}, {zmax}]");
        assert!(e.torso_up() > 0.95, "seed {seed}: up {}", e.torso_up());
        let v = e.qvel();
        assert!(v[..3].iter().all(|x| x.abs() < 0.05), "seed {seed}: at rest, v {:?}", &v[..3]);
        let [x, y] = e.position();
        assert!(x.hypot(y) < 0.5, "seed {seed}: stays near the start ({x}, {y})");
    }
}

#[test]
fn random_actions_stay_finite_in_every_maze() {
    for (n, id) in ENV_IDS.iter().enumerate() {
        let mut e = env(id);
        reset(&mut e, n as u64, json!({}));
        let mut rng = Rng::new(100 + n as u64);
        for t in 0..1000 {
            let (o, s) = step(&mut e, random_action(&mut rng));
            assert!(o.iter().all(|v| v.is_finite()), "{id} step {t}: {o:?}");
            let [x, y] = e.position();
            assert!(!e.maze().is_wall_at(x, y), "{id} step {t}: torso inside a wall at ({x}, {y})");
            assert!(e.torso_z() < 2.0, "{id} step {t}: z {}", e.torso_z());
            if s.terminated {
                break;
            }
        }
    }
}

#[test]
fn teleporting_onto_the_goal_rewards_and_terminates() {
    let mut e = env("antmaze-umaze-v2");
    reset(&mut e, 7, json!({}));
    for _ in 0..20 {
        step(&mut e, [0.0; 8]);
    }
    let saved = e.state().unwrap();
    let g = goal_of(&e);
    let (gx, gy) = (g[0] as f64, g[1] as f64);
    assert!((0.0..=1.5).contains(&gx) && (8.0..=9.5).contains(&gy), "umaze target range: {g:?}");

    e.teleport(gx, gy).unwrap();
    let (o, s) = step(&mut e, [0.0; 8]);
    assert!((o[0] as f64 - gx).hypot(o[1] as f64 - gy) < 0.1);
    assert_eq!(s.reward, 1.0);
    assert!(s.terminated && !s.truncated);
    let info = s.info.expect("terminal info");
    assert_eq!(info["success"], json!(true));

    e.set_state(&saved).unwrap();
    e.teleport(gx, gy - 0.6).unwrap();
    let (_, s) = step(&mut e, [0.0; 8]);
    assert!((e.distance() - 0.6).abs() < 0.05, "d {}", e.distance());
    assert_eq!(s.reward, 0.0);
    assert!(!s.terminated && s.info.is_none());

    // set_goal moves the target under the ant.
    let [x, y] = e.position();
    e.set_goal(&[x as f32 + 0.3, y as f32]).unwrap();
    let (_, s) = step(&mut e, [0.0; 8]);
    assert!(s.terminated && s.reward == 1.0);
}

/// Pushes the torso with an external horizontal force of 1.3× the ant's weight for 200
/// steps; returns the torso positions.
fn push(e: &mut AntMazeEnv, dir: [f64; 2]) -> Vec<[f64; 2]> {
    let f = 1.3 * e.model().totalmass() * 9.81;
    let mut path = Vec::new();
    for _ in 0..200 {
        {
            let xfrc = e.data.xfrc_applied_mut();
            xfrc[1] = [f * dir[0], f * dir[1], 0.0, 0.0, 0.0, 0.0];
        }
        step(e, [0.0; 8]);
        path.push(e.position());
    }
    path
}

#[test]
fn walls_block_a_push() {
    let mut e = env("antmaze-umaze-v2");
    // Control: pushing +x from the start runs along the free corridor (1,1) → (1,3).
    reset(&mut e, 1, json!({}));
    let path = push(&mut e, [1.0, 0.0]);
    let [x, _] = *path.last().unwrap();
    assert!(x > 9.0, "the push is strong enough to move the ant: x {x}");
    // The corridor's far end, (1,4), is a wall at x ∈ [10, 14].
    assert!(path.iter().all(|p| p[0] < 10.0), "stopped by the east wall");

    // Pushing +y from the start: wall (2,1) spans y ∈ [2, 6]; the goal row (3, ·) is behind it.
    reset(&mut e, 1, json!({}));
    let path = push(&mut e, [0.0, 1.0]);
    let ymax = path.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    assert!(ymax < 2.0, "torso crossed into the wall: y {ymax}");
    assert!(ymax > 1.0, "the ant was pushed up to the wall: y {ymax}");
    for p in &path {
        assert_eq!(e.maze().xy_to_cell(p[0], p[1]).map(|c| c.0), Some(1), "stays in row 1: {p:?}");
    }

    // Teleported next to the wall from the goal side, pushing −y: it never crosses back.
    reset(&mut e, 2, json!({"start_cell": [3, 1]}));
    let path = push(&mut e, [0.0, -1.0]);
    let ymin = path.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    assert!(ymin > 6.0, "crossed the wall from above: y {ymin}");
}

#[test]
fn same_seed_same_episode_and_seeds_differ() {
    let (mut a, mut b) = (env("antmaze-medium-play-v2"), env("antmaze-medium-play-v2"));
    assert_eq!(bits(&reset(&mut a, 42, json!({}))), bits(&reset(&mut b, 42, json!({}))));
    assert_eq!(goal_of(&a), goal_of(&b));
    for t in 0..100 {
        let (oa, sa) = step(&mut a, action(t));
        let (ob, sb) = step(&mut b, action(t));
        assert_eq!(bits(&oa), bits(&ob), "step {t}");
        assert_eq!(sa, sb);
    }
    let o1 = reset(&mut a, 1, json!({}));
    let g1 = goal_of(&a);
    let o2 = reset(&mut a, 2, json!({}));
    let g2 = goal_of(&a);
    assert_ne!(bits(&o1), bits(&o2));
    assert_ne!(g1, g2, "the target is re-sampled on every reset");
    // Reset noise: qpos within ±0.1 of qpos0 (xy at the origin), velocities noisy.
    for seed in 0..50 {
        let o = reset(&mut a, seed, json!({}));
        let q0 = [0.0, 0.0, 0.75, 1.0, 0.0, 0.0, 0.0];
        for i in 0..15 {
            let base = if i < 7 { q0[i] } else { 0.0 };
            assert!((o[i] as f64 - base).abs() <= 0.1 + 1e-6, "seed {seed} qpos[{i}] = {}", o[i]);
        }
        assert!(o[15..].iter().any(|v| *v != 0.0));
        let g = goal_of(&a);
        assert!((20.0..=21.5).contains(&g[0]) && (20.0..=21.5).contains(&g[1]), "medium target {g:?}");
    }
}

#[test]
fn state_round_trip_replays_bit_for_bit() {
    let mut e = env("antmaze-umaze-v2");
    reset(&mut e, 11, json!({}));
    for t in 0..60 {
        step(&mut e, action(t));
    }
    let saved = e.state().unwrap();
    let trail = e.trail();
    let steps = e.steps();
    let run = |e: &mut AntMazeEnv| -> Vec<(Vec<u32>, Step)> {
        (60..160)
            .map(|t| {
                let (o, s) = step(e, action(t));
                (bits(&o), s)
            })
            .collect()
    };
    let first = run(&mut e);
    assert_ne!(e.trail(), trail);
    e.set_state(&saved).unwrap();
    assert_eq!(e.steps(), steps);
    assert_eq!(e.trail(), trail, "the trail is part of the state");
    assert_eq!(e.state().unwrap(), saved);
    assert_eq!(run(&mut e), first);

    let mut other = env("antmaze-umaze-diverse-v2");
    reset(&mut other, 999, json!({}));
    other.set_state(&saved).unwrap();
    e.set_state(&saved).unwrap();
    assert_eq!(goal_of(&other), goal_of(&e));
    assert_eq!(run(&mut other), first);
    // The RNG is restored too: a later reset is unaffected, but the state carries it.
    assert_eq!(other.rng, e.rng);

    // A state from a different maze is refused.
    let mut medium = env("antmaze-medium-play-v2");
    let err = medium.set_state(&saved).unwrap_err();
    assert!(err.message().contains("different maze"), "{err}");
}

#[test]
fn set_state_rejects_garbage() {
    let mut e = env("antmaze-umaze-v2");
    reset(&mut e, 4, json!({}));
    let good = e.state().unwrap();
    let mut garbage: Vec<Vec<u8>> = vec![vec![], vec![0u8; 3], vec![0xAB; good.len()], good[..good.len() - 1].to_vec()];
    let mut longer = good.clone();
    longer.push(0);
    garbage.push(longer);
    for (offset, value) in [(0usize, b'X'), (4, 2), (8, 1), (16, 0)] {
        let mut g = good.clone();
        g[offset] ^= value | 1;
        garbage.push(g);
    }
    let mut nan = good.clone();
    let n = nan.len();
    nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    garbage.push(nan);
    // goal: after magic 4, version 4, fingerprint 8, spec 4, steps 4, rng 32, length 4.
    let mut bad_goal = good.clone();
    bad_goal[64..68].copy_from_slice(&500.0f32.to_le_bytes());
    garbage.push(bad_goal);
    let mut bad_trail = good.clone();
    bad_trail[72..76].copy_from_slice(&999u32.to_le_bytes());
    garbage.push(bad_trail);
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
fn custom_grid_via_config() {
    let grid = json!({"maze": ["#####", "#R.E#", "#####"], "max_steps": 5});
    let mut e = AntMazeEnv::new("antmaze-umaze-v2", &grid).unwrap();
    assert_eq!(e.model().ffi().ngeom, 14 + 12);
    let spec = e.spec();
    assert_eq!(spec.max_steps, 5);
    assert_eq!(spec.extra["maze"], json!(["#####", "#R.E#", "#####"]));
    assert_eq!(spec.extra["goal_cells"], json!([[1, 3]]));
    assert_eq!(spec.extra["maze_source"], json!("config"));
    // R at (1,1) is the origin; the E cell (1,3) is centred at (8, 0).
    for seed in 0..30 {
        reset(&mut e, seed, json!({}));
        let g = goal_of(&e);
        assert!((8.0..=9.5).contains(&g[0]) && (0.0..=1.5).contains(&g[1]), "{g:?}");
    }
    for t in 1..=5 {
        let (_, s) = step(&mut e, [0.0; 8]);
        assert_eq!(s.truncated, t == 5);
    }
    // A newline-separated string and a grid whose R is not at (1,1).
    let e2 = AntMazeEnv::new("antmaze-large-play-v2", &json!({"maze": "######\n#...E#\n#.R..#\n######"})).unwrap();
    assert_eq!(e2.maze().reset_cell(), (2, 2));
    assert_eq!(e2.maze().cell_to_xy(1, 4), [8.0, -4.0]);
    assert_eq!(e2.maze().xy_to_cell(0.0, 0.0), Some((2, 2)));
    assert!(e2.distance() > 8.0);

    let cases: [(Value, &str); 9] = [
        (json!({"maze": ["#####", "#R.E", "#####"]}), "row 1 has 4 columns"),
        (json!({"maze": ["#####", "#Rx.E#"]}), "row 1"),
        (json!({"maze": ["#####", "#R?E#", "#####"]}), "row 1, col 2"),
        (json!({"maze": ["#####", "#R.R#", "#E..#"]}), "row 1, col 3"),
        (json!({"maze": ["#####", "#..E#", "#####"]}), "no reset cell"),
        (json!({"maze": ["#####", "#R..#", "#####"]}), "no goal"),
        (json!({"maze": []}), "no rows"),
        (json!({"maze": ["#####", 5]}), "row 1"),
        (json!({"mazes": []}), "unknown config key"),
    ];
    for (cfg, needle) in cases {
        match AntMazeEnv::new("antmaze-umaze-v2", &cfg) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains(needle), "{cfg}: {msg}"),
            Err(e) => panic!("{cfg}: wrong kind {e:?}"),
            Ok(_) => panic!("{cfg}: accepted"),
        }
    }
    assert!(matches!(AntMazeEnv::new("antmaze-umaze-v2", &json!({"max_steps": 0})), Err(Error::InvalidArgument(_))));
    assert!(matches!(AntMazeEnv::new("antmaze-umaze-v2", &json!([1])), Err(Error::InvalidArgument(_))));
}

#[test]
fn reset_options_are_validated_and_applied() {
    let mut e = env("antmaze-large-play-v2");
    // start_cell: the ant starts at that cell's centre (± the reset noise).
    let o = reset(&mut e, 3, json!({"start_cell": [7, 8]}));
    assert!((o[0] - 28.0).abs() <= 0.1 && (o[1] - 24.0).abs() <= 0.1, "{:?}", &o[..2]);
    // goal_cell: the target is sampled in that cell.
    reset(&mut e, 3, json!({"goal_cell": [1, 4]}));
    let g = goal_of(&e);
    assert!((12.0..=13.5).contains(&g[0]) && (0.0..=1.5).contains(&g[1]), "{g:?}");
    // goal: fixed.
    let info = e.reset(3, &json!({"goal": [4.0, 8.0]}), &mut [0.0; OBS_DIM]).unwrap();
    assert_eq!(goal_of(&e), [4.0, 8.0]);
    assert_eq!(info["goal_cell"], json!([3, 2]));

    let before = e.state().unwrap();
    let cases = [
        (json!({"start_cell": [0, 0]}), "wall"),
        (json!({"start_cell": [20, 1]}), "outside"),
        (json!({"goal_cell": [2, 2]}), "wall"),
        (json!({"goal_cell": [1]}), "goal_cell"),
        (json!({"goal": [1000.0, 0.0]}), "outside the maze"),
        (json!({"goal": [1.0]}), "goal"),
        (json!({"goal": [1.0, 2.0], "goal_cell": [1, 1]}), "exclusive"),
        (json!({"speed": 1}), "speed"),
    ];
    for (opt, needle) in cases {
        match e.reset(1, &opt, &mut [0.0; OBS_DIM]) {
            Err(Error::InvalidArgument(msg)) => assert!(msg.contains(needle), "{opt}: {msg}"),
            other => panic!("{opt}: {other:?}"),
        }
    }
    assert_eq!(e.state().unwrap(), before, "a rejected reset leaves the env alone");
    assert!(matches!(e.reset(1, &json!([1]), &mut [0.0; OBS_DIM]), Err(Error::InvalidArgument(_))));
    // Large-maze targets over many seeds.
    for seed in 0..50 {
        reset(&mut e, seed, json!({}));
        let g = goal_of(&e);
        assert!((32.0..=33.5).contains(&g[0]) && (24.0..=25.5).contains(&g[1]), "{g:?}");
    }
}

#[test]
fn bad_actions_and_goals_are_rejected_and_actions_clip() {
    let mut e = env("antmaze-umaze-v2");
    let mut obs = [0.0; OBS_DIM];
    assert!(matches!(e.step(&[0.0; 7], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[f32::NAN; 8], &mut obs), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.step(&[0.0; 8], &mut [0.0; 28]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[0.0, 100.0]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[f32::INFINITY, 0.0]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.set_goal(&[0.0]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.goal(&mut [0.0; 3]), Err(Error::InvalidArgument(_))));
    assert!(matches!(e.reset(0, &json!({}), &mut [0.0; 3]), Err(Error::InvalidArgument(_))));
    assert_eq!(e.steps(), 0);
    assert!(matches!(e.set_qpos_qvel(&[0.0; 15], &[f64::NAN; 14]), Err(Error::InvalidArgument(_))));

    let (mut a, mut b) = (env("antmaze-umaze-v2"), env("antmaze-umaze-v2"));
    reset(&mut a, 5, json!({}));
    reset(&mut b, 5, json!({}));
    for _ in 0..5 {
        let big = [5.0, -7.0, 2.0, -2.0, 1.5, -1.5, 100.0, -100.0];
        let unit = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0];
        assert_eq!(bits(&step(&mut a, big).0), bits(&step(&mut b, unit).0));
    }
    assert_eq!(a.data.ctrl()[0], 30.0);
}

#[test]
fn bfs_paths_on_the_builtin_mazes() {
    let cases = [(Maze::umaze(), 6, 7), (Maze::medium(), 10, 26), (Maze::large(), 14, 46)];
    for (m, len, nfree) in cases {
        let (from, to) = (m.reset_cell(), m.goal_cells()[0]);
        let path = m.bfs_path(from, to).unwrap();
        assert_eq!(path.len() - 1, len, "{:?}", m.to_strings());
        assert_eq!(m.bfs_distance(from, to), Some(len));
        assert_eq!((path[0], *path.last().unwrap()), (from, to));
        for w in path.windows(2) {
            let d = w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1);
            assert_eq!(d, 1);
            assert!(m.is_free(w[1].0, w[1].1));
        }
        assert_eq!(m.free_cells().len(), nfree);
        assert_eq!(m.bfs_distance(from, from), Some(0));
        assert_eq!(m.bfs_path(from, (0, 0)), None, "a wall end");
        assert_eq!(m.bfs_path(from, (99, 99)), None);
    }
    assert_eq!(Maze::umaze().goal_cells(), &[(3, 1)]);
    assert_eq!(Maze::medium().goal_cells(), &[(6, 6)]);
    assert_eq!(Maze::large().goal_cells(), &[(7, 9)]);
    // umaze path, hand-checked: along row 1, down column 3, back along row 3.
    assert_eq!(
        Maze::umaze().bfs_path((1, 1), (3, 1)).unwrap(),
        vec![(1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (3, 2), (3, 1)]
    );
    // medium: a dead end to the goal corner, hand-checked.
    assert_eq!(Maze::medium().bfs_distance((5, 1), (6, 6)), Some(10));
    // Unreachable: two pockets.
    let m = Maze::parse(&["#####", "#R#E#", "#####"]).unwrap();
    assert_eq!(m.bfs_path((1, 1), (1, 3)), None);
    // Sampling free cells only ever returns free cells.
    let mut rng = Rng::new(3);
    let l = Maze::large();
    for _ in 0..200 {
        let (r, c) = l.sample_free_cell(&mut rng);
        assert!(l.is_free(r, c));
    }
}

#[test]
fn frames_convert_and_round_trip() {
    let m = Maze::umaze();
    assert_eq!(m.cell_to_xy(1, 1), [0.0, 0.0]);
    assert_eq!(m.cell_to_xy(3, 1), [0.0, 8.0]);
    assert_eq!(Maze::medium().cell_to_xy(6, 6), [20.0, 20.0]);
    assert_eq!(Maze::large().cell_to_xy(7, 9), [32.0, 24.0]);
    for maze in [Maze::umaze(), Maze::medium(), Maze::large()] {
        for r in 0..maze.rows() {
            for c in 0..maze.cols() {
                let [x, y] = maze.cell_to_xy(r, c);
                assert_eq!(maze.xy_to_cell(x, y), Some((r, c)));
                assert_eq!(maze.xy_to_cell(x + 1.99, y - 1.99), Some((r, c)));
            }
        }
        assert_eq!(maze.xy_to_cell(-6.5, 0.0), None);
        assert_eq!(maze.xy_to_cell(f64::NAN, 0.0), None);
        // D4RL frame ↔ Gymnasium-Robotics frame, both forms agree and round-trip.
        let (w, h) = (maze.cols(), maze.rows());
        for p in [[0.0, 0.0], [3.25, -1.5], [32.75, 24.75]] {
            let g = maze.d4rl_to_gymnasium(p);
            assert_eq!(g, maze::d4rl_to_gymnasium(p, w, h));
            assert_eq!(maze.gymnasium_to_d4rl(g), p);
            assert_eq!(maze::gymnasium_to_d4rl(g, w, h), p);
        }
        // GR centres the grid: the four corner cells map to ±(W·s/2 − s/2), ±(H·s/2 − s/2).
        let s = maze.scale();
        let g = maze.d4rl_to_gymnasium(maze.cell_to_xy(0, 0));
        assert_eq!(g, [-(w as f64) * s / 2.0 + s / 2.0, h as f64 * s / 2.0 - s / 2.0]);
    }
    assert_eq!(maze::d4rl_to_gymnasium([1.0, 2.0], 5, 5), [-3.0, 2.0], "umaze: (x − 4, 4 − y)");
    assert_eq!(maze::d4rl_to_gymnasium([1.0, 2.0], 8, 8), [-9.0, 8.0], "medium: (x − 10, 10 − y)");
    assert_eq!(maze::d4rl_to_gymnasium([1.0, 2.0], 12, 9), [-17.0, 10.0], "large: (x − 18, 12 − y)");
    // D4RL's own _xy_to_rowcol: (int(1 + y/4), int(1 + x/4)), clamped at 1e-4.
    assert_eq!(m.d4rl_xy_to_rowcol(0.5, 8.5), (3, 1));
    assert_eq!(m.d4rl_xy_to_rowcol(-3.0, -3.0), (1, 1));
    assert_eq!(m.d4rl_xy_to_rowcol(4.5, 0.1), (1, 2));
    // Wall test points.
    assert!(m.is_wall_at(0.0, 4.0) && !m.is_wall_at(8.0, 4.0) && m.is_wall_at(100.0, 0.0));
}

use augur_plugin::testing::assert_fits as lines_fit;

#[test]
fn render_text_draws_maze_ant_goal_trail_and_overlay() {
    let mut e = env("antmaze-umaze-v2");
    reset(&mut e, 0, json!({}));
    for t in 0..30 {
        step(&mut e, action(t));
    }
    let p = |x: f32, y: f32, kind| AugurOverlayPoint { x, y, z: 0.0, kind };
    let overlay = [
        p(8.0, 0.0, AugurOverlayKind::PREDICTED),
        p(8.0, 8.0, AugurOverlayKind::TRAIL),
        p(-1.5, 9.0, AugurOverlayKind::GOAL),
        p(8.0, 4.0, AugurOverlayKind::CURSOR),
        p(500.0, 0.0, AugurOverlayKind::CURSOR),
        p(f32::NAN, 0.0, AugurOverlayKind::TRAIL),
    ];
    let text = e.render_text(40, 12, &overlay).unwrap();
    lines_fit(&text, 40, 12);
    for ch in ['#', '@', 'G', '.', 'g', '+', '*'] {
        assert!(text.contains(ch), "{ch} missing in\n{text}");
    }
    assert!(text.lines().last().unwrap().starts_with("step 30/700"), "{text}");
    // +y up: the goal (row 3) is drawn above the ant (row 1).
    let lines: Vec<&str> = text.lines().collect();
    let find = |ch: char| lines.iter().position(|l| l.contains(ch)).unwrap();
    assert!(find('G') < find('@'), "\n{text}");
    // Each cell is an exact 4×2 block at 40×12: the wall row 2 has 2 lines of "####" blocks.
    let text = e.render_text(40, 12, &[]).unwrap();
    assert_eq!(text.matches('#').count(), 18 * 8, "\n{text}");

    for (c, r) in [(0, 0), (0, 5), (5, 0), (1, 1), (2, 2), (3, 3), (7, 4), (40, 12), (80, 24), (200, 50), (13, 200)] {
        let t = e.render_text(c, r, &overlay).unwrap();
        lines_fit(&t, c as usize, r as usize);
        if c == 0 || r == 0 {
            assert!(t.is_empty());
        }
    }
    let big = e.render_text(200, 50, &[]).unwrap();
    assert!(big.contains('@') && big.contains('G'));
    let huge = e.render_text(u32::MAX, 3, &[]).unwrap();
    assert!(huge.contains('@'));
    for id in ["antmaze-medium-play-v2", "antmaze-large-play-v2"] {
        let e = env(id);
        let t = e.render_text(40, 12, &[]).unwrap();
        lines_fit(&t, 40, 12);
        assert!(t.contains('@') && t.contains('G') && t.contains('#'), "{id}\n{t}");
    }
}

/// The exported entry point works end to end through the C ABI.
#[test]
fn abi_entry_point_offers_all_six_envs() {
    use augur_plugin::testing::{EnvClient, env_ids};
    assert_eq!(unsafe { &*augur_plugin_entry() }.abi_major, AUGUR_ABI_MAJOR);
    assert_eq!(env_ids(augur_plugin_entry), ENV_IDS.to_vec());
    let id = ENV_IDS[4];
    let mut env = EnvClient::create(augur_plugin_entry, id, "{}").unwrap();
    env.reset(1, "{}").unwrap();
    let (obs, _, _) = env.step(&[0.1f32; 8]).unwrap();
    assert!(obs.iter().all(|v| v.is_finite()));
    let bad = EnvClient::create(augur_plugin_entry, id, "{\"maze\": [\"###\", \"#R#\"]}").err().unwrap();
    assert_eq!(bad.status, AugurStatus::INVALID_ARGUMENT);
}

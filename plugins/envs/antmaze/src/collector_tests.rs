//! Tests of the AntMaze demonstrator ([`super::collector`]).

use super::collector::*;
use super::maze::Maze;
use super::*;

/// A 7 × 7 free area inside walls (plus a goal row), the R cell in its centre.
const OPEN: [&str; 10] = [
    "#########",
    "#.......#",
    "#.......#",
    "#.......#",
    "#...R...#",
    "#.......#",
    "#.......#",
    "#.......#",
    "#......E#",
    "#########",
];

fn open_env() -> AntMazeEnv {
    AntMazeEnv::new("antmaze-medium-play-v2", &json!({ "maze": OPEN, "max_steps": 1000 })).unwrap()
}

/// Open-floor reach trials: start at the R cell (env reset noise), a target 4 m away at a
/// seeded random angle, the gait controller with `noise`, at most `limit` steps; success is the
/// env's `terminated` (within 0.5 m). Returns (successes, mean steps of the successes).
fn reach_trials(
    env: &mut AntMazeEnv,
    params: GaitParams,
    noise: f64,
    trials: usize,
    limit: usize,
    seed: u64,
) -> (usize, f64) {
    let mut rng = Rng::new(seed);
    let (mut ok, mut steps_sum) = (0, 0usize);
    for t in 0..trials {
        let ang = rng.uniform(0.0, std::f64::consts::TAU);
        let goal = [4.0 * ang.cos(), 4.0 * ang.sin()];
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(seed.wrapping_mul(1000) + t as u64, &json!({ "goal": goal }), &mut obs).unwrap();
        let mut c = GaitController::new(params);
        for k in 0..limit {
            let mut a = c.action(&obs, goal);
            add_action_noise(&mut a, noise, &mut rng);
            if env.step(&a, &mut obs).unwrap().terminated {
                ok += 1;
                steps_sum += k + 1;
                break;
            }
        }
    }
    (ok, if ok > 0 { steps_sum as f64 / ok as f64 } else { f64::NAN })
}

#[test]
fn gait_reaches_open_floor_waypoints_4m_away_in_any_direction() {
    let mut env = open_env();
    let trials = 40;
    for (noise, seed) in [(DEFAULT_ACTION_NOISE, 11), (0.0, 12)] {
        let (ok, mean) = reach_trials(&mut env, GaitParams::default(), noise, trials, 150, seed);
        println!("noise {noise}: {ok}/{trials} reached within 150 steps (mean {mean:.1} steps)");
        assert!(ok * 10 >= trials * 8, "noise {noise}: only {ok}/{trials} reached");
        assert!(mean < 100.0, "noise {noise}: mean {mean:.1} steps");
    }
}

#[test]
fn gait_walks_on_for_long_runs_without_falling() {
    // Chained random targets on the open floor for 1000 noisy steps: the ant stays upright
    // and keeps reaching targets (≈ 1 m/s).
    let mut env = open_env();
    let mut rng = Rng::new(5);
    let mut obs = [0.0f32; OBS_DIM];
    let mut goal = [rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)];
    env.reset(5, &json!({ "goal": goal }), &mut obs).unwrap();
    let mut c = GaitController::new(GaitParams::default());
    let (mut reaches, mut min_up) = (0, 1.0f64);
    for _ in 0..1000 {
        let mut a = c.action(&obs, goal);
        add_action_noise(&mut a, DEFAULT_ACTION_NOISE, &mut rng);
        assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
        if env.step(&a, &mut obs).unwrap().terminated {
            reaches += 1;
            goal = [rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)];
            env.set_goal(&[goal[0] as f32, goal[1] as f32]).unwrap();
        }
        min_up = min_up.min(env.torso_up());
    }
    println!("long run: {reaches} targets, min torso up {min_up:.3}");
    assert!(min_up > 0.5, "the ant tipped over (up {min_up})");
    assert!(reaches >= 5, "only {reaches} targets in 1000 steps");
}

#[test]
fn umaze_start_to_goal_within_700_steps() {
    let mut env = AntMazeEnv::new("antmaze-umaze-v2", &json!({})).unwrap();
    let mut demo = Demonstrator::new(env.maze(), Variant::Fixed);
    let mut rng = Rng::new(3);
    let trials = 12;
    let mut ok = 0;
    let mut steps = Vec::new();
    for t in 0..trials {
        let plan = demo.plan_episode(&mut rng);
        assert_eq!(plan.start_cell, (1, 1));
        assert_eq!(plan.goal_cell, (3, 1));
        let s = run_episode(&mut env, &mut demo, &plan, 100 + t, 700, true, &mut rng, |_| {}).unwrap();
        if let Some(k) = s.first_reach {
            ok += 1;
            steps.push(k);
        }
    }
    println!("umaze: {ok}/{trials} reached the goal within 700 steps (steps {steps:?})");
    assert!(ok * 4 >= trials * 3, "only {ok}/{trials}");
}

/// Diagnostics: the demonstrator itself on each maze's evaluation task (start cell (1, 1), the
/// evaluation goal, 1000 steps, D4RL's action noise): how often, and how fast, the policy that
/// writes the data solves the task a cloned policy is scored on.
#[test]
#[ignore]
fn survey_demonstrator_on_the_evaluation_task() {
    for id in ["antmaze-medium-play-v2", "antmaze-large-play-v2"] {
        let mut env = AntMazeEnv::new(id, &json!({})).unwrap();
        let mut demo = Demonstrator::new(env.maze(), Variant::Fixed);
        let mut rng = Rng::new(5);
        let trials = 40;
        let mut steps = Vec::new();
        for t in 0..trials {
            let plan = demo.plan_episode(&mut rng);
            assert_eq!(plan.start_cell, (1, 1));
            let s = run_episode(&mut env, &mut demo, &plan, 500 + t, EPISODE_STEPS, true, &mut rng, |_| {}).unwrap();
            steps.extend(s.first_reach);
        }
        steps.sort_unstable();
        let median = steps.get(steps.len() / 2).copied().unwrap_or(0);
        println!(
            "{id}: {}/{trials} reach the evaluation goal within {EPISODE_STEPS} steps, median {median} steps: {steps:?}",
            steps.len()
        );
    }
}

/// Runs `episodes` full 1000-step collection episodes; returns targets reached per episode.
fn collect_reaches(id: &str, variant: Variant, episodes: u64, seed: u64) -> Vec<usize> {
    let mut env = AntMazeEnv::new(id, &json!({})).unwrap();
    let mut demo = Demonstrator::new(env.maze(), variant);
    let mut rng = Rng::new(seed);
    (0..episodes)
        .map(|e| {
            let plan = demo.plan_episode(&mut rng);
            let mut n = 0;
            let mut goal_changes = 0;
            let mut last_goal = plan.goal_xy;
            let s = run_episode(&mut env, &mut demo, &plan, seed * 100 + e, EPISODE_STEPS, false, &mut rng, |tr| {
                n += 1;
                if tr.goal != last_goal {
                    goal_changes += 1;
                    last_goal = tr.goal;
                }
                assert_eq!(tr.timeout, n == EPISODE_STEPS);
            })
            .unwrap();
            assert_eq!(s.steps, EPISODE_STEPS);
            assert_eq!(n, EPISODE_STEPS);
            assert!(goal_changes <= s.reached);
            s.reached
        })
        .collect()
}

#[test]
fn medium_and_large_collection_episodes_keep_reaching_targets() {
    for (id, variant) in [("antmaze-medium-diverse-v2", Variant::Diverse), ("antmaze-large-play-v2", Variant::Play)] {
        let r = collect_reaches(id, variant, 3, 9);
        println!("{id} ({}): targets reached per 1000-step episode {r:?}", variant.name());
        assert!(r.iter().sum::<usize>() >= 3, "{id}: {r:?}");
    }
}

#[test]
fn episode_plans_follow_the_variants() {
    let large = Maze::large();
    let play = play_goal_cells(&large);
    assert_eq!(play, vec![(1, 6), (3, 5), (3, 10), (5, 2), (7, 4), (7, 6), (7, 9)]);
    assert_eq!(play_goal_cells(&Maze::medium()), vec![(2, 6), (5, 1), (6, 5)]);
    assert_eq!(play_goal_cells(&Maze::umaze()), vec![(3, 1)]);
    let custom = Maze::parse(&OPEN).unwrap();
    assert_eq!(play_goal_cells(&custom), custom.goal_cells().to_vec());

    let mut rng = Rng::new(1);
    let mut starts = std::collections::HashSet::new();
    let mut goals = std::collections::HashSet::new();
    for _ in 0..200 {
        let p = episode_plan(&large, Variant::Play, &mut rng);
        assert!(large.is_free(p.start_cell.0, p.start_cell.1));
        // D4RL's multistart: never in the evaluation goal cell, U(0, 1)² off the cell centre.
        assert!(!large.goal_cells().contains(&p.start_cell), "start {:?} is an evaluation goal cell", p.start_cell);
        assert!(p.start_offset.iter().all(|o| (0.0..1.0).contains(o)), "offset {:?}", p.start_offset);
        assert!(play.contains(&p.goal_cell) && p.goal_cell != p.start_cell);
        assert_eq!(large.xy_to_cell(p.goal_xy[0], p.goal_xy[1]), Some(p.goal_cell));
        starts.insert(p.start_cell);
        let d = episode_plan(&large, Variant::Diverse, &mut rng);
        assert!(large.is_free(d.goal_cell.0, d.goal_cell.1) && d.goal_cell != d.start_cell);
        goals.insert(d.goal_cell);
        assert!(!large.goal_cells().contains(&d.start_cell));
        let f = episode_plan(&large, Variant::Fixed, &mut rng);
        assert_eq!((f.start_cell, f.goal_cell, f.start_offset), ((1, 1), (7, 9), [0.0, 0.0]));
    }
    assert!(starts.len() > 20 && goals.len() > 20, "multistart and diverse goals cover the maze");
    let plan = episode_plan(&large, Variant::Play, &mut Rng::new(2));
    let opts = plan.reset_options();
    assert!(opts.get("start_cell").is_some() && opts.get("goal").is_some());
    let mut env = AntMazeEnv::new("antmaze-large-play-v2", &json!({})).unwrap();
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(0, &opts, &mut obs).unwrap();
    // The env puts the ant at the cell centre plus the offset (plus its ±0.1 reset noise).
    let centre = large.cell_to_xy(plan.start_cell.0, plan.start_cell.1);
    for a in 0..2 {
        let want = centre[a] + plan.start_offset[a];
        assert!((obs[a] as f64 - want).abs() <= 0.1 + 1e-6, "axis {a}: {} vs {want}", obs[a]);
    }
    let bad = json!({ "start_offset": [2.5, 0.0] });
    let e = env.reset(0, &bad, &mut obs).unwrap_err().to_string();
    assert!(e.contains("start_offset"), "{e}");

    assert_eq!(Variant::for_env_id("antmaze-umaze-v2"), Variant::Fixed);
    assert_eq!(Variant::for_env_id("antmaze-umaze-diverse-v2"), Variant::Diverse);
    assert_eq!(Variant::for_env_id("antmaze-large-play-v2"), Variant::Play);
    assert_eq!(Variant::parse("play"), Some(Variant::Play));
}

/// A noise-free planner in the U maze with `rule`, aiming at `target`.
fn quiet_planner(rule: WaypointRule, target: [f64; 2]) -> WaypointPlanner {
    let mut p = WaypointPlanner::new(&Maze::umaze());
    p.rule = rule;
    p.waypoint_noise = 0.0;
    p.set_goal(target);
    p
}

#[test]
fn per_step_waypoints_depend_on_the_position_alone() {
    // The per-step rule (with the exact cells here): the next BFS cell's centre from the
    // torso's cell, fresh noise every step; nothing carries over from earlier calls.
    assert_eq!(WaypointPlanner::new(&Maze::umaze()).rule, WaypointRule::D4rl, "D4RL's navigation is the default");
    let target = [0.7, 8.9];
    let mut p = quiet_planner(WaypointRule::ExactCells, target);
    let mut rng = Rng::new(0);
    // Aiming at (1, 3)'s centre from (1, 2), then in (1, 3), where the path turns toward
    // (2, 3): the next cell's centre at once (the committed rule keeps (1, 3)'s centre until
    // the torso is within the turn radius of it).
    assert_eq!(p.waypoint([2.5, 0.0], &mut rng), [8.0, 0.0]);
    assert_eq!(p.waypoint([6.5, 0.0], &mut rng), [8.0, 4.0]);
    let mut fresh = quiet_planner(WaypointRule::ExactCells, target);
    assert_eq!(fresh.waypoint([6.5, 0.0], &mut rng), [8.0, 4.0]);
    // The cell before the goal's: the target itself.
    assert_eq!(p.waypoint([4.0, 8.0], &mut rng), target);
    // Noise: within [c, c + 1] per axis and drawn anew on every call.
    p.waypoint_noise = 1.0;
    let ws: Vec<[f64; 2]> = (0..20).map(|_| p.waypoint([0.0, 0.0], &mut rng)).collect();
    assert!(ws.iter().all(|w| (4.0..5.0).contains(&w[0]) && (0.0..1.0).contains(&w[1])), "{ws:?}");
    assert!(ws.windows(2).all(|w| w[0] != w[1]), "noise repeated between steps: {ws:?}");
}

#[test]
fn committed_waypoints_follow_the_bfs_path_and_end_at_the_target() {
    let target = [0.7, 8.9];
    let mut p = quiet_planner(WaypointRule::Committed, target);
    let mut rng = Rng::new(0);
    // In the R cell (1, 1): the next cell is (1, 2), centred at (4, 0).
    assert_eq!(p.waypoint([0.0, 0.0], &mut rng), [4.0, 0.0]);
    // Entering (1, 2) on a straight run: on to (1, 3) at once.
    assert_eq!(p.waypoint([2.5, 0.0], &mut rng), [8.0, 0.0]);
    // In (1, 3), the path turns toward (2, 3): keep (1, 3)'s centre until within the radius.
    assert_eq!(p.waypoint([6.5, 0.0], &mut rng), [8.0, 0.0]);
    assert_eq!(p.waypoint([7.5, 0.2], &mut rng), [8.0, 4.0]);
    // The cell before the goal's: aim at the target; in the goal cell too.
    assert_eq!(p.waypoint([4.0, 8.0], &mut rng), target);
    assert_eq!(p.waypoint([1.0, 8.0], &mut rng), target);
    // Noise: within [c, c + 1] per axis, drawn once per waypoint.
    p.waypoint_noise = 1.0;
    p.set_goal(target);
    let w1 = p.waypoint([0.0, 0.0], &mut rng);
    assert!((4.0..5.0).contains(&w1[0]) && (0.0..1.0).contains(&w1[1]));
    assert_eq!(p.waypoint([0.3, 0.1], &mut rng), w1);
}

#[test]
fn demonstrator_is_deterministic_and_noisy_actions_are_clipped() {
    let maze = Maze::medium();
    let run = |seed: u64| {
        let mut env = AntMazeEnv::new("antmaze-medium-play-v2", &json!({})).unwrap();
        let mut demo = Demonstrator::new(&maze, Variant::Play);
        let mut rng = Rng::new(seed);
        let plan = demo.plan_episode(&mut rng);
        let mut acts = Vec::new();
        run_episode(&mut env, &mut demo, &plan, seed, 50, false, &mut rng, |t| acts.push(t.action)).unwrap();
        acts
    };
    let a = run(4);
    assert_eq!(a, run(4));
    assert_ne!(a, run(5));
    assert!(a.iter().flatten().all(|v| (-1.0..=1.0).contains(v)));
    // With action_noise 0, `action` is the clean action; with noise it differs from it.
    let mut env = AntMazeEnv::new("antmaze-medium-play-v2", &json!({})).unwrap();
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(0, &json!({}), &mut obs).unwrap();
    let quiet = DemonstratorConfig { action_noise: 0.0, ..Default::default() };
    let (mut d0, mut d1) =
        (Demonstrator::with_config(&maze, Variant::Play, quiet), Demonstrator::new(&maze, Variant::Play));
    for d in [&mut d0, &mut d1] {
        d.begin_episode(&obs, [4.0, 0.0], &mut Rng::new(0));
    }
    let clean = d0.clone().clean_action(&obs, &mut Rng::new(1));
    assert_eq!(d0.action(&obs, &mut Rng::new(1)), clean);
    assert_ne!(d1.action(&obs, &mut Rng::new(1)), clean);
}

/// The default gait's action is a function of the observation and the target alone (so a
/// policy that sees the state can clone it exactly); the clock gait's also depends on how many
/// steps the controller has taken.
#[test]
fn feedback_gait_actions_depend_on_the_observation_alone() {
    let mut env = open_env();
    let goal = [4.0, 1.0];
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(3, &json!({ "goal": goal }), &mut obs).unwrap();
    // Walk a few steps so the legs are mid-stride.
    let mut walker = GaitController::new(GaitParams::default());
    let mut rng = Rng::new(9);
    for _ in 0..13 {
        let mut a = walker.action(&obs, goal);
        add_action_noise(&mut a, DEFAULT_ACTION_NOISE, &mut rng);
        env.step(&a, &mut obs).unwrap();
    }
    let fresh = GaitController::new(GaitParams::default()).action(&obs, goal);
    assert_eq!(walker.action(&obs, goal), fresh, "the feedback gait's action depends on its history");
    let clock = GaitParams { phase: PhaseSource::Clock, ..GaitParams::default() };
    let (mut old, mut new) = (GaitController::new(clock), GaitController::new(clock));
    for _ in 0..3 {
        old.action(&obs, goal);
    }
    assert_ne!(old.action(&obs, goal), new.action(&obs, goal), "the clock gait ignores its clock");
}

/// How the default gait was found: random search over [`GaitParams`] maximising the mean plus
/// half the worst progress toward far targets in 6 directions over 60 steps (no noise).
#[test]
#[ignore]
fn search_gait() {
    let mut env = open_env();
    let progress = |env: &mut AntMazeEnv, p: GaitParams| {
        let (mut sum, mut mn) = (0.0, f64::INFINITY);
        for d in 0..6 {
            let ang = (d as f64 + 0.37) / 6.0 * std::f64::consts::TAU;
            let goal = [10.0 * ang.cos(), 10.0 * ang.sin()];
            let mut obs = [0.0f32; OBS_DIM];
            env.reset(7 + d, &json!({ "goal": goal }), &mut obs).unwrap();
            let mut c = GaitController::new(p);
            for _ in 0..60 {
                let a = c.action(&obs, goal);
                env.step(&a, &mut obs).unwrap();
            }
            let prog = 10.0 - env.distance() - if env.torso_up() < 0.3 { 5.0 } else { 0.0 };
            sum += prog;
            mn = f64::min(mn, prog);
        }
        sum / 6.0 + 0.5 * mn
    };
    let mut rng = Rng::new(42);
    let mut best = f64::NEG_INFINITY;
    for it in 0..400 {
        let p = GaitParams {
            period: rng.uniform(4.0, 14.0),
            hip_amp: rng.uniform(0.1, 0.6),
            ankle_mid: rng.uniform(0.5, 1.2),
            ankle_amp: rng.uniform(0.0, 0.5),
            hip_phase: rng.uniform(0.0, std::f64::consts::TAU),
            kp: rng.uniform(10.0, 100.0),
            kd: rng.uniform(0.0, 6.0),
            phase: PhaseSource::Clock,
        };
        let score = progress(&mut env, p);
        if score > best {
            best = score;
            println!("{it}: score {score:.2} {p:?}");
        }
    }
}

#[test]
#[ignore]
fn survey_collection() {
    for (id, variant) in [
        ("antmaze-medium-play-v2", Variant::Play),
        ("antmaze-medium-diverse-v2", Variant::Diverse),
        ("antmaze-large-play-v2", Variant::Play),
        ("antmaze-large-diverse-v2", Variant::Diverse),
    ] {
        let r = collect_reaches(id, variant, 12, 21);
        println!("{id}: {r:?}");
    }
}

/// Diagnostics: steps per BFS cell between consecutive reaches in large-diverse episodes.
#[test]
#[ignore]
fn survey_efficiency() {
    let mut env = AntMazeEnv::new("antmaze-large-diverse-v2", &json!({})).unwrap();
    let maze = env.maze().clone();
    let mut demo = Demonstrator::new(&maze, Variant::Diverse);
    let mut rng = Rng::new(77);
    let mut ratios = Vec::new();
    for e in 0..8 {
        let plan = demo.plan_episode(&mut rng);
        let (mut seg_start, mut from, mut k) = (0usize, plan.start_cell, 0usize);
        run_episode(&mut env, &mut demo, &plan, e, EPISODE_STEPS, false, &mut rng, |t| {
            k += 1;
            if t.reached {
                let gc = maze.xy_to_cell(t.goal[0], t.goal[1]).unwrap();
                let cells = maze.bfs_distance(from, gc).unwrap().max(1);
                ratios.push((k - seg_start) as f64 / cells as f64);
                seg_start = k;
                from = gc;
            }
        })
        .unwrap();
    }
    ratios.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("steps per BFS cell: median {:.1}, n {}: {ratios:.1?}", ratios[ratios.len() / 2], ratios.len());
}

#[test]
fn before_reach_retargeting_keeps_the_env_from_terminating() {
    let mut env = AntMazeEnv::new("antmaze-medium-diverse-v2", &json!({})).unwrap();
    let config = DemonstratorConfig { retarget: Retarget::BeforeReach(DEFAULT_PREEMPT_RADIUS), ..Default::default() };
    let mut demo = Demonstrator::with_config(env.maze(), Variant::Diverse, config);
    let mut rng = Rng::new(8);
    let plan = demo.plan_episode(&mut rng);
    assert_eq!(plan.option_pairs()[0], ("start_cell", vec![plan.start_cell.0 as f64, plan.start_cell.1 as f64]));
    assert_eq!(plan.option_pairs()[1], ("start_offset", plan.start_offset.to_vec()));
    assert_eq!(plan.option_pairs()[2], ("goal", plan.goal_xy.to_vec()));
    let mut goals = 1;
    let mut last = plan.goal_xy;
    let s = run_episode(&mut env, &mut demo, &plan, 8, EPISODE_STEPS, false, &mut rng, |t| {
        assert!(!t.reached && t.reward == 0.0);
        if t.goal != last {
            goals += 1;
            last = t.goal;
        }
    })
    .unwrap();
    println!("before-reach retargeting: {} targets approached within 1 m in 1000 steps", demo.reached());
    assert_eq!(s.reached, 0);
    assert!(demo.reached() >= 3 && goals >= 3, "{} targets", demo.reached());
}

#[test]
fn d4rl_search_steps_along_a_shortest_path_and_out_of_walls() {
    for maze in [Maze::umaze(), Maze::medium(), Maze::large()] {
        let free = maze.free_cells();
        for &from in &free {
            for &to in &free {
                let next = maze.d4rl_next_cell(from, to).expect("the built-in mazes are connected");
                let (d, dn) = (maze.bfs_distance(from, to).unwrap(), maze.bfs_distance(next, to).unwrap());
                assert_eq!(dn, d.saturating_sub(1), "{from:?} → {to:?}: {next:?} is not one step closer");
                let step = from.0.abs_diff(next.0) + from.1.abs_diff(next.1);
                assert_eq!(step, usize::from(from != to), "{from:?} → {next:?} is not a neighbour");
            }
        }
    }
    // A torso counted in a wall cell (the half-cell shift does that beside a wall): the free
    // neighbour on a shortest path. Medium maze, (1, 3) is a wall beside (1, 2).
    let m = Maze::medium();
    assert!(!m.is_free(1, 3));
    assert_eq!(m.d4rl_next_cell((1, 3), (1, 1)), Some((1, 2)));
    // A wall with no free neighbour connects to nothing.
    assert_eq!(m.d4rl_next_cell((0, 0), (1, 1)), None);
}

#[test]
fn d4rl_cells_turn_after_the_cell_centre_through_the_evaluation_corner() {
    // Medium maze: the only way into the play target cell (6, 5) is through the evaluation
    // goal cell (6, 6), entered from (5, 6) moving +y. A torso at y = 18.5 has just crossed into
    // (6, 6) (centre (20, 20)). The exact lookup puts it there and aims at the target at once,
    // cutting the corner; D4RL's shifted lookup still counts row 5 until y = 20, so it aims at
    // (6, 6)'s centre + U(0, 1)²: into [20, 21]², inside the evaluation target's [20, 21.5]².
    let target = [16.7, 20.6];
    let mut rng = Rng::new(3);
    let planner = |rule| {
        let mut p = WaypointPlanner::new(&Maze::medium());
        p.rule = rule;
        p.set_goal(target);
        p
    };
    let torso = [20.4, 18.5];
    assert_eq!(planner(WaypointRule::ExactCells).waypoint(torso, &mut rng), target);
    let mut d4rl = planner(WaypointRule::D4rl);
    for _ in 0..20 {
        let w = d4rl.waypoint(torso, &mut rng);
        assert!((20.0..21.0).contains(&w[0]) && (20.0..21.0).contains(&w[1]), "{w:?}");
    }
    // Past the centre the shifted lookup reaches (6, 6) too: on to the target.
    assert_eq!(d4rl.waypoint([20.4, 20.2], &mut rng), target);
}

#[test]
fn wall_safe_lookup_aims_from_the_torsos_own_cell_where_d4rls_lands_in_a_wall() {
    // Medium maze, heading for the evaluation goal cell (6, 6). A torso in the lower-left
    // quarter of (3, 4) (centre (12, 8)) is in D4RL's shifted cell (2, 3), a wall. D4RL's
    // search then aims at that wall's free neighbour nearest the target, (3, 3): back along
    // the route, away from its next cell (4, 4). The wall-safe rule uses (3, 4) itself and aims
    // up at (4, 4); where the shifted cell is free, both rules agree.
    let maze = Maze::medium();
    let target = [20.75, 20.75];
    let torso = [11.0, 7.0];
    assert_eq!(maze.d4rl_xy_to_rowcol(torso[0], torso[1]), (2, 3));
    assert!(!maze.is_free(2, 3));
    let planner = |rule| {
        let mut p = WaypointPlanner::new(&maze);
        p.rule = rule;
        p.set_goal(target);
        p
    };
    let (mut d4rl, mut safe) = (planner(WaypointRule::D4rl), planner(WaypointRule::D4rlWallSafe));
    let mut rng = Rng::new(5);
    let in_cell = |w: [f64; 2], (r, c): (usize, usize)| {
        let [x, y] = maze.cell_to_xy(r, c);
        (x..x + 1.0).contains(&w[0]) && (y..y + 1.0).contains(&w[1])
    };
    for _ in 0..20 {
        let w = d4rl.waypoint(torso, &mut rng);
        assert!(in_cell(w, (3, 3)), "D4RL's rule aims at {w:?}");
        let w = safe.waypoint(torso, &mut rng);
        assert!(in_cell(w, (4, 4)), "the wall-safe rule aims at {w:?}");
    }
    // The upper-right quarter of (3, 4): the shifted cell is (3, 4), free; the same waypoint
    // from the same noise.
    let torso = [13.0, 9.0];
    let (mut r1, mut r2) = (Rng::new(8), Rng::new(8));
    assert_eq!(d4rl.waypoint(torso, &mut r1), safe.waypoint(torso, &mut r2));
}

/// How the feedback gait's lead was chosen: open-floor reach trials (noise 0.2) over a grid.
#[test]
#[ignore]
fn search_feedback_lead() {
    let mut env = open_env();
    let leads: Vec<f64> = std::env::var("LEADS")
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| (0..16).map(|i| i as f64 * std::f64::consts::PI / 8.0).collect());
    for lead in leads {
        let p = GaitParams { phase: PhaseSource::Feedback { lead }, ..GaitParams::default() };
        let (ok, mean) = reach_trials(&mut env, p, DEFAULT_ACTION_NOISE, 20, 150, 11);
        let (ok0, mean0) = reach_trials(&mut env, p, 0.0, 20, 150, 12);
        println!("lead {lead:.3}: noisy {ok}/20 mean {mean:.1}; clean {ok0}/20 mean {mean0:.1}");
    }
}

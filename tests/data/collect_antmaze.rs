//! The AntMaze demonstrator (plugins/envs/antmaze/src/collection.rs) through the real `antmaze-*` plugin: D4RL's
//! protocol (1000-step episodes with one target each, multistart starts outside the evaluation
//! goal cells with a U(0, 1)² offset, rewards relabelled against the evaluation goal,
//! `infos/qpos`/`infos/qvel`, the env id recorded in the file), the `*-retarget` variants with
//! their goal segments, determinism, variants from the env id, the episode end at the step limit
//! when the last step is a reach, the replay check; and the shipped
//! `datasets/antmaze-umaze-v2-small.hdf5`.

use crate::support;

use augur::collect::replay::{self, ReplayReport, VerifyOptions};
use augur::collect::{self, Amount, CollectOptions, Collection};
use augur::data::{Dataset, LoadOptions, load};
use augur::plugin_host::{DemonstratorInstance, EnvInstance, Registry};
use serde_json::{Value, json};
use support::*;

const UMAZE: &str = "antmaze-umaze-v2";

fn registry() -> Registry {
    Registry::from_files(&[built_plugin("libaugur_env_antmaze.so")]).unwrap()
}

fn env(id: &str, config: &Value) -> EnvInstance {
    EnvInstance::create(registry().env(id).unwrap(), config).unwrap()
}

/// The env as the demonstrator configures it (`{"max_steps": 1000}`).
fn collector_env(id: &str) -> EnvInstance {
    let reg = registry();
    let config = collect::offer_for(reg.env(id).unwrap()).env_config;
    assert_eq!(config, json!({"max_steps": 1000}));
    env(id, &config)
}

/// The plugin's demonstrator for `id` (variant `None` = its default).
fn demonstrator(id: &str, variant: Option<&str>, seed: u64, spec: &augur_plugin::EnvSpec) -> DemonstratorInstance {
    let reg = registry();
    let factory = reg.env(id).unwrap();
    let variant = collect::offer_for(factory).resolve(variant).unwrap();
    DemonstratorInstance::create(factory, &variant, seed, spec).unwrap()
}

fn run(env: &mut EnvInstance, id: &str, variant: Option<&str>, amount: Amount, seed: u64) -> Collection {
    let mut c = demonstrator(id, variant, seed, &env.spec().clone());
    collect::collect(env, &mut c, &CollectOptions { amount, seed, ..Default::default() }, &mut |_| {}).unwrap()
}

fn verify(ds: &Dataset, env: &mut EnvInstance) -> ReplayReport {
    replay::verify(ds, env, &VerifyOptions::default(), &mut |_, _| {}).unwrap_or_else(|e| panic!("replay failed: {e}"))
}

fn info_row(ds: &Dataset, key: &str, row: usize) -> Vec<f32> {
    ds.info(key).unwrap_or_else(|| panic!("no infos/{key}")).row(row).to_vec()
}

/// The cell (row, col) of a point: cells are 4 m, centred at 4·(col − 1), 4·(row − 1) (the R
/// cell (1, 1) at the origin) in every built-in maze.
fn cell_of(p: &[f32]) -> (i64, i64) {
    (((p[1] as f64 + 2.0) / 4.0).floor() as i64 + 1, ((p[0] as f64 + 2.0) / 4.0).floor() as i64 + 1)
}

/// The env's own reward for the target in force (`infos/env_reward`) at `row`.
fn env_reach(ds: &Dataset, row: usize) -> bool {
    let r = info_row(ds, "env_reward", row)[0];
    assert_eq!(r, info_row(ds, "env_terminal", row)[0], "row {row}: the env's reward 1 exactly on its terminals");
    r != 0.0
}

/// The relabelled rewards: 1 exactly where the next torso xy is within 0.5 m of the file's
/// evaluation goal (its `augur_collection.relabel` rule), and terminals equal to them.
fn check_relabelled(ds: &Dataset) -> usize {
    let rule = ds.metadata["collection"]["relabel"].clone();
    let g: Vec<f64> = rule["goal"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(rule["radius"], json!(0.5));
    let mut hits = 0;
    for r in 0..ds.len() {
        let next = info_row(ds, "next_observations", r);
        let near = (next[0] as f64 - g[0]).hypot(next[1] as f64 - g[1]) <= 0.5;
        assert_eq!(ds.rewards[r], near as u8 as f64, "row {r}: relabelled reward");
        assert_eq!(ds.terminals[r], near as u8, "row {r}: relabelled terminal");
        hits += near as usize;
    }
    hits
}

/// Per episode (for the `*-retarget` variants): the rows where the goal in force changes are
/// exactly the rows after a reach (the env's terminal), each reach has the env's reward 1 and
/// only reaches do, and only the last row is a timeout. Returns (reaches, first reach step) per
/// episode.
fn check_goal_segments(ds: &Dataset) -> Vec<(usize, Option<usize>)> {
    let goal = ds.info("goal").unwrap();
    let mut out = Vec::new();
    for (i, e) in ds.episodes.iter().enumerate() {
        let mut reaches = 0;
        let mut first = None;
        for r in e.clone() {
            assert_eq!(ds.timeouts[r] != 0, r + 1 == e.end, "episode {i}, row {r}: only the last step is a timeout");
            if env_reach(ds, r) {
                reaches += 1;
                first.get_or_insert(r - e.start + 1);
                // The torso is within 0.5 m of the goal in force after a reach.
                let next = info_row(ds, "next_observations", r);
                let g = goal.row(r);
                assert!(((next[0] - g[0]) as f64).hypot((next[1] - g[1]) as f64) <= 0.5 + 1e-6, "episode {i}, row {r}");
            }
            if r + 1 < e.end {
                let changed = goal.row(r + 1) != goal.row(r);
                assert_eq!(
                    changed,
                    env_reach(ds, r),
                    "episode {i}, row {}: a new goal exactly after each reach",
                    r + 1
                );
            }
        }
        out.push((reaches, first));
    }
    out
}

/// Two 1000-step umaze episodes in D4RL's protocol: the layout, the start and goal options, one
/// target per episode, the relabelled rewards, qpos/qvel, the recorded env id and the replay
/// check; the same seed gives the same file, another seed differs.
#[test]
fn umaze_episodes_follow_the_d4rl_protocol_and_replay() {
    let mut env = collector_env(UMAZE);
    let col = run(&mut env, UMAZE, None, Amount::Episodes(2), 0);
    let ds = &col.dataset;
    assert_eq!(col.variant, "fixed");
    assert_eq!((ds.observation_dim, ds.action_dim), (29, 8));
    assert_eq!(ds.len(), 2000);
    assert_eq!(ds.episodes, vec![0..1000, 1000..2000]);
    for (i, e) in ds.episodes.iter().enumerate() {
        // Fixed variant: the R cell (no offset) to a target in the goal cell (row 3, col 1),
        // passed as reset options; the first row's goal is the option, as the env read it back.
        assert_eq!(info_row(ds, "reset_start_cell", e.start), vec![1.0, 1.0]);
        assert_eq!(info_row(ds, "reset_start_offset", e.start), vec![0.0, 0.0]);
        assert_eq!(info_row(ds, "reset_start_cell_given", e.start), vec![1.0]);
        assert_eq!(info_row(ds, "reset_goal_given", e.start), vec![1.0]);
        let g0 = info_row(ds, "goal", e.start);
        assert_eq!(info_row(ds, "reset_goal", e.start), g0);
        assert_eq!(cell_of(&g0), (3, 1), "episode {i}: goal {g0:?}");
        assert!(
            ds.observation(e.start)[0].abs() < 0.11 && ds.observation(e.start)[1].abs() < 0.11,
            "starts at the R cell centre ± reset noise"
        );
        assert!(
            e.clone()
                .all(|r| info_row(ds, "episode_kind", r) == vec![0.0] && info_row(ds, "obs_noise", r) == vec![0.0])
        );
        // One target per episode (D4RL): the goal never changes, and the ant reaches it.
        assert!(e.clone().all(|r| info_row(ds, "goal", r) == g0), "episode {i}: the goal changed");
        let first = e.clone().position(|r| env_reach(ds, r)).unwrap_or_else(|| panic!("episode {i} never reached"));
        assert!(first < 500, "episode {i}: first reach at step {}", first + 1);
        assert!(col.episodes[i].success && col.episodes[i].length == 1000);
        assert_eq!(ds.timeouts[e.end - 1], 1);
    }
    // qpos and qvel as D4RL records them: the observation is qpos[0..15] ++ qvel[0..14].
    for r in [0, 1, 999, 1500] {
        assert_eq!(info_row(ds, "qpos", r), ds.observation(r)[..15].to_vec());
        assert_eq!(info_row(ds, "qvel", r), ds.observation(r)[15..].to_vec());
    }
    // Rewards relabelled against the evaluation goal (the goal cell's centre + 0.75, 0.75).
    assert_eq!(ds.metadata["collection"]["relabel"]["goal"], json!([0.75, 8.75]));
    let hits = check_relabelled(ds);
    assert!(hits > 100, "the ant loiters at the evaluation goal: {hits} relabelled rewards");
    // The terminals are not episode ends: the loader's AntMaze preset (timeouts + xy jumps)
    // finds the same two episodes in the written file, which names its env.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.hdf5");
    collect::write(&path, &col).unwrap();
    assert_eq!(augur::data::d4rl::recorded_env_id(&path).as_deref(), Some(UMAZE));
    let back = load(&path, &LoadOptions::for_env(UMAZE)).unwrap();
    assert_eq!(back.metadata, ds.metadata);
    assert_eq!(back.episodes, ds.episodes);
    assert_eq!(back.observations, ds.observations);
    assert_eq!(back.infos, ds.infos);
    let report = verify(&back, &mut collector_env(UMAZE));
    assert_eq!((report.episodes, report.transitions), (2, 2000));
    assert!(report.checked_next_observations && report.max_observation_error <= 1e-5, "{report:?}");
    // A relabelled reward edited in the file is caught by the replay.
    let mut edited = back.clone();
    edited.rewards[10] = 1.0 - edited.rewards[10];
    let e = replay::verify(&edited, &mut collector_env(UMAZE), &VerifyOptions::default(), &mut |_, _| {});
    assert!(e.unwrap_err().to_string().contains("relabelled reward"));

    // Determinism: the same seed writes the same bytes, another seed other data.
    let again = run(&mut env, UMAZE, None, Amount::Episodes(2), 0);
    let path2 = dir.path().join("b.hdf5");
    collect::write(&path2, &again).unwrap();
    assert!(std::fs::read(&path).unwrap() == std::fs::read(&path2).unwrap(), "same seed: byte-identical files");
    let other = run(&mut env, UMAZE, None, Amount::Steps(200), 1);
    assert_ne!(other.dataset.actions[..200 * 8], ds.actions[..200 * 8]);
    assert_ne!(info_row(&other.dataset, "goal", 0), info_row(ds, "goal", 0));
}

/// The `*-committed`, `*-exact-cells` and `*-clock` variants (augur's earlier planners and
/// gait) and `*-wall-safe` through the plugin: the description says which planner and gait
/// ran, the earlier ones' data differ from the default's (D4RL's half-cell-shifted cells, the
/// phase read from the legs), and the episodes still reach their goal and replay.
#[test]
fn earlier_planner_variants_keep_their_waypoints() {
    let mut env = collector_env(UMAZE);
    let committed = run(&mut env, UMAZE, Some("fixed-committed"), Amount::Episodes(1), 0);
    let exact = run(&mut env, UMAZE, Some("fixed-exact-cells"), Amount::Episodes(1), 0);
    let clock = run(&mut env, UMAZE, Some("fixed-clock"), Amount::Episodes(1), 0);
    let wall_safe = run(&mut env, UMAZE, Some("fixed-wall-safe"), Amount::Episodes(1), 0);
    let d4rl = run(&mut env, UMAZE, None, Amount::Episodes(1), 0);
    assert!(wall_safe.description.contains("own cell where the shift lands in a wall"), "{}", wall_safe.description);
    assert!(wall_safe.description.contains("gait phase read from the observed ankles"), "{}", wall_safe.description);
    assert_eq!((committed.variant.as_str(), exact.variant.as_str()), ("fixed-committed", "fixed-exact-cells"));
    for c in [&committed, &exact, &clock] {
        assert!(c.description.contains("gait phase from an internal clock"), "{}", c.description);
    }
    assert!(d4rl.description.contains("gait phase read from the observed ankles"), "{}", d4rl.description);
    assert!(clock.description.contains("half-cell-shifted cells"), "{}", clock.description);
    assert!(committed.description.contains("committed waypoints"), "{}", committed.description);
    assert!(exact.description.contains("waypoints from the exact cells"), "{}", exact.description);
    assert!(d4rl.description.contains("half-cell-shifted cells"), "{}", d4rl.description);
    assert_ne!(committed.dataset.actions, d4rl.dataset.actions);
    assert_ne!(exact.dataset.actions, d4rl.dataset.actions);
    assert_ne!(clock.dataset.actions, d4rl.dataset.actions);
    let reached = |c: &Collection| (0..c.dataset.len()).any(|r| env_reach(&c.dataset, r));
    assert!(reached(&committed) && reached(&exact) && reached(&clock) && reached(&wall_safe) && reached(&d4rl));
    assert_eq!(verify(&wall_safe.dataset, &mut collector_env(UMAZE)).transitions, 1000);
    assert_eq!(verify(&committed.dataset, &mut collector_env(UMAZE)).transitions, 1000);
    assert_eq!(verify(&clock.dataset, &mut collector_env(UMAZE)).transitions, 1000);
    assert_eq!(verify(&exact.dataset, &mut collector_env(UMAZE)).transitions, 1000);
}

/// The `fixed-retarget` variant (augur's earlier default): a new target after each reach, the
/// goal per row changing exactly after the env's reaches, still replayable.
#[test]
fn retarget_variant_draws_a_new_target_after_each_reach() {
    let mut env = collector_env(UMAZE);
    let col = run(&mut env, UMAZE, Some("fixed-retarget"), Amount::Episodes(1), 0);
    assert_eq!(col.variant, "fixed-retarget");
    let ds = &col.dataset;
    let reaches = check_goal_segments(ds);
    let (n, first) = reaches[0];
    // U maze start → goal takes ≈ 200–250 steps (collector.rs), then new targets in the goal cell.
    assert!(first.is_some_and(|f| f <= 500) && n >= 3, "reaches {reaches:?}");
    assert!(ds.episodes.iter().all(|e| e.clone().all(|r| cell_of(&info_row(ds, "goal", r)) == (3, 1))));
    check_relabelled(ds);
    assert_eq!(verify(ds, &mut collector_env(UMAZE)).transitions, 1000);
}

/// `play` / `diverse` from the env id: random start cells, goals per the variant, replayed.
/// (A short step limit keeps it fast: episodes end at the spec's `max_steps`.)
#[test]
fn variants_come_from_the_env_id_and_diverse_starts_and_goals_vary() {
    for (id, want) in [
        ("antmaze-umaze-v2", "fixed"),
        ("antmaze-umaze-diverse-v2", "diverse"),
        ("antmaze-medium-play-v2", "play"),
        ("antmaze-medium-diverse-v2", "diverse"),
        ("antmaze-large-play-v2", "play"),
        ("antmaze-large-diverse-v2", "diverse"),
    ] {
        let spec = collector_env(id).spec().clone();
        let c = demonstrator(id, None, 0, &spec);
        let info = c.info();
        assert_eq!(info.variant, want, "{id}");
        assert_eq!(info.kinds, ["fixed", "play", "diverse"]);
        assert_eq!(info.default_episodes, Some(1000), "D4RL's 1000 × 1000 steps");
        assert!(info.continue_after_terminal);
    }
    let spec = collector_env("antmaze-large-play-v2").spec().clone();
    assert_eq!(demonstrator("antmaze-large-play-v2", Some("diverse"), 0, &spec).info().variant, "diverse");
    let reg = registry();
    let e = collect::setup(reg.env(UMAZE).unwrap(), Some("paper"), 0).err().unwrap().to_string();
    assert_eq!(
        e,
        "antmaze-umaze-v2: unknown variant 'paper' (known: fixed, play, diverse, fixed-retarget, play-retarget, diverse-retarget, fixed-committed, play-committed, diverse-committed, fixed-retarget-committed, play-retarget-committed, diverse-retarget-committed, fixed-exact-cells, play-exact-cells, diverse-exact-cells, fixed-retarget-exact-cells, play-retarget-exact-cells, diverse-retarget-exact-cells, fixed-clock, play-clock, diverse-clock, fixed-retarget-clock, play-retarget-clock, diverse-retarget-clock, fixed-wall-safe, play-wall-safe, diverse-wall-safe, fixed-retarget-wall-safe, play-retarget-wall-safe, diverse-retarget-wall-safe)"
    );
    assert!(reg.env("antmaze-huge-v9").is_err());

    let id = "antmaze-medium-diverse-v2";
    let config = json!({"max_steps": 150});
    let mut e = env(id, &config);
    let col = run(&mut e, id, None, Amount::Episodes(4), 3);
    let ds = &col.dataset;
    assert_eq!(ds.episodes, vec![0..150, 150..300, 300..450, 450..600]);
    let starts: Vec<Vec<f32>> = ds.episodes.iter().map(|e| info_row(ds, "reset_start_cell", e.start)).collect();
    let goals: Vec<Vec<f32>> = ds.episodes.iter().map(|e| info_row(ds, "goal", e.start)).collect();
    for ((s, g), e) in starts.iter().zip(&goals).zip(&ds.episodes) {
        let (r, c) = cell_of(g);
        assert_ne!((r as f32, c as f32), (s[0], s[1]), "the goal is in another cell than the start");
        // D4RL's multistart: never the evaluation goal cell (medium: row 6, col 6), U(0, 1)² off
        // the cell centre.
        assert_ne!((s[0], s[1]), (6.0, 6.0));
        let off = info_row(ds, "reset_start_offset", e.start);
        assert!(off.iter().all(|o| (0.0..1.0).contains(o)), "offset {off:?}");
        let o = ds.observation(e.start);
        let centre = [4.0 * (s[1] - 1.0), 4.0 * (s[0] - 1.0)];
        assert!((0..2).all(|a| (o[a] - centre[a] - off[a]).abs() <= 0.1 + 1e-5), "start {o:?} vs {centre:?} + {off:?}");
    }
    assert!(starts.iter().all(|s| (s[0], s[1]) != (6.0, 6.0)));
    assert!(starts.iter().any(|s| s != &starts[0]), "random start cells: {starts:?}");
    assert!(ds.episodes.iter().all(|e| info_row(ds, "episode_kind", e.start) == vec![2.0]));
    assert!(ds.episodes.iter().all(|e| e.clone().all(|r| info_row(ds, "goal", r) == info_row(ds, "goal", e.start))));
    check_relabelled(ds);
    let report = verify(ds, &mut env(id, &config));
    assert_eq!(report.transitions, 600);
}

/// D4RL's terminals are reaches, not episode ends: an episode whose last allowed step is a reach
/// still ends there, with a timeout (the env reports `terminated`, not `truncated`, then).
#[test]
fn an_episode_whose_last_step_is_a_reach_ends_at_the_limit_with_a_timeout() {
    let mut e = collector_env(UMAZE);
    let full = run(&mut e, UMAZE, Some("fixed-retarget"), Amount::Episodes(1), 7);
    let ds = &full.dataset;
    // A reach after the first one, at step k (1-based).
    let reach_rows: Vec<usize> = (0..ds.len()).filter(|&r| env_reach(ds, r)).collect();
    assert!(reach_rows.len() >= 2, "{reach_rows:?}");
    let k = reach_rows[1] + 1;
    // The same collection with the limit at k: the same first k rows, ending on the reach.
    let config = json!({"max_steps": k});
    let mut short = env(UMAZE, &config);
    let cut = run(&mut short, UMAZE, Some("fixed-retarget"), Amount::Episodes(2), 7);
    let cds = &cut.dataset;
    assert_eq!(cds.episodes[0], 0..k);
    assert_eq!(cds.observations[..k * 29], ds.observations[..k * 29]);
    assert!(env_reach(cds, k - 1) && cds.timeouts[k - 1] == 1);
    assert_eq!(cds.episodes[1].len(), k);
    let report = verify(cds, &mut env(UMAZE, &config));
    assert_eq!(report.episodes, 2);
    // With --steps the cut of the last episode is a timeout too, even on a reach.
    let steps = run(&mut e, UMAZE, Some("fixed-retarget"), Amount::Steps(k), 7);
    assert!(env_reach(&steps.dataset, k - 1) && steps.dataset.timeouts[k - 1] == 1);
}

/// The shipped small umaze file: loads with the reader's AntMaze preset into its episodes of
/// 1000 steps, every episode reaches its goal, the whole file replays (≈ 12 s in debug), and the collection
/// command of datasets/README.md reproduces them exactly.
#[test]
fn shipped_antmaze_umaze_small_loads_and_replays() {
    const EPISODES: usize = 30;
    let path = repo_root().join("datasets/antmaze-umaze-v2-small.hdf5");
    let ds = load(&path, &LoadOptions::for_env(UMAZE)).unwrap();
    assert_eq!((ds.observation_dim, ds.action_dim), (29, 8));
    assert_eq!(ds.len(), EPISODES * 1000);
    assert_eq!(ds.episodes.len(), EPISODES);
    assert!(ds.episodes.iter().all(|e| e.len() == 1000));
    assert_eq!(ds.stored_dtypes["terminals"], "bool");
    assert_collected_keys(
        &ds,
        &[
            "infos/reset_start_cell",
            "infos/reset_start_offset",
            "infos/reset_goal",
            "infos/qpos",
            "infos/qvel",
            "infos/env_reward",
        ],
    );
    assert_eq!(ds.metadata["env_id"], json!(UMAZE));
    check_relabelled(&ds);
    let reached = ds.episodes.iter().filter(|e| (e.start..e.end).any(|r| env_reach(&ds, r))).count();
    assert_eq!(reached, EPISODES, "every episode reaches its goal");

    let mut env = collector_env(UMAZE);
    ds.check_env(env.spec()).unwrap();
    let report = verify(&ds, &mut env);
    assert_eq!((report.episodes, report.transitions), (EPISODES, EPISODES * 1000));
    assert!(report.max_observation_error <= 1e-5, "{report:?}");
    // `augur collect antmaze-umaze-v2 --episodes 30 --seed 0`: its first episodes are these.
    let fresh = run(&mut env, UMAZE, None, Amount::Episodes(2), 0);
    assert!(
        fresh.dataset.observations == ds.observations[..2000 * 29] && fresh.dataset.actions == ds.actions[..2000 * 8],
        "regenerating gives other data: the env or the demonstrator changed? regenerate with the command in datasets/README.md"
    );
    assert_eq!(fresh.dataset.info("goal").unwrap().data, ds.info("goal").unwrap().data[..2000 * 2]);
}

//! The env-consistency check of a collected file: every episode is reset from its recorded
//! start (`infos/episode_seed` and the `infos/reset_<key>` options) and its recorded actions are
//! replayed in the env; the observations the env produces must match the recorded ones (and
//! `next_observations`, when present) within a tolerance, the goal after the reset must match
//! `infos/goal`, and rewards and termination must match exactly.
//!
//! Only files collected without observation noise can pass (`infos/obs_noise` = 0); a file
//! with noise is refused with a message saying so.

use super::{GIVEN_SUFFIX, RESET_PREFIX};
use crate::data::{Array, Dataset};
use crate::plugin_host::EnvInstance;
use serde_json::{Map, Value};
use std::ops::Range;

/// The default tolerance on observations (absolute, per value).
pub const DEFAULT_TOLERANCE: f64 = 1e-5;

#[derive(Clone, Debug)]
pub struct VerifyOptions {
    /// Largest accepted |recorded − replayed| of any observation value (and goal value).
    pub tolerance: f64,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        Self { tolerance: DEFAULT_TOLERANCE }
    }
}

/// What a passing check measured.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayReport {
    pub episodes: usize,
    pub transitions: usize,
    /// The largest |recorded − replayed| over every observation value compared.
    pub max_observation_error: f64,
    /// Whether `next_observations` was checked too.
    pub checked_next_observations: bool,
}

/// Why a file failed the check.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The file lacks what a replay needs (a collected file has it).
    #[error("the file has no '{key}': {why}")]
    Missing { key: String, why: String },
    /// The file's layout or bookkeeping cannot be replayed.
    #[error("{0}")]
    Layout(String),
    /// The env refused a reset or a step.
    #[error("episode {episode}, step {step}: the env failed: {message}")]
    Env { episode: usize, step: usize, message: String },
    /// A recorded value differs from the replay. `step` counts actions taken: step 0 is the
    /// observation after the reset, step t the one after the t-th action.
    #[error(
        "episode {episode}, {}, row {row}: {what} is {recorded} in the file but {replayed} on replay (|Δ| = {:.3e}, tolerance {tolerance:e})",
        if *step == 0 { "step 0 (reset)".to_string() } else { format!("step {step}") },
        (recorded - replayed).abs()
    )]
    Mismatch { episode: usize, step: usize, row: usize, what: String, recorded: f64, replayed: f64, tolerance: f64 },
}

fn require<'a>(ds: &'a Dataset, key: &str, width: usize) -> Result<&'a Array, ReplayError> {
    let a = ds.info(key).ok_or_else(|| ReplayError::Missing {
        key: format!("infos/{key}"),
        why: "replay needs each episode's recorded start (files written by `augur collect` have it)".into(),
    })?;
    if a.row_len() != width {
        return Err(ReplayError::Layout(format!("infos/{key} has {} values per row, expected {width}", a.row_len())));
    }
    Ok(a)
}

/// The reset options of the episode starting at `row`, from `infos/reset_<key>` and its
/// `_given` flag.
fn options_at(ds: &Dataset, row: usize) -> Value {
    let mut map = Map::new();
    for (name, given) in &ds.infos {
        let Some(key) = name.strip_prefix(RESET_PREFIX).and_then(|k| k.strip_suffix(GIVEN_SUFFIX)) else { continue };
        if given.row_len() != 1 || given.data[row] < 0.5 {
            continue;
        }
        if let Some(values) = ds.infos.get(&format!("{RESET_PREFIX}{key}")) {
            map.insert(key.to_string(), super::option_value(values.row(row)));
        }
    }
    Value::Object(map)
}

/// Splits rows into episodes by `infos/episode` (the collector's own numbering; `terminals`
/// may be mid-episode goal reaches, so the loaded segmentation is not used).
fn episodes(ds: &Dataset, index: &Array) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=ds.len() {
        if i == ds.len() || index.data[i] != index.data[start] {
            out.push(start..i);
            start = i;
        }
    }
    out
}

/// Replays every episode of `ds` in `env` (a fresh instance of the env the file was collected
/// in, with the collector's config). `progress(done, total)` is called after each episode.
pub fn verify(
    ds: &Dataset,
    env: &mut EnvInstance,
    opts: &VerifyOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReplayReport, ReplayError> {
    let spec = env.spec().clone();
    ds.check_env(&spec).map_err(|e| ReplayError::Layout(e.to_string()))?;
    if ds.is_empty() {
        return Err(ReplayError::Layout("the file has no transitions".into()));
    }
    let seeds = require(ds, "episode_seed", 1)?;
    let index = require(ds, "episode", 1)?;
    let goal = require(ds, "goal", spec.goal.dim)?;
    if let Some(&s) = ds.info("obs_noise").and_then(|noise| noise.data.iter().find(|&&s| s != 0.0)) {
        return Err(ReplayError::Layout(format!(
            "the file was collected with observation noise (σ = {s}); replay reproduces the noise-free observations only, so collect with --no-obs-noise to check it"
        )));
    }
    let next = ds.info("next_observations").filter(|a| a.row_len() == ds.observation_dim);
    // With a relabel rule, the env's own reward and termination are in infos, and `rewards`
    // must follow the rule on the replayed observations.
    let relabel = match super::relabel_rule_of(ds) {
        None => None,
        Some(r) => Some(r.map_err(|e| ReplayError::Layout(e.to_string()))?),
    };
    let env_flags = match relabel {
        None => None,
        Some(_) => Some((require(ds, "env_reward", 1)?, require(ds, "env_terminal", 1)?)),
    };
    let eps = episodes(ds, index);
    let od = ds.observation_dim;
    let tol = opts.tolerance;
    let mut max_err = 0.0f64;
    let mut obs = vec![0.0f32; od];
    let total = eps.len();

    let compare = |episode: usize,
                   step: usize,
                   row: usize,
                   what: &str,
                   recorded: &[f32],
                   replayed: &[f32],
                   max_err: &mut f64|
     -> Result<(), ReplayError> {
        for (d, (&a, &b)) in recorded.iter().zip(replayed).enumerate() {
            let err = (a as f64 - b as f64).abs();
            // NaN fails too.
            if err.is_nan() || err > tol {
                return Err(ReplayError::Mismatch {
                    episode,
                    step,
                    row,
                    what: format!("{what}[{d}]"),
                    recorded: a as f64,
                    replayed: b as f64,
                    tolerance: tol,
                });
            }
            *max_err = max_err.max(err);
        }
        Ok(())
    };

    for (e, range) in eps.iter().enumerate() {
        let first = range.start;
        let ep_no = index.data[first] as usize;
        let seed = seeds.data[first];
        if !(seed >= 0.0 && seed.fract() == 0.0) {
            return Err(ReplayError::Layout(format!("episode {ep_no}: infos/episode_seed {seed} is not a seed")));
        }
        for r in range.clone() {
            if seeds.data[r] != seed {
                return Err(ReplayError::Layout(format!(
                    "episode {ep_no}: infos/episode_seed changes within the episode (row {r})"
                )));
            }
        }
        let options = options_at(ds, first);
        env.reset_into(seed as u64, &options, &mut obs).map_err(|m| ReplayError::Env {
            episode: ep_no,
            step: 0,
            message: m.to_string(),
        })?;
        let g = env.goal().map_err(|m| ReplayError::Env { episode: ep_no, step: 0, message: m.to_string() })?;
        compare(ep_no, 0, first, "goal", goal.row(first), &g, &mut 0.0)?;
        compare(ep_no, 0, first, "observation", ds.observation(first), &obs, &mut max_err)?;
        let mut current_goal = g;
        for (t, row) in range.clone().enumerate() {
            let step = t + 1;
            if goal.row(row) != current_goal.as_slice() {
                // The collector retargeted the env here (the demonstrator's `observe` asked for a new goal).
                env.set_goal(goal.row(row)).map_err(|m| ReplayError::Env {
                    episode: ep_no,
                    step,
                    message: format!("set_goal: {m}"),
                })?;
                current_goal = goal.row(row).to_vec();
            }
            let s = env.step_into(ds.action(row), &mut obs).map_err(|m| ReplayError::Env {
                episode: ep_no,
                step,
                message: m.to_string(),
            })?;
            let last = row + 1 == range.end;
            if let Some(n) = next {
                compare(ep_no, step, row, "next_observation", n.row(row), &obs, &mut max_err)?;
            }
            if !last {
                compare(ep_no, step, row + 1, "observation", ds.observation(row + 1), &obs, &mut max_err)?;
            }
            let (env_reward, env_terminal, reward_key) = match env_flags {
                Some((r, t)) => (r.data[row] as f64, t.data[row] != 0.0, "infos/env_reward"),
                None => (ds.rewards[row], ds.terminals[row] != 0, "reward"),
            };
            let mismatch = |what: &str, recorded: f64, replayed: f64| ReplayError::Mismatch {
                episode: ep_no,
                step,
                row,
                what: what.into(),
                recorded,
                replayed,
                tolerance: 0.0,
            };
            if (s.reward as f32) as f64 != env_reward {
                return Err(mismatch(reward_key, env_reward, s.reward));
            }
            if s.terminated != env_terminal {
                return Err(mismatch("terminal", env_terminal as u8 as f64, s.terminated as u8 as f64));
            }
            if let Some(rule) = &relabel {
                let r = rule.reward(&obs);
                if r != ds.rewards[row] {
                    return Err(mismatch("relabelled reward", ds.rewards[row], r));
                }
                if (r > 0.0) != (ds.terminals[row] != 0) {
                    return Err(mismatch("relabelled terminal", ds.terminals[row] as f64, r));
                }
            }
            if s.truncated && !last {
                return Err(ReplayError::Mismatch {
                    episode: ep_no,
                    step,
                    row,
                    what: "episode end (the env truncated the episode here, the file goes on)".into(),
                    recorded: 0.0,
                    replayed: 1.0,
                    tolerance: 0.0,
                });
            }
            if s.truncated && ds.timeouts[row] == 0 {
                return Err(ReplayError::Mismatch {
                    episode: ep_no,
                    step,
                    row,
                    what: "timeout".into(),
                    recorded: 0.0,
                    replayed: 1.0,
                    tolerance: 0.0,
                });
            }
        }
        progress(e + 1, total);
    }
    Ok(ReplayReport {
        episodes: eps.len(),
        transitions: ds.len(),
        max_observation_error: max_err,
        checked_next_observations: next.is_some(),
    })
}

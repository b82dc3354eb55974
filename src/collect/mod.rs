//! Scripted data collection in the real envs, written in the D4RL layout.
//!
//! A [`Demonstrator`] plans each episode (which reset options to use, what kind of episode it
//! is) and picks each action. Env plugins offer their own through the ABI (1.1, a capability of
//! an env factory: plugins/sdk/src/demonstrator.rs); any other env gets the host's [`generic`]
//! fallback. The framework ([`collect`]) owns everything else, the same for every demonstrator:
//! it resets the env through the plugin ABI ([`EnvInstance`]), steps it, adds the optional
//! observation noise, records every transition, and lays out the per-episode bookkeeping that
//! lets [`replay::verify`] rebuild each episode's start exactly:
//!
//! | key | shape | meaning |
//! |-----|-------|---------|
//! | `observations` | `[N, obs]` | what the policy saw (the env's observation, plus noise if any) |
//! | `actions` | `[N, act]` | the action sent to the env (after clipping to the action box) |
//! | `rewards` | `[N]` f32 | the env's reward for that step |
//! | `terminals`, `timeouts` | `[N]` enum bool | env termination; truncation (or the `--steps` cut) |
//! | `next_observations` | `[N, obs]` | the observation after the step (so the last step of an episode is checkable too) |
//! | `infos/goal` | `[N, goal]` | the env's goal in force when the step was taken (`get_goal` after the reset, then each retarget the demonstrator's `observe` asked for) |
//! | `infos/episode` | `[N]` | episode index in the file (0, 1, ...) |
//! | `infos/episode_seed` | `[N]` | the seed passed to `reset` (< 2²⁴, so exact in f32) |
//! | `infos/episode_kind` | `[N]` | index into the demonstrator's `kinds` (Sawyer: 0 play, 1 completed) |
//! | `infos/obs_noise` | `[N]` | σ of the Gaussian observation noise (0 when off) |
//! | `infos/reset_<key>` | `[N, len]` | reset option `key` of the episode (0 where not given) |
//! | `infos/reset_<key>_given` | `[N]` | 1 when the episode's reset passed option `key` |
//! | `infos/env_reward`, `infos/env_terminal` | `[N]` | with a [`RelabelRule`]: the env's own reward and `terminated` (`rewards`/`terminals` are then relabelled) |
//!
//! The file's root attributes say where it came from: `env_id` (so loading needs no `--env`)
//! and `augur_collection`, JSON with the variant, seed, observation noise, the demonstrator's
//! one-line description, the relabel rule and, for a part of a collection, its
//! `first_episode`.
//!
//! Option values are rounded to f32 *before* the reset, so the stored values are exactly the
//! ones the env saw. Collection is deterministic given the seed: the demonstrator's random
//! stream starts from the seed, the observation noise of episode `i` has its own stream, and
//! episode `i` resets with [`episode_seed`]`(seed, i)`. Where the demonstrator's streams are
//! per episode too (`independent_episodes`), a collection can start at any episode
//! ([`CollectOptions::first_episode`]) and the parts be [`join`]ed into the whole.
//!
//! [`setup`] finds the demonstrator for an env factory and creates the env with its config;
//! [`relabel`] makes a collection from another's file where the demonstrator can (ABI 1.2).

pub mod generic;
pub mod join;
pub mod relabel;
pub mod replay;

use crate::data::d4rl::{self, WriteOptions};
use crate::data::{Dataset, DatasetBuilder, SegmentOptions};
use crate::plugin_host::{DemonstratorInstance, EnvFactory, EnvInstance, RelabelArrays};
use anyhow::{Context, Result, anyhow, bail};
use augur_plugin::{DemonstratorInfo, DemonstratorOffer, EpisodePlan, Observed, RelabelRule, Relabelled, Rng};
use serde_json::{Map, Value, json};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Episode reset seeds are kept below 2²⁴ so `infos/episode_seed` (f32) stores them exactly.
pub const EPISODE_SEED_LIMIT: u64 = 1 << 24;

/// The prefix of the per-episode reset option keys in `infos`.
pub const RESET_PREFIX: &str = "reset_";
/// The suffix of the "option was given" flags.
pub const GIVEN_SUFFIX: &str = "_given";

/// Mixed into the seed for the host's observation-noise streams.
const OBS_NOISE_STREAM: u64 = 0x6F62_735F_6E6F_6973;
/// The `augur_collection` key of a part's first episode (absent when it is 0).
pub const FIRST_EPISODE_KEY: &str = "first_episode";

/// Hard cap on one episode's length, for envs that never end their episodes.
const MAX_EPISODE_STEPS: usize = 10_000_000;

/// The reset seed of episode `index` of a collection seeded with `seed` (below
/// [`EPISODE_SEED_LIMIT`]).
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    let mut x = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (x ^ (x >> 31)) % EPISODE_SEED_LIMIT
}

/// A reset option's JSON value (see [`augur_plugin::spec::option_value`]); the collection and
/// the replay both use it, so both pass the env the same options.
pub use augur_plugin::spec::option_value;

/// The relabel rule recorded in a file collected by augur (`augur_collection.relabel`).
pub fn relabel_rule_of(ds: &Dataset) -> Option<Result<RelabelRule>> {
    let v = ds.metadata.get("collection")?.get("relabel").filter(|v| !v.is_null())?;
    Some(serde_json::from_value(v.clone()).map_err(|e| anyhow!("the file's relabel rule is malformed: {e}")))
}

/// A scripted demonstrator as the framework drives it: an env plugin's (ABI 1.1, through
/// [`DemonstratorInstance`]) or the host's [`generic`] fallback. Per episode: [`plan`](Self::plan),
/// (reset), [`begin`](Self::begin), then [`act`](Self::act) and [`observe`](Self::observe) per
/// step, then [`end_episode`](Self::end_episode).
pub trait Demonstrator {
    fn info(&self) -> &DemonstratorInfo;
    fn plan(&mut self, index: usize, planned: usize) -> Result<EpisodePlan>;
    fn begin(&mut self, obs: &[f32], goal: &[f32], info: &Value) -> Result<()>;
    fn act(&mut self, obs: &[f32], clean: &[f32], step: usize, action: &mut [f32], extras: &mut [f32]) -> Result<()>;
    fn observe(&mut self, next_obs: &[f32], ended: bool) -> Result<Observed>;
    fn end_episode(&mut self) -> Result<Option<bool>>;
    /// One episode of a `relabel_source` file as this variant's ([`relabel::relabel`]).
    fn relabel(&mut self, arrays: &mut RelabelArrays) -> Result<Relabelled> {
        let _ = arrays;
        bail!("the {} demonstrator relabels no other collection", self.info().variant)
    }
}

impl Demonstrator for DemonstratorInstance {
    fn info(&self) -> &DemonstratorInfo {
        DemonstratorInstance::info(self)
    }
    fn plan(&mut self, index: usize, planned: usize) -> Result<EpisodePlan> {
        Ok(DemonstratorInstance::plan(self, index, planned)?)
    }
    fn begin(&mut self, obs: &[f32], goal: &[f32], info: &Value) -> Result<()> {
        Ok(DemonstratorInstance::begin(self, obs, goal, info)?)
    }
    fn act(&mut self, obs: &[f32], clean: &[f32], step: usize, action: &mut [f32], extras: &mut [f32]) -> Result<()> {
        Ok(DemonstratorInstance::act(self, obs, clean, step, action, extras)?)
    }
    fn observe(&mut self, next_obs: &[f32], ended: bool) -> Result<Observed> {
        Ok(DemonstratorInstance::observe(self, next_obs, ended)?)
    }
    fn end_episode(&mut self) -> Result<Option<bool>> {
        Ok(DemonstratorInstance::end_episode(self)?)
    }
    fn relabel(&mut self, arrays: &mut RelabelArrays) -> Result<Relabelled> {
        Ok(DemonstratorInstance::relabel(self, arrays)?)
    }
}

/// What collecting in `factory` offers: its plugin's demonstrator, else the host's generic
/// fallback ([`generic::offer`]).
pub fn offer_for(factory: &EnvFactory) -> DemonstratorOffer {
    factory.demonstrator.clone().unwrap_or_else(generic::offer)
}

/// Whether `factory`'s collections use the generic fallback (its plugin offers no demonstrator).
pub fn uses_generic(factory: &EnvFactory) -> bool {
    factory.demonstrator.is_none()
}

/// A collection set up: the env instance (created with the demonstrator's env config) and the
/// demonstrator for it.
pub struct Setup {
    pub env: EnvInstance,
    pub demonstrator: Box<dyn Demonstrator + Send>,
}

/// Creates the env and the demonstrator for a collection of `variant` (`None` = the default)
/// in `factory`, seeded with `seed`.
pub fn setup(factory: &EnvFactory, variant: Option<&str>, seed: u64) -> Result<Setup> {
    let offer = offer_for(factory);
    let variant = offer.resolve(variant).map_err(|e| anyhow!("{}: {e}", factory.id))?;
    let env = EnvInstance::create(factory, &offer.env_config).map_err(|e| anyhow!("{e}"))?;
    let demonstrator: Box<dyn Demonstrator + Send> = if uses_generic(factory) {
        Box::new(generic::GenericDemonstrator::new(&variant, seed, env.spec())?)
    } else {
        Box::new(DemonstratorInstance::create(factory, &variant, seed, env.spec()).map_err(|e| anyhow!("{e}"))?)
    };
    Ok(Setup { env, demonstrator })
}

/// How much to collect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Amount {
    /// The demonstrator's default number of episodes.
    Default,
    Episodes(usize),
    /// Exactly this many transitions; the last episode is cut (with a timeout) to fit.
    Steps(usize),
}

#[derive(Clone, Debug)]
pub struct CollectOptions {
    pub amount: Amount,
    pub seed: u64,
    /// σ of the Gaussian observation noise; `None` = the demonstrator's default.
    pub obs_noise: Option<f64>,
    /// The index of the first episode: above 0, this is the part of the seed's collection from
    /// there on (for a collection split across processes, then [`join`]ed); needs a
    /// demonstrator with `independent_episodes`.
    pub first_episode: usize,
}

impl Default for CollectOptions {
    fn default() -> Self {
        Self { amount: Amount::Default, seed: 0, obs_noise: None, first_episode: 0 }
    }
}

/// Where a collection stands (for progress lines).
#[derive(Clone, Debug)]
pub struct Progress {
    pub episodes: usize,
    pub planned_episodes: usize,
    pub transitions: usize,
    /// The target transitions with `--steps`.
    pub planned_transitions: Option<usize>,
    pub elapsed: Duration,
}

impl Progress {
    /// Fraction done in [0, 1].
    pub fn fraction(&self) -> f64 {
        match self.planned_transitions {
            Some(n) if n > 0 => self.transitions as f64 / n as f64,
            _ if self.planned_episodes > 0 => self.episodes as f64 / self.planned_episodes as f64,
            _ => 1.0,
        }
        .clamp(0.0, 1.0)
    }
    /// Estimated time left (None before the first episode ends).
    pub fn eta(&self) -> Option<Duration> {
        let f = self.fraction();
        (f > 0.0).then(|| self.elapsed.mul_f64((1.0 - f) / f))
    }
}

/// One episode's outcome, for the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSummary {
    pub kind: usize,
    pub length: usize,
    pub success: bool,
    pub final_distance: Option<f64>,
}

/// Per-kind counts.
#[derive(Clone, Debug, PartialEq)]
pub struct KindSummary {
    pub kind: String,
    pub episodes: usize,
    pub successes: usize,
}

impl KindSummary {
    pub fn success_rate(&self) -> f64 {
        if self.episodes == 0 { 0.0 } else { self.successes as f64 / self.episodes as f64 }
    }
}

/// A finished collection.
#[derive(Clone, Debug)]
pub struct Collection {
    pub dataset: Dataset,
    pub env_id: String,
    pub variant: String,
    /// The demonstrator's one-line description.
    pub description: String,
    pub seed: u64,
    pub obs_noise: f64,
    pub kinds: Vec<String>,
    pub episodes: Vec<EpisodeSummary>,
    pub elapsed: Duration,
}

impl Collection {
    /// Episodes and successes per kind, in [`DemonstratorInfo::kinds`] order.
    pub fn by_kind(&self) -> Vec<KindSummary> {
        self.kinds
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let eps = self.episodes.iter().filter(|e| e.kind == k);
                KindSummary {
                    kind: name.clone(),
                    episodes: eps.clone().count(),
                    successes: eps.filter(|e| e.success).count(),
                }
            })
            .collect()
    }
}

fn env_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// Runs `demo` in `env` and returns the recorded dataset. `progress` is called after every
/// episode.
pub fn collect(
    env: &mut EnvInstance,
    demo: &mut dyn Demonstrator,
    opts: &CollectOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Collection> {
    let spec = env.spec().clone();
    let info = demo.info().clone();
    let obs_noise = opts.obs_noise.unwrap_or(info.default_obs_noise);
    if !(obs_noise.is_finite() && obs_noise >= 0.0) {
        bail!("observation noise must be a finite σ ≥ 0, got {obs_noise}");
    }
    let per_episode = (spec.max_steps as usize).max(1);
    let (planned, step_budget) = match opts.amount {
        Amount::Episodes(0) | Amount::Steps(0) => bail!("nothing to collect: the amount must be at least 1"),
        Amount::Episodes(n) => (n, None),
        Amount::Steps(n) => (n.div_ceil(per_episode), Some(n)),
        Amount::Default => match info.default_episodes {
            Some(n) => (n, None),
            None => bail!("the {} demonstrator has no default size: give --episodes N or --steps N", spec.id),
        },
    };
    let first = opts.first_episode;
    if first > 0 && !info.independent_episodes {
        bail!(
            "the {} demonstrator ({}) draws each episode from a stream shared with the ones before it, so a collection cannot start at episode {first} (its info does not declare independent_episodes)",
            spec.id,
            info.variant
        );
    }
    let relabel = info.relabel.clone();
    let goes_on = info.continue_after_terminal;
    if relabel.is_some() && !goes_on {
        bail!("the {} demonstrator relabels rewards, which needs episodes that go on after `terminated`", spec.id);
    }
    if let Some(r) = &relabel
        && (r.dims.len() != r.goal.len() || r.dims.iter().any(|&d| d >= spec.observation.dim))
    {
        bail!(
            "the {} demonstrator's relabel rule {r:?} does not fit the {}-D observation",
            spec.id,
            spec.observation.dim
        );
    }
    let kinds = &info.kinds;
    let option_keys = &info.reset_options;
    let extras = &info.extra_infos;
    let (od, ad, gd) = (spec.observation.dim, spec.action.dim, spec.goal.dim);
    let mut builder = DatasetBuilder::new(od, ad);
    let mut summaries = Vec::new();
    let mut extra_flat = vec![0.0f32; extras.iter().map(|(_, w)| w).sum()];
    let (lo, hi) = (&spec.action.low, &spec.action.high);
    let start = Instant::now();
    let mut transitions = 0usize;
    let mut index = first;
    let noisy = |obs: &[f32], rng: &mut Rng| -> Vec<f32> {
        if obs_noise == 0.0 {
            obs.to_vec()
        } else {
            obs.iter().map(|&o| o + (obs_noise * rng.normal()) as f32).collect()
        }
    };

    loop {
        let done = match step_budget {
            Some(n) => transitions >= n,
            None => index - first >= planned,
        };
        if done {
            break;
        }
        let plan =
            demo.plan(index, (first + planned).max(index + 1)).with_context(|| format!("planning episode {index}"))?;
        if plan.kind >= kinds.len() {
            bail!("episode {index}: the demonstrator planned kind {} but has only {} kinds", plan.kind, kinds.len());
        }
        // Options, rounded to f32 so the file holds exactly what the env saw.
        let mut options = Map::new();
        let mut option_rows: Vec<(Vec<f32>, f32)> = option_keys.iter().map(|(_, len)| (vec![0.0; *len], 0.0)).collect();
        for (key, values) in &plan.options {
            let Some(slot) = option_keys.iter().position(|(k, _)| k == key) else {
                bail!("episode {index}: reset option '{key}' is not among the demonstrator's declared options");
            };
            if values.len() != option_keys[slot].1 {
                bail!(
                    "episode {index}: reset option '{key}' has {} values, declared {}",
                    values.len(),
                    option_keys[slot].1
                );
            }
            let rounded: Vec<f32> = values.iter().map(|&v| v as f32).collect();
            if rounded.iter().any(|v| !v.is_finite()) {
                bail!("episode {index}: reset option '{key}' is not finite: {values:?}");
            }
            options.insert(key.clone(), option_value(&rounded));
            option_rows[slot] = (rounded, 1.0);
        }
        let options = Value::Object(options);
        let eseed = episode_seed(opts.seed, index);
        let (obs0, reset_info) = env
            .reset(eseed, &options)
            .map_err(env_err)
            .with_context(|| format!("episode {index}: reset with seed {eseed} and options {options}"))?;
        let mut goal = env.goal().map_err(env_err)?;
        if goal.len() != gd {
            bail!("episode {index}: the env's goal has {} values, its spec says {gd}", goal.len());
        }
        // Each episode's own noise stream, so episode ranges collected apart join exactly.
        let mut noise_rng = Rng::for_episode(opts.seed ^ OBS_NOISE_STREAM, index);
        let mut seen = noisy(&obs0, &mut noise_rng);
        let mut clean = obs0;
        demo.begin(&seen, &goal, &reset_info).with_context(|| format!("episode {index}: starting the demonstrator"))?;
        let fixed: Vec<(String, Vec<f32>)> = {
            let mut v = vec![
                ("episode".to_string(), vec![index as f32]),
                ("episode_seed".to_string(), vec![eseed as f32]),
                ("episode_kind".to_string(), vec![plan.kind as f32]),
                ("obs_noise".to_string(), vec![obs_noise as f32]),
            ];
            for ((key, _), (vals, given)) in option_keys.iter().zip(&option_rows) {
                v.push((format!("{RESET_PREFIX}{key}"), vals.clone()));
                v.push((format!("{RESET_PREFIX}{key}{GIVEN_SUFFIX}"), vec![*given]));
            }
            v
        };
        let mut action = vec![0.0f32; ad];
        let mut length = 0usize;
        let mut success = false;
        let mut final_distance = None;
        loop {
            action.iter_mut().for_each(|a| *a = 0.0);
            extra_flat.iter_mut().for_each(|a| *a = 0.0);
            demo.act(&seen, &clean, length, &mut action, &mut extra_flat)
                .with_context(|| format!("episode {index}, step {length}: choosing the action"))?;
            for (i, a) in action.iter_mut().enumerate() {
                if !a.is_finite() {
                    bail!("episode {index}, step {length}: the demonstrator produced action[{i}] = {a}");
                }
                if let Some(Some(l)) = lo.get(i) {
                    *a = a.max(*l);
                }
                if let Some(Some(h)) = hi.get(i) {
                    *a = a.min(*h);
                }
            }
            let tr = env.step(&action).map_err(env_err).with_context(|| format!("episode {index}, step {length}"))?;
            length += 1;
            transitions += 1;
            success |= tr.reward > 0.0 || tr.info.get("success").and_then(Value::as_bool) == Some(true);
            if let Some(d) = tr.info.get("distance").and_then(Value::as_f64) {
                final_distance = Some(d);
            }
            let next = noisy(&tr.observation, &mut noise_rng);
            // Episodes that go on past `terminated` end at the spec's step limit even when the
            // env reports `terminated` (not `truncated`) on that step.
            let budget_cut = step_budget.is_some_and(|n| transitions >= n)
                || length >= MAX_EPISODE_STEPS
                || (goes_on && length >= per_episode);
            let env_ends = tr.truncated || budget_cut || (tr.terminated && !goes_on);
            let seen_next = demo
                .observe(&next, env_ends)
                .with_context(|| format!("episode {index}, step {length}: the demonstrator's observe"))?;
            let cut = budget_cut || seen_next.episode_over;
            let ends = env_ends || cut;
            // A cut is a timeout; a terminal ends the episode only where episodes stop at it.
            let timeout = tr.truncated || (cut && (goes_on || !tr.terminated));
            let mut infos: Vec<(&str, &[f32])> = fixed.iter().map(|(k, v)| (k.as_str(), v.as_slice())).collect();
            infos.push(("goal", &goal));
            infos.push(("next_observations", &next));
            let mut at = 0;
            for (k, w) in extras.iter() {
                infos.push((k, &extra_flat[at..at + w]));
                at += w;
            }
            let env_flags = [tr.reward as f32, tr.terminated as u8 as f32];
            let (reward, terminal) = match &relabel {
                Some(rule) => {
                    infos.push(("env_reward", &env_flags[..1]));
                    infos.push(("env_terminal", &env_flags[1..]));
                    let r = rule.reward(&tr.observation);
                    (r, r > 0.0)
                }
                None => (tr.reward, tr.terminated),
            };
            builder.push(&seen, &action, reward, terminal, timeout, &infos);
            seen = next;
            clean = tr.observation;
            if ends {
                break;
            }
            if let Some(g) = seen_next.new_goal {
                env.set_goal(&g)
                    .map_err(env_err)
                    .with_context(|| format!("episode {index}, step {length}: set_goal({g:?})"))?;
                goal = env.goal().map_err(env_err)?;
            }
        }
        builder.end_episode();
        let success = demo.end_episode().with_context(|| format!("episode {index}: ending it"))?.unwrap_or(success);
        summaries.push(EpisodeSummary { kind: plan.kind, length, success, final_distance });
        index += 1;
        progress(&Progress {
            episodes: index - first,
            planned_episodes: planned.max(index - first),
            transitions,
            planned_transitions: step_budget,
            elapsed: start.elapsed(),
        });
    }
    let mut collection = json!({
        "variant": info.variant,
        "seed": opts.seed,
        "obs_noise": obs_noise,
        "demonstrator": info.description,
        "relabel": relabel,
    });
    if first > 0 {
        collection[FIRST_EPISODE_KEY] = json!(first);
    }
    finish(builder, &spec.id, &info, collection, summaries, start)
}

/// The collected rows as a [`Collection`]: episodes segmented at the explicit ends (terminals
/// may be mid-episode goal reaches), one-wide infos stored `[N]` as D4RL does, the file's
/// attributes (`collection` is the `augur_collection` JSON).
fn finish(
    builder: DatasetBuilder,
    env_id: &str,
    info: &DemonstratorInfo,
    collection: Value,
    episodes: Vec<EpisodeSummary>,
    start: Instant,
) -> Result<Collection> {
    let mut dataset = builder.finish(&SegmentOptions { timeouts: true, terminals: false, jump: None });
    for a in dataset.infos.values_mut() {
        if a.shape.len() == 2 && a.shape[1] == 1 {
            a.shape.truncate(1);
        }
    }
    dataset.validate().map_err(|e| anyhow!("the collected dataset is inconsistent: {e}"))?;
    let (seed, obs_noise) = (collection["seed"].as_u64().unwrap_or(0), collection["obs_noise"].as_f64().unwrap_or(0.0));
    dataset.metadata = json!({ "env_id": env_id, "collection": collection });
    Ok(Collection {
        dataset,
        env_id: env_id.to_string(),
        variant: info.variant.clone(),
        description: info.description.clone(),
        seed,
        obs_noise,
        kinds: info.kinds.clone(),
        episodes,
        elapsed: start.elapsed(),
    })
}

/// Checks, before a long collection, that `path` can be written: its folder exists and a file
/// can be created there, and (unless `overwrite`) that it does not exist yet.
pub fn check_writable(path: &Path, overwrite: bool) -> Result<()> {
    if path.as_os_str().is_empty() {
        bail!("the output path is empty");
    }
    if path.is_dir() {
        bail!("cannot write {}: it is a directory", path.display());
    }
    if path.exists() && !overwrite {
        bail!("{} already exists (pass --force to overwrite it)", path.display());
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        bail!("cannot write {}: folder {} does not exist", path.display(), dir.display());
    }
    let probe = temp_path(path);
    std::fs::File::create(&probe).with_context(|| format!("cannot write {}", path.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    parent_dir(path).join(format!(".{name}.{}.partial", std::process::id()))
}

/// Writes a collection in the D4RL layout (gzip, f32 rewards, enum-bool flags), through a
/// temporary file in the same folder so a failed write never leaves half a file.
pub fn write(path: &Path, collection: &Collection) -> Result<()> {
    write_dataset(path, &collection.dataset, true)
}

/// [`write`] for a dataset with the collection attributes in its metadata (a [`join`]);
/// `gzip: false` writes the arrays uncompressed (larger, but faster to write and to read back,
/// for the parts of a collection that are joined at once).
pub fn write_dataset(path: &Path, dataset: &Dataset, gzip: bool) -> Result<()> {
    let tmp = temp_path(path);
    let mut options = WriteOptions::default();
    if !gzip {
        options.gzip = None;
    }
    let result = d4rl::write(&tmp, dataset, &options).map_err(|e| anyhow!("{e}"));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("writing {}", path.display()));
    }
    std::fs::rename(&tmp, path).with_context(|| format!("moving the new file to {}", path.display()))
}

//! The trajectory sampler: windows of k history steps and L future steps with padding masks,
//! goals, keep masks, lookahead states, returns-to-go and timesteps, written into contiguous
//! tensors in exactly the fields (and shapes) a model's [`FieldSpec`]s ask for
//! (`augur_plugin::fields`). Deterministic given the seed; [`Prefetcher`] runs the same sampler
//! on a background thread and yields the identical batch sequence.
//!
//! State normalisation ([`super::normalize`]): with [`SamplerConfig::normalization`] set, every
//! state written into a batch (`states`, `future_states`, `lookahead_states`) is (s − mean)/std
//! and `goals` use the goal statistics; padding stays zero. [`Sampler::for_model`] computes the
//! statistics from the dataset when the model's config says `state_normalization: "mean_std"`
//! and none were given ([`Sampler::normalization`] returns what was used, for checkpoints and
//! rollouts).
//!
//! Goals chosen by the caller: [`Sampler::next_batch_with_goals`] asks a [`GoalIndexFn`] (a rhai
//! goal function, on the script's thread) for each window's goal index instead of
//! [`SamplerConfig::goal`]; everything else is drawn exactly as in [`Sampler::next_batch`].

use super::Dataset;
use super::error::{DataError, Result};
use super::goal::{GoalProjection, GoalStrategy};
use super::mask::{KeepAll, MaskGenerator};
use super::normalize::{self, Normalization, StateNormalization};
use super::rng::Rng;
use augur_plugin::fields;
use augur_plugin::spec::{Dim, FieldSpec, ModelDescription};
use augur_plugin::{Tensor, TensorData};
use std::convert::Infallible;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// One batch: named owned tensors, ready for `ModelInstance::train_step`.
pub type Batch = Vec<(String, Tensor)>;

/// Which steps t a window may end at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowPolicy {
    /// Any step (t uniform over all transitions); windows near an episode's start are padded.
    AnyStep,
    /// The released code: start ∈ [0, len−k), i.e. t ∈ [k−1, len−2]; no padding. Episodes shorter
    /// than k+1 are skipped.
    FullHistory,
}

#[derive(Clone, Debug)]
pub struct SamplerConfig {
    /// `B`.
    pub batch_size: usize,
    /// `k`: history length.
    pub k: usize,
    /// `L`: future length.
    pub future_len: usize,
    /// `K`: lookahead for `lookahead_states`.
    pub lookahead: usize,
    pub goal: GoalStrategy,
    pub projection: GoalProjection,
    pub window: WindowPolicy,
    /// Future targets stop before the goal step (the released code's `s[start:end]`).
    pub future_until_goal: bool,
    /// Returns-to-go are multiplied by this (DT's `scale`).
    pub rtg_scale: f64,
    pub seed: u64,
    /// State / goal statistics to normalise with (`None`: raw units). [`Sampler::for_model`]
    /// fills it from the dataset for models that ask for `mean_std`.
    pub normalization: Option<Arc<Normalization>>,
}

/// Picks the goal of each window on the caller's side (e.g. a rhai function, which cannot run
/// on the sampler thread). `t` is the window's last step and `len` the episode's length, both
/// relative to the episode; the answer must be in `t..len`.
pub trait GoalIndexFn {
    fn goal_index(&mut self, episode: usize, t: usize, len: usize) -> std::result::Result<usize, String>;
}

impl Default for SamplerConfig {
    /// The paper's AntMaze setting: k = 10, L = 100, B = 256, g ∼ U(s_{t:H}), full-state goal.
    fn default() -> Self {
        Self {
            batch_size: 256,
            k: 10,
            future_len: 100,
            lookahead: 30,
            goal: GoalStrategy::UniformFuture,
            projection: GoalProjection::Identity,
            window: WindowPolicy::AnyStep,
            future_until_goal: false,
            rtg_scale: 1.0,
            seed: 0,
            normalization: None,
        }
    }
}

impl SamplerConfig {
    /// The released code's data pipeline (plugins/models/pcdt/METHOD.md §6.5): full windows, g ∼ U(s_{t+1:H−1}),
    /// future targets stop at the goal.
    pub fn released_code(mut self) -> Self {
        self.goal = GoalStrategy::ReleasedCode;
        self.window = WindowPolicy::FullHistory;
        self.future_until_goal = true;
        self
    }

    /// Takes k and L from a model's description, and `K`, `batch_size` from its resolved config
    /// where it has them.
    pub fn apply_model(&mut self, desc: &ModelDescription) {
        let config = &desc.config;
        let get = |key: &str| config.get(key).and_then(|v| v.as_u64()).map(|v| v as usize);
        if desc.context_length.is_some() || config.get("k").is_some() {
            self.k = desc.context_length();
        }
        if let Some(v) = desc.horizon() {
            self.future_len = v;
        }
        if let Some(v) = get("K") {
            self.lookahead = v;
        }
        if let Some(v) = get("batch_size") {
            self.batch_size = v;
        }
    }
}

/// What the sampler knows how to produce for one field, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    States,
    Valid,
    Keep,
    Actions,
    Goals,
    FutureStates,
    FutureValid,
    Lookahead,
    Rtg,
    Timesteps,
}

#[derive(Clone, Debug)]
struct Plan {
    name: String,
    kind: Kind,
    shape: Vec<i64>,
}

/// The symbol values for a batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Symbols {
    pub b: usize,
    pub k: usize,
    pub l: usize,
    pub lookahead: usize,
    pub observation_dim: usize,
    pub action_dim: usize,
    pub goal_dim: usize,
}

impl Symbols {
    fn get(&self, s: &str) -> Option<usize> {
        Some(match s {
            "B" => self.b,
            "k" => self.k,
            "L" => self.l,
            "K" => self.lookahead,
            "observation_dim" => self.observation_dim,
            "action_dim" => self.action_dim,
            "goal_dim" => self.goal_dim,
            _ => return None,
        })
    }
}

pub struct Sampler {
    ds: Arc<Dataset>,
    cfg: SamplerConfig,
    sym: Symbols,
    plans: Vec<Plan>,
    mask: Box<dyn MaskGenerator>,
    rng: Rng,
    /// Eligible steps per episode: (episode index, first eligible offset), and the cumulative
    /// counts (exclusive prefix sums) for drawing t uniformly over all eligible steps.
    eligible: Vec<(usize, usize)>,
    cum: Vec<usize>,
    total: usize,
    rtg: Vec<f32>,
}

/// The (dtype, shape in symbols) each known field has.
fn natural(kind: Kind) -> (&'static str, &'static [&'static str]) {
    match kind {
        Kind::States => ("f32", &["B", "k", "observation_dim"]),
        Kind::Valid => ("bool", &["B", "k"]),
        Kind::Keep => ("bool", &["B", "k"]),
        Kind::Actions => ("f32", &["B", "k", "action_dim"]),
        Kind::Goals => ("f32", &["B", "goal_dim"]),
        Kind::FutureStates => ("f32", &["B", "L", "observation_dim"]),
        Kind::FutureValid => ("bool", &["B", "L"]),
        Kind::Lookahead => ("f32", &["B", "k", "observation_dim"]),
        Kind::Rtg => ("f32", &["B", "k"]),
        Kind::Timesteps => ("i64", &["B", "k"]),
    }
}

fn kind_of(name: &str) -> Option<Kind> {
    Some(match name {
        fields::STATES => Kind::States,
        fields::VALID => Kind::Valid,
        fields::KEEP => Kind::Keep,
        fields::ACTIONS => Kind::Actions,
        fields::GOALS => Kind::Goals,
        fields::FUTURE_STATES => Kind::FutureStates,
        fields::FUTURE_VALID => Kind::FutureValid,
        fields::LOOKAHEAD_STATES => Kind::Lookahead,
        fields::RETURNS_TO_GO => Kind::Rtg,
        fields::TIMESTEPS => Kind::Timesteps,
        _ => return None,
    })
}

/// Every field the sampler can fill, in the contract's shapes (for tests and tools).
pub fn all_fields() -> Vec<FieldSpec> {
    fields::ALL
        .iter()
        .map(|&n| {
            let (dtype, shape) = natural(kind_of(n).expect("known"));
            FieldSpec {
                name: n.into(),
                dtype: dtype.into(),
                shape: shape.iter().map(|s| Dim::Symbol((*s).into())).collect(),
                description: String::new(),
            }
        })
        .collect()
}

impl Sampler {
    /// A sampler filling `specs` from `ds` with the `KeepAll` mask.
    pub fn new(ds: Arc<Dataset>, cfg: SamplerConfig, specs: &[FieldSpec]) -> Result<Self> {
        Self::with_mask(ds, cfg, specs, Box::new(KeepAll))
    }

    /// A sampler for one training phase of a model: `k`/`L`/`K`/`batch_size` come from the
    /// model's config where present, and its `observation_dim`/`action_dim`/`goal_dim` must
    /// match the dataset and goal projection.
    ///
    /// Normalisation follows the model's `state_normalization`: `mean_std` uses
    /// `cfg.normalization` or, when that is `None`, statistics of `ds` through `cfg.projection`;
    /// `none` with statistics given is an error (they would be silently ignored otherwise).
    pub fn for_model(
        ds: Arc<Dataset>,
        mut cfg: SamplerConfig,
        desc: &ModelDescription,
        phase: &str,
        mask: Box<dyn MaskGenerator>,
    ) -> Result<Self> {
        cfg.apply_model(desc);
        let file = ds.source.clone();
        let mode = desc.normalization().map_err(|m| DataError::config(&file, Some(normalize::CONFIG_KEY), m))?;
        match (mode, &cfg.normalization) {
            (StateNormalization::MeanStd, None) => {
                let n =
                    Normalization::from_dataset(&ds, &cfg.projection).map_err(|m| DataError::config(&file, None, m))?;
                cfg.normalization = Some(Arc::new(n));
            }
            (StateNormalization::None, Some(_)) => {
                return Err(DataError::config(
                    &file,
                    Some(normalize::CONFIG_KEY),
                    format!(
                        "model '{}' has state_normalization = \"none\", but normalisation statistics were given to its sampler",
                        desc.id
                    ),
                ));
            }
            _ => {}
        }
        let p = desc.phases.iter().find(|p| p.name == phase).ok_or_else(|| {
            let have: Vec<&str> = desc.phases.iter().map(|p| p.name.as_str()).collect();
            DataError::config(&file, None, format!("model '{}' has no phase '{phase}' (it has {have:?})", desc.id))
        })?;
        let goal_dim = cfg.projection.dim(ds.observation_dim);
        for (key, want) in
            [("observation_dim", ds.observation_dim), ("action_dim", ds.action_dim), ("goal_dim", goal_dim)]
        {
            if let Some(v) = desc.config.get(key).and_then(|v| v.as_u64())
                && v as usize != want
            {
                return Err(DataError::config(
                    &file,
                    Some(key),
                    format!("model '{}' was created with {key} {v}, the data gives {want}", desc.id),
                ));
            }
        }
        Self::with_mask(ds, cfg, &p.fields, mask)
    }

    pub fn with_mask(
        ds: Arc<Dataset>,
        mut cfg: SamplerConfig,
        specs: &[FieldSpec],
        mask: Box<dyn MaskGenerator>,
    ) -> Result<Self> {
        let file = ds.source.clone();
        let bad = |key: Option<&str>, m: String| DataError::config(&file, key, m);
        if cfg.batch_size == 0 || cfg.k == 0 {
            return Err(bad(
                None,
                format!("batch size and k must be positive (got B = {}, k = {})", cfg.batch_size, cfg.k),
            ));
        }
        cfg.goal.check().map_err(|m| bad(None, m))?;
        cfg.projection.check(ds.observation_dim).map_err(|m| bad(None, m))?;
        let goal_dim = match &cfg.goal {
            GoalStrategy::Fixed(g) => g.len(),
            _ => cfg.projection.dim(ds.observation_dim),
        };
        if let Some(n) = &cfg.normalization {
            let mut n = (**n).clone();
            n.check(ds.observation_dim, goal_dim)
                .map_err(|m| bad(Some(normalize::CONFIG_KEY), format!("normalisation statistics: {m}")))?;
            cfg.normalization = Some(Arc::new(n));
        }
        let sym = Symbols {
            b: cfg.batch_size,
            k: cfg.k,
            l: cfg.future_len,
            lookahead: cfg.lookahead,
            observation_dim: ds.observation_dim,
            action_dim: ds.action_dim,
            goal_dim,
        };
        let mut plans = Vec::new();
        for s in specs {
            let key = Some(s.name.as_str());
            let kind = kind_of(&s.name).ok_or_else(|| {
                bad(key, format!("the sampler cannot fill field '{}' (it fills {:?})", s.name, fields::ALL))
            })?;
            let (dtype, nat) = natural(kind);
            if s.dtype != dtype {
                return Err(bad(key, format!("field '{}' is {dtype}, the spec asks for {}", s.name, s.dtype)));
            }
            let mut shape = Vec::new();
            for d in &s.shape {
                shape.push(match d {
                    Dim::Fixed(v) => *v,
                    Dim::Symbol(sy) => sym
                        .get(sy)
                        .ok_or_else(|| bad(key, format!("unknown shape symbol '{sy}' in field '{}'", s.name)))?
                        as i64,
                });
            }
            let want: Vec<i64> = nat.iter().map(|sy| sym.get(sy).expect("known") as i64).collect();
            if shape != want {
                return Err(bad(
                    key,
                    format!(
                        "field '{}' has shape {:?} = {shape:?}, the sampler produces {nat:?} = {want:?}",
                        s.name, s.shape
                    ),
                ));
            }
            plans.push(Plan { name: s.name.clone(), kind, shape });
        }

        // Eligible window ends.
        let mut eligible = Vec::new();
        let mut cum = Vec::new();
        let mut total = 0;
        for (i, e) in ds.episodes.iter().enumerate() {
            let len = e.len();
            let (lo, count) = match cfg.window {
                WindowPolicy::AnyStep => (0, len),
                WindowPolicy::FullHistory => {
                    if len > cfg.k {
                        (cfg.k - 1, len - cfg.k)
                    } else {
                        (0, 0)
                    }
                }
            };
            if count > 0 {
                eligible.push((i, lo));
                cum.push(total);
                total += count;
            }
        }
        if total == 0 {
            return Err(bad(
                None,
                format!("no episode is long enough to sample from (k = {}, window policy {:?})", cfg.k, cfg.window),
            ));
        }

        // Returns-to-go: undiscounted suffix sums within each episode.
        let mut rtg = vec![0f32; ds.len()];
        if plans.iter().any(|p| p.kind == Kind::Rtg) {
            for e in &ds.episodes {
                let mut acc = 0f64;
                for i in e.clone().rev() {
                    acc += ds.rewards[i];
                    rtg[i] = (acc * cfg.rtg_scale) as f32;
                }
            }
        }
        let rng = Rng::new(cfg.seed);
        Ok(Self { ds, cfg, sym, plans, mask, rng, eligible, cum, total, rtg })
    }

    pub fn symbols(&self) -> &Symbols {
        &self.sym
    }
    pub fn config(&self) -> &SamplerConfig {
        &self.cfg
    }
    pub fn dataset(&self) -> &Arc<Dataset> {
        &self.ds
    }
    /// The statistics batches are normalised with (`None`: raw units).
    pub fn normalization(&self) -> Option<&Arc<Normalization>> {
        self.cfg.normalization.as_ref()
    }

    /// Draws a window end: (episode index, t as a global row).
    fn draw_t(&mut self) -> (usize, usize) {
        let u = self.rng.below(self.total);
        let j = self.cum.partition_point(|&c| c <= u) - 1;
        let (ep, lo) = self.eligible[j];
        (ep, self.ds.episodes[ep].start + lo + (u - self.cum[j]))
    }

    /// The next batch, goals from [`SamplerConfig::goal`].
    pub fn next_batch(&mut self) -> Batch {
        match self.fill(|strategy, rng, _ep, t, len| Ok::<_, Infallible>(strategy.sample_index(t, len - 1, rng))) {
            Ok(b) => b,
            Err(never) => match never {},
        }
    }

    /// The next batch with each window's goal index chosen by `goal_fn` (called once per window,
    /// in batch order, on this thread). An error from `goal_fn`, or an index outside `t..len`,
    /// ends the batch with that error.
    pub fn next_batch_with_goals(&mut self, goal_fn: &mut dyn GoalIndexFn) -> std::result::Result<Batch, String> {
        self.fill(|_, _, ep, t, len| {
            let g = goal_fn.goal_index(ep, t, len)?;
            if g < t || g >= len {
                return Err(format!("goal index {g} for the window ending at t = {t} of episode {ep} (length {len}) is outside {t}..={}", len - 1));
            }
            Ok(Some(g))
        })
    }

    /// Fills one batch; `pick(strategy, rng, episode, t, len)` gives the goal step (relative to
    /// the episode) of each window, `None` for fixed goals.
    fn fill<E>(
        &mut self,
        mut pick: impl FnMut(&GoalStrategy, &mut Rng, usize, usize, usize) -> std::result::Result<Option<usize>, E>,
    ) -> std::result::Result<Batch, E> {
        let Symbols { b, k, l, lookahead, observation_dim: od, action_dim: ad, goal_dim: gd } = self.sym.clone();
        let want = |kind: Kind| self.plans.iter().any(|p| p.kind == kind);
        let (w_states, w_actions, w_goals, w_future, w_fvalid, w_look, w_rtg, w_ts, w_keep) = (
            want(Kind::States),
            want(Kind::Actions),
            want(Kind::Goals),
            want(Kind::FutureStates),
            want(Kind::FutureValid),
            want(Kind::Lookahead),
            want(Kind::Rtg),
            want(Kind::Timesteps),
            want(Kind::Keep),
        );
        let mut states = if w_states { vec![0f32; b * k * od] } else { Vec::new() };
        let mut actions = if w_actions { vec![0f32; b * k * ad] } else { Vec::new() };
        let mut goals = if w_goals { vec![0f32; b * gd] } else { Vec::new() };
        let mut future = if w_future { vec![0f32; b * l * od] } else { Vec::new() };
        let mut fvalid = if w_fvalid { vec![0u8; b * l] } else { Vec::new() };
        let mut look = if w_look { vec![0f32; b * k * od] } else { Vec::new() };
        let mut rtg = if w_rtg { vec![0f32; b * k] } else { Vec::new() };
        let mut ts = if w_ts { vec![0i64; b * k] } else { Vec::new() };
        let mut valid = vec![0u8; b * k];
        let mut keep = if w_keep { vec![0u8; b * k] } else { Vec::new() };

        self.mask.begin_batch(b, &mut self.rng);
        let ds = Arc::clone(&self.ds);
        let norm = self.cfg.normalization.clone();
        let mut vflags = vec![false; k];
        for i in 0..b {
            let (ep, t) = self.draw_t();
            let e = ds.episodes[ep].clone();
            let last = e.end - 1;
            let goal_row = pick(&self.cfg.goal, &mut self.rng, ep, t - e.start, e.len())?.map(|g| e.start + g);
            // History: rows t-k+1..=t, the ones before the episode's start are padding.
            let first = t.saturating_sub(k - 1).max(e.start);
            let pad = k - (t - first + 1);
            for (j, v) in vflags.iter_mut().enumerate() {
                *v = j >= pad;
            }
            for j in pad..k {
                valid[i * k + j] = 1;
            }
            if w_states {
                let rows = &mut states[(i * k + pad) * od..(i + 1) * k * od];
                rows.copy_from_slice(&ds.observations[first * od..(t + 1) * od]);
                if let Some(n) = &norm {
                    n.normalize_states(rows);
                }
            }
            if w_actions {
                actions[(i * k + pad) * ad..(i + 1) * k * ad].copy_from_slice(&ds.actions[first * ad..(t + 1) * ad]);
            }
            if w_look {
                for j in pad..k {
                    let row = (first + (j - pad) + lookahead).min(last);
                    look[(i * k + j) * od..(i * k + j + 1) * od].copy_from_slice(ds.observation(row));
                }
                if let Some(n) = &norm {
                    n.normalize_states(&mut look[(i * k + pad) * od..(i + 1) * k * od]);
                }
            }
            if w_rtg {
                rtg[i * k + pad..(i + 1) * k].copy_from_slice(&self.rtg[first..t + 1]);
            }
            if w_ts {
                for j in pad..k {
                    ts[i * k + j] = (first + (j - pad) - e.start) as i64;
                }
            }
            // Future: rows t+1..=t+L up to the episode's end (and before the goal if asked).
            let mut fend = (t + l).min(last);
            if self.cfg.future_until_goal
                && let Some(g) = goal_row
            {
                fend = fend.min(g.saturating_sub(1));
            }
            let nf = fend.saturating_sub(t);
            if w_future && nf > 0 {
                let rows = &mut future[i * l * od..(i * l + nf) * od];
                rows.copy_from_slice(&ds.observations[(t + 1) * od..(t + 1 + nf) * od]);
                if let Some(n) = &norm {
                    n.normalize_states(rows);
                }
            }
            if w_fvalid {
                fvalid[i * l..i * l + nf].fill(1);
            }
            if w_goals {
                let out = &mut goals[i * gd..(i + 1) * gd];
                match (&self.cfg.goal, goal_row) {
                    (GoalStrategy::Fixed(g), _) => out.copy_from_slice(g),
                    (_, Some(g)) => self.cfg.projection.project(ds.observation(g), out),
                    _ => {}
                }
                // Projected from raw states, then normalised with the goal statistics.
                if let Some(n) = &norm {
                    n.normalize_goals(out);
                }
            }
            if w_keep {
                let m = self.mask.sample(k, &vflags, &mut self.rng);
                for j in 0..k {
                    keep[i * k + j] = (m.get(j).copied().unwrap_or(false) && vflags[j]) as u8;
                }
            }
        }

        let mut out: Batch = Vec::with_capacity(self.plans.len());
        let mut take = |kind: Kind| -> TensorData {
            match kind {
                Kind::States => TensorData::F32(std::mem::take(&mut states)),
                Kind::Actions => TensorData::F32(std::mem::take(&mut actions)),
                Kind::Goals => TensorData::F32(std::mem::take(&mut goals)),
                Kind::FutureStates => TensorData::F32(std::mem::take(&mut future)),
                Kind::FutureValid => TensorData::Bool(std::mem::take(&mut fvalid)),
                Kind::Lookahead => TensorData::F32(std::mem::take(&mut look)),
                Kind::Rtg => TensorData::F32(std::mem::take(&mut rtg)),
                Kind::Timesteps => TensorData::I64(std::mem::take(&mut ts)),
                Kind::Valid => TensorData::Bool(valid.clone()),
                Kind::Keep => TensorData::Bool(std::mem::take(&mut keep)),
            }
        };
        let mut seen: Vec<(Kind, usize)> = Vec::new();
        for p in &self.plans {
            // A field listed twice gets a copy of the first.
            let data = match seen.iter().find(|(kd, _)| *kd == p.kind) {
                Some(&(_, idx)) => {
                    let t: &Tensor = &out[idx].1;
                    t.data.clone()
                }
                None => take(p.kind),
            };
            seen.push((p.kind, out.len()));
            out.push((p.name.clone(), Tensor { shape: p.shape.clone(), data }));
        }
        Ok(out)
    }

    /// Moves this sampler to a background thread that keeps up to `depth` batches ready.
    pub fn prefetch(self, depth: usize) -> Prefetcher {
        Prefetcher::spawn(self, depth)
    }
}

impl Iterator for Sampler {
    type Item = Batch;
    fn next(&mut self) -> Option<Batch> {
        Some(self.next_batch())
    }
}

/// A sampler running on its own thread with a bounded queue (`sync_channel(depth)`); yields the
/// same batches, in the same order, as calling [`Sampler::next_batch`] directly.
pub struct Prefetcher {
    rx: Option<Receiver<Batch>>,
    handle: Option<JoinHandle<()>>,
}

impl Prefetcher {
    pub fn spawn(mut sampler: Sampler, depth: usize) -> Self {
        let (tx, rx): (SyncSender<Batch>, Receiver<Batch>) = sync_channel(depth.max(1));
        let handle = std::thread::Builder::new()
            .name("augur-sampler".into())
            .spawn(move || {
                loop {
                    let b = sampler.next_batch();
                    if tx.send(b).is_err() {
                        break; // the consumer is gone
                    }
                }
            })
            .expect("spawning the sampler thread");
        Self { rx: Some(rx), handle: Some(handle) }
    }

    /// The next batch (blocks until the worker has one). `None` only if the worker died.
    pub fn next_batch(&mut self) -> Option<Batch> {
        self.rx.as_ref()?.recv().ok()
    }
}

impl Iterator for Prefetcher {
    type Item = Batch;
    fn next(&mut self) -> Option<Batch> {
        self.next_batch()
    }
}

impl Drop for Prefetcher {
    fn drop(&mut self) {
        drop(self.rx.take()); // unblocks a worker waiting in `send`
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

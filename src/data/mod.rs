//! Offline datasets: D4RL and Minari readers into one in-memory [`Dataset`], a D4RL-layout
//! writer, episode segmentation, and the trajectory sampler that fills model batches.
//!
//! - [`d4rl`]: read/write the flat D4RL HDF5 layout (`observations`, `actions`, `rewards`,
//!   `terminals`, `timeouts`, `infos/*`; enum-of-int8 booleans; f32/f64/bool rewards).
//! - [`minari`]: read (and, for tests and tools, write) a Minari `main_data.hdf5` folder.
//! - [`segment`]: episode boundaries (timeouts, terminals, observation jumps).
//! - [`sampler`]: windows, goals, masks, returns-to-go; batches shaped by a model's field specs;
//!   a prefetching background thread. [`goal`] and [`mask`] hold the strategies.
//! - [`stats`]: what `augur dataset info` prints.
//! - [`normalize`]: per-dimension state mean/std, applied host-side for models that ask for it.

pub mod d4rl;
pub mod error;
pub mod goal;
pub mod h5;
pub mod mask;
pub mod meaning;
pub mod minari;
pub mod normalize;
pub mod rng;
pub mod sampler;
pub mod segment;
pub mod stats;

pub use error::{DataError, DataErrorKind, Result};
pub use h5::KeyInfo;
pub use rng::Rng;
pub use segment::{JumpRule, SegmentOptions};

use augur_plugin::spec::EnvSpec;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Which on-disk layout a dataset came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    D4rl,
    Minari,
    /// Built in memory (a collector, a test).
    Memory,
}

/// A per-transition side array (`infos/qpos`, `infos/goal`, ...): `rows × row_len` f32.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// The full shape, first dim = number of transitions.
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl Array {
    pub fn row_len(&self) -> usize {
        self.shape.iter().skip(1).product()
    }
    pub fn row(&self, i: usize) -> &[f32] {
        let r = self.row_len();
        &self.data[i * r..(i + 1) * r]
    }
}

/// A whole offline dataset in memory: contiguous row-major arrays, one row per transition, and
/// the episodes as index ranges.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub source: PathBuf,
    pub format: Format,
    pub observation_dim: usize,
    pub action_dim: usize,
    /// `[N, observation_dim]`.
    pub observations: Vec<f32>,
    /// `[N, action_dim]`.
    pub actions: Vec<f32>,
    /// `[N]`, kept in f64 so float64 rewards round-trip exactly.
    pub rewards: Vec<f64>,
    /// `[N]` 0/1.
    pub terminals: Vec<u8>,
    /// `[N]` 0/1 (all 0 when the file has none).
    pub timeouts: Vec<u8>,
    /// Side arrays by key without the `infos/` prefix (`goal`, `qpos`, `qvel`, ...);
    /// `next_observations` lands here too when a file has it.
    pub infos: BTreeMap<String, Array>,
    /// Episodes as row ranges, in order, covering `0..N`.
    pub episodes: Vec<Range<usize>>,
    /// Keys, shapes and dtypes as stored in the file (for `dataset info`).
    pub keys: Vec<KeyInfo>,
    /// Dtypes of the core arrays as stored (`rewards` → `f64`, `terminals` → `bool`, ...).
    pub stored_dtypes: BTreeMap<String, String>,
    /// Minari's `metadata.json`; for D4RL files the augur attributes, `{"env_id": ..,
    /// "collection": {..}}` (null for files without them, as D4RL's own).
    pub metadata: serde_json::Value,
}

/// How to load a file.
#[derive(Clone, Debug)]
pub struct LoadOptions {
    /// Episode segmentation for flat (D4RL) files; Minari episodes are explicit.
    pub segment: SegmentOptions,
    /// Reject NaN / infinite values (default on).
    pub check_finite: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self { segment: SegmentOptions::default(), check_finite: true }
    }
}

impl LoadOptions {
    /// Defaults for an env id (AntMaze segmentation for `antmaze*`).
    pub fn for_env(env_id: &str) -> Self {
        Self { segment: SegmentOptions::for_env(env_id), ..Self::default() }
    }
}

/// Loads a D4RL `.hdf5` file or a Minari dataset (its folder with `metadata.json` and
/// `data/main_data.hdf5`, or that `main_data.hdf5` itself).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Dataset> {
    if minari::looks_like_minari(path) { minari::read(path, opts) } else { d4rl::read(path, opts) }
}

impl Dataset {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
    pub fn observation(&self, i: usize) -> &[f32] {
        &self.observations[i * self.observation_dim..(i + 1) * self.observation_dim]
    }
    pub fn action(&self, i: usize) -> &[f32] {
        &self.actions[i * self.action_dim..(i + 1) * self.action_dim]
    }
    pub fn info(&self, key: &str) -> Option<&Array> {
        self.infos.get(key)
    }

    /// Re-splits the episodes (flat datasets).
    pub fn resegment(&mut self, opts: &SegmentOptions) {
        let next = self
            .infos
            .get("next_observations")
            .filter(|a| a.row_len() == self.observation_dim)
            .map(|a| a.data.as_slice());
        self.episodes =
            segment::segment(&self.observations, self.observation_dim, &self.terminals, &self.timeouts, next, opts);
    }

    /// Checks the dims against an env's spec: observations, actions, and `infos/goal` if present.
    /// Checks that the file fits `spec`'s env: its meaning ([`Dataset::check_meaning`]), then
    /// its observation, action and goal dims.
    pub fn check_env(&self, spec: &EnvSpec) -> Result<()> {
        self.check_meaning(&spec.id)?;
        let bad = |key: &str, what: &str, have: usize, want: usize| {
            DataError::shape(
                &self.source,
                Some(key),
                format!("{what} dim is {have}, but env '{}' has {what} dim {want}", spec.id),
            )
        };
        if self.observation_dim != spec.observation.dim {
            return Err(bad("observations", "observation", self.observation_dim, spec.observation.dim));
        }
        if self.action_dim != spec.action.dim {
            return Err(bad("actions", "action", self.action_dim, spec.action.dim));
        }
        if let Some(g) = self.infos.get("goal")
            && spec.goal.dim > 0
            && g.row_len() != spec.goal.dim
        {
            return Err(bad("infos/goal", "goal", g.row_len(), spec.goal.dim));
        }
        Ok(())
    }

    /// Checks internal consistency (lengths and episode ranges); the readers and the builder
    /// guarantee it, callers that edit the fields can re-check.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        let f = &self.source;
        let rows = |key: &str, len: usize, per: usize| -> Result<()> {
            if per == 0 || !len.is_multiple_of(per) || len / per != n {
                return Err(DataError::new(
                    f,
                    Some(key),
                    DataErrorKind::LengthMismatch {
                        expected: n,
                        found: len.checked_div(per).unwrap_or(0),
                        against: "rewards".into(),
                    },
                ));
            }
            Ok(())
        };
        rows("observations", self.observations.len(), self.observation_dim)?;
        rows("actions", self.actions.len(), self.action_dim)?;
        rows("terminals", self.terminals.len(), 1)?;
        rows("timeouts", self.timeouts.len(), 1)?;
        for (k, a) in &self.infos {
            if a.shape.first().copied() != Some(n) {
                return Err(DataError::new(
                    f,
                    Some(&format!("infos/{k}")),
                    DataErrorKind::LengthMismatch {
                        expected: n,
                        found: a.shape.first().copied().unwrap_or(0),
                        against: "rewards".into(),
                    },
                ));
            }
        }
        let mut at = 0;
        for e in &self.episodes {
            if e.start != at || e.end <= e.start || e.end > n {
                return Err(DataError::config(f, None, format!("episode range {e:?} does not continue at row {at}")));
            }
            at = e.end;
        }
        if at != n {
            return Err(DataError::config(f, None, format!("episodes cover {at} of {n} rows")));
        }
        Ok(())
    }
}

/// Accumulates transitions (for collectors and tests), then segments into a [`Dataset`].
#[derive(Clone, Debug)]
pub struct DatasetBuilder {
    ds: Dataset,
    /// Rows where `end_episode` was called (episode ends independent of flags).
    ends: Vec<usize>,
}

impl DatasetBuilder {
    pub fn new(observation_dim: usize, action_dim: usize) -> Self {
        Self {
            ds: Dataset {
                source: PathBuf::from("<memory>"),
                format: Format::Memory,
                observation_dim,
                action_dim,
                observations: Vec::new(),
                actions: Vec::new(),
                rewards: Vec::new(),
                terminals: Vec::new(),
                timeouts: Vec::new(),
                infos: BTreeMap::new(),
                episodes: Vec::new(),
                keys: Vec::new(),
                stored_dtypes: BTreeMap::new(),
                metadata: serde_json::Value::Null,
            },
            ends: Vec::new(),
        }
    }

    /// Appends one transition. `infos` rows must keep the same keys and widths for every push.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f64,
        terminal: bool,
        timeout: bool,
        infos: &[(&str, &[f32])],
    ) {
        assert_eq!(obs.len(), self.ds.observation_dim, "observation width");
        assert_eq!(action.len(), self.ds.action_dim, "action width");
        let n = self.ds.rewards.len();
        self.ds.observations.extend_from_slice(obs);
        self.ds.actions.extend_from_slice(action);
        self.ds.rewards.push(reward);
        self.ds.terminals.push(terminal as u8);
        self.ds.timeouts.push(timeout as u8);
        for (k, v) in infos {
            let a = self
                .ds
                .infos
                .entry((*k).to_string())
                .or_insert_with(|| Array { shape: vec![0, v.len()], data: Vec::new() });
            assert_eq!(a.shape[0], n, "info '{k}' must be pushed with every transition");
            assert_eq!(a.row_len(), v.len(), "info '{k}' width");
            a.data.extend_from_slice(v);
            a.shape[0] += 1;
        }
    }

    /// Marks the last pushed transition as an episode end (in addition to the flags).
    pub fn end_episode(&mut self) {
        if !self.ds.rewards.is_empty() {
            self.ends.push(self.ds.rewards.len());
        }
    }

    pub fn len(&self) -> usize {
        self.ds.rewards.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ds.rewards.is_empty()
    }

    /// Segments with `opts` and the explicit `end_episode` marks.
    pub fn finish(mut self, opts: &SegmentOptions) -> Dataset {
        let base = segment::segment(
            &self.ds.observations,
            self.ds.observation_dim,
            &self.ds.terminals,
            &self.ds.timeouts,
            None,
            opts,
        );
        let mut cuts: Vec<usize> = base.iter().map(|r| r.end).chain(self.ends.iter().copied()).collect();
        cuts.sort_unstable();
        cuts.dedup();
        let mut start = 0;
        self.ds.episodes = cuts
            .into_iter()
            .filter(|&c| c > 0)
            .map(|c| {
                let r = start..c;
                start = c;
                r
            })
            .collect();
        self.ds
    }
}

//! Host-side observation (state) normalisation: per-dimension mean and std of the training
//! dataset, applied to every state a model sees — the sampler's batches (`states`,
//! `future_states`, `lookahead_states`, and state-valued `goals`) and the rollout contexts
//! ([`crate::rollout::ContextBuffer`]) — and undone on the state-valued outputs of `predict`
//! (`future_states`, `reconstruction`, `waypoint`) before anything shows or records them.
//!
//! Which models normalise is the model's choice: its resolved config (`describe().config`)
//! carries [`CONFIG_KEY`] = `"none"` | `"mean_std"`, with the plugin's default (DT_R / DT_G:
//! `mean_std`, as the original DT normalises states by the dataset mean and std, plugins/models/pcdt/METHOD.md §8;
//! PCDT, WT, GCBC, BC: `none`, plugins/models/pcdt/METHOD.md §7 "normalisation: none, optional mean/std"). A plugin
//! that does not mention the key gets `none`.
//!
//! Conventions (the defaults are the constants below, in one place):
//! - statistics are over every transition of the dataset (all episodes), population std
//!   (numpy's `np.std`, as DT's `experiment.py`), accumulated in f64;
//! - a dimension whose std is below [`MIN_STD`] (constant in the data, e.g. Kitchen's goal part
//!   of the observation) is only centred, not scaled (std stored as 1): dividing by ~0 would turn
//!   any evaluation-time deviation into an enormous input. DT adds 1e-6 to every std instead;
//!   for any non-degenerate dim the two agree to within 1e-6 relative;
//! - padding (positions before an episode's start, or past its end) stays exactly zero;
//! - goal dim j is normalised with the statistics of the state dim it is projected from
//!   ([`GoalProjection`]): identity → the same dim, `Indices` (xy) → that index, `Masked`
//!   (Kitchen) → the same dim for kept dims; zeroed (not kept) dims keep mean 0 / std 1, so
//!   "don't care" stays 0.

use super::Dataset;
use super::goal::GoalProjection;
use serde::{Deserialize, Serialize};

/// The model config key that selects normalisation (1.0 plugins; newer ones also say it in their
/// description's `state_normalization`).
pub const CONFIG_KEY: &str = augur_plugin::spec::STATE_NORMALIZATION_KEY;
/// Below this a dimension's std counts as zero (the dim is centred only).
pub const MIN_STD: f64 = 1e-6;

/// What a model asks for: the SDK's one definition, which model plugins share.
pub use augur_plugin::StateNormalization;

/// Per-dimension statistics (stored in checkpoints as they are).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    pub observation_mean: Vec<f32>,
    /// Already floored: every entry is positive (see [`MIN_STD`]).
    pub observation_std: Vec<f32>,
    /// Statistics of the goal vector's dims (`goal_dim` entries); empty in files written before
    /// goals were normalised, which is read as "the goal is the full state" when the dims match.
    #[serde(default)]
    pub goal_mean: Vec<f32>,
    #[serde(default)]
    pub goal_std: Vec<f32>,
}

fn normalize_rows(data: &mut [f32], mean: &[f32], std: &[f32]) {
    let d = mean.len();
    if d == 0 {
        return;
    }
    for row in data.chunks_exact_mut(d) {
        for ((x, m), s) in row.iter_mut().zip(mean).zip(std) {
            *x = (*x - m) / s;
        }
    }
}

fn denormalize_rows(data: &mut [f32], mean: &[f32], std: &[f32]) {
    let d = mean.len();
    if d == 0 {
        return;
    }
    for row in data.chunks_exact_mut(d) {
        for ((x, m), s) in row.iter_mut().zip(mean).zip(std) {
            *x = *x * s + m;
        }
    }
}

impl Normalization {
    /// Mean and std of every observation of `ds`, and the goal statistics through `projection`.
    /// An empty dataset is an error.
    pub fn from_dataset(ds: &Dataset, projection: &GoalProjection) -> Result<Self, String> {
        let (n, d) = (ds.len(), ds.observation_dim);
        if n == 0 || d == 0 {
            return Err(format!(
                "{}: cannot compute state normalisation statistics of an empty dataset",
                ds.source.display()
            ));
        }
        let mut sum = vec![0f64; d];
        for row in ds.observations.chunks_exact(d) {
            for (s, &x) in sum.iter_mut().zip(row) {
                *s += x as f64;
            }
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
        // Second pass for the variance (numerically safer than E[x²] − E[x]²).
        let mut sq = vec![0f64; d];
        for row in ds.observations.chunks_exact(d) {
            for ((q, &x), m) in sq.iter_mut().zip(row).zip(&mean) {
                let c = x as f64 - m;
                *q += c * c;
            }
        }
        let std: Vec<f32> = sq
            .iter()
            .map(|q| (q / n as f64).sqrt())
            .map(|s| if s < MIN_STD || !s.is_finite() { 1.0 } else { s as f32 })
            .collect();
        let mut out = Self {
            observation_mean: mean.iter().map(|&m| m as f32).collect(),
            observation_std: std,
            goal_mean: vec![],
            goal_std: vec![],
        };
        out.set_goal_projection(projection, d)?;
        Ok(out)
    }

    /// Fills the goal statistics from the state statistics through `projection`.
    pub fn set_goal_projection(&mut self, projection: &GoalProjection, obs_dim: usize) -> Result<(), String> {
        projection.check(obs_dim)?;
        let (m, s) = (&self.observation_mean, &self.observation_std);
        let (gm, gs) = match projection {
            GoalProjection::Identity => (m.clone(), s.clone()),
            GoalProjection::Indices(ix) => (ix.iter().map(|&i| m[i]).collect(), ix.iter().map(|&i| s[i]).collect()),
            GoalProjection::Masked { dim, keep } => {
                let (mut gm, mut gs) = (vec![0.0; *dim], vec![1.0; *dim]);
                for &i in keep {
                    gm[i] = m[i];
                    gs[i] = s[i];
                }
                (gm, gs)
            }
        };
        self.goal_mean = gm;
        self.goal_std = gs;
        Ok(())
    }

    pub fn observation_dim(&self) -> usize {
        self.observation_mean.len()
    }

    pub fn goal_dim(&self) -> usize {
        self.goal_mean.len()
    }

    /// Checks the statistics against a model's dims: lengths, finiteness, positive stds. Files
    /// without goal statistics get the state's when `goal_dim == observation_dim` (the
    /// full-state goal). The error says which vector is wrong and how.
    pub fn check(&mut self, observation_dim: usize, goal_dim: usize) -> Result<(), String> {
        if self.goal_mean.is_empty() && self.goal_std.is_empty() && goal_dim > 0 {
            if goal_dim != observation_dim {
                return Err(format!(
                    "there are no goal statistics, and the {goal_dim}-dim goal is not the {observation_dim}-dim state"
                ));
            }
            self.goal_mean = self.observation_mean.clone();
            self.goal_std = self.observation_std.clone();
        }
        for (name, v, want) in [
            ("observation_mean", &self.observation_mean, observation_dim),
            ("observation_std", &self.observation_std, observation_dim),
            ("goal_mean", &self.goal_mean, goal_dim),
            ("goal_std", &self.goal_std, goal_dim),
        ] {
            if v.len() != want {
                return Err(format!(
                    "{name} has {} entries, the model's {} dim is {want}",
                    v.len(),
                    if name.starts_with("goal") { "goal" } else { "observation" }
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(format!("{name}[{i}] is {}, not a finite number", v[i]));
            }
            if name.ends_with("_std")
                && let Some(i) = v.iter().position(|&x| x <= 0.0)
            {
                return Err(format!("{name}[{i}] is {}; every std must be positive", v[i]));
            }
        }
        Ok(())
    }

    /// Normalises whole rows of states in place (`data.len()` a multiple of the state dim).
    pub fn normalize_states(&self, data: &mut [f32]) {
        normalize_rows(data, &self.observation_mean, &self.observation_std)
    }

    /// Maps normalised states back to raw units, in place.
    pub fn denormalize_states(&self, data: &mut [f32]) {
        denormalize_rows(data, &self.observation_mean, &self.observation_std)
    }

    pub fn normalize_goals(&self, data: &mut [f32]) {
        normalize_rows(data, &self.goal_mean, &self.goal_std)
    }

    pub fn denormalize_goals(&self, data: &mut [f32]) {
        denormalize_rows(data, &self.goal_mean, &self.goal_std)
    }

    /// One line for logs and `augur model checkpoint`.
    pub fn summary(&self) -> String {
        let show = |v: &[f32]| {
            let head: Vec<String> = v.iter().take(4).map(|x| format!("{x:.4}")).collect();
            format!(
                "[{}{}]",
                head.join(", "),
                if v.len() > 4 { format!(", … {} dims", v.len()) } else { String::new() }
            )
        };
        format!(
            "mean {} std {} (goal: {} dims)",
            show(&self.observation_mean),
            show(&self.observation_std),
            self.goal_dim()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{DatasetBuilder, SegmentOptions};

    fn ds(rows: &[[f32; 3]]) -> Dataset {
        let mut b = DatasetBuilder::new(3, 1);
        for r in rows {
            b.push(r, &[0.0], 0.0, false, false, &[]);
        }
        b.end_episode();
        b.finish(&SegmentOptions::default())
    }

    #[test]
    fn mean_and_population_std_per_dimension_and_constant_dims_are_only_centred() {
        // dim 0: 1, 2, 3, 4 → mean 2.5, std sqrt(1.25); dim 1: -10, 10, -10, 10 → 0, 10;
        // dim 2 constant 7 → mean 7, std floored to 1.
        let d = ds(&[[1.0, -10.0, 7.0], [2.0, 10.0, 7.0], [3.0, -10.0, 7.0], [4.0, 10.0, 7.0]]);
        let n = Normalization::from_dataset(&d, &GoalProjection::Indices(vec![1, 0])).unwrap();
        assert_eq!(n.observation_mean, vec![2.5, 0.0, 7.0]);
        assert!((n.observation_std[0] - 1.25f32.sqrt()).abs() < 1e-6);
        assert_eq!(n.observation_std[1], 10.0);
        assert_eq!(n.observation_std[2], 1.0);
        // goal dims follow the dims they project from
        assert_eq!(n.goal_mean, vec![0.0, 2.5]);
        assert_eq!(n.goal_std, vec![10.0, n.observation_std[0]]);
        let mut x = vec![4.0, 10.0, 8.0];
        n.normalize_states(&mut x);
        assert!((x[0] - 1.5 / 1.25f32.sqrt()).abs() < 1e-6 && x[1] == 1.0 && x[2] == 1.0, "{x:?}");
        n.denormalize_states(&mut x);
        assert!((x[0] - 4.0).abs() < 1e-6 && (x[1] - 10.0).abs() < 1e-6 && (x[2] - 8.0).abs() < 1e-6);
    }

    #[test]
    fn masked_goal_dims_that_are_zeroed_stay_zero() {
        let d = ds(&[[1.0, 5.0, 0.0], [3.0, 7.0, 0.0]]);
        let n = Normalization::from_dataset(&d, &GoalProjection::Masked { dim: 3, keep: vec![1] }).unwrap();
        assert_eq!(n.goal_mean, vec![0.0, 6.0, 0.0]);
        assert_eq!(n.goal_std, vec![1.0, 1.0, 1.0]);
        let mut g = vec![0.0, 7.0, 0.0];
        n.normalize_goals(&mut g);
        assert_eq!(g, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn bad_statistics_are_refused_with_the_vector_named() {
        let d = ds(&[[1.0, 2.0, 3.0], [2.0, 3.0, 5.0]]);
        let n = Normalization::from_dataset(&d, &GoalProjection::Identity).unwrap();
        assert!(n.clone().check(3, 3).is_ok());
        let e = n.clone().check(4, 3).unwrap_err();
        assert!(e.contains("observation_mean has 3 entries") && e.contains("observation dim is 4"), "{e}");
        let mut z = n.clone();
        z.observation_std[1] = 0.0;
        assert!(z.check(3, 3).unwrap_err().contains("observation_std[1] is 0"));
        let mut nan = n.clone();
        nan.goal_mean[2] = f32::NAN;
        assert!(nan.check(3, 3).unwrap_err().contains("goal_mean[2] is NaN"));
        // Old files without goal stats: accepted for full-state goals only.
        let mut old = n.clone();
        old.goal_mean.clear();
        old.goal_std.clear();
        assert!(old.clone().check(3, 3).is_ok());
        assert!(old.check(3, 2).unwrap_err().contains("no goal statistics"));
        assert!(
            StateNormalization::from_config("x", &serde_json::json!({"state_normalization": "zscore"}))
                .unwrap_err()
                .contains("\"none\" or \"mean_std\"")
        );
        assert_eq!(StateNormalization::from_config("x", &serde_json::json!({})).unwrap(), StateNormalization::None);
    }
}

//! Goal sampling (which state of the trajectory a window is conditioned on) and goal projection
//! (which part of that state the model sees).

use super::rng::Rng;

/// Where the goal of a window ending at step t comes from; H is the episode's last step.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalStrategy {
    /// g ∼ U(s_{t:H}) — the paper (plugins/models/pcdt/METHOD.md §2), the default.
    UniformFuture,
    /// g = s_{min(t+Δ, H)}, Δ ∼ Geometric(p) on {1, 2, ...} (g = s_H when t = H).
    Geometric { p: f64 },
    /// g = s_H.
    Final,
    /// The same goal for every window, already in goal space (not projected).
    Fixed(Vec<f32>),
    /// The released code (sequence.py): g ∼ U(s_{t+1:H−1}) inclusive (numpy `randint(t+1, H)`);
    /// when that range is empty, g = s_{min(t+1, H)}.
    ReleasedCode,
}

impl GoalStrategy {
    /// The strategy as the script call that makes it (`goal_uniform_future()`, ...).
    pub fn script_name(&self) -> String {
        match self {
            GoalStrategy::UniformFuture => "goal_uniform_future()".into(),
            GoalStrategy::Geometric { p } => format!("goal_geometric({p})"),
            GoalStrategy::Final => "goal_final()".into(),
            GoalStrategy::ReleasedCode => "goal_released()".into(),
            GoalStrategy::Fixed(g) => format!("a fixed goal ({} dims)", g.len()),
        }
    }

    /// The goal's step within the episode, for window end `t` (both relative to the episode's
    /// start) and last step `last`; `None` for [`GoalStrategy::Fixed`].
    pub fn sample_index(&self, t: usize, last: usize, rng: &mut Rng) -> Option<usize> {
        Some(match self {
            GoalStrategy::UniformFuture => rng.range_inclusive(t, last),
            GoalStrategy::Geometric { p } => {
                if t >= last {
                    last
                } else {
                    t.saturating_add(rng.geometric(*p)).min(last)
                }
            }
            GoalStrategy::Final => last,
            GoalStrategy::Fixed(_) => return None,
            GoalStrategy::ReleasedCode => {
                if last >= 1 && t < last - 1 {
                    rng.range_inclusive(t + 1, last - 1)
                } else {
                    (t + 1).min(last)
                }
            }
        })
    }

    pub fn check(&self) -> Result<(), String> {
        match self {
            GoalStrategy::Geometric { p } if !(*p > 0.0 && *p <= 1.0) => {
                Err(format!("geometric goal p must be in (0, 1], got {p}"))
            }
            _ => Ok(()),
        }
    }
}

/// How a state becomes a goal vector.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalProjection {
    /// The full state (AntMaze default: 29-D).
    Identity,
    /// A subset of dims in this order (e.g. AntMaze xy: `[0, 1]`).
    Indices(Vec<usize>),
    /// The first `dim` dims with every dim not in `keep` zeroed (Kitchen: 30-D, keeping the task
    /// objects' dims, as its env spec's `training_goal` says).
    Masked { dim: usize, keep: Vec<usize> },
}

impl GoalProjection {
    pub fn antmaze_xy() -> Self {
        GoalProjection::Indices(vec![0, 1])
    }
    pub fn dim(&self, obs_dim: usize) -> usize {
        match self {
            GoalProjection::Identity => obs_dim,
            GoalProjection::Indices(ix) => ix.len(),
            GoalProjection::Masked { dim, .. } => *dim,
        }
    }

    pub fn check(&self, obs_dim: usize) -> Result<(), String> {
        match self {
            GoalProjection::Identity => Ok(()),
            GoalProjection::Indices(ix) => match ix.iter().find(|&&i| i >= obs_dim) {
                Some(i) => Err(format!("goal index {i} is outside the observation (dim {obs_dim})")),
                None if ix.is_empty() => Err("goal index list is empty".into()),
                None => Ok(()),
            },
            GoalProjection::Masked { dim, keep } => {
                if *dim > obs_dim || *dim == 0 {
                    return Err(format!("masked goal dim {dim} must be in 1..={obs_dim}"));
                }
                match keep.iter().find(|&&i| i >= *dim) {
                    Some(i) => Err(format!("kept goal dim {i} is outside the goal (dim {dim})")),
                    None => Ok(()),
                }
            }
        }
    }

    /// Writes the projection of `state` into `out` (length [`Self::dim`]).
    pub fn project(&self, state: &[f32], out: &mut [f32]) {
        match self {
            GoalProjection::Identity => out.copy_from_slice(state),
            GoalProjection::Indices(ix) => {
                for (o, &i) in out.iter_mut().zip(ix) {
                    *o = state[i];
                }
            }
            GoalProjection::Masked { keep, .. } => {
                out.fill(0.0);
                for &i in keep {
                    out[i] = state[i];
                }
            }
        }
    }
}

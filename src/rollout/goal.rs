//! The one rule that turns goals into a model's goal vector, shared by scripts, the workbench
//! keys, evaluation and the Rollout pane: which goal space a model trained on an env's data
//! uses ([`train_projection`]), and how an env's goal is written into that space when the
//! model acts ([`eval_projection`]).

use crate::data::goal::GoalProjection as TrainProjection;
use augur_plugin::spec::{EnvSpec, TrainingGoal};

/// How the model's goal vector is built from the env's goal.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalProjection {
    /// The env's goal as it is (dims must match the model's goal_dim).
    EnvGoal,
    /// A fixed template with the env goal written at `indices` — the released code's AntMaze
    /// eval goal: a dataset state with xy overwritten by the target (PCDT's released
    /// evaluation; the paper conditions on the goal state, Sec. IV-A).
    Template { template: Vec<f32>, indices: Vec<usize> },
}

impl GoalProjection {
    pub fn project(&self, env_goal: &[f32]) -> Vec<f32> {
        match self {
            Self::EnvGoal => env_goal.to_vec(),
            Self::Template { template, indices } => {
                let mut g = template.clone();
                for (&i, &v) in indices.iter().zip(env_goal) {
                    if i < g.len() {
                        g[i] = v;
                    }
                }
                g
            }
        }
    }
}

/// The goal space of a model trained on `obs_dim`-D data for `spec`: what the env's spec says
/// (`training_goal`: AntMaze the full state, Kitchen its 30 masked task dims), else the env's
/// position dims when its goal is a position (Sawyer), else the full state.
pub fn train_projection(spec: Option<&EnvSpec>, obs_dim: usize) -> TrainProjection {
    let Some(spec) = spec else { return TrainProjection::Identity };
    match &spec.training_goal {
        Some(TrainingGoal::FullState) => return TrainProjection::Identity,
        Some(TrainingGoal::Indices { indices }) if indices.iter().all(|&i| i < obs_dim) => {
            return TrainProjection::Indices(indices.clone());
        }
        Some(TrainingGoal::Masked { dim, keep }) if *dim <= obs_dim => {
            return TrainProjection::Masked { dim: *dim, keep: keep.clone() };
        }
        _ => {}
    }
    if spec.goal.dim == obs_dim {
        return TrainProjection::Identity;
    }
    if spec.goal.dim > 0 && spec.position_indices.len() == spec.goal.dim {
        return TrainProjection::Indices(spec.position_indices.clone());
    }
    TrainProjection::Identity
}

/// The goal_dim a fresh model for `spec` gets when it trains on the env's own data.
pub fn model_goal_dim(spec: &EnvSpec) -> usize {
    let od = spec.observation.dim;
    train_projection(Some(spec), od).dim(od)
}

/// How `spec`'s env goal reaches a model whose goal has `model_goal_dim` dims: as it is, or
/// written at the position dims of `template` (a state of the training data; zeros without one).
pub fn eval_projection(
    spec: &EnvSpec,
    model_goal_dim: usize,
    template: Option<&[f32]>,
) -> Result<GoalProjection, String> {
    if model_goal_dim == spec.goal.dim {
        return Ok(GoalProjection::EnvGoal);
    }
    let od = spec.observation.dim;
    if model_goal_dim == od && spec.position_indices.len() >= spec.goal.dim {
        let template = template.filter(|t| t.len() == od).map(<[f32]>::to_vec).unwrap_or_else(|| vec![0.0; od]);
        return Ok(GoalProjection::Template { template, indices: spec.position_indices[..spec.goal.dim].to_vec() });
    }
    Err(format!(
        "the model's goal has {model_goal_dim} dims, env '{}' gives a {}-dim goal and no projection fits",
        spec.id, spec.goal.dim
    ))
}

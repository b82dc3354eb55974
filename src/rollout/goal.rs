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
    /// A full-state template with the env goal's own entries copied in place wherever they are
    /// set (g[i] = env_goal[i] for each i in `dims` with env_goal[i] ≠ 0): the Kitchen goal of
    /// RvS-G and the Waypoint Transformer, the "all tasks complete" state. D4RL's Kitchen goal
    /// vector is zero outside its tasks' dims (kitchen_multitask_v0), so the template (the
    /// training data's first state, the reset pose) keeps every other dim; a task dim whose
    /// goal value is exactly 0 (the hinge's left door, the kettle's quaternion x and y) is at
    /// that value in the reset pose too.
    Overlay { template: Vec<f32>, dims: Vec<usize> },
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
            Self::Overlay { template, dims } => {
                let mut g = template.clone();
                for &i in dims {
                    if let (Some(&v), Some(slot)) = (env_goal.get(i), g.get_mut(i))
                        && v != 0.0
                    {
                        *slot = v;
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
    // A full-state goal for an env whose own goal is a masked state (Kitchen: GCBC and WT with
    // `goal_dims` = every observation dim, as their papers condition).
    if model_goal_dim == od
        && let Some(TrainingGoal::Masked { dim, keep }) = &spec.training_goal
        && *dim == spec.goal.dim
        && keep.iter().all(|&i| i < od)
    {
        let Some(template) = template.filter(|t| t.len() == od) else {
            return Err(format!(
                "a full-state goal for env '{}' needs a state of the training data to fill in (the model has none: train it first)",
                spec.id
            ));
        };
        return Ok(GoalProjection::Overlay { template: template.to_vec(), dims: keep.clone() });
    }
    if model_goal_dim == od && spec.position_indices.len() >= spec.goal.dim {
        let template = template.filter(|t| t.len() == od).map(<[f32]>::to_vec).unwrap_or_else(|| vec![0.0; od]);
        return Ok(GoalProjection::Template { template, indices: spec.position_indices[..spec.goal.dim].to_vec() });
    }
    Err(format!(
        "the model's goal has {model_goal_dim} dims, env '{}' gives a {}-dim goal and no projection fits",
        spec.id, spec.goal.dim
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use augur_plugin::spec::BoxSpace;

    fn kitchen_like() -> EnvSpec {
        let mut spec = EnvSpec { id: "kitchen-like".into(), ..Default::default() };
        spec.observation = BoxSpace { dim: 6, ..Default::default() };
        spec.goal = BoxSpace { dim: 3, ..Default::default() };
        spec.training_goal = Some(TrainingGoal::Masked { dim: 3, keep: vec![1, 2] });
        spec
    }

    #[test]
    fn a_full_state_goal_overlays_the_set_task_dims_on_the_template() {
        let spec = kitchen_like();
        let template = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0];
        let p = eval_projection(&spec, 6, Some(&template)).unwrap();
        // Dim 0 is not a task dim, dim 1 is a task dim without a goal value in this task set.
        assert_eq!(p.project(&[9.0, 0.0, -2.0]), vec![0.5, 0.6, -2.0, 0.8, 0.9, 1.0]);
        // The masked goal itself still goes through as it is; without a template: an error.
        assert_eq!(eval_projection(&spec, 3, None).unwrap(), GoalProjection::EnvGoal);
        let e = eval_projection(&spec, 6, None).unwrap_err();
        assert!(e.contains("needs a state of the training data"), "{e}");
    }
}

//! One episode's running totals and the one success rule every stepper uses (batched
//! evaluation, script rollouts, the Rollout pane).

use crate::plugin_host::StepOutcome;
use augur_plugin::spec::EnvSpec;

/// Whether this step reaches the env's success condition: for goal reaching, the sparse
/// reward fires inside the goal radius (D4RL AntMaze, Sawyer); for task completion
/// (FrankaKitchen), the episode terminates when every task is done.
pub fn step_succeeds(spec: &EnvSpec, step: &StepOutcome) -> bool {
    spec.success.reached(step.reward, step.terminated)
}

/// Euclidean distance from the agent's position (`spec.position_indices`) to `goal`; `None`
/// when the goal is not a position.
pub fn goal_distance(spec: &EnvSpec, obs: &[f32], goal: &[f32]) -> Option<f64> {
    let ix = &spec.position_indices;
    if ix.is_empty() || goal.len() != ix.len() {
        return None;
    }
    Some(ix.iter().zip(goal).map(|(&i, &g)| ((obs[i] - g) as f64).powi(2)).sum::<f64>().sqrt())
}

/// Steps taken, return, success and whether the episode is over.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Episode {
    pub t: u32,
    pub ret: f64,
    pub success: bool,
    pub done: bool,
}

impl Episode {
    /// Counts one step; true when the episode ended with it (terminated, truncated, or the
    /// spec's `max_steps` reached).
    pub fn record(&mut self, spec: &EnvSpec, step: &StepOutcome) -> bool {
        self.t += 1;
        self.ret += step.reward;
        self.success |= step_succeeds(spec, step);
        self.done = step.terminated || step.truncated || self.t >= spec.max_steps;
        self.done
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use augur_plugin::spec::{BoxSpace, EnvSpec, SuccessMetric};

    fn spec(kind: &str) -> EnvSpec {
        EnvSpec {
            id: "t".into(),
            observation: BoxSpace::unbounded(3),
            action: BoxSpace::uniform(1, -1.0, 1.0),
            goal: BoxSpace::unbounded(2),
            max_steps: 3,
            dt: 0.1,
            success: SuccessMetric { kind: kind.into(), threshold: Some(0.5), score: String::new() },
            position_indices: vec![0, 1],
            state: false,
            render_text: false,
            extra: serde_json::Value::Null,
            training_goal: None,
        }
    }

    #[test]
    fn goal_reaching_succeeds_on_reward_and_task_completion_on_termination() {
        let s = spec("goal_distance");
        let mut e = Episode::default();
        assert!(!e.record(&s, &StepOutcome { reward: 0.0, terminated: false, truncated: false }));
        assert!(!e.success);
        e.record(&s, &StepOutcome { reward: 1.0, terminated: false, truncated: false });
        assert!(e.success && !e.done);
        assert!(e.record(&s, &StepOutcome { reward: 0.0, terminated: false, truncated: false }), "max_steps ends it");
        assert!(e.success, "success stays once reached");
        assert_eq!((e.t, e.ret), (3, 1.0));

        let k = spec("tasks_completed");
        assert!(!step_succeeds(&k, &StepOutcome { reward: 1.0, terminated: false, truncated: false }));
        assert!(step_succeeds(&k, &StepOutcome { reward: 0.0, terminated: true, truncated: false }));
        assert!(!step_succeeds(&k, &StepOutcome { reward: 0.0, terminated: false, truncated: true }));
    }

    #[test]
    fn distance_is_measured_at_the_position_dims_only_for_position_goals() {
        let s = spec("goal_distance");
        assert_eq!(goal_distance(&s, &[3.0, 4.0, 100.0], &[0.0, 0.0]), Some(5.0));
        assert_eq!(goal_distance(&s, &[3.0, 4.0, 100.0], &[0.0, 0.0, 0.0]), None);
    }
}

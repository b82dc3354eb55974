//! Running models in environments: the rolling per-env context a policy sees, the goal a
//! model is given, one episode's tally and success rule, and batched evaluation episodes.

pub mod context;
pub mod episode;
pub mod evaluate;
pub mod goal;

pub use context::{ContextBuffer, denormalize_predictions};
pub use episode::{Episode, goal_distance, step_succeeds};
pub use evaluate::{EpisodeResult, EvalOptions, EvalReport, check_normalization, evaluate, evaluate_cancellable};
pub use goal::{GoalProjection, eval_projection, model_goal_dim, train_projection};

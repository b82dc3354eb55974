//! Running models in environments: the rolling per-env context a policy sees, and batched
//! evaluation episodes.

pub mod context;
pub mod evaluate;

pub use context::{ContextBuffer, denormalize_predictions};
pub use evaluate::{
    EpisodeResult, EvalOptions, EvalReport, GoalProjection, check_normalization, evaluate, evaluate_cancellable,
};

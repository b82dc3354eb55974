//! Running models in environments: the rolling per-env context a policy sees, and batched
//! evaluation episodes.

pub mod context;
pub mod evaluate;

pub use context::ContextBuffer;
pub use evaluate::{EpisodeResult, EvalOptions, EvalReport, GoalProjection, evaluate, evaluate_cancellable};

//! What a script (or a key) asks of the workbench panes. Scripts send these through the
//! workbench handle; the TUI routes each to the worker that owns the state. Headless sessions
//! have no panes and say so instead.

use crate::data::Dataset;
use crate::data::goal::GoalStrategy;
use crate::data::mask::MaskGenerator;
use crate::data::normalize::Normalization;
use crate::data::sampler::GoalIndexFn;
use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

/// Builds one mask generator per training phase (`seed`) for a model with history length `k`.
pub type MaskFactory = Arc<dyn Fn(usize, u64) -> Result<Box<dyn MaskGenerator>, String> + Send + Sync>;
/// Builds the goal-index function of a scripted goal sampler for one job (its dataset, its
/// cancel flag).
pub type GoalFnFactory =
    Arc<dyn Fn(Arc<Dataset>, Arc<std::sync::atomic::AtomicBool>) -> Box<dyn GoalIndexFn + Send> + Send + Sync>;

/// A model put on the panes by `show(m)`: enough to build the same model in the rollout worker.
#[derive(Clone)]
pub struct ShownModel {
    /// The script object's identity: a job training it streams weights to the panes.
    pub uid: u64,
    pub plugin_id: String,
    /// The resolved config (what `describe().config` says).
    pub config: serde_json::Value,
    /// Its weights (`None`: untrained, or training now, in which case the job sends them).
    pub weights: Option<Vec<u8>>,
    pub normalization: Option<Arc<Normalization>>,
    pub step: u64,
    /// The env it was trained for, when known (loaded when the panes have none).
    pub env_id: Option<String>,
    /// For the status bar: the mask it was trained with and the goal sampler.
    pub mask: Option<String>,
    pub goal: Option<String>,
    /// e.g. `m: pcdt k=5 L=20, step 200`.
    pub label: String,
    /// A state of its training data, for full-state goals ([`crate::rollout::eval_projection`]).
    pub template: Option<Vec<f32>>,
}

/// One step of a script rollout on the panes (`show(ro)`): the action it took and, for envs
/// that save state, the state and observation it reached, so the pane's copy matches exactly.
#[derive(Clone, Debug)]
pub struct MirrorStep {
    pub action: Vec<f32>,
    pub state: Option<Vec<u8>>,
    pub observation: Vec<f32>,
}

/// The workbench's scripted mask: a name for the status bar and its generators.
#[derive(Clone)]
pub struct MaskChoice {
    pub label: String,
    /// The k its patterns were sampled for (script closures fill a pool for one k).
    pub k: Option<usize>,
    pub build: MaskFactory,
    /// A few patterns as the encoder sees them (true = kept), for the mask popup.
    pub preview: Vec<Vec<bool>>,
}

/// The workbench's goal sampler for training.
#[derive(Clone)]
pub enum GoalChoice {
    Builtin { label: String, strategy: GoalStrategy },
    Script { label: String, build: GoalFnFactory },
}

impl GoalChoice {
    pub fn label(&self) -> &str {
        match self {
            GoalChoice::Builtin { label, .. } | GoalChoice::Script { label, .. } => label,
        }
    }
}

#[derive(Clone)]
pub enum WorkbenchCmd {
    Env(String),
    Model(String),
    Step(u32),
    Reset(Option<u64>),
    Play(bool),
    Goal(Vec<f32>),
    Train(u64),
    Checkpoint(String),
    /// A second model beside the first on the same seed: a model id or a checkpoint file.
    Compare(String),
    /// Leave comparison mode.
    CompareOff,
    /// `show(m)`: step this model in the Rollout pane, watch it in Predictions.
    ShowModel(Box<ShownModel>),
    /// A step of the script rollout on the panes (`ro.step()` after `show(ro)`).
    Mirror(Box<MirrorStep>),
    /// `show(ds)`: the dataset keys (`t`) train on.
    UseDataset {
        label: String,
        path: PathBuf,
        data: Arc<Dataset>,
    },
    /// `show(mask)`: the mask keys (`t`) train with, drawn in the mask popup.
    UseMask(MaskChoice),
    /// `show(goal_sampler)`: the goal sampler keys (`t`) train with.
    UseGoal(GoalChoice),
    /// `show(job)`: the job the Training pane shows.
    SelectJob(u64),
    /// `show(preview_mask(...))`: draw these patterns (true = kept).
    PreviewMask {
        label: String,
        rows: Vec<Vec<bool>>,
    },
}

impl fmt::Debug for WorkbenchCmd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Env(id) => write!(f, "Env({id:?})"),
            Self::Model(id) => write!(f, "Model({id:?})"),
            Self::Step(n) => write!(f, "Step({n})"),
            Self::Reset(s) => write!(f, "Reset({s:?})"),
            Self::Play(p) => write!(f, "Play({p})"),
            Self::Goal(g) => write!(f, "Goal({g:?})"),
            Self::Train(n) => write!(f, "Train({n})"),
            Self::Checkpoint(p) => write!(f, "Checkpoint({p:?})"),
            Self::Compare(w) => write!(f, "Compare({w:?})"),
            Self::CompareOff => write!(f, "CompareOff"),
            Self::ShowModel(m) => write!(f, "ShowModel({})", m.label),
            Self::Mirror(m) => write!(f, "Mirror({:?})", m.action),
            Self::UseDataset { label, .. } => write!(f, "UseDataset({label})"),
            Self::UseMask(m) => write!(f, "UseMask({})", m.label),
            Self::UseGoal(g) => write!(f, "UseGoal({})", g.label()),
            Self::SelectJob(id) => write!(f, "SelectJob({id})"),
            Self::PreviewMask { label, rows } => write!(f, "PreviewMask({label}, {} rows)", rows.len()),
        }
    }
}

/// Commands compare by what they say (payloads by their labels): for tests of the parser.
impl PartialEq for WorkbenchCmd {
    fn eq(&self, other: &Self) -> bool {
        format!("{self:?}") == format!("{other:?}")
    }
}

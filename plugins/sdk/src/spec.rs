//! The JSON documents that cross the ABI: what an env is ([`EnvSpec`]) and what a model needs
//! ([`ModelDescription`]). Plugins in any language write these; the host parses and checks them.

use serde::{Deserialize, Serialize};

/// A box of `dim` reals. `low`/`high` are empty (unbounded) or have `dim` entries; `null` entries
/// are unbounded on that side (JSON has no infinity).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BoxSpace {
    pub dim: usize,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub low: Vec<Option<f32>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub high: Vec<Option<f32>>,
}

impl BoxSpace {
    pub fn unbounded(dim: usize) -> Self {
        Self { dim, low: vec![], high: vec![] }
    }

    pub fn uniform(dim: usize, low: f32, high: f32) -> Self {
        Self { dim, low: vec![Some(low); dim], high: vec![Some(high); dim] }
    }

    pub fn low(&self, i: usize) -> f32 {
        self.low.get(i).copied().flatten().unwrap_or(f32::NEG_INFINITY)
    }

    pub fn high(&self, i: usize) -> f32 {
        self.high.get(i).copied().flatten().unwrap_or(f32::INFINITY)
    }

    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.dim && x.iter().enumerate().all(|(i, &v)| v >= self.low(i) && v <= self.high(i))
    }

    /// Names what is inconsistent, e.g. `"low has 3 entries for dim 2"`.
    pub fn check(&self) -> Result<(), String> {
        for (name, b) in [("low", &self.low), ("high", &self.high)] {
            if !b.is_empty() && b.len() != self.dim {
                return Err(format!("{name} has {} entries for dim {}", b.len(), self.dim));
            }
        }
        for i in 0..self.dim {
            if self.low(i) > self.high(i) {
                return Err(format!("low[{i}] = {} is above high[{i}] = {}", self.low(i), self.high(i)));
            }
        }
        Ok(())
    }
}

/// When an episode counts as a success, as the host applies it ([`SuccessMetric::rule`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SuccessRule {
    /// A step whose sparse reward fires, i.e. inside the goal radius (D4RL AntMaze, Sawyer):
    /// kind `goal_distance`.
    RewardFires,
    /// The env terminates the episode on success (FrankaKitchen: every task done): kind
    /// `tasks_completed`, `return`, or any other.
    Terminates,
}

/// How an env judges an episode and scores it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SuccessMetric {
    /// `goal_distance` (success within `threshold` of the goal), `tasks_completed`, or `return`.
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// How the normalised score is computed, in words (e.g. "success rate × 100").
    #[serde(default)]
    pub score: String,
}

impl SuccessMetric {
    /// The rule `kind` names.
    pub fn rule(&self) -> SuccessRule {
        match self.kind.as_str() {
            "goal_distance" => SuccessRule::RewardFires,
            _ => SuccessRule::Terminates,
        }
    }

    /// Whether a step with this reward and termination reaches success.
    pub fn reached(&self, reward: f64, terminated: bool) -> bool {
        match self.rule() {
            SuccessRule::RewardFires => reward > 0.0,
            SuccessRule::Terminates => terminated,
        }
    }
}

/// How a dataset state becomes the goal a model trains on for an env (the model's goal space),
/// when the generic rule does not fit: the env's goal dims where `position_indices` has the
/// goal's length, else the full state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TrainingGoal {
    /// The whole state (AntMaze: the released PCDT code conditions on a 29-D state).
    FullState,
    /// `state[indices]`, in this order.
    Indices { indices: Vec<usize> },
    /// The first `dim` dims with every dim not in `keep` zeroed (FrankaKitchen: the 30 qpos
    /// dims, keeping the task objects', as the released code masks its goals).
    Masked { dim: usize, keep: Vec<usize> },
}

/// Everything the host needs to know about an env instance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    pub id: String,
    pub observation: BoxSpace,
    pub action: BoxSpace,
    pub goal: BoxSpace,
    /// Episode limit (truncation).
    pub max_steps: u32,
    /// Seconds of simulated time per step.
    pub dt: f64,
    pub success: SuccessMetric,
    /// Observation indices holding the agent's world position (x, y[, z]), for path overlays.
    #[serde(default)]
    pub position_indices: Vec<usize>,
    /// Whether `get_state`/`set_state` are supported.
    #[serde(default)]
    pub state: bool,
    /// Whether `render_text` draws something.
    #[serde(default)]
    pub render_text: bool,
    /// Env-specific facts (maze grid, task list, ...).
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub extra: serde_json::Value,
    /// The goal space models train in on this env's data; absent: the generic rule (see
    /// [`TrainingGoal`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_goal: Option<TrainingGoal>,
}

impl EnvSpec {
    /// Parses and checks a spec JSON; the error names the first problem.
    pub fn parse(json: &str) -> Result<Self, String> {
        let spec: Self = serde_json::from_str(json).map_err(|e| format!("spec JSON: {e}"))?;
        spec.check()?;
        Ok(spec)
    }

    pub fn check(&self) -> Result<(), String> {
        for (name, s) in [("observation", &self.observation), ("action", &self.action), ("goal", &self.goal)] {
            s.check().map_err(|e| format!("{name} space: {e}"))?;
        }
        if self.observation.dim == 0 || self.action.dim == 0 {
            return Err("observation and action dims must be positive".into());
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(format!("dt must be a positive number, got {}", self.dt));
        }
        if let Some(&i) = self.position_indices.iter().find(|&&i| i >= self.observation.dim) {
            return Err(format!("position index {i} is outside the observation (dim {})", self.observation.dim));
        }
        let od = self.observation.dim;
        match &self.training_goal {
            Some(TrainingGoal::Indices { indices }) if indices.is_empty() || indices.iter().any(|&i| i >= od) => {
                return Err(format!(
                    "training_goal indices {indices:?} must be non-empty and inside the observation (dim {od})"
                ));
            }
            Some(TrainingGoal::Masked { dim, keep }) if *dim == 0 || *dim > od || keep.iter().any(|k| k >= dim) => {
                return Err(format!(
                    "training_goal masked dim {dim} / keep {keep:?} must fit the observation (dim {od})"
                ));
            }
            _ => {}
        }
        Ok(())
    }
}

/// A dimension in a field's shape: a number, or a symbol such as `"B"` (batch) or `"k"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dim {
    Fixed(i64),
    Symbol(String),
}

/// A named tensor a model consumes or produces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldSpec {
    pub name: String,
    /// `f32`, `i64` or `bool`.
    pub dtype: String,
    pub shape: Vec<Dim>,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

impl FieldSpec {
    pub fn f32(name: &str, shape: &[Dim], description: &str) -> Self {
        Self { name: name.into(), dtype: "f32".into(), shape: shape.to_vec(), description: description.into() }
    }
}

/// One training phase (e.g. PCDT's `autoencoder`, then `policy`) and the batch it needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseSpec {
    pub name: String,
    pub fields: Vec<FieldSpec>,
}

/// The config key a model's state normalisation is read from (1.0 plugins) and set by.
pub const STATE_NORMALIZATION_KEY: &str = "state_normalization";

/// What a model asks the host to do to states before they reach it: the host computes the
/// training dataset's per-dimension mean/std, normalises every state (and state-valued goal) it
/// hands the model, keeps the statistics in checkpoints and maps predicted states back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateNormalization {
    /// States reach the model in raw units.
    None,
    /// (s − mean) / std per dimension, with the training dataset's statistics.
    MeanStd,
}

impl StateNormalization {
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::MeanStd => "mean_std",
        }
    }

    /// Reads [`STATE_NORMALIZATION_KEY`] from a model's config (absent or null → `None`); an
    /// unknown value is an error naming the model, the key and the valid values.
    pub fn from_config(model_id: &str, config: &serde_json::Value) -> Result<Self, String> {
        match config.get(STATE_NORMALIZATION_KEY) {
            None | Some(serde_json::Value::Null) => Ok(Self::None),
            Some(serde_json::Value::String(s)) if s == "none" => Ok(Self::None),
            Some(serde_json::Value::String(s)) if s == "mean_std" => Ok(Self::MeanStd),
            Some(other) => Err(format!(
                "model '{model_id}': {STATE_NORMALIZATION_KEY} is {other}; it must be \"none\" or \"mean_std\""
            )),
        }
    }
}

/// What `describe` returns.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelDescription {
    pub id: String,
    /// Phases in training order.
    pub phases: Vec<PhaseSpec>,
    /// Fields `act` and `predict` read (leading dim = number of contexts).
    pub context: Vec<FieldSpec>,
    /// Tensors `predict` returns.
    #[serde(default)]
    pub predictions: Vec<FieldSpec>,
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Resolved hyperparameters.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub config: serde_json::Value,
    /// Trainable parameter counts per component (e.g. `encoder`, `decoder`, `policy`), for
    /// `augur model info`.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub parameters: std::collections::BTreeMap<String, u64>,
    /// The history length k of its contexts (the `k` of field shapes); absent: `config.k`,
    /// else 1. Read with [`ModelDescription::context_length`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub context_length: Option<usize>,
    /// The future horizon L (the `L` of field shapes); absent: `config.L`. Read with
    /// [`ModelDescription::horizon`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
    /// Where it computes (`cpu`, `cuda`); absent: `config.device`, else `cpu`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<String>,
    /// What it asks the host to do to states; absent: `config.state_normalization`, else none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_normalization: Option<StateNormalization>,
    /// Script keys that set other config keys: PCDT's `lr` sets `ae_lr` and `policy_lr`.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub aliases: std::collections::BTreeMap<String, Vec<String>>,
    /// Named config overlays the host applies on request: `workbench` (small and fast, for a
    /// model the workbench creates itself) and `paper:<env-id prefix>` (the paper's settings
    /// for envs whose id starts with the prefix, e.g. `paper:antmaze` = k 10, L 100), applied
    /// under the user's own keys.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub presets: std::collections::BTreeMap<String, serde_json::Value>,
}

impl ModelDescription {
    /// The history length k (at least 1).
    pub fn context_length(&self) -> usize {
        self.context_length
            .or_else(|| self.config.get("k").and_then(serde_json::Value::as_u64).map(|k| k as usize))
            .unwrap_or(1)
            .max(1)
    }

    /// The future horizon L, when the model has one.
    pub fn horizon(&self) -> Option<usize> {
        self.horizon.or_else(|| self.config.get("L").and_then(serde_json::Value::as_u64).map(|l| l as usize))
    }

    /// The device it computes on (`cpu` unless it says otherwise).
    pub fn device(&self) -> String {
        self.device
            .clone()
            .or_else(|| self.config.get("device").and_then(serde_json::Value::as_str).map(String::from))
            .unwrap_or_else(|| "cpu".into())
    }

    /// The state normalisation it asks for.
    pub fn normalization(&self) -> Result<StateNormalization, String> {
        match self.state_normalization {
            Some(n) => Ok(n),
            None => StateNormalization::from_config(&self.id, &self.config),
        }
    }

    /// The config keys a script key sets (itself, unless the model aliases it).
    pub fn config_keys_of(&self, key: &str) -> Vec<String> {
        self.aliases.get(key).cloned().unwrap_or_else(|| vec![key.to_string()])
    }

    /// The preset `paper:<prefix>` whose prefix starts `env_id` (the longest such prefix).
    pub fn paper_preset(&self, env_id: &str) -> Option<&serde_json::Value> {
        self.presets
            .iter()
            .filter_map(|(name, v)| name.strip_prefix("paper:").filter(|p| env_id.starts_with(p)).map(|p| (p.len(), v)))
            .max_by_key(|(n, _)| *n)
            .map(|(_, v)| v)
    }

    /// Whether any training phase reads the batch field `name` (e.g. [`crate::fields::KEEP`]).
    pub fn phases_read(&self, name: &str) -> bool {
        self.phases.iter().any(|p| p.fields.iter().any(|f| f.name == name))
    }

    pub fn parse(json: &str) -> Result<Self, String> {
        let d: Self = serde_json::from_str(json).map_err(|e| format!("description JSON: {e}"))?;
        if d.phases.is_empty() {
            return Err("a model needs at least one training phase".into());
        }
        if d.action_dim == 0 {
            return Err("action_dim must be positive".into());
        }
        Ok(d)
    }
}

/// What an env factory's scripted demonstrator offers (ABI 1.1, static JSON in its
/// `AugurDemonstratorFactory::offer`), known before any instance exists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemonstratorOffer {
    /// Dataset variants it can collect (`play`, `diverse`, ...), at least one.
    pub variants: Vec<String>,
    /// The variant used when none is asked for; empty = the first of `variants`.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub default_variant: String,
    /// One line: what the demonstrator does.
    pub description: String,
    /// The env config a collection creates the env with (`{}` = the env's defaults), e.g.
    /// AntMaze's `{"max_steps": 1000}` (D4RL's collection length).
    #[serde(default = "empty_object", skip_serializing_if = "is_empty_object")]
    pub env_config: serde_json::Value,
}

fn empty_object() -> serde_json::Value {
    serde_json::Value::Object(Default::default())
}

fn is_empty_object(v: &serde_json::Value) -> bool {
    v.as_object().is_some_and(|o| o.is_empty())
}

impl DemonstratorOffer {
    /// The variant to use for `asked` (`None` = the default), or an error naming the known ones.
    pub fn resolve(&self, asked: Option<&str>) -> Result<String, String> {
        let default = if self.default_variant.is_empty() { self.variants.first() } else { Some(&self.default_variant) };
        match asked {
            Some(v) if self.variants.iter().any(|k| k == v) => Ok(v.to_string()),
            Some(v) => Err(format!("unknown variant '{v}' (known: {})", self.variants.join(", "))),
            None => default.cloned().ok_or_else(|| "the demonstrator offers no variants".to_string()),
        }
    }

    pub fn check(&self) -> Result<(), String> {
        if self.variants.is_empty() {
            return Err("a demonstrator must offer at least one variant".into());
        }
        if !self.default_variant.is_empty() && !self.variants.contains(&self.default_variant) {
            return Err(format!("default variant '{}' is not among {:?}", self.default_variant, self.variants));
        }
        if !self.env_config.is_object() {
            return Err("env_config must be a JSON object".into());
        }
        Ok(())
    }
}

/// A reward relabelling, as in D4RL's AntMaze v2 files (D4RL recomputed their rewards and
/// terminals against the single evaluation goal): `reward = 1[‖next_obs[dims] − goal‖ ≤ radius]`,
/// `terminal = reward > 0`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelabelRule {
    pub dims: Vec<usize>,
    pub goal: Vec<f32>,
    pub radius: f64,
    /// What the goal is (for the file's attribute), e.g. "the mean evaluation target".
    pub goal_is: String,
}

impl RelabelRule {
    /// The relabelled reward of a transition ending in `next_obs`.
    pub fn reward(&self, next_obs: &[f32]) -> f64 {
        let d2: f64 = self.dims.iter().zip(&self.goal).map(|(&i, &g)| (next_obs[i] as f64 - g as f64).powi(2)).sum();
        if d2.sqrt() <= self.radius { 1.0 } else { 0.0 }
    }
}

/// What one demonstrator instance (one collection, one variant) does: its `describe` JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemonstratorInfo {
    pub variant: String,
    /// One line for the collection summary and the file's attribute.
    pub description: String,
    /// Names of the episode kinds, indexed by [`EpisodePlan::kind`] (`infos/episode_kind`).
    pub kinds: Vec<String>,
    /// Reset options it may pass, with their lengths; they fix the file's `infos/reset_<key>`.
    #[serde(default)]
    pub reset_options: Vec<(String, usize)>,
    /// Extra per-step arrays (`infos/<key>`, width) that `act` fills.
    #[serde(default)]
    pub extra_infos: Vec<(String, usize)>,
    /// Episodes collected when no amount is given.
    #[serde(default)]
    pub default_episodes: Option<usize>,
    /// σ of the host's Gaussian observation noise when none is asked for.
    #[serde(default)]
    pub default_obs_noise: f64,
    /// Relabels the file's rewards and terminals; needs `continue_after_terminal`.
    #[serde(default)]
    pub relabel: Option<RelabelRule>,
    /// Whether an episode goes on after the env's `terminated` (until truncation or the spec's
    /// `max_steps`), as D4RL's AntMaze collection does: `terminals` then mark goal reaches.
    #[serde(default)]
    pub continue_after_terminal: bool,
    /// ABI 1.2: the collection this variant can be made from without simulating, by relabelling
    /// its episodes (`relabel` in the demonstrator vtable), or `None`.
    #[serde(default)]
    pub relabel_source: Option<RelabelSource>,
    /// ABI 1.2: every random draw of episode `index` depends only on the collection's seed and
    /// `index` (e.g. [`crate::Rng::for_episode`] in `plan`) and no state crosses episodes, so
    /// the host may collect a range of episodes in its own process (`augur collect
    /// --first-episode`) and join the ranges into the file one process would write.
    #[serde(default)]
    pub independent_episodes: bool,
}

/// Which collection a variant relabels (ABI 1.2): a file `augur collect` wrote for `env_id` with
/// `variant` and the same seed holds the same demonstrations, labelled for another task set
/// (D4RL's kitchen partial and mixed are one set of demonstrations labelled twice).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RelabelSource {
    pub env_id: String,
    pub variant: String,
}

/// A reset option's JSON value: integral values as JSON integers (envs read cell indices such
/// as AntMaze's `start_cell` with `as_u64`), the others as floats.
pub fn option_value(values: &[f32]) -> serde_json::Value {
    serde_json::Value::Array(
        values
            .iter()
            .map(|&v| {
                if v.fract() == 0.0 && v.abs() < (1u64 << 24) as f32 {
                    serde_json::json!(v as i64)
                } else {
                    serde_json::json!(v as f64)
                }
            })
            .collect(),
    )
}

/// How one episode starts: its `plan` JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodePlan {
    /// Index into [`DemonstratorInfo::kinds`].
    pub kind: usize,
    /// Reset options (keys among [`DemonstratorInfo::reset_options`], each an array of numbers;
    /// the host rounds them to f32 before the reset). Options not listed are not passed.
    #[serde(default)]
    pub options: Vec<(String, Vec<f64>)>,
}

impl EpisodePlan {
    /// The reset options object, each value rounded to f32 (what the host passes `reset`).
    pub fn options_json(&self) -> serde_json::Value {
        let map = self
            .options
            .iter()
            .map(|(k, v)| (k.clone(), option_value(&v.iter().map(|&x| x as f32).collect::<Vec<_>>())))
            .collect();
        serde_json::Value::Object(map)
    }
}

//! `gcbc` (RvS-G, goal-conditioned behaviour cloning) and `bc` (the same network without the
//! goal) — plugins/models/pcdt/METHOD.md §8.
//!
//! An MLP over concat(s, g) (or s) with ReLU and dropout after each activation, then SB3's
//! diagonal Gaussian head with a state-independent log-std; loss −log p(a) (summed over action
//! dims, averaged over valid positions); the deterministic mean at evaluation. Adam 1e-3.
//!
//! The window length `k` defaults to 1 (one state per sample); with k > 1 every valid position
//! is an independent sample and `act` uses the last one.

use crate::common::{Activation, DiagGaussian, Mlp, check_positive, check_prob, field, masked_mean};
use augur_nn::{CandleModel, Ctx, Inputs, Loss, Net, OptimConfig, OptimKind, PhaseOptimizer};
use augur_plugin::fields::{self, predictions};
use augur_plugin::serde_json::{self, Value};
use augur_plugin::{Error, FieldSpec, ModelDescription, PhaseSpec, Result};
use candle_core::{D, Tensor};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

pub const GCBC_ID: &str = "gcbc";
pub const BC_ID: &str = "bc";
pub use crate::common::PHASE_POLICY;

augur_nn::serde_defaults! {
    d_device: String = "cpu".into();
    d_k: usize = 1;
    d_hidden: Vec<usize> = vec![1024, 1024];
    d_lr: f64 = 1e-3;
    d_adam: OptimKind = OptimKind::Adam;
}

/// GCBC / BC config; defaults are RvS-G's AntMaze settings (plugins/models/pcdt/METHOD.md §8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GcbcConfig {
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Used by `gcbc`; accepted (the host always passes it) by `bc`.
    pub goal_dim: usize,
    #[serde(default, skip_serializing)]
    pub env_spec: Option<Value>,
    #[serde(default = "d_device")]
    pub device: String,
    #[serde(default)]
    pub seed: u64,
    /// Window length (1: a single state per sample).
    #[serde(default = "d_k")]
    pub k: usize,
    /// Hidden layer widths (RvS: 2 × 1024).
    #[serde(default = "d_hidden")]
    pub hidden: Vec<usize>,
    /// Dropout after each activation (0 AntMaze, 0.1 Kitchen).
    #[serde(default)]
    pub dropout: f32,
    #[serde(default)]
    pub log_std_init: f64,
    #[serde(default = "d_adam")]
    pub optimizer: OptimKind,
    #[serde(default = "d_lr")]
    pub lr: f64,
    #[serde(default)]
    pub weight_decay: f64,
    #[serde(default)]
    pub grad_clip: Option<f64>,
    /// Host-side state normalisation: `none` (RvS default) or `mean_std`.
    #[serde(default = "crate::common::d_no_normalization")]
    pub state_normalization: crate::common::StateNormalization,
}

impl GcbcConfig {
    pub fn from_json(id: &str, config: &Value) -> Result<Self> {
        let c: Self = augur_nn::parse_config(id, config)?;
        c.check().map_err(|e| Error::invalid(format!("{id} config: {e}")))?;
        Ok(c)
    }

    fn check(&self) -> std::result::Result<(), String> {
        check_positive(&[("observation_dim", self.observation_dim), ("action_dim", self.action_dim), ("k", self.k)])?;
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!("'hidden' must be a non-empty list of positive widths, got {:?}", self.hidden));
        }
        check_prob("dropout", self.dropout)
    }

    pub fn optim(&self) -> OptimConfig {
        OptimConfig {
            kind: self.optimizer,
            lr: self.lr,
            weight_decay: self.weight_decay,
            grad_clip: self.grad_clip,
            ..Default::default()
        }
    }
}

/// Parameter count by formula (all under `policy.`).
pub fn parameter_count(c: &GcbcConfig, goal_conditioned: bool) -> usize {
    let input = c.observation_dim + if goal_conditioned { c.goal_dim } else { 0 };
    Mlp::params(input, &c.hidden) + DiagGaussian::params(*c.hidden.last().unwrap(), c.action_dim)
}

pub struct Gcbc {
    pub config: GcbcConfig,
    pub goal_conditioned: bool,
    mlp: Mlp,
    head: DiagGaussian,
}

impl Gcbc {
    pub fn new(config: GcbcConfig, goal_conditioned: bool, vb: VarBuilder) -> Result<Self> {
        let input = config.observation_dim + if goal_conditioned { config.goal_dim } else { 0 };
        let mlp = Mlp::new(input, &config.hidden, Activation::Relu, config.dropout, vb.pp("mlp"))?;
        let head = DiagGaussian::new(mlp.out_dim(), config.action_dim, config.log_std_init, vb.pp("head"))?;
        Ok(Self { config, goal_conditioned, mlp, head })
    }

    fn id(&self) -> &'static str {
        if self.goal_conditioned { GCBC_ID } else { BC_ID }
    }

    /// MLP features `[B, k, width]` and the valid mask.
    fn features(&self, x: &Inputs, ctx: &mut Ctx) -> Result<(Tensor, Tensor, usize)> {
        let c = &self.config;
        let b = x.leading_dim(fields::STATES)?;
        let states = x.f32(fields::STATES, &[b, c.k, c.observation_dim])?;
        let valid = x.mask(fields::VALID, &[b, c.k])?;
        let input = if self.goal_conditioned {
            let g = x
                .f32(fields::GOALS, &[b, c.goal_dim])?
                .unsqueeze(1)?
                .broadcast_as((b, c.k, c.goal_dim))?
                .contiguous()?;
            Tensor::cat(&[&states, &g], 2)?
        } else {
            states
        };
        Ok((self.mlp.forward(&input, ctx)?, valid, b))
    }

    fn window_fields(&self) -> Vec<FieldSpec> {
        let mut f = vec![field(fields::STATES, "f32", &["B", "k", "observation_dim"], "state s_t (k = 1) or a window")];
        if self.goal_conditioned {
            f.push(field(fields::GOALS, "f32", &["B", "goal_dim"], "goal g"));
        }
        f.push(field(fields::VALID, "bool", &["B", "k"], "real (not padding) positions"));
        f
    }
}

impl Net for Gcbc {
    fn describe(&self) -> ModelDescription {
        let c = &self.config;
        let mut train = self.window_fields();
        train.push(field(fields::ACTIONS, "f32", &["B", "k", "action_dim"], "behaviour actions (NLL targets)"));
        ModelDescription {
            parameters: Default::default(),
            id: self.id().into(),
            phases: vec![PhaseSpec { name: PHASE_POLICY.into(), fields: train }],
            context: self.window_fields(),
            predictions: vec![field(predictions::ACTION, "f32", &["B", "action_dim"], "the Gaussian's mean at step t")],
            observation_dim: c.observation_dim,
            action_dim: c.action_dim,
            context_length: Some(c.k),
            device: Some(c.device.clone()),
            state_normalization: Some(c.state_normalization),
            config: serde_json::to_value(c).unwrap_or(Value::Null),
            ..Default::default()
        }
    }

    fn optimizers(&self) -> Vec<PhaseOptimizer> {
        crate::common::policy_optimizer(self.config.optim())
    }

    fn loss(&self, phase: &str, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        crate::common::expect_policy_phase(phase)?;
        let c = &self.config;
        let (h, valid, b) = self.features(x, ctx)?;
        let target = x.f32(fields::ACTIONS, &[b, c.k, c.action_dim])?;
        let (nll, mu) = self.head.nll(&h, &target)?;
        let loss = masked_mean(&nll, &valid, 1)?;
        let mse =
            masked_mean(&(mu - &target)?.sqr()?.sum(D::Minus1)?, &valid, c.action_dim)?.to_scalar::<f32>()? as f64;
        Ok(Loss { loss, metrics: vec![("action_mse".into(), mse)] })
    }

    fn act(&self, x: &Inputs) -> Result<Tensor> {
        let (h, _, _) = self.features(x, &mut Ctx::eval())?;
        let k = self.config.k;
        Ok(self.head.mean(&h.narrow(1, k - 1, 1)?.squeeze(1)?)?)
    }
}

/// Builds `gcbc` or `bc` (by `id`).
pub fn build(id: &str, config: &Value) -> Result<CandleModel<Gcbc>> {
    let goal_conditioned = match id {
        GCBC_ID => true,
        BC_ID => false,
        other => return Err(Error::invalid(format!("unknown behaviour-cloning id '{other}'"))),
    };
    let c = GcbcConfig::from_json(id, config)?;
    let device = augur_nn::device_from_name(&c.device)?;
    let seed = c.seed;
    CandleModel::new(id, device, seed, move |vb| Gcbc::new(c, goal_conditioned, vb.pp("policy")))
}

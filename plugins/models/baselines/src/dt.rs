//! Decision Transformer: `dt-return` (DT_R, the original DT on (R̂_t, s_t, a_t) tokens) and
//! `dt-goal` (DT_G, a goal token Linear(g) at every timestep in place of R̂_t) — plugins/models/pcdt/METHOD.md §8.
//!
//! Network (kzl/decision-transformer gym/): HF GPT-2 without its positional embedding, pre-LN
//! blocks with a final `ln_f`, ReLU MLP of width 4h, dropout on embeddings, attention
//! probabilities and residuals; a learned timestep embedding is added to every token, followed
//! by `embed_ln`; the action head Linear + tanh reads the s_t token; MSE over valid positions.
//! Padding (left, `valid = 0`) is hidden by the attention mask, so DT's −10 action padding has
//! no effect and is not needed. States are normalised by the host, not here.
//!
//! The unused `predict_state` / `predict_return` heads of the original are left out (they take
//! no part in DT's loss).

use crate::common::{Activation, Warmup, attention_mask, check_positive, check_prob, field, gpt_config, masked_mean};
use augur_nn::{
    CandleModel, Ctx, Dropout, Inputs, LayerNorm, Loss, Net, OptimConfig, OptimKind, PhaseOptimizer, linear,
    linear_params,
};
use augur_plugin::fields::{self, predictions};
use augur_plugin::serde_json::{self, Value};
use augur_plugin::{Error, FieldSpec, ModelDescription, PhaseSpec, Result};
use candle_core::{D, DType, Module, Tensor};
use candle_nn::{Embedding, Init, Linear, VarBuilder};
use serde::{Deserialize, Serialize};

pub const DT_RETURN_ID: &str = "dt-return";
pub const DT_GOAL_ID: &str = "dt-goal";
pub use crate::common::PHASE_POLICY;

/// What the first token of each timestep carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DtConditioning {
    /// DT_R: the return-to-go R̂_t (`returns_to_go`).
    Return,
    /// DT_G: Linear(goal), the same at every timestep (`goals`).
    Goal,
}

impl DtConditioning {
    pub fn from_id(id: &str) -> Result<Self> {
        match id {
            DT_RETURN_ID => Ok(Self::Return),
            DT_GOAL_ID => Ok(Self::Goal),
            other => Err(Error::invalid(format!("unknown decision-transformer id '{other}'"))),
        }
    }

    pub fn id(self) -> &'static str {
        match self {
            Self::Return => DT_RETURN_ID,
            Self::Goal => DT_GOAL_ID,
        }
    }
}

augur_nn::serde_defaults! {
    d_device: String = "cpu".into();
    d_k: usize = 20;
    d_hidden: usize = 128;
    d_layers: usize = 3;
    d_heads: usize = 1;
    d_relu: Activation = Activation::Relu;
    d_dropout: f32 = 0.1;
    d_max_t: usize = 1000;
    d_one: f64 = 1.0;
    d_true: bool = true;
    d_lr: f64 = 1e-4;
    d_wd: f64 = 1e-4;
    d_adamw: OptimKind = OptimKind::AdamW;
    d_warmup: u64 = 10_000;
    d_clip: Option<f64> = Some(0.25);
}

/// DT_R / DT_G config; defaults are the original DT's gym settings (plugins/models/pcdt/METHOD.md §8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DtConfig {
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Used by `dt-goal`; accepted (the host always passes it) by `dt-return`.
    pub goal_dim: usize,
    #[serde(default, skip_serializing)]
    pub env_spec: Option<Value>,
    #[serde(default = "d_device")]
    pub device: String,
    #[serde(default)]
    pub seed: u64,
    /// Context length (DT's K = 20).
    #[serde(default = "d_k")]
    pub k: usize,
    #[serde(default = "d_hidden")]
    pub hidden: usize,
    #[serde(default = "d_layers")]
    pub layers: usize,
    #[serde(default = "d_heads")]
    pub heads: usize,
    /// MLP width (null = 4·hidden).
    #[serde(default)]
    pub ff: Option<usize>,
    /// `relu` (DT) | `gelu` | `gelu_tanh` (HF GPT-2's default).
    #[serde(default = "d_relu")]
    pub activation: Activation,
    /// Embedding, attention and residual dropout.
    #[serde(default = "d_dropout")]
    pub dropout: f32,
    /// Rows of the timestep embedding (DT's `max_ep_len`); later timesteps use the last row.
    #[serde(default = "d_max_t")]
    pub max_timestep: usize,
    /// `returns_to_go` is divided by this before embedding (DT's `scale`; 1000 for gym
    /// locomotion, 1 for the sparse AntMaze / Kitchen returns).
    #[serde(default = "d_one")]
    pub return_scale: f64,
    #[serde(default = "d_true")]
    pub action_tanh: bool,
    #[serde(default = "d_adamw")]
    pub optimizer: OptimKind,
    #[serde(default = "d_lr")]
    pub lr: f64,
    #[serde(default = "d_wd")]
    pub weight_decay: f64,
    /// Linear warmup: lr·min((step+1)/warmup_steps, 1); 0 = none.
    #[serde(default = "d_warmup")]
    pub warmup_steps: u64,
    #[serde(default = "d_clip")]
    pub grad_clip: Option<f64>,
    /// Host-side state normalisation: `mean_std` (DT's default, plugins/models/pcdt/METHOD.md §8) or `none`.
    #[serde(default = "crate::common::d_mean_std")]
    pub state_normalization: crate::common::StateNormalization,
}

impl DtConfig {
    pub fn from_json(id: &str, config: &Value) -> Result<Self> {
        let mut c: Self = augur_nn::parse_config(id, config)?;
        c.ff = Some(c.ff.unwrap_or(4 * c.hidden));
        c.check().map_err(|e| Error::invalid(format!("{id} config: {e}")))?;
        Ok(c)
    }

    fn check(&self) -> std::result::Result<(), String> {
        check_positive(&[
            ("observation_dim", self.observation_dim),
            ("action_dim", self.action_dim),
            ("k", self.k),
            ("hidden", self.hidden),
            ("heads", self.heads),
            ("max_timestep", self.max_timestep),
            ("ff", self.ff_dim()),
        ])?;
        if !self.hidden.is_multiple_of(self.heads) {
            return Err(format!("hidden {} is not divisible by heads {}", self.hidden, self.heads));
        }
        check_prob("dropout", self.dropout)?;
        if !(self.return_scale.is_finite() && self.return_scale != 0.0) {
            return Err(format!("'return_scale' must be finite and non-zero, got {}", self.return_scale));
        }
        Ok(())
    }

    pub fn ff_dim(&self) -> usize {
        self.ff.unwrap_or(4 * self.hidden)
    }

    pub fn gpt(&self) -> augur_nn::TransformerConfig {
        gpt_config(self.hidden, self.heads, self.layers, self.ff_dim(), self.activation, self.dropout, true)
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
pub fn parameter_count(c: &DtConfig, cond: DtConditioning) -> usize {
    let h = c.hidden;
    let cond_in = match cond {
        DtConditioning::Return => 1,
        DtConditioning::Goal => c.goal_dim,
    };
    c.max_timestep * h
        + linear_params(cond_in, h)
        + linear_params(c.observation_dim, h)
        + linear_params(c.action_dim, h)
        + LayerNorm::params(h)
        + c.gpt().params()
        + linear_params(h, c.action_dim)
}

pub struct DecisionTransformer {
    pub config: DtConfig,
    pub conditioning: DtConditioning,
    embed_timestep: Embedding,
    embed_cond: Linear,
    embed_state: Linear,
    embed_action: Linear,
    embed_ln: LayerNorm,
    embed_drop: Dropout,
    gpt: augur_nn::Transformer,
    head: Linear,
}

impl DecisionTransformer {
    pub fn new(config: DtConfig, conditioning: DtConditioning, vb: VarBuilder) -> Result<Self> {
        let (h, o, a) = (config.hidden, config.observation_dim, config.action_dim);
        // torch defaults for DT's own layers: Embedding ~ N(0, 1), Linear U(±1/√in).
        let table = vb.pp("embed_timestep").get_with_hints(
            (config.max_timestep, h),
            "weight",
            Init::Randn { mean: 0.0, stdev: 1.0 },
        )?;
        let embed_cond = match conditioning {
            DtConditioning::Return => linear(1, h, vb.pp("embed_return"))?,
            DtConditioning::Goal => linear(config.goal_dim, h, vb.pp("embed_goal"))?,
        };
        Ok(Self {
            embed_timestep: Embedding::new(table, h),
            embed_cond,
            embed_state: linear(o, h, vb.pp("embed_state"))?,
            embed_action: linear(a, h, vb.pp("embed_action"))?,
            embed_ln: LayerNorm::new(h, 1e-5, vb.pp("embed_ln"))?,
            embed_drop: Dropout::new(config.dropout),
            gpt: augur_nn::Transformer::new(&config.gpt(), vb.pp("gpt"))?,
            head: linear(h, a, vb.pp("predict_action"))?,
            config,
            conditioning,
        })
    }

    /// Timestep indices as u32, clamped to the embedding table.
    fn timesteps(&self, x: &Inputs, b: usize) -> Result<Tensor> {
        let k = self.config.k;
        let t = x.i64(fields::TIMESTEPS, &[b, k])?.flatten_all()?.to_vec1::<i64>()?;
        let max = (self.config.max_timestep - 1) as i64;
        let v: Vec<u32> = t.iter().map(|&t| t.clamp(0, max) as u32).collect();
        Ok(Tensor::from_vec(v, (b, k), x.device())?)
    }

    /// The conditioning tokens `[B, k, hidden]` (before the timestep embedding).
    fn condition(&self, x: &Inputs, b: usize) -> Result<Tensor> {
        let c = &self.config;
        match self.conditioning {
            DtConditioning::Return => {
                let r = (x.f32(fields::RETURNS_TO_GO, &[b, c.k])? / c.return_scale)?;
                Ok(augur_nn::linear_forward(&self.embed_cond, &r.unsqueeze(2)?)?)
            }
            DtConditioning::Goal => {
                let g = augur_nn::linear_forward(&self.embed_cond, &x.f32(fields::GOALS, &[b, c.goal_dim])?)?;
                Ok(g.unsqueeze(1)?.broadcast_as((b, c.k, c.hidden))?.contiguous()?)
            }
        }
    }

    /// Actions predicted at every s_t token, `[B, k, act]`.
    pub fn forward_tokens(
        &self,
        cond: &Tensor,
        states: &Tensor,
        actions: &Tensor,
        timesteps: &Tensor,
        valid: &Tensor,
        ctx: &mut Ctx,
    ) -> Result<Tensor> {
        let (b, k, _) = states.dims3()?;
        let h = self.config.hidden;
        let te = self.embed_timestep.forward(timesteps)?;
        let r = (cond + &te)?;
        let s = (augur_nn::linear_forward(&self.embed_state, states)? + &te)?;
        let a = (augur_nn::linear_forward(&self.embed_action, actions)? + &te)?;
        let x = Tensor::stack(&[r, s, a], 2)?.reshape((b, 3 * k, h))?;
        let x = self.embed_drop.forward(&self.embed_ln.forward(&x)?, ctx)?;
        let keep = valid.unsqueeze(2)?.broadcast_as((b, k, 3))?.contiguous()?.reshape((b, 3 * k))?;
        let mask = attention_mask(3 * k, Some(&keep), states.device())?;
        let y = self.gpt.forward(&x, Some(&mask), ctx)?;
        let s_out = y.reshape((b, k, 3, h))?.narrow(2, 1, 1)?.squeeze(2)?;
        let out = augur_nn::linear_forward(&self.head, &s_out)?;
        Ok(if self.config.action_tanh { out.tanh()? } else { out })
    }

    fn forward(&self, x: &Inputs, ctx: &mut Ctx) -> Result<(Tensor, Tensor, usize)> {
        let c = &self.config;
        let b = x.leading_dim(fields::STATES)?;
        let states = x.f32(fields::STATES, &[b, c.k, c.observation_dim])?;
        let actions = x.f32(fields::ACTIONS, &[b, c.k, c.action_dim])?;
        let valid = x.mask(fields::VALID, &[b, c.k])?;
        let cond = self.condition(x, b)?;
        let ts = self.timesteps(x, b)?;
        let pred = self.forward_tokens(&cond, &states, &actions, &ts, &valid, ctx)?;
        Ok((pred, valid, b))
    }

    fn cond_field(&self) -> FieldSpec {
        match self.conditioning {
            DtConditioning::Return => {
                field(fields::RETURNS_TO_GO, "f32", &["B", "k"], "returns-to-go R̂ (divided by return_scale)")
            }
            DtConditioning::Goal => field(fields::GOALS, "f32", &["B", "goal_dim"], "goal g, one token per timestep"),
        }
    }
}

impl Net for DecisionTransformer {
    fn describe(&self) -> ModelDescription {
        let c = &self.config;
        let common = |actions: &str| {
            vec![
                field(
                    fields::STATES,
                    "f32",
                    &["B", "k", "observation_dim"],
                    "states s_{t-k+1..t} (normalised by the host)",
                ),
                field(fields::ACTIONS, "f32", &["B", "k", "action_dim"], actions),
                self.cond_field(),
                field(fields::TIMESTEPS, "i64", &["B", "k"], "episode time index (timestep embedding)"),
                field(fields::VALID, "bool", &["B", "k"], "real (not padding) positions"),
            ]
        };
        ModelDescription {
            parameters: Default::default(),
            id: self.conditioning.id().into(),
            phases: vec![PhaseSpec {
                name: PHASE_POLICY.into(),
                fields: common("behaviour actions a_{t-k+1..t} (inputs and MSE targets)"),
            }],
            context: common("previous actions; the last (a_t) is ignored"),
            predictions: vec![field(predictions::ACTION, "f32", &["B", "action_dim"], "the action at step t")],
            observation_dim: c.observation_dim,
            action_dim: c.action_dim,
            context_length: Some(c.k),
            device: Some(c.device.clone()),
            state_normalization: Some(c.state_normalization),
            // Small and fast for the workbench: DT's 3-step context, a 20-step warm-up instead
            // of DT's 10,000 (workbench training runs a few hundred steps).
            presets: std::collections::BTreeMap::from([(
                "workbench".to_string(),
                serde_json::json!({"k": 3, "hidden": 32, "layers": 1, "heads": 1, "dropout": 0.0, "lr": 3e-3,
                    "warmup_steps": 20}),
            )]),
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
        let (pred, valid, b) = self.forward(x, ctx)?;
        let target = x.f32(fields::ACTIONS, &[b, c.k, c.action_dim])?;
        let se = (pred - &target)?.sqr()?.sum(D::Minus1)?;
        let loss = masked_mean(&se, &valid, c.action_dim)?;
        Ok(Loss { loss, metrics: vec![] })
    }

    fn act(&self, x: &Inputs) -> Result<Tensor> {
        let (pred, _, _) = self.forward(x, &mut Ctx::eval())?;
        let k = self.config.k;
        Ok(pred.narrow(1, k - 1, 1)?.squeeze(1)?.to_dtype(DType::F32)?)
    }
}

/// Builds `dt-return` or `dt-goal` (by `id`), wrapped in the learning-rate warmup.
pub fn build(id: &str, config: &Value) -> Result<Warmup<DecisionTransformer>> {
    let cond = DtConditioning::from_id(id)?;
    let c = DtConfig::from_json(id, config)?;
    let device = augur_nn::device_from_name(&c.device)?;
    let (seed, warmup_steps) = (c.seed, c.warmup_steps);
    let inner = CandleModel::new(id, device, seed, move |vb| DecisionTransformer::new(c, cond, vb.pp("policy")))?;
    Ok(Warmup { inner, warmup_steps })
}

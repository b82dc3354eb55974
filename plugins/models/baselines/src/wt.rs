//! `wt`: the Waypoint Transformer (StanfordAI4HI/waypoint-transformer) — plugins/models/pcdt/METHOD.md §8.
//!
//! Two phases, in order:
//! 1. `waypoint`: an MLP over concat(s_t, ω) (ω = the final goal, `goals`) with a residual
//!    output ŵ = s_t[goal_indices] + MLP, trained by MSE to predict the goal-space coordinates
//!    K steps ahead (`lookahead_states[.., goal_indices]`). Adam 1e-3.
//! 2. `policy`: one token per timestep, Tanh(Linear(concat(s, ω, ŵ))) with ŵ from the frozen
//!    waypoint network (eval mode, stop-gradient); minGPT pre-LN blocks (GELU, final LN) with a
//!    learned positional embedding; head Linear(hidden → 512) + Tanh, an MLP [1024] (ReLU), and
//!    SB3's diagonal Gaussian with a state-independent log-std; loss −log p(a) over valid
//!    positions, the mean action at evaluation. Adam 1e-3.
//!
//! Released-code behaviour kept as the default: the policy has no padding mask (left padding is
//! attended to; `padding_mask = true` hides it). The released waypoint loss also covers padding
//! (a defect, plugins/models/pcdt/METHOD.md §8): off by default, `waypoint_loss_on_padding = true` restores it.
//! Action tokens (optional in WT, off by default there) are not implemented.

use crate::common::{
    Activation, DiagGaussian, Mlp, attention_mask, check_positive, check_prob, field, gpt_config, masked_mean,
};
use augur_nn::{
    CandleModel, Ctx, Dropout, Inputs, Loss, Net, OptimConfig, OptimKind, PhaseOptimizer, linear, linear_params,
};
use augur_plugin::fields::{self, predictions};
use augur_plugin::serde_json::{self, Value};
use augur_plugin::{Error, ModelDescription, PhaseSpec, Result};
use candle_core::{D, DType, Tensor};
use candle_nn::{Init, Linear, VarBuilder};
use serde::{Deserialize, Serialize};

pub const WT_ID: &str = "wt";
pub const PHASE_WAYPOINT: &str = "waypoint";
pub use crate::common::PHASE_POLICY;

augur_nn::serde_defaults! {
    d_device: String = "cpu".into();
    d_k: usize = 20;
    d_lookahead: usize = 30;
    d_wp_hidden: Vec<usize> = vec![1024; 4];
    d_lr: f64 = 1e-3;
    d_hidden: usize = 128;
    d_layers: usize = 2;
    d_heads: usize = 16;
    d_gelu: Activation = Activation::Gelu;
    d_dropout: f32 = 0.15;
    d_head_hidden: usize = 512;
    d_head_mlp: Vec<usize> = vec![1024];
    d_adam: OptimKind = OptimKind::Adam;
}

/// WT config; defaults are the released code's (plugins/models/pcdt/METHOD.md §8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WtConfig {
    pub observation_dim: usize,
    pub action_dim: usize,
    /// Goal-space width (2 = xy on AntMaze).
    pub goal_dim: usize,
    #[serde(default, skip_serializing)]
    pub env_spec: Option<Value>,
    #[serde(default = "d_device")]
    pub device: String,
    #[serde(default)]
    pub seed: u64,
    /// Policy context length.
    #[serde(default = "d_k")]
    pub k: usize,
    /// Waypoint horizon: the host fills `lookahead_states` with the states K steps ahead.
    #[serde(rename = "K", default = "d_lookahead")]
    pub lookahead: usize,
    /// Observation dims that form the goal space (null = the first goal_dim dims).
    #[serde(default)]
    pub goal_indices: Option<Vec<usize>>,
    #[serde(default = "d_wp_hidden")]
    pub waypoint_hidden: Vec<usize>,
    #[serde(default = "d_lr")]
    pub waypoint_lr: f64,
    #[serde(default)]
    pub waypoint_grad_clip: Option<f64>,
    #[serde(default)]
    pub waypoint_loss_on_padding: bool,
    #[serde(default = "d_hidden")]
    pub hidden: usize,
    #[serde(default = "d_layers")]
    pub layers: usize,
    #[serde(default = "d_heads")]
    pub heads: usize,
    /// MLP width of the blocks (null = 4·hidden).
    #[serde(default)]
    pub ff: Option<usize>,
    #[serde(default = "d_gelu")]
    pub activation: Activation,
    /// Attention and residual dropout.
    #[serde(default = "d_dropout")]
    pub dropout: f32,
    /// Dropout after the token + positional embedding (null = dropout).
    #[serde(default)]
    pub embed_dropout: Option<f32>,
    #[serde(default)]
    pub padding_mask: bool,
    #[serde(default = "d_head_hidden")]
    pub head_hidden: usize,
    #[serde(default = "d_head_mlp")]
    pub head_mlp: Vec<usize>,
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
    /// Host-side state normalisation: `none` (the released WT code) or `mean_std`.
    #[serde(default = "crate::common::d_no_normalization")]
    pub state_normalization: crate::common::StateNormalization,
}

impl WtConfig {
    pub fn from_json(id: &str, config: &Value) -> Result<Self> {
        let mut c: Self = augur_nn::parse_config(id, config)?;
        c.goal_indices = Some(c.goal_indices.take().unwrap_or_else(|| (0..c.goal_dim).collect()));
        c.ff = Some(c.ff.unwrap_or(4 * c.hidden));
        c.embed_dropout = Some(c.embed_dropout.unwrap_or(c.dropout));
        c.check().map_err(|e| Error::invalid(format!("{id} config: {e}")))?;
        Ok(c)
    }

    fn check(&self) -> std::result::Result<(), String> {
        check_positive(&[
            ("observation_dim", self.observation_dim),
            ("action_dim", self.action_dim),
            ("goal_dim", self.goal_dim),
            ("k", self.k),
            ("hidden", self.hidden),
            ("heads", self.heads),
            ("head_hidden", self.head_hidden),
            ("ff", self.ff_dim()),
        ])?;
        if !self.hidden.is_multiple_of(self.heads) {
            return Err(format!("hidden {} is not divisible by heads {}", self.hidden, self.heads));
        }
        let gi = self.goal_indices();
        if gi.len() != self.goal_dim {
            return Err(format!("'goal_indices' has {} entries, goal_dim is {}", gi.len(), self.goal_dim));
        }
        if let Some(i) = gi.iter().find(|&&i| i >= self.observation_dim) {
            return Err(format!("goal index {i} is outside the observation (dim {})", self.observation_dim));
        }
        if self.waypoint_hidden.contains(&0) || self.head_mlp.contains(&0) {
            return Err("'waypoint_hidden' and 'head_mlp' widths must be positive".into());
        }
        check_prob("dropout", self.dropout)?;
        check_prob("embed_dropout", self.embed_dropout.unwrap_or(self.dropout))
    }

    pub fn goal_indices(&self) -> Vec<usize> {
        self.goal_indices.clone().unwrap_or_else(|| (0..self.goal_dim).collect())
    }

    pub fn ff_dim(&self) -> usize {
        self.ff.unwrap_or(4 * self.hidden)
    }

    pub fn gpt(&self) -> augur_nn::TransformerConfig {
        gpt_config(self.hidden, self.heads, self.layers, self.ff_dim(), self.activation, self.dropout, false)
    }

    fn head_out(&self) -> usize {
        self.head_mlp.last().copied().unwrap_or(self.head_hidden)
    }
}

/// Parameter counts by formula: `waypoint`, `policy`, `total`.
pub fn parameter_counts(c: &WtConfig) -> Vec<(String, usize)> {
    let (o, g, h) = (c.observation_dim, c.goal_dim, c.hidden);
    let wp_out = c.waypoint_hidden.last().copied().unwrap_or(o + g);
    let waypoint = Mlp::params(o + g, &c.waypoint_hidden) + linear_params(wp_out, g);
    let policy = linear_params(o + 2 * g, h)
        + c.k * h
        + c.gpt().params()
        + linear_params(h, c.head_hidden)
        + Mlp::params(c.head_hidden, &c.head_mlp)
        + DiagGaussian::params(c.head_out(), c.action_dim);
    vec![("waypoint".into(), waypoint), ("policy".into(), policy), ("total".into(), waypoint + policy)]
}

/// ŵ = s[goal_indices] + MLP(concat(s, ω)).
pub struct WaypointNet {
    mlp: Mlp,
    out: Linear,
    goal_idx: Tensor,
}

impl WaypointNet {
    fn new(c: &WtConfig, vb: VarBuilder) -> Result<Self> {
        let (o, g) = (c.observation_dim, c.goal_dim);
        let mlp = Mlp::new(o + g, &c.waypoint_hidden, Activation::Relu, 0.0, vb.pp("mlp"))?;
        let out = linear(mlp.out_dim(), g, vb.pp("out"))?;
        let idx: Vec<u32> = c.goal_indices().iter().map(|&i| i as u32).collect();
        Ok(Self { mlp, out, goal_idx: Tensor::from_vec(idx, g, vb.device())? })
    }

    /// `x` `[.., obs]` → `x[.., goal_indices]`.
    pub fn project(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        x.index_select(&self.goal_idx, x.rank() - 1)
    }

    /// `states` `[B, k, obs]`, `goals` `[B, goal]` → ŵ `[B, k, goal]`.
    pub fn forward(&self, states: &Tensor, goals: &Tensor, ctx: &mut Ctx) -> candle_core::Result<Tensor> {
        let (b, k, _) = states.dims3()?;
        let g = goals.dim(1)?;
        let om = goals.unsqueeze(1)?.broadcast_as((b, k, g))?.contiguous()?;
        let delta = augur_nn::linear_forward(&self.out, &self.mlp.forward(&Tensor::cat(&[states, &om], 2)?, ctx)?)?;
        self.project(states)? + delta
    }
}

/// The WT policy: per-timestep tokens, minGPT, Gaussian head.
pub struct WtPolicy {
    token: Linear,
    pos: Tensor,
    embed_drop: Dropout,
    gpt: augur_nn::Transformer,
    head_in: Linear,
    head_mlp: Mlp,
    dist: DiagGaussian,
    padding_mask: bool,
}

impl WtPolicy {
    fn new(c: &WtConfig, vb: VarBuilder) -> Result<Self> {
        let h = c.hidden;
        let head_mlp = Mlp::new(c.head_hidden, &c.head_mlp, Activation::Relu, 0.0, vb.pp("head_mlp"))?;
        Ok(Self {
            // minGPT init inside the GPT (N(0, 0.02), zero bias, zero positional embedding);
            // the RvS/SB3 head keeps PyTorch's default init.
            token: augur_nn::linear_init(
                c.observation_dim + 2 * c.goal_dim,
                h,
                augur_nn::LinearInit::Normal { std: 0.02 },
                vb.pp("token"),
            )?,
            pos: vb.get_with_hints((c.k, h), "pos_emb", Init::Const(0.0))?,
            embed_drop: Dropout::new(c.embed_dropout.unwrap_or(c.dropout)),
            gpt: augur_nn::Transformer::new(&c.gpt(), vb.pp("gpt"))?,
            head_in: linear(h, c.head_hidden, vb.pp("head_in"))?,
            dist: DiagGaussian::new(head_mlp.out_dim(), c.action_dim, c.log_std_init, vb.pp("dist"))?,
            head_mlp,
            padding_mask: c.padding_mask,
        })
    }

    /// Head features `[B, k, width]` for the Gaussian.
    pub fn features(
        &self,
        states: &Tensor,
        goals: &Tensor,
        waypoints: &Tensor,
        valid: &Tensor,
        ctx: &mut Ctx,
    ) -> candle_core::Result<Tensor> {
        let (b, k, _) = states.dims3()?;
        let g = goals.dim(1)?;
        let om = goals.unsqueeze(1)?.broadcast_as((b, k, g))?.contiguous()?;
        let x = augur_nn::linear_forward(&self.token, &Tensor::cat(&[states, &om, waypoints], 2)?)?.tanh()?;
        let x = self.embed_drop.forward(&x.broadcast_add(&self.pos)?, ctx)?;
        let mask = attention_mask(k, if self.padding_mask { Some(valid) } else { None }, states.device())?;
        let y = self.gpt.forward(&x, Some(&mask), ctx)?;
        let z = augur_nn::linear_forward(&self.head_in, &y)?.tanh()?;
        self.head_mlp.forward(&z, ctx)
    }
}

pub struct WaypointTransformer {
    pub config: WtConfig,
    pub waypoint: WaypointNet,
    pub policy: WtPolicy,
}

impl WaypointTransformer {
    pub fn new(config: WtConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            waypoint: WaypointNet::new(&config, vb.pp("waypoint"))?,
            policy: WtPolicy::new(&config, vb.pp("policy"))?,
            config,
        })
    }

    fn window(&self, x: &Inputs) -> Result<(usize, Tensor, Tensor, Tensor)> {
        let c = &self.config;
        let b = x.leading_dim(fields::STATES)?;
        let states = x.f32(fields::STATES, &[b, c.k, c.observation_dim])?;
        let goals = x.f32(fields::GOALS, &[b, c.goal_dim])?;
        let valid = x.mask(fields::VALID, &[b, c.k])?;
        Ok((b, states, goals, valid))
    }

    /// Policy features and ŵ (frozen waypoint network, eval mode, stop-gradient).
    fn policy_features(
        &self,
        states: &Tensor,
        goals: &Tensor,
        valid: &Tensor,
        ctx: &mut Ctx,
    ) -> Result<(Tensor, Tensor)> {
        let w = self.waypoint.forward(states, goals, &mut Ctx::eval())?.detach();
        Ok((self.policy.features(states, goals, &w, valid, ctx)?, w))
    }

    fn waypoint_loss(&self, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        let c = &self.config;
        let (b, states, goals, valid) = self.window(x)?;
        let ahead = x.f32(fields::LOOKAHEAD_STATES, &[b, c.k, c.observation_dim])?;
        let target = self.waypoint.project(&ahead)?;
        let pred = self.waypoint.forward(&states, &goals, ctx)?;
        let se = (pred - target)?.sqr()?.sum(D::Minus1)?;
        let w = if c.waypoint_loss_on_padding { valid.ones_like()? } else { valid };
        Ok(Loss { loss: masked_mean(&se, &w, c.goal_dim)?, metrics: vec![] })
    }

    fn policy_loss(&self, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        let c = &self.config;
        let (b, states, goals, valid) = self.window(x)?;
        let target = x.f32(fields::ACTIONS, &[b, c.k, c.action_dim])?;
        let (h, _) = self.policy_features(&states, &goals, &valid, ctx)?;
        let (nll, mu) = self.policy.dist.nll(&h, &target)?;
        let loss = masked_mean(&nll, &valid, 1)?;
        let mse =
            masked_mean(&(mu - &target)?.sqr()?.sum(D::Minus1)?, &valid, c.action_dim)?.to_scalar::<f32>()? as f64;
        Ok(Loss { loss, metrics: vec![("action_mse".into(), mse)] })
    }

    fn last(&self, t: &Tensor) -> Result<Tensor> {
        let k = self.config.k;
        Ok(t.narrow(1, k - 1, 1)?.squeeze(1)?.to_dtype(DType::F32)?)
    }

    fn act_all(&self, x: &Inputs) -> Result<(Tensor, Tensor)> {
        let (_, states, goals, valid) = self.window(x)?;
        let (h, w) = self.policy_features(&states, &goals, &valid, &mut Ctx::eval())?;
        let a = self.policy.dist.mean(&self.last(&h)?)?;
        Ok((a, self.last(&w)?))
    }
}

impl Net for WaypointTransformer {
    fn describe(&self) -> ModelDescription {
        let c = &self.config;
        let window = vec![
            field(fields::STATES, "f32", &["B", "k", "observation_dim"], "states s_{t-k+1..t}"),
            field(fields::GOALS, "f32", &["B", "goal_dim"], "final goal ω (goal space)"),
            field(fields::VALID, "bool", &["B", "k"], "real (not padding) positions"),
        ];
        let mut wp = window.clone();
        wp.push(field(
            fields::LOOKAHEAD_STATES,
            "f32",
            &["B", "k", "observation_dim"],
            "s_{i+K} per position (waypoint targets via goal_indices)",
        ));
        let mut pol = window.clone();
        pol.push(field(fields::ACTIONS, "f32", &["B", "k", "action_dim"], "behaviour actions (NLL targets)"));
        ModelDescription {
            parameters: Default::default(),
            id: WT_ID.into(),
            phases: vec![
                PhaseSpec { name: PHASE_WAYPOINT.into(), fields: wp },
                PhaseSpec { name: PHASE_POLICY.into(), fields: pol },
            ],
            context: window,
            predictions: vec![
                field(predictions::ACTION, "f32", &["B", "action_dim"], "the Gaussian's mean at step t"),
                field(predictions::WAYPOINT, "f32", &["B", "goal_dim"], "predicted waypoint ŵ_t (goal space)"),
            ],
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
        let c = &self.config;
        let adam = |lr, clip| OptimConfig {
            kind: c.optimizer,
            lr,
            weight_decay: c.weight_decay,
            grad_clip: clip,
            ..Default::default()
        };
        vec![
            PhaseOptimizer {
                phase: PHASE_WAYPOINT.into(),
                var_prefixes: vec!["waypoint.".into()],
                config: OptimConfig {
                    kind: OptimKind::Adam,
                    weight_decay: 0.0,
                    ..adam(c.waypoint_lr, c.waypoint_grad_clip)
                },
            },
            PhaseOptimizer {
                phase: PHASE_POLICY.into(),
                var_prefixes: vec!["policy.".into()],
                config: adam(c.lr, c.grad_clip),
            },
        ]
    }

    fn loss(&self, phase: &str, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        match phase {
            PHASE_WAYPOINT => self.waypoint_loss(x, ctx),
            PHASE_POLICY => self.policy_loss(x, ctx),
            other => Err(Error::invalid(format!("unknown phase '{other}'"))),
        }
    }

    fn act(&self, x: &Inputs) -> Result<Tensor> {
        Ok(self.act_all(x)?.0)
    }

    fn predict(&self, x: &Inputs) -> Result<Vec<(String, Tensor)>> {
        let (a, w) = self.act_all(x)?;
        Ok(vec![(predictions::ACTION.into(), a), (predictions::WAYPOINT.into(), w)])
    }
}

pub fn build(config: &Value) -> Result<CandleModel<WaypointTransformer>> {
    let c = WtConfig::from_json(WT_ID, config)?;
    let device = augur_nn::device_from_name(&c.device)?;
    let seed = c.seed;
    CandleModel::new(WT_ID, device, seed, move |vb| WaypointTransformer::new(c, vb))
}

//! Building blocks shared by the baselines that `augur-nn` does not (yet) provide:
//!
//! - [`gpt_config`]: DT's and WT's GPT stack as an `augur_nn::Transformer` config.
//! - [`Mlp`], [`DiagGaussian`]: RvS / SB3-style MLP trunk and diagonal Gaussian head with a
//!   state-independent log-std.
//! - [`Warmup`]: a linear learning-rate warmup around [`CandleModel`] (augur-nn's optimiser has
//!   a constant learning rate).
//! - Masked means, field specs.

use augur_nn::{
    CandleModel, Ctx, Dropout, Net, NormPlacement, TransformerConfig, WeightInit, causal_mask, key_padding_mask,
    linear, linear_forward, linear_params,
};
use augur_plugin::spec::Dim;
use augur_plugin::{Batch, FieldSpec, Model, ModelDescription, Result};
use candle_core::{D, DType, Tensor};
use candle_nn::{Init, Linear, VarBuilder};

/// The state normalisation a model asks the host for (config key `state_normalization`). The
/// host computes the dataset's per-dimension mean/std, normalises every state (and state-valued
/// goal) it hands the model, stores the statistics in checkpoints and maps predicted states back
/// (augur `src/data/normalize.rs`); the networks never see raw states of a `mean_std` model.
pub use augur_plugin::StateNormalization;

/// DT_R / DT_G: the original DT normalises states by the dataset mean and std (plugins/models/pcdt/METHOD.md §8).
pub fn d_mean_std() -> StateNormalization {
    StateNormalization::MeanStd
}

/// WT, GCBC, BC: raw states, as their released code (RvS / WT do not normalise).
pub fn d_no_normalization() -> StateNormalization {
    StateNormalization::None
}

/// MLP non-linearity (augur-nn's; DT's ReLU, minGPT's GELU).
pub use augur_nn::Activation;

/// The training phase of the single-phase models (and WT's second phase).
pub const PHASE_POLICY: &str = "policy";

/// The one optimiser of a single-phase model: phase `policy`, every `policy.*` variable.
pub fn policy_optimizer(config: augur_nn::OptimConfig) -> Vec<augur_nn::PhaseOptimizer> {
    vec![augur_nn::PhaseOptimizer { phase: PHASE_POLICY.into(), var_prefixes: vec!["policy.".into()], config }]
}

/// Refuses any phase but `policy` (single-phase models).
pub fn expect_policy_phase(phase: &str) -> Result<()> {
    if phase != PHASE_POLICY {
        return Err(augur_plugin::Error::invalid(format!("unknown phase '{phase}'")));
    }
    Ok(())
}

pub fn sym(s: &str) -> Dim {
    Dim::Symbol(s.into())
}

pub fn field(name: &str, dtype: &str, shape: &[&str], description: &str) -> FieldSpec {
    FieldSpec {
        name: name.into(),
        dtype: dtype.into(),
        shape: shape.iter().map(|s| sym(s)).collect(),
        description: description.into(),
    }
}

/// The pre-LN GPT stack DT and WT use (GPT-2 / minGPT: a final LayerNorm, N(0, 0.02) init), as
/// augur-nn's transformer: its fused attention, LayerNorm, GELU and linear layers. Parameter names
/// are `blocks.{i}.{ln1, attn.{q,k,v,out}, ln2, fc1, fc2}` and `ln_f`.
pub fn gpt_config(
    hidden: usize,
    heads: usize,
    layers: usize,
    ff: usize,
    activation: Activation,
    dropout: f32,
    scaled_residual_init: bool,
) -> TransformerConfig {
    TransformerConfig {
        ff: Some(ff),
        dropout,
        activation,
        norm: NormPlacement::Pre,
        final_norm: true,
        ln_eps: 1e-5,
        init: WeightInit::Gpt2 { scaled_residual: scaled_residual_init },
        ..TransformerConfig::new(hidden, heads, layers)
    }
}

/// The additive mask for `t` tokens: causal, plus key padding from `keep` `[B, t]` when given.
pub fn attention_mask(t: usize, keep: Option<&Tensor>, device: &candle_core::Device) -> candle_core::Result<Tensor> {
    let causal = causal_mask(t, device)?;
    match keep {
        Some(k) => causal.broadcast_add(&key_padding_mask(k)?),
        None => Ok(causal),
    }
}

/// Hidden layers `Linear → act → Dropout` (`{i}.weight`, `{i}.bias`), PyTorch default init.
pub struct Mlp {
    layers: Vec<Linear>,
    act: Activation,
    drop: Dropout,
    out_dim: usize,
}

impl Mlp {
    pub fn new(
        in_dim: usize,
        sizes: &[usize],
        act: Activation,
        dropout: f32,
        vb: VarBuilder,
    ) -> candle_core::Result<Self> {
        let mut layers = vec![];
        let mut d = in_dim;
        for (i, &s) in sizes.iter().enumerate() {
            layers.push(linear(d, s, vb.pp(i))?);
            d = s;
        }
        Ok(Self { layers, act, drop: Dropout::new(dropout), out_dim: d })
    }

    pub fn params(in_dim: usize, sizes: &[usize]) -> usize {
        let mut d = in_dim;
        let mut n = 0;
        for &s in sizes {
            n += linear_params(d, s);
            d = s;
        }
        n
    }

    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    pub fn forward(&self, x: &Tensor, ctx: &mut Ctx) -> candle_core::Result<Tensor> {
        let mut x = x.clone();
        for l in &self.layers {
            x = self.drop.forward(&self.act.apply(&linear_forward(l, &x)?)?, ctx)?;
        }
        Ok(x)
    }
}

/// SB3's `DiagGaussianDistribution`: mean `Linear(in → act)` (`mean`) and a state-independent
/// `log_std` parameter `[act]`.
pub struct DiagGaussian {
    mean: Linear,
    log_std: Tensor,
}

impl DiagGaussian {
    pub fn new(in_dim: usize, action_dim: usize, log_std_init: f64, vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Self {
            mean: linear(in_dim, action_dim, vb.pp("mean"))?,
            log_std: vb.get_with_hints(action_dim, "log_std", Init::Const(log_std_init))?,
        })
    }

    pub fn params(in_dim: usize, action_dim: usize) -> usize {
        linear_params(in_dim, action_dim) + action_dim
    }

    pub fn mean(&self, features: &Tensor) -> candle_core::Result<Tensor> {
        linear_forward(&self.mean, features)
    }

    /// −log p(a) summed over the action dims: `features` `[.., in]`, `actions` `[.., act]` →
    /// `[..]`; also returns the mean.
    pub fn nll(&self, features: &Tensor, actions: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let mu = self.mean(features)?;
        let z = (actions - &mu)?.broadcast_mul(&self.log_std.neg()?.exp()?)?;
        let per_dim = ((z.sqr()? * 0.5)?.broadcast_add(&self.log_std)? + 0.5 * (2.0 * std::f64::consts::PI).ln())?;
        Ok((per_dim.sum(D::Minus1)?, mu))
    }
}

/// `Σ (x · w) / (Σ w · per_element)` with the denominator at least `per_element` (x, w same
/// shape, w 0/1).
pub fn masked_mean(x: &Tensor, w: &Tensor, per_element: usize) -> candle_core::Result<Tensor> {
    let n = (w.sum_all()?.to_dtype(DType::F64)?.to_scalar::<f64>()?).max(1.0) * per_element as f64;
    (x * w)?.sum_all()? / n
}

/// Linear learning-rate warmup around a [`CandleModel`], as `torch.optim.lr_scheduler.LambdaLR`
/// with `min((step + 1) / warmup_steps, 1)` (DT's gym `experiment.py`).
///
/// augur-nn's optimiser has a constant learning rate, so the schedule is applied exactly from
/// outside: Adam(W)'s update, including decoupled weight decay, is linear in the learning rate,
/// so the step at lr·f is `θ_old + f·(θ_new − θ_old)`. The moment estimates are unaffected, as
/// with a torch scheduler. The step counter (saved in checkpoints) drives the schedule, so a
/// loaded model resumes it; this assumes a single training phase.
pub struct Warmup<N: Net> {
    pub inner: CandleModel<N>,
    pub warmup_steps: u64,
}

impl<N: Net> Warmup<N> {
    /// The learning-rate multiplier of the next step.
    pub fn factor(&self) -> f64 {
        if self.warmup_steps == 0 { 1.0 } else { ((self.inner.steps() + 1) as f64 / self.warmup_steps as f64).min(1.0) }
    }
}

impl<N: Net> std::ops::Deref for Warmup<N> {
    type Target = CandleModel<N>;
    fn deref(&self) -> &CandleModel<N> {
        &self.inner
    }
}

impl<N: Net> Model for Warmup<N> {
    fn describe(&self) -> ModelDescription {
        self.inner.describe()
    }

    fn train_step(&mut self, phase: &str, batch: &Batch) -> Result<Vec<(String, f64)>> {
        let f = self.factor();
        if f >= 1.0 {
            return self.inner.train_step(phase, batch);
        }
        let vars = self.inner.varmap().all_vars();
        let before: Vec<Tensor> =
            vars.iter().map(|v| v.as_tensor().copy().map(|t| t.detach())).collect::<candle_core::Result<_>>()?;
        let mut metrics = self.inner.train_step(phase, batch)?;
        for (v, old) in vars.iter().zip(&before) {
            let next = (old + ((v.as_tensor() - old)? * f)?)?;
            v.set(&next)?;
        }
        for (name, value) in metrics.iter_mut() {
            if name == "lr" {
                *value *= f;
            }
        }
        Ok(metrics)
    }

    fn act(&mut self, context: &Batch, actions: &mut [f32]) -> Result<()> {
        self.inner.act(context, actions)
    }

    fn predict(&mut self, context: &Batch) -> Result<Vec<(String, augur_plugin::Tensor)>> {
        self.inner.predict(context)
    }

    fn save(&self, out: &mut dyn std::io::Write) -> Result<()> {
        self.inner.save(out)
    }

    fn load(&mut self, input: &mut dyn std::io::Read) -> Result<()> {
        self.inner.load(input)
    }
}

/// Checks a dropout probability.
pub fn check_prob(name: &str, p: f32) -> std::result::Result<(), String> {
    if (0.0..1.0).contains(&p) { Ok(()) } else { Err(format!("'{name}' must be in [0, 1), got {p}")) }
}

/// Checks that named sizes are positive.
pub fn check_positive(items: &[(&str, usize)]) -> std::result::Result<(), String> {
    match items.iter().find(|(_, v)| *v == 0) {
        Some((name, _)) => Err(format!("'{name}' must be positive")),
        None => Ok(()),
    }
}

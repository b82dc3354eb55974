//! Building blocks shared by the baselines that `augur-nn` does not (yet) provide:
//!
//! - [`Gpt`]: a pre-LN GPT stack (GPT-2 / minGPT) with a choice of MLP activation (ReLU for
//!   DT, GELU for minGPT), separate attention and residual dropout, a final LayerNorm and
//!   GPT-2's N(0, 0.02) initialisation (`augur_nn::Transformer` is GELU-only with PyTorch's
//!   default init).
//! - [`Mlp`], [`DiagGaussian`]: RvS / SB3-style MLP trunk and diagonal Gaussian head with a
//!   state-independent log-std.
//! - [`Warmup`]: a linear learning-rate warmup around [`CandleModel`] (augur-nn's optimiser has
//!   a constant learning rate).
//! - Masked means, field specs.

use augur_nn::{
    CandleModel, Ctx, Dropout, LayerNorm, Net, causal_mask, key_padding_mask, linear, linear_forward, linear_params,
};
use augur_plugin::spec::Dim;
use augur_plugin::{Batch, FieldSpec, Model, ModelDescription, Result};
use candle_core::{D, DType, Module, Tensor};
use candle_nn::{Init, Linear, VarBuilder};
use serde::{Deserialize, Serialize};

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

/// MLP non-linearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Relu,
    /// Exact (erf) GELU, PyTorch's `nn.GELU()` (minGPT).
    Gelu,
    /// Tanh-approximated GELU (HF GPT-2's `gelu_new`).
    GeluTanh,
}

impl Activation {
    pub fn apply(self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Activation::Relu => x.relu(),
            Activation::Gelu => x.gelu_erf(),
            Activation::GeluTanh => x.gelu(),
        }
    }
}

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

/// A linear layer with weight ~ N(0, std) and zero bias (GPT-2 / minGPT initialisation).
pub fn normal_linear(in_dim: usize, out_dim: usize, std: f64, vb: VarBuilder) -> candle_core::Result<Linear> {
    let w = vb.get_with_hints((out_dim, in_dim), "weight", Init::Randn { mean: 0.0, stdev: std })?;
    let b = vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?;
    Ok(Linear::new(w, Some(b)))
}

/// Hyperparameters of a [`Gpt`] stack.
#[derive(Clone, Debug, PartialEq)]
pub struct GptConfig {
    pub hidden: usize,
    pub heads: usize,
    pub layers: usize,
    pub ff: usize,
    pub activation: Activation,
    pub attn_dropout: f32,
    pub resid_dropout: f32,
    pub ln_eps: f64,
    /// GPT-2: the residual projections (`attn.out`, `fc2`) start with std 0.02/√(2·layers).
    pub scaled_residual_init: bool,
}

impl GptConfig {
    pub fn block_params(&self) -> usize {
        let (h, f) = (self.hidden, self.ff);
        4 * linear_params(h, h) + 2 * LayerNorm::params(h) + linear_params(h, f) + linear_params(f, h)
    }

    /// Blocks plus the final LayerNorm.
    pub fn params(&self) -> usize {
        self.layers * self.block_params() + LayerNorm::params(self.hidden)
    }
}

/// Multi-head self-attention (`q`, `k`, `v`, `out`) with attention-probability dropout and
/// residual dropout on the output projection (GPT-2 / minGPT).
struct SelfAttention {
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    heads: usize,
    attn_drop: Dropout,
    resid_drop: Dropout,
}

impl SelfAttention {
    fn new(c: &GptConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let h = c.hidden;
        if c.heads == 0 || !h.is_multiple_of(c.heads) {
            candle_core::bail!("hidden size {h} is not divisible by {} heads", c.heads);
        }
        let proj_std = if c.scaled_residual_init { 0.02 / (2.0 * c.layers.max(1) as f64).sqrt() } else { 0.02 };
        Ok(Self {
            q: normal_linear(h, h, 0.02, vb.pp("q"))?,
            k: normal_linear(h, h, 0.02, vb.pp("k"))?,
            v: normal_linear(h, h, 0.02, vb.pp("v"))?,
            out: normal_linear(h, h, proj_std, vb.pp("out"))?,
            heads: c.heads,
            attn_drop: Dropout::new(c.attn_dropout),
            resid_drop: Dropout::new(c.resid_dropout),
        })
    }

    fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> candle_core::Result<Tensor> {
        let (b, t, h) = x.dims3()?;
        let hd = h / self.heads;
        let split = |y: Tensor| -> candle_core::Result<Tensor> {
            y.reshape((b, t, self.heads, hd))?.transpose(1, 2)?.contiguous()
        };
        let q = split(linear_forward(&self.q, x)?)?;
        let k = split(linear_forward(&self.k, x)?)?;
        let v = split(linear_forward(&self.v, x)?)?;
        let mut scores = (q.matmul(&k.t()?.contiguous()?)? * (1.0 / (hd as f64).sqrt()))?;
        if let Some(m) = mask {
            scores = scores.broadcast_add(m)?;
        }
        let p = candle_nn::ops::softmax(&scores, D::Minus1)?;
        let p = self.attn_drop.forward(&p, ctx)?;
        let y = p.matmul(&v)?.transpose(1, 2)?.contiguous()?.reshape((b, t, h))?;
        self.resid_drop.forward(&linear_forward(&self.out, &y)?, ctx)
    }
}

/// Pre-LN block: `x += Attn(LN1 x)`, `x += Drop(fc2(act(fc1(LN2 x))))`; parameters `ln1`,
/// `attn.{q,k,v,out}`, `ln2`, `fc1`, `fc2`.
struct GptBlock {
    ln1: LayerNorm,
    attn: SelfAttention,
    ln2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    act: Activation,
    drop: Dropout,
}

impl GptBlock {
    fn new(c: &GptConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let proj_std = if c.scaled_residual_init { 0.02 / (2.0 * c.layers.max(1) as f64).sqrt() } else { 0.02 };
        Ok(Self {
            ln1: LayerNorm::new(c.hidden, c.ln_eps, vb.pp("ln1"))?,
            attn: SelfAttention::new(c, vb.pp("attn"))?,
            ln2: LayerNorm::new(c.hidden, c.ln_eps, vb.pp("ln2"))?,
            fc1: normal_linear(c.hidden, c.ff, 0.02, vb.pp("fc1"))?,
            fc2: normal_linear(c.ff, c.hidden, proj_std, vb.pp("fc2"))?,
            act: c.activation,
            drop: Dropout::new(c.resid_dropout),
        })
    }

    fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> candle_core::Result<Tensor> {
        let x = (x + self.attn.forward(&self.ln1.forward(x)?, mask, ctx)?)?;
        let m = linear_forward(&self.fc2, &self.act.apply(&linear_forward(&self.fc1, &self.ln2.forward(&x)?)?)?)?;
        &x + self.drop.forward(&m, ctx)?
    }
}

/// A pre-LN GPT stack (`blocks.{i}`) with a final LayerNorm (`ln_f`).
pub struct Gpt {
    blocks: Vec<GptBlock>,
    ln_f: LayerNorm,
}

impl Gpt {
    pub fn new(c: &GptConfig, vb: VarBuilder) -> candle_core::Result<Self> {
        let blocks =
            (0..c.layers).map(|i| GptBlock::new(c, vb.pp("blocks").pp(i))).collect::<candle_core::Result<_>>()?;
        Ok(Self { blocks, ln_f: LayerNorm::new(c.hidden, c.ln_eps, vb.pp("ln_f"))? })
    }

    pub fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> candle_core::Result<Tensor> {
        let mut x = x.clone();
        for b in &self.blocks {
            x = b.forward(&x, mask, ctx)?;
        }
        self.ln_f.forward(&x)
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

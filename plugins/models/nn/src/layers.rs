//! Basic layers and the forward-pass context.

use augur_plugin::Rng;
use candle_core::{D, Device, Module, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder};

/// Forward-pass context: the mode (train or eval) and the random source for dropout.
///
/// There is no global train flag: every `forward` that behaves differently in training takes a
/// `&mut Ctx`. `Ctx::eval()` needs no RNG.
pub struct Ctx<'a> {
    pub train: bool,
    rng: Option<&'a mut Rng>,
}

impl<'a> Ctx<'a> {
    /// Training mode; dropout masks are drawn from `rng` (on CPU; see [`Dropout`]).
    pub fn train(rng: &'a mut Rng) -> Self {
        Self { train: true, rng: Some(rng) }
    }

    /// Evaluation mode: dropout is the identity.
    pub fn eval() -> Ctx<'static> {
        Ctx { train: false, rng: None }
    }

    /// A shorter-lived context with the same mode and RNG.
    pub fn reborrow(&mut self) -> Ctx<'_> {
        Ctx { train: self.train, rng: self.rng.as_deref_mut() }
    }

    pub fn rng(&mut self) -> Option<&mut Rng> {
        self.rng.as_deref_mut()
    }
}

/// Inverted dropout with probability `p`. On CPU the mask comes from the context's seeded RNG
/// (bit-reproducible); on other devices candle's device RNG is used (seeded once at model
/// creation), to avoid a host → device copy per call.
#[derive(Clone, Copy, Debug)]
pub struct Dropout {
    pub p: f32,
}

impl Dropout {
    pub fn new(p: f32) -> Self {
        Self { p }
    }

    pub fn forward(&self, x: &Tensor, ctx: &mut Ctx) -> Result<Tensor> {
        match self.cpu_mask(x, ctx)? {
            Mask::Identity => Ok(x.clone()),
            Mask::Zero => x.zeros_like(),
            Mask::Cpu(m) if crate::fused::usable(x) => crate::fused::dropout_mul(x, &m),
            Mask::Cpu(m) => x * m.to_dtype(x.dtype())?,
            Mask::Device => candle_nn::ops::dropout(x, self.p),
        }
    }

    /// `residual + dropout(x)`, as one fused op where it can be.
    pub fn forward_add(&self, residual: &Tensor, x: &Tensor, ctx: &mut Ctx) -> Result<Tensor> {
        match self.cpu_mask(x, ctx)? {
            Mask::Cpu(m)
                if crate::fused::usable(x) && crate::fused::usable(residual) && residual.shape() == x.shape() =>
            {
                crate::fused::dropout_add(residual, x, &m)
            }
            Mask::Identity => residual + x,
            Mask::Cpu(m) => residual + (x * m.to_dtype(x.dtype())?)?,
            Mask::Zero => Ok(residual.clone()),
            Mask::Device => residual + candle_nn::ops::dropout(x, self.p)?,
        }
    }

    /// What dropout does to `x` in this context: nothing, zero it, or a scaled keep-mask drawn
    /// from the context's RNG (CPU) or candle's device RNG (elsewhere).
    fn cpu_mask(&self, x: &Tensor, ctx: &mut Ctx) -> Result<Mask> {
        if !ctx.train || self.p <= 0.0 {
            return Ok(Mask::Identity);
        }
        if self.p >= 1.0 {
            return Ok(Mask::Zero);
        }
        match (x.device(), ctx.rng()) {
            (Device::Cpu, Some(rng)) => {
                let keep = 1.0 - self.p as f64;
                let scale = (1.0 / keep) as f32;
                // Two 32-bit draws per 64-bit output of the RNG: P(keep) = ⌊keep·2³²⌋/2³².
                let threshold = (keep * 4_294_967_296.0) as u64;
                let n = x.elem_count();
                let mut mask = Vec::with_capacity(n);
                while mask.len() < n {
                    let r = rng.next_u64();
                    for half in [r & 0xFFFF_FFFF, r >> 32] {
                        if mask.len() < n {
                            mask.push(if half < threshold { scale } else { 0.0 });
                        }
                    }
                }
                Ok(Mask::Cpu(Tensor::from_vec(mask, x.shape(), x.device())?))
            }
            (Device::Cpu, None) => candle_core::bail!("dropout in training mode needs a Ctx with an RNG"),
            _ => Ok(Mask::Device),
        }
    }
}

enum Mask {
    Identity,
    Zero,
    /// An f32 keep-mask scaled by 1/(1-p), on the CPU.
    Cpu(Tensor),
    /// Use candle's device-side dropout.
    Device,
}

/// Layer normalisation over the last dimension, written with differentiable primitive ops
/// (candle-nn's fused kernel has no backward pass). Parameters: `weight` (ones), `bias` (zeros).
#[derive(Clone, Debug)]
pub struct LayerNorm {
    pub weight: Tensor,
    pub bias: Tensor,
    pub eps: f64,
}

impl LayerNorm {
    pub fn new(size: usize, eps: f64, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints(size, "weight", Init::Const(1.0))?;
        let bias = vb.get_with_hints(size, "bias", Init::Const(0.0))?;
        Ok(Self { weight, bias, eps })
    }

    /// Parameter count of a LayerNorm of width `size`.
    pub fn params(size: usize) -> usize {
        2 * size
    }
}

impl Module for LayerNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if crate::fused::usable(x) && crate::fused::usable(&self.weight) && crate::fused::usable(&self.bias) {
            // One fused pass forward and one backward (same formula, see `fused`).
            return crate::fused::layer_norm(x, &self.weight, &self.bias, self.eps);
        }
        let mean = x.mean_keepdim(D::Minus1)?;
        let xc = x.broadcast_sub(&mean)?;
        let var = xc.sqr()?.mean_keepdim(D::Minus1)?;
        let xn = xc.broadcast_div(&(var + self.eps)?.sqrt()?)?;
        xn.broadcast_mul(&self.weight)?.broadcast_add(&self.bias)
    }
}

/// A linear layer `y = x Wᵀ + b` (`weight` [out, in], `bias` [out]) with PyTorch's default
/// initialisation (both uniform in ±1/√in). Works on inputs of any rank ≥ 1.
pub fn linear(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Linear> {
    let bound = 1.0 / (in_dim.max(1) as f64).sqrt();
    let init = Init::Uniform { lo: -bound, up: bound };
    let w = vb.get_with_hints((out_dim, in_dim), "weight", init)?;
    let b = vb.get_with_hints(out_dim, "bias", init)?;
    Ok(Linear::new(w, Some(b)))
}

/// How a linear layer's parameters start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinearInit {
    /// PyTorch's `nn.Linear` default (see [`linear`]).
    Torch,
    /// Weights N(0, std²), bias 0 (GPT-2 / minGPT).
    Normal { std: f64 },
}

/// A linear layer `in_dim → out_dim` (parameters `weight`, `bias`) started as `init` says.
pub fn linear_init(in_dim: usize, out_dim: usize, init: LinearInit, vb: VarBuilder) -> Result<Linear> {
    match init {
        LinearInit::Torch => linear(in_dim, out_dim, vb),
        LinearInit::Normal { std } => {
            let w = vb.get_with_hints((out_dim, in_dim), "weight", Init::Randn { mean: 0.0, stdev: std })?;
            let b = vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?;
            Ok(Linear::new(w, Some(b)))
        }
    }
}

/// MLP non-linearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Relu,
    /// Exact (erf) GELU, PyTorch's `nn.GELU()` (one fused node on CPU).
    Gelu,
    /// Tanh-approximated GELU (HF GPT-2's `gelu_new`).
    GeluTanh,
}

impl Activation {
    pub fn apply(self, x: &Tensor) -> Result<Tensor> {
        match self {
            Activation::Relu => x.relu(),
            Activation::Gelu if crate::fused::usable(x) => crate::fused::gelu_erf(x),
            Activation::Gelu => x.gelu_erf(),
            Activation::GeluTanh => x.gelu(),
        }
    }
}

/// Parameter count of [`linear`]`(in_dim, out_dim)`.
pub fn linear_params(in_dim: usize, out_dim: usize) -> usize {
    in_dim * out_dim + out_dim
}

#[cfg(test)]
mod dropout_tests {
    use super::*;

    #[test]
    fn dropout_drops_p_of_the_values_and_keeps_the_mean() {
        let x = Tensor::ones((400, 250), candle_core::DType::F32, &Device::Cpu).unwrap();
        let mut rng = Rng::new(3);
        let y = Dropout::new(0.25)
            .forward(&x, &mut Ctx::train(&mut rng))
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let zeros = y.iter().filter(|&&v| v == 0.0).count() as f64 / y.len() as f64;
        let mean = y.iter().map(|&v| v as f64).sum::<f64>() / y.len() as f64;
        assert!((zeros - 0.25).abs() < 0.005, "dropped fraction {zeros}");
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        assert!(y.iter().all(|&v| v == 0.0 || (v - 4.0 / 3.0).abs() < 1e-6));
        // The residual form adds the same kind of masked values.
        let mut rng = Rng::new(3);
        let r = Dropout::new(0.25)
            .forward_add(&x, &x, &mut Ctx::train(&mut rng))
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!(
            r.iter().zip(&y).all(|(a, b)| (a - 1.0 - b).abs() < 1e-6),
            "forward_add = residual + forward with the same RNG"
        );
    }
}

//! Multi-head self-attention with additive masks.

use crate::layers::{Ctx, Dropout, LinearInit, linear_init, linear_params};
use candle_core::{D, DType, Device, Result, Tensor};
use candle_nn::{Linear, VarBuilder};

/// The value added to attention scores at masked positions. Finite, so a fully masked row
/// gives a uniform (not NaN) distribution; large enough that `exp` underflows to exactly 0
/// for any partially masked row, so masked keys have bit-exactly no influence.
pub const MASK_VALUE: f32 = -1e9;

/// `[1, 1, t, t]` additive causal mask: query i sees keys j ≤ i.
pub fn causal_mask(t: usize, device: &Device) -> Result<Tensor> {
    let v: Vec<f32> = (0..t * t).map(|x| if x % t > x / t { MASK_VALUE } else { 0.0 }).collect();
    Tensor::from_vec(v, (1, 1, t, t), device)
}

/// `[B, 1, 1, T]` additive key-padding mask from a `[B, T]` 0/1 (f32) keep tensor: keys with 0
/// are invisible to every query. Add it to a causal mask to combine both.
pub fn key_padding_mask(keep: &Tensor) -> Result<Tensor> {
    let (b, t) = keep.dims2()?;
    let keep = keep.to_dtype(DType::F32)?;
    // (1 - keep) * MASK_VALUE
    keep.affine(-(MASK_VALUE as f64), MASK_VALUE as f64)?.reshape((b, 1, 1, t))
}

/// Multi-head self-attention: parameters `q`, `k`, `v`, `out` (each a [`linear`] h → h).
#[derive(Clone, Debug)]
pub struct MultiHeadAttention {
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    heads: usize,
    attn_drop: Dropout,
}

impl MultiHeadAttention {
    pub fn new(hidden: usize, heads: usize, attn_dropout: f32, vb: VarBuilder) -> Result<Self> {
        Self::with_init(hidden, heads, attn_dropout, LinearInit::Torch, LinearInit::Torch, vb)
    }

    /// As [`Self::new`], with `q`/`k`/`v` started as `init` and `out` as `out_init`.
    pub fn with_init(
        hidden: usize,
        heads: usize,
        attn_dropout: f32,
        init: LinearInit,
        out_init: LinearInit,
        vb: VarBuilder,
    ) -> Result<Self> {
        if heads == 0 || !hidden.is_multiple_of(heads) {
            candle_core::bail!("hidden size {hidden} is not divisible by {heads} heads");
        }
        Ok(Self {
            q: linear_init(hidden, hidden, init, vb.pp("q"))?,
            k: linear_init(hidden, hidden, init, vb.pp("k"))?,
            v: linear_init(hidden, hidden, init, vb.pp("v"))?,
            out: linear_init(hidden, hidden, out_init, vb.pp("out"))?,
            heads,
            attn_drop: Dropout::new(attn_dropout),
        })
    }

    pub fn params(hidden: usize) -> usize {
        4 * linear_params(hidden, hidden)
    }

    /// `x`: `[B, T, h]`; `mask`: additive, broadcastable to `[B, heads, T, T]` (e.g. the sum of
    /// [`causal_mask`] and [`key_padding_mask`]).
    pub fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> Result<Tensor> {
        let (_, _, h) = x.dims3()?;
        let hd = h / self.heads;
        let split = |y: Tensor| crate::fused::split_heads(&y, self.heads);
        let q = split(crate::fused::linear(&self.q, x)?)?;
        let k = split(crate::fused::linear(&self.k, x)?)?;
        let v = split(crate::fused::linear(&self.v, x)?)?;
        let scale = 1.0 / (hd as f64).sqrt();
        let p = if crate::fused::usable(&q) {
            // q kᵀ without a transposed copy, then scale, mask and softmax in one pass (and one
            // pass back).
            crate::fused::scaled_masked_softmax(&crate::fused::batched_matmul(&q, &k, true)?, mask, scale)?
        } else {
            let mut scores = (q.matmul(&k.t()?.contiguous()?)? * scale)?;
            if let Some(m) = mask {
                scores = scores.broadcast_add(m)?;
            }
            candle_nn::ops::softmax(&scores, D::Minus1)?
        };
        let p = self.attn_drop.forward(&p, ctx)?;
        let y = crate::fused::merge_heads(&crate::fused::batched_matmul(&p, &v, false)?)?;
        crate::fused::linear(&self.out, &y)
    }
}

//! Splitting attention heads out of the feature dimension and merging them back, each as one
//! graph node: `[B, T, H·d] ↔ [B, H, T, d]`.
//!
//! The composed version (reshape, transpose, contiguous copy) is three nodes, and candle's
//! backward pass accumulates a full-size gradient into each. The two ops here are each other's
//! backward. With one head both are plain reshapes (views), so nothing is copied at all.

use super::{Out, par_rows, slice};
use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor};

/// `[B, T, H·d] → [B, H, T, d]` (`split`) or its inverse (`!split`).
struct HeadPermute {
    heads: usize,
    split: bool,
}

impl HeadPermute {
    /// Copies between the two layouts; `(b, h, t)` indexes one `d`-long run in both.
    fn permute(&self, src: &[f32], dims: (usize, usize, usize, usize)) -> Vec<f32> {
        let (b, h, t, d) = dims;
        let mut out = vec![0f32; src.len()];
        let o = Out(out.as_mut_ptr());
        // One task row per (batch, time) pair: it owns H runs of d in the merged layout.
        par_rows(b * t, h * d, |rows| {
            for bt in rows {
                let (bi, ti) = (bt / t, bt % t);
                for hi in 0..h {
                    let merged = (bt * h + hi) * d;
                    let split = ((bi * h + hi) * t + ti) * d;
                    let (from, to) = if self.split { (merged, split) } else { (split, merged) };
                    // SAFETY: each (b, h, t) run is written by exactly one task.
                    let dst = unsafe { o.slice(to..to + d) };
                    dst.copy_from_slice(&src[from..from + d]);
                }
            }
        });
        out
    }
}

impl CustomOp1 for HeadPermute {
    fn name(&self) -> &'static str {
        if self.split { "augur-split-heads" } else { "augur-merge-heads" }
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = slice(s, l, self.name())?;
        let h = self.heads;
        let (dims, out_shape) = match (self.split, l.dims()) {
            (true, &[b, t, f]) if f % h == 0 => ((b, h, t, f / h), Shape::from((b, h, t, f / h))),
            (false, &[b, hh, t, d]) if hh == h => ((b, h, t, d), Shape::from((b, t, h * d))),
            (_, d) => candle_core::bail!("{}: unexpected shape {d:?} for {h} heads", self.name()),
        };
        Ok((CpuStorage::F32(self.permute(x, dims)), out_shape))
    }

    fn bwd(&self, _arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let inverse = HeadPermute { heads: self.heads, split: !self.split };
        Ok(Some(grad.contiguous()?.apply_op1_no_bwd(&inverse)?))
    }
}

/// `[B, T, H·d] → [B, H, T, d]`, contiguous.
pub(crate) fn split_heads(x: &Tensor, heads: usize) -> Result<Tensor> {
    let (b, t, f) = x.dims3()?;
    if heads == 1 {
        return x.reshape((b, 1, t, f));
    }
    if super::usable(x) {
        return x.contiguous()?.apply_op1(HeadPermute { heads, split: true });
    }
    x.reshape((b, t, heads, f / heads))?.transpose(1, 2)?.contiguous()
}

/// `[B, H, T, d] → [B, T, H·d]`, contiguous.
pub(crate) fn merge_heads(x: &Tensor) -> Result<Tensor> {
    let (b, h, t, d) = x.dims4()?;
    if h == 1 {
        return x.contiguous()?.reshape((b, t, d));
    }
    if super::usable(x) {
        return x.contiguous()?.apply_op1(HeadPermute { heads: h, split: false });
    }
    x.transpose(1, 2)?.contiguous()?.reshape((b, t, h * d))
}

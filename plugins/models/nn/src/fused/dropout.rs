//! Applying a dropout mask, alone or followed by the residual add, as one graph node.
//!
//! `x * mask` as a candle op also computes (and accumulates) a gradient for the constant mask
//! in the backward pass; `residual + x * mask` adds one more node. Here the mask gets no
//! gradient and the residual add is part of the same op.

use super::{Out, par_rows, slice};
use candle_core::{CpuStorage, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};

const CHUNK: usize = 4096;

/// `out[i] = f(i)` over `len` elements, in parallel chunks.
fn elementwise(len: usize, f: impl Fn(usize) -> f32 + Sync) -> Vec<f32> {
    let mut out = vec![0f32; len];
    let o = Out(out.as_mut_ptr());
    par_rows(len.div_ceil(CHUNK), CHUNK, |c| {
        let r = c.start * CHUNK..(c.end * CHUNK).min(len);
        // SAFETY: chunk ranges are disjoint.
        let dst = unsafe { o.slice(r.clone()) };
        for (d, i) in dst.iter_mut().zip(r) {
            *d = f(i);
        }
    });
    out
}

fn same_len(a: usize, b: usize, what: &str) -> Result<()> {
    if a != b {
        candle_core::bail!("fused {what}: {a} values but a mask of {b}");
    }
    Ok(())
}

/// `(x, mask) → x * mask`; the mask is a constant.
struct DropoutMul;

impl CustomOp2 for DropoutMul {
    fn name(&self) -> &'static str {
        "augur-dropout"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, m) = (slice(s1, l1, "dropout")?, slice(s2, l2, "dropout")?);
        same_len(x.len(), m.len(), "dropout")?;
        Ok((CpuStorage::F32(elementwise(x.len(), |i| x[i] * m[i])), l1.shape().clone()))
    }

    fn bwd(
        &self,
        _x: &Tensor,
        mask: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        Ok((Some(grad.contiguous()?.apply_op2_no_bwd(mask, &DropoutMul)?), None))
    }
}

/// `(residual, x, mask) → residual + x * mask`; the mask is a constant.
struct DropoutAdd;

impl CustomOp3 for DropoutAdd {
    fn name(&self) -> &'static str {
        "augur-dropout-add"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (r, x, m) = (slice(s1, l1, "dropout add")?, slice(s2, l2, "dropout add")?, slice(s3, l3, "dropout add")?);
        same_len(x.len(), m.len(), "dropout add")?;
        same_len(x.len(), r.len(), "dropout add")?;
        Ok((CpuStorage::F32(elementwise(x.len(), |i| r[i] + x[i] * m[i])), l1.shape().clone()))
    }

    fn bwd(
        &self,
        _r: &Tensor,
        _x: &Tensor,
        mask: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let g = grad.contiguous()?;
        let dx = g.apply_op2_no_bwd(mask, &DropoutMul)?;
        Ok((Some(g), Some(dx), None))
    }
}

/// `x * mask` (all contiguous f32 on the CPU, same shape).
pub(crate) fn dropout_mul(x: &Tensor, mask: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op2(mask, DropoutMul)
}

/// `residual + x * mask` (all f32 on the CPU, same shape).
pub(crate) fn dropout_add(residual: &Tensor, x: &Tensor, mask: &Tensor) -> Result<Tensor> {
    residual.contiguous()?.apply_op3(&x.contiguous()?, mask, DropoutAdd)
}

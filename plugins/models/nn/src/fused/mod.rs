//! Fused CPU kernels (forward and backward) for the hot spots of transformer training:
//! LayerNorm, GELU (erf), scaled + masked softmax and linear layers ([`linear`]). Each is one candle custom op whose backward
//! is again a single fused pass, instead of the 5–20 elementwise tensor ops (each allocating a
//! full-size temporary) that the composed versions cost.
//!
//! Only used for contiguous f32 tensors on the CPU; callers fall back to composed candle ops
//! elsewhere (CUDA), so behaviour is the same on every device. All kernels are row-local (a row's
//! result depends only on that row's inputs, in a fixed order), and every cross-row reduction
//! (LayerNorm's weight/bias gradients) sums fixed blocks in a fixed order, so results are
//! bit-reproducible and independent of the thread count.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Result, Shape, Tensor};
use std::ops::Range;

mod blas;
mod bmm;
mod dropout;
pub use blas::backend as matmul_backend;
mod heads;
mod linear;
mod math;
pub(crate) use bmm::batched_matmul;
pub(crate) use dropout::{dropout_add, dropout_mul};
pub(crate) use heads::{merge_heads, split_heads};
pub use linear::linear;

/// A raw output pointer shared by the workers of one kernel; each worker writes disjoint rows.
#[derive(Clone, Copy)]
struct Out(*mut f32);
unsafe impl Send for Out {}
unsafe impl Sync for Out {}

impl Out {
    /// # Safety
    /// `range` must be in bounds and no other worker may touch it.
    #[allow(clippy::mut_from_ref)] // disjoint ranges per worker, as the Safety line says
    unsafe fn slice(&self, range: Range<usize>) -> &mut [f32] {
        unsafe { std::slice::from_raw_parts_mut(self.0.add(range.start), range.len()) }
    }
}

/// Runs `f` over `0..rows` in chunks on this thread's worker pool (`crate::pool`) when the work
/// (`rows × cols` elements) is large enough to be worth it.
fn par_rows(rows: usize, cols: usize, f: impl Fn(Range<usize>) + Sync) {
    if rows * cols < 1 << 15 || rows < 2 || crate::pool::threads() < 2 {
        f(0..rows);
    } else {
        crate::pool::execute_chunked(rows, f);
    }
}

fn slice<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let v = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("fused {what}: input must be contiguous"),
    }
}

/// Whether `t` can go through the fused CPU kernels.
pub(crate) fn usable(t: &Tensor) -> bool {
    t.device().is_cpu() && t.dtype() == DType::F32
}

// ---------------------------------------------------------------------------------------------
// LayerNorm over the last dimension.

struct LayerNormOp {
    eps: f32,
}

/// `Σ v(i)` for `i < n` with 16 independent partial sums (so the compiler can keep them in one
/// vector register), added up in a fixed order: deterministic, and independent of the thread
/// count; it differs from a left-to-right sum only by rounding.
#[inline(always)]
fn lane_sum(n: usize, v: impl Fn(usize) -> f32) -> f32 {
    let mut acc = [0f32; 16];
    let full = n / 16 * 16;
    for c in (0..full).step_by(16) {
        for (l, a) in acc.iter_mut().enumerate() {
            *a += v(c + l);
        }
    }
    let mut tail = 0f32;
    for i in full..n {
        tail += v(i);
    }
    acc.iter().sum::<f32>() + tail
}

/// Row statistics as the composed version defines them: mean, biased variance of the centred
/// values, and `sqrt(var + eps)`.
#[inline(always)]
fn ln_stats(row: &[f32], eps: f32) -> (f32, f32) {
    // `mean_keepdim` multiplies the sum by 1/n (as an f32 affine).
    let inv_n = (1.0 / row.len() as f64) as f32;
    let mean = lane_sum(row.len(), |i| row[i]) * inv_n;
    let var = lane_sum(row.len(), |i| (row[i] - mean) * (row[i] - mean)) * inv_n;
    (mean, (var + eps).sqrt())
}

math::simd_kernel! {
    /// LayerNorm of each `w.len()`-wide row of `x` into `dst`.
    fn ln_forward_rows(dst: &mut [f32], x: &[f32], w: &[f32], b: &[f32], eps: f32) {
        let n = w.len();
        for (src, dst) in x.chunks_exact(n).zip(dst.chunks_exact_mut(n)) {
            let (mean, sd) = ln_stats(src, eps);
            for j in 0..n {
                dst[j] = (src[j] - mean) / sd * w[j] + b[j];
            }
        }
    }
}

math::simd_kernel! {
    /// LayerNorm backward for a block of rows: writes `dx`, adds into `dw`/`db`; `xhat` is scratch.
    fn ln_backward_rows(dx: &mut [f32], dw: &mut [f32], db: &mut [f32], xhat: &mut [f32], x: &[f32], g: &[f32], w: &[f32], eps: f32) {
        let n = w.len();
        for ((src, gr), dxr) in x.chunks_exact(n).zip(g.chunks_exact(n)).zip(dx.chunks_exact_mut(n)) {
            let (mean, sd) = ln_stats(src, eps);
            let rstd = 1.0 / sd;
            for j in 0..n {
                xhat[j] = (src[j] - mean) * rstd;
                dw[j] += gr[j] * xhat[j];
                db[j] += gr[j];
            }
            let s_dy = lane_sum(n, |j| gr[j] * w[j]);
            let s_dyx = lane_sum(n, |j| gr[j] * w[j] * xhat[j]);
            let (m_dy, m_dyx) = (s_dy / n as f32, s_dyx / n as f32);
            for j in 0..n {
                dxr[j] = rstd * (gr[j] * w[j] - m_dy - xhat[j] * m_dyx);
            }
        }
    }
}

impl CustomOp3 for LayerNormOp {
    fn name(&self) -> &'static str {
        "augur-layer-norm"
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
        let (x, w, b) = (slice(s1, l1, "layer norm")?, slice(s2, l2, "layer norm")?, slice(s3, l3, "layer norm")?);
        let n = w.len();
        let rows = x.len() / n;
        let mut out = vec![0f32; x.len()];
        let o = Out(out.as_mut_ptr());
        let eps = self.eps;
        par_rows(rows, n, |r| {
            let dst = unsafe { o.slice(r.start * n..r.end * n) };
            ln_forward_rows(dst, &x[r.start * n..r.end * n], w, b, eps);
        });
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let n = w.elem_count();
        let g = grad.contiguous()?;
        let packed = x.apply_op3_no_bwd(w, &g, &LayerNormBwd { eps: self.eps })?;
        let rows = x.elem_count() / n;
        let dx = packed.narrow(0, 0, rows * n)?.reshape(x.shape())?;
        let dw = packed.narrow(0, rows * n, n)?.reshape(w.shape())?;
        let db = packed.narrow(0, rows * n + n, n)?.reshape(w.shape())?;
        Ok((Some(dx), Some(dw), Some(db)))
    }
}

/// Rows per block of the weight/bias-gradient reduction (a constant, so the summation order, and
/// therefore the result, does not depend on the number of threads).
const LN_BLOCK: usize = 64;

/// Backward of [`LayerNormOp`] from `(x, weight, grad)`: one flat tensor `[dx | dweight | dbias]`.
struct LayerNormBwd {
    eps: f32,
}

impl CustomOp3 for LayerNormBwd {
    fn name(&self) -> &'static str {
        "augur-layer-norm-bwd"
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
        let (x, w, g) =
            (slice(s1, l1, "layer norm bwd")?, slice(s2, l2, "layer norm bwd")?, slice(s3, l3, "layer norm bwd")?);
        let n = w.len();
        let rows = x.len() / n;
        let blocks = rows.div_ceil(LN_BLOCK);
        let mut out = vec![0f32; rows * n + 2 * n];
        // Per-block partial sums of dweight and dbias, reduced in block order afterwards.
        let mut partial = vec![0f32; blocks * 2 * n];
        let (o, p) = (Out(out.as_mut_ptr()), Out(partial.as_mut_ptr()));
        par_rows(blocks, LN_BLOCK * n, |br| {
            for blk in br {
                let r = blk * LN_BLOCK..((blk + 1) * LN_BLOCK).min(rows);
                let dx = unsafe { o.slice(r.start * n..r.end * n) };
                let acc = unsafe { p.slice(blk * 2 * n..(blk + 1) * 2 * n) };
                let (dw, db) = acc.split_at_mut(n);
                let mut xhat = vec![0f32; n];
                let span = r.start * n..r.end * n;
                ln_backward_rows(dx, dw, db, &mut xhat, &x[span.clone()], &g[span], w, self.eps);
            }
        });
        let (dw, db) = out[rows * n..].split_at_mut(n);
        for blk in partial.chunks_exact(2 * n) {
            for j in 0..n {
                dw[j] += blk[j];
                db[j] += blk[n + j];
            }
        }
        Ok((CpuStorage::F32(out), Shape::from(rows * n + 2 * n)))
    }
}

/// `LayerNorm(x) * weight + bias` over the last dimension (`x` contiguous f32 on the CPU).
pub(crate) fn layer_norm(x: &Tensor, weight: &Tensor, bias: &Tensor, eps: f64) -> Result<Tensor> {
    x.contiguous()?.apply_op3(weight, bias, LayerNormOp { eps: eps as f32 })
}

// ---------------------------------------------------------------------------------------------
// GELU with the exact erf, as candle's `gelu_erf`.

struct GeluOp;

#[inline(always)]
fn gelu(v: f32) -> f32 {
    // candle's f32 `gelu_erf` formula, with the vectorisable erf (within 1.5e-7 of libm's).
    (math::erf(v * std::f32::consts::FRAC_1_SQRT_2) + 1.) * 0.5 * v
}

#[inline(always)]
fn gelu_grad(v: f32) -> f32 {
    // d/dx gelu_erf(x) = 0.5 + 0.398942 e^(-x²/2) x + 0.5 erf(x/√2) (candle's constants).
    0.5 + 0.398942 * math::exp(-0.5 * v * v) * v + 0.5 * math::erf(v * std::f32::consts::FRAC_1_SQRT_2)
}

math::simd_kernel! {
    fn gelu_slice(dst: &mut [f32], x: &[f32]) {
        for (d, &v) in dst.iter_mut().zip(x) {
            *d = gelu(v);
        }
    }
}

math::simd_kernel! {
    fn gelu_grad_slice(dst: &mut [f32], x: &[f32], g: &[f32]) {
        for ((d, &v), &gv) in dst.iter_mut().zip(x).zip(g) {
            *d = gv * gelu_grad(v);
        }
    }
}

const ELEM_CHUNK: usize = 4096;

impl CustomOp1 for GeluOp {
    fn name(&self) -> &'static str {
        "augur-gelu"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = slice(s, l, "gelu")?;
        let mut out = vec![0f32; x.len()];
        let o = Out(out.as_mut_ptr());
        par_rows(x.len().div_ceil(ELEM_CHUNK), ELEM_CHUNK, |c| {
            let r = c.start * ELEM_CHUNK..(c.end * ELEM_CHUNK).min(x.len());
            let dst = unsafe { o.slice(r.clone()) };
            gelu_slice(dst, &x[r]);
        });
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(&grad.contiguous()?, &GeluBwd)?))
    }
}

struct GeluBwd;

impl CustomOp2 for GeluBwd {
    fn name(&self) -> &'static str {
        "augur-gelu-bwd"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, g) = (slice(s1, l1, "gelu bwd")?, slice(s2, l2, "gelu bwd")?);
        let mut out = vec![0f32; x.len()];
        let o = Out(out.as_mut_ptr());
        par_rows(x.len().div_ceil(ELEM_CHUNK), ELEM_CHUNK, |c| {
            let r = c.start * ELEM_CHUNK..(c.end * ELEM_CHUNK).min(x.len());
            let dst = unsafe { o.slice(r.clone()) };
            gelu_grad_slice(dst, &x[r.clone()], &g[r]);
        });
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// `gelu_erf(x)` (`x` f32 on the CPU).
pub(crate) fn gelu_erf(x: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op1(GeluOp)
}

// ---------------------------------------------------------------------------------------------
// softmax(scores · scale + mask) over the last dimension.

struct SoftmaxOp {
    scale: f32,
}

/// Where row `r` of a `[d0, d1, d2, t]` tensor starts in a (possibly broadcast) rank-4 layout.
#[inline]
fn row_offset(r: usize, dims: &[usize], start: usize, stride: &[usize]) -> usize {
    let q = r % dims[2];
    let h = (r / dims[2]) % dims[1];
    let b = r / (dims[2] * dims[1]);
    start + b * stride[0] + h * stride[1] + q * stride[2]
}

fn softmax_rows(s: &[f32], t: usize, scale: f32, mask: Option<(&[f32], &Layout)>) -> Vec<f32> {
    let rows = s.len() / t;
    let mut out = vec![0f32; s.len()];
    let o = Out(out.as_mut_ptr());
    par_rows(rows, t, |r| {
        let dst = unsafe { o.slice(r.start * t..r.end * t) };
        for (i, (src, dst)) in s[r.start * t..r.end * t].chunks_exact(t).zip(dst.chunks_exact_mut(t)).enumerate() {
            match mask {
                Some((m, ml)) => {
                    let (dims, st) = (ml.dims(), ml.stride());
                    let off = row_offset(r.start + i, dims, ml.start_offset(), st);
                    for j in 0..t {
                        dst[j] = src[j] * scale + m[off + j * st[3]];
                    }
                }
                None => {
                    for j in 0..t {
                        dst[j] = src[j] * scale;
                    }
                }
            }
            let max = dst.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mut sum = 0f32;
            for v in dst.iter_mut() {
                *v = (*v - max).exp();
                sum += *v;
            }
            for v in dst.iter_mut() {
                *v /= sum;
            }
        }
    });
    out
}

impl CustomOp1 for SoftmaxOp {
    fn name(&self) -> &'static str {
        "augur-softmax"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = slice(s, l, "softmax")?;
        let t = l.dims().last().copied().unwrap_or(1).max(1);
        Ok((CpuStorage::F32(softmax_rows(x, t, self.scale, None)), l.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(res.apply_op2_no_bwd(&grad.contiguous()?, &SoftmaxBwd { scale: self.scale })?))
    }
}

impl CustomOp2 for SoftmaxOp {
    fn name(&self) -> &'static str {
        "augur-masked-softmax"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = slice(s1, l1, "softmax")?;
        let t = l1.dims().last().copied().unwrap_or(1).max(1);
        if l2.dims().len() != 4 || l2.dims() != l1.dims() {
            candle_core::bail!("fused softmax: mask must be broadcast to the scores' rank-4 shape");
        }
        let m = s2.as_slice::<f32>()?;
        Ok((CpuStorage::F32(softmax_rows(x, t, self.scale, Some((m, l2)))), l1.shape().clone()))
    }

    fn bwd(&self, _a: &Tensor, _m: &Tensor, res: &Tensor, grad: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>)> {
        // Masks are constants: no gradient flows into them.
        Ok((Some(res.apply_op2_no_bwd(&grad.contiguous()?, &SoftmaxBwd { scale: self.scale })?), None))
    }
}

/// `scale · p ⊙ (g − Σ g⊙p)` per row, from `(p, g)`.
struct SoftmaxBwd {
    scale: f32,
}

impl CustomOp2 for SoftmaxBwd {
    fn name(&self) -> &'static str {
        "augur-softmax-bwd"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (p, g) = (slice(s1, l1, "softmax bwd")?, slice(s2, l2, "softmax bwd")?);
        let t = l1.dims().last().copied().unwrap_or(1).max(1);
        let rows = p.len() / t;
        let mut out = vec![0f32; p.len()];
        let o = Out(out.as_mut_ptr());
        par_rows(rows, t, |r| {
            let dst = unsafe { o.slice(r.start * t..r.end * t) };
            let span = r.start * t..r.end * t;
            for ((pr, gr), dr) in
                p[span.clone()].chunks_exact(t).zip(g[span].chunks_exact(t)).zip(dst.chunks_exact_mut(t))
            {
                let dot: f32 = pr.iter().zip(gr).map(|(a, b)| a * b).sum();
                for j in 0..t {
                    dr[j] = self.scale * pr[j] * (gr[j] - dot);
                }
            }
        });
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// `softmax(scores · scale + mask)` over the last dimension; `scores` `[B, H, T, T]` f32 on the
/// CPU, `mask` additive and broadcastable to it.
pub(crate) fn scaled_masked_softmax(scores: &Tensor, mask: Option<&Tensor>, scale: f64) -> Result<Tensor> {
    let op = SoftmaxOp { scale: scale as f32 };
    let s = scores.contiguous()?;
    match mask {
        Some(m) => s.apply_op2(&m.to_dtype(DType::F32)?.broadcast_as(s.shape())?, op),
        None => s.apply_op1(op),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{D, Device, Var};

    fn close(a: &Tensor, b: &Tensor, tol: f32) {
        let (a, b) =
            (a.flatten_all().unwrap().to_vec1::<f32>().unwrap(), b.flatten_all().unwrap().to_vec1::<f32>().unwrap());
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!((x - y).abs() <= tol * (1.0 + y.abs()), "element {i}: fused {x} vs composed {y}");
        }
    }

    /// Forward values and gradients of `fused` and `composed` agree for a random input.
    fn check(shape: &[usize], fused: impl Fn(&Tensor) -> Tensor, composed: impl Fn(&Tensor) -> Tensor) {
        let dev = Device::Cpu;
        let x = Var::from_tensor(&(Tensor::randn(0f32, 1.0, shape, &dev).unwrap() * 2.0).unwrap()).unwrap();
        let (yf, yc) = (fused(x.as_tensor()), composed(x.as_tensor()));
        assert_eq!(yf.dims(), yc.dims());
        let w = Tensor::randn(0f32, 1.0, yf.shape(), &dev).unwrap();
        close(&yf, &yc, 1e-5);
        let gf = (yf * &w).unwrap().sum_all().unwrap().backward().unwrap();
        let gc = (yc * &w).unwrap().sum_all().unwrap().backward().unwrap();
        close(gf.get(x.as_tensor()).unwrap(), gc.get(x.as_tensor()).unwrap(), 1e-4);
    }

    #[test]
    fn layer_norm_matches_the_composed_version_with_gradients() {
        let dev = Device::Cpu;
        let w = Var::from_tensor(&Tensor::randn(1f32, 0.3, 48, &dev).unwrap()).unwrap();
        let b = Var::from_tensor(&Tensor::randn(0f32, 0.3, 48, &dev).unwrap()).unwrap();
        let composed = |x: &Tensor| {
            let mean = x.mean_keepdim(D::Minus1).unwrap();
            let xc = x.broadcast_sub(&mean).unwrap();
            let var = xc.sqr().unwrap().mean_keepdim(D::Minus1).unwrap();
            let xn = xc.broadcast_div(&(var + 1e-5).unwrap().sqrt().unwrap()).unwrap();
            xn.broadcast_mul(w.as_tensor()).unwrap().broadcast_add(b.as_tensor()).unwrap()
        };
        let fused = |x: &Tensor| layer_norm(x, w.as_tensor(), b.as_tensor(), 1e-5).unwrap();
        // 300 rows: several reduction blocks and (with ≥ 2 threads) the parallel path.
        check(&[3, 100, 48], fused, composed);
        let x = Tensor::randn(0f32, 1.0, (300, 48), &dev).unwrap();
        let g = Tensor::randn(0f32, 1.0, (300, 48), &dev).unwrap();
        let gf = (fused(&x) * &g).unwrap().sum_all().unwrap().backward().unwrap();
        let gc = (composed(&x) * &g).unwrap().sum_all().unwrap().backward().unwrap();
        for v in [&w, &b] {
            close(gf.get(v.as_tensor()).unwrap(), gc.get(v.as_tensor()).unwrap(), 1e-4);
        }
    }

    #[test]
    fn linear_matches_candle_nn_with_gradients() {
        // 3 × 700 rows: several column-sum blocks and (with ≥ 2 threads) the parallel path; and
        // width-1 layers (DT_R's return embedding takes one value per token), where a BLAS call
        // with a leading dimension of 1 was refused.
        for (out_dim, in_dim) in [(24, 40), (24, 1), (1, 40), (1, 1)] {
            linear_case(out_dim, in_dim);
        }
    }

    fn linear_case(out_dim: usize, in_dim: usize) {
        use candle_core::Module;
        let dev = Device::Cpu;
        let w = Var::from_tensor(&Tensor::randn(0f32, 0.3, (out_dim, in_dim), &dev).unwrap()).unwrap();
        let b = Var::from_tensor(&Tensor::randn(0f32, 0.3, out_dim, &dev).unwrap()).unwrap();
        let lin = candle_nn::Linear::new(w.as_tensor().clone(), Some(b.as_tensor().clone()));
        let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (3, 700, in_dim), &dev).unwrap()).unwrap();
        let g = Tensor::randn(0f32, 1.0, (3, 700, out_dim), &dev).unwrap();
        let (yf, yc) = (linear(&lin, x.as_tensor()).unwrap(), lin.forward(x.as_tensor()).unwrap());
        assert_eq!(yf.dims(), yc.dims());
        // The fused op starts from the bias and accumulates x Wᵀ: one rounding order apart.
        close(&yf, &yc, 1e-6);
        let gf = (yf * &g).unwrap().sum_all().unwrap().backward().unwrap();
        let gc = (yc * &g).unwrap().sum_all().unwrap().backward().unwrap();
        for v in [&x, &w, &b] {
            close(gf.get(v.as_tensor()).unwrap(), gc.get(v.as_tensor()).unwrap(), 1e-4);
        }
    }

    #[test]
    fn head_split_and_merge_match_reshape_transpose_with_gradients() {
        for heads in [1, 4] {
            let composed_split = |x: &Tensor| {
                x.reshape((3, 7, heads, 32 / heads)).unwrap().transpose(1, 2).unwrap().contiguous().unwrap()
            };
            check(&[3, 7, 32], |x| split_heads(x, heads).unwrap(), composed_split);
            let composed_merge =
                |x: &Tensor| x.transpose(1, 2).unwrap().contiguous().unwrap().reshape((3, 7, 32)).unwrap();
            check(&[3, heads, 7, 32 / heads], |x| merge_heads(x).unwrap(), composed_merge);
        }
    }

    #[test]
    fn batched_matmul_matches_candle_with_gradients() {
        let dev = Device::Cpu;
        for transpose_b in [false, true] {
            let a = Var::from_tensor(&Tensor::randn(0f32, 1.0, (3, 2, 9, 16), &dev).unwrap()).unwrap();
            let bshape = if transpose_b { (3, 2, 9, 16) } else { (3, 2, 16, 9) };
            let b = Var::from_tensor(&Tensor::randn(0f32, 1.0, bshape, &dev).unwrap()).unwrap();
            let yf = batched_matmul(a.as_tensor(), b.as_tensor(), transpose_b).unwrap();
            let yc = if transpose_b {
                a.as_tensor().matmul(&b.as_tensor().t().unwrap()).unwrap()
            } else {
                a.as_tensor().matmul(b.as_tensor()).unwrap()
            };
            assert_eq!(yf.dims(), yc.dims());
            close(&yf, &yc, 1e-5);
            let w = Tensor::randn(0f32, 1.0, yf.shape(), &dev).unwrap();
            let gf = (yf * &w).unwrap().sum_all().unwrap().backward().unwrap();
            let gc = (yc * &w).unwrap().sum_all().unwrap().backward().unwrap();
            for v in [&a, &b] {
                close(gf.get(v.as_tensor()).unwrap(), gc.get(v.as_tensor()).unwrap(), 1e-4);
            }
        }
    }

    #[test]
    fn gelu_matches_candle_with_gradients() {
        check(&[7, 5000], |x| gelu_erf(x).unwrap(), |x| x.gelu_erf().unwrap());
    }

    #[test]
    fn masked_softmax_matches_the_composed_version_with_gradients() {
        let dev = Device::Cpu;
        let (b, h, t) = (3, 2, 9);
        let causal = crate::attention::causal_mask(t, &dev).unwrap();
        let keep =
            Tensor::new(&[[1f32, 1., 0., 1., 1., 1., 1., 0., 1.], [1.; 9], [0., 1., 1., 1., 1., 1., 1., 1., 1.]], &dev)
                .unwrap();
        let pad = crate::attention::key_padding_mask(&keep).unwrap();
        let both = causal.broadcast_add(&pad).unwrap();
        for mask in [None, Some(&causal), Some(&pad), Some(&both)] {
            let composed = |x: &Tensor| {
                let mut s = (x * 0.125).unwrap();
                if let Some(m) = mask {
                    s = s.broadcast_add(m).unwrap();
                }
                candle_nn::ops::softmax(&s, D::Minus1).unwrap()
            };
            check(&[b, h, t, t], |x| scaled_masked_softmax(x, mask, 0.125).unwrap(), composed);
        }
    }
}

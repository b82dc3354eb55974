//! Linear layers `y = x Wᵀ + b` as one graph node, forward and backward.
//!
//! candle's composed version records a reshape, a transpose of `W`, a matmul, the bias add and a
//! reshape back, and its backward pass accumulates a full-size gradient (a zeroed allocation plus
//! an add) into every one of them. Here the forward is one gemm that starts from the bias rows,
//! and the backward is two gemms and a column sum, straight from the input tensors. The matmuls
//! go through OpenBLAS when it is available ([`super::blas`]), else the `gemm` crate candle uses,
//! with candle's thread count either way.

use super::{Out, par_rows, slice};
use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};

/// A row-major `rows × cols` operand (or its transpose) for [`gemm_into`].
#[derive(Clone, Copy)]
struct Operand<'a> {
    data: &'a [f32],
    /// Strides of the logical matrix: `(row stride, column stride)`.
    rs: usize,
    cs: usize,
    /// Whether the logical matrix is the transpose of the stored one. Said explicitly: with one
    /// stored column both strides are 1, and guessing from them gave BLAS a leading dimension of
    /// 1 for a wide matrix (refused, "parameter number 8").
    transposed: bool,
}

impl<'a> Operand<'a> {
    /// A row-major matrix with `cols` columns.
    fn rows(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: cols, cs: 1, transposed: false }
    }
    /// The transpose of a row-major matrix with `cols` columns.
    fn transposed(data: &'a [f32], cols: usize) -> Self {
        Self { data, rs: 1, cs: cols, transposed: true }
    }
    /// The same operand in CBLAS terms (row-major storage, maybe transposed); the leading
    /// dimension is the stored matrix's column count.
    fn as_blas(self) -> super::blas::Mat<'a> {
        if self.transposed {
            super::blas::Mat { data: self.data, ld: self.cs, transposed: true }
        } else {
            super::blas::Mat { data: self.data, ld: self.rs, transposed: false }
        }
    }
}

/// `dst[m×n] (+)= lhs[m×k] · rhs[k×n]`, `dst` row-major. With `accumulate` the product is added to
/// what `dst` holds; otherwise `dst` is overwritten (it may then be uninitialised memory).
///
/// # Safety
/// `dst` must point to `m·n` writable floats (initialised when `accumulate`), and the operands
/// must cover their `m×k` / `k×n` index ranges.
unsafe fn gemm_into(m: usize, n: usize, k: usize, dst: *mut f32, accumulate: bool, lhs: Operand, rhs: Operand) {
    if let Some(blas) = super::blas::get() {
        // SAFETY: as for this function.
        unsafe { blas.sgemm(m, n, k, dst, accumulate, lhs.as_blas(), rhs.as_blas()) };
        return;
    }
    let threads = candle_core::utils::get_num_threads();
    let par = if threads > 1 { gemm::Parallelism::Rayon(threads) } else { gemm::Parallelism::None };
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        )
    }
}

/// A fresh `m × n` result of `lhs · rhs` (no zero fill: the gemm writes every element).
fn product(m: usize, n: usize, k: usize, lhs: Operand, rhs: Operand) -> Vec<f32> {
    let mut out = Vec::with_capacity(m * n);
    if k == 0 {
        out.resize(m * n, 0.0);
        return out;
    }
    // SAFETY: capacity m·n, fully written by the non-accumulating gemm before `set_len`.
    unsafe {
        gemm_into(m, n, k, out.as_mut_ptr(), false, lhs, rhs);
        out.set_len(m * n);
    }
    out
}

fn check_dims(x: usize, w: &Layout, b: usize) -> Result<(usize, usize, usize)> {
    let (out, inp) = match w.dims() {
        [o, i] => (*o, *i),
        d => candle_core::bail!("fused linear: weight must be [out, in], got {d:?}"),
    };
    if inp == 0 || !x.is_multiple_of(inp) || b != out {
        candle_core::bail!("fused linear: {x} inputs are not rows of {inp}, or bias {b} ≠ {out} outputs");
    }
    Ok((x / inp, inp, out))
}

/// `(x [.., in], W [out, in], b [out]) → x Wᵀ + b [.., out]`.
struct LinearOp;

impl CustomOp3 for LinearOp {
    fn name(&self) -> &'static str {
        "augur-linear"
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
        let (x, w, b) = (slice(s1, l1, "linear")?, slice(s2, l2, "linear")?, slice(s3, l3, "linear")?);
        let (rows, inp, out) = check_dims(x.len(), l2, b.len())?;
        // Start from the bias rows, then accumulate x Wᵀ on top.
        let mut y = vec![0f32; rows * out];
        let o = Out(y.as_mut_ptr());
        par_rows(rows, out, |r| {
            let dst = unsafe { o.slice(r.start * out..r.end * out) };
            for row in dst.chunks_exact_mut(out) {
                row.copy_from_slice(b);
            }
        });
        // SAFETY: y holds rows·out initialised floats; x is rows×in, W is out×in.
        unsafe { gemm_into(rows, out, inp, y.as_mut_ptr(), true, Operand::rows(x, inp), Operand::transposed(w, inp)) };
        let mut dims = l1.dims().to_vec();
        *dims.last_mut().expect("rank ≥ 1") = out;
        Ok((CpuStorage::F32(y), Shape::from(dims)))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let g = grad.contiguous()?;
        let dx = g.apply_op2_no_bwd(w, &InputGrad)?.reshape(x.shape())?;
        let dw = g.apply_op2_no_bwd(x, &WeightGrad { inp: w.dim(1)? })?;
        let db = g.apply_op1_no_bwd(&ColumnSum { n: b.elem_count() })?.reshape(b.shape())?;
        Ok((Some(dx), Some(dw), Some(db)))
    }
}

/// `(g [rows, out], W [out, in]) → g W [rows, in]`.
struct InputGrad;

impl CustomOp2 for InputGrad {
    fn name(&self) -> &'static str {
        "augur-linear-dx"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (g, w) = (slice(s1, l1, "linear dx")?, slice(s2, l2, "linear dx")?);
        let (out, inp) = l2.shape().dims2()?;
        let rows = g.len() / out.max(1);
        let dx = product(rows, inp, out, Operand::rows(g, out), Operand::rows(w, inp));
        Ok((CpuStorage::F32(dx), Shape::from((rows, inp))))
    }
}

/// `(g [rows, out], x [rows, in]) → gᵀ x [out, in]`.
struct WeightGrad {
    inp: usize,
}

impl CustomOp2 for WeightGrad {
    fn name(&self) -> &'static str {
        "augur-linear-dw"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (g, x) = (slice(s1, l1, "linear dw")?, slice(s2, l2, "linear dw")?);
        let inp = self.inp;
        let rows = x.len() / inp.max(1);
        let out = g.len() / rows.max(1);
        let dw = product(out, inp, rows, Operand::transposed(g, out), Operand::rows(x, inp));
        Ok((CpuStorage::F32(dw), Shape::from((out, inp))))
    }
}

/// Rows per block of [`ColumnSum`] (a constant, so the summation order does not depend on the
/// number of threads).
const COL_BLOCK: usize = 64;

/// Sums a contiguous `[rows, n]` tensor over its rows: `[n]`.
struct ColumnSum {
    n: usize,
}

impl CustomOp1 for ColumnSum {
    fn name(&self) -> &'static str {
        "augur-column-sum"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let g = slice(s, l, "column sum")?;
        let n = self.n;
        let rows = g.len() / n.max(1);
        let blocks = rows.div_ceil(COL_BLOCK);
        let mut partial = vec![0f32; blocks * n];
        let p = Out(partial.as_mut_ptr());
        par_rows(blocks, COL_BLOCK * n, |br| {
            for blk in br {
                let acc = unsafe { p.slice(blk * n..(blk + 1) * n) };
                let r = blk * COL_BLOCK..((blk + 1) * COL_BLOCK).min(rows);
                for row in g[r.start * n..r.end * n].chunks_exact(n) {
                    for j in 0..n {
                        acc[j] += row[j];
                    }
                }
            }
        });
        let mut out = vec![0f32; n];
        for blk in partial.chunks_exact(n) {
            for j in 0..n {
                out[j] += blk[j];
            }
        }
        Ok((CpuStorage::F32(out), Shape::from(n)))
    }
}

/// `x Wᵀ + b` for a [`candle_nn::Linear`], as its `forward` computes it, as one fused node for
/// contiguous f32 inputs on the CPU (anything else goes through `forward` itself).
pub fn linear(l: &candle_nn::Linear, x: &Tensor) -> Result<Tensor> {
    use candle_core::Module;
    let w = l.weight();
    match l.bias() {
        Some(b)
            if super::usable(x)
                && super::usable(w)
                && super::usable(b)
                && x.rank() >= 2
                && w.is_contiguous()
                && b.is_contiguous() =>
        {
            x.contiguous()?.apply_op3(w, b, LinearOp)
        }
        _ => l.forward(x),
    }
}

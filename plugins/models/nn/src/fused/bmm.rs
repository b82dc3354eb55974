//! Batched matmul `C[i] = op(A[i]) · op(B[i])` (op = identity or transpose) as one graph node,
//! for attention's `q kᵀ` and `p v`.
//!
//! candle runs a batched matmul as one multi-threaded gemm call per batch item, each far too
//! small to be worth splitting (30 × 30 × 256 in the policy), and it needs a transposed copy node
//! for `kᵀ`. Here each item is one single-threaded call and the items are spread over candle's
//! workers; transposes are just flags, forward and backward.

use super::blas;
use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

#[derive(Clone, Copy)]
struct BatchedMatmul {
    /// Use `A[i]ᵀ` / `B[i]ᵀ`.
    ta: bool,
    tb: bool,
}

/// A raw output pointer shared by the workers (each writes its own batch items).
#[derive(Clone, Copy)]
struct OutPtr(*mut f32);
unsafe impl Send for OutPtr {}
unsafe impl Sync for OutPtr {}

impl OutPtr {
    fn at(self, offset: usize) -> *mut f32 {
        // SAFETY: callers stay inside the allocation.
        unsafe { self.0.add(offset) }
    }
}

/// One single-threaded `m×n×k` product into `c` (row-major, `n` columns).
///
/// # Safety
/// `c` must have room for `m·n` floats; `a`/`b` hold the item's matrices with the given leading
/// dimensions.
#[allow(clippy::too_many_arguments)] // a BLAS-style call: sizes, pointers and leading dims
unsafe fn item(
    m: usize,
    n: usize,
    k: usize,
    c: *mut f32,
    a: &[f32],
    lda: usize,
    ta: bool,
    b: &[f32],
    ldb: usize,
    tb: bool,
) {
    if let Some(bl) = blas::get() {
        let ma = blas::Mat { data: a, ld: lda, transposed: ta };
        let mb = blas::Mat { data: b, ld: ldb, transposed: tb };
        return unsafe { bl.call(m, n, k, c, n, false, (a.as_ptr(), ma), (b.as_ptr(), mb)) };
    }
    // (row stride, column stride) of the logical matrices.
    let (a_rs, a_cs) = if ta { (1, lda) } else { (lda, 1) };
    let (b_rs, b_cs) = if tb { (1, ldb) } else { (ldb, 1) };
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c,
            1,
            n as isize,
            false,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs as isize,
            b_rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

impl CustomOp2 for BatchedMatmul {
    fn name(&self) -> &'static str {
        "augur-batched-matmul"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        let (a, b) = (super::slice(s1, l1, "batched matmul")?, super::slice(s2, l2, "batched matmul")?);
        let (da, db) = (l1.dims(), l2.dims());
        let r = da.len();
        if r < 3 || db.len() != r || da[..r - 2] != db[..r - 2] {
            candle_core::bail!("fused batched matmul: shapes {da:?} and {db:?} do not share batch dims");
        }
        let (ar, ac, br, bc) = (da[r - 2], da[r - 1], db[r - 2], db[r - 1]);
        let (m, k) = if self.ta { (ac, ar) } else { (ar, ac) };
        let (k2, n) = if self.tb { (bc, br) } else { (br, bc) };
        if k != k2 {
            candle_core::bail!(
                "fused batched matmul: inner sizes differ ({da:?} × {db:?}, transposes {}/{})",
                self.ta,
                self.tb
            );
        }
        let batch: usize = da[..r - 2].iter().product();
        let mut out: Vec<f32> = Vec::with_capacity(batch * m * n);
        let o = OutPtr(out.as_mut_ptr());
        let (sa, sb) = (ar * ac, br * bc);
        let run = |items: std::ops::Range<usize>| {
            for i in items {
                // SAFETY: item i writes only its own m·n block of `out`.
                unsafe {
                    item(
                        m,
                        n,
                        k,
                        o.at(i * m * n),
                        &a[i * sa..(i + 1) * sa],
                        ac,
                        self.ta,
                        &b[i * sb..(i + 1) * sb],
                        bc,
                        self.tb,
                    )
                };
            }
        };
        if k == 0 {
            out.resize(batch * m * n, 0.0);
        } else {
            if batch > 1 && crate::pool::threads() > 1 {
                crate::pool::execute_chunked(batch, run);
            } else {
                run(0..batch);
            }
            // SAFETY: every block was fully written by a non-accumulating product.
            unsafe { out.set_len(batch * m * n) };
        }
        let mut dims = da[..r - 2].to_vec();
        dims.extend([m, n]);
        Ok((CpuStorage::F32(out), Shape::from(dims)))
    }

    fn bwd(&self, a: &Tensor, b: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let g = grad.contiguous()?;
        let op = |ta, tb| BatchedMatmul { ta, tb };
        // C = op(A)·op(B); the gradients in each case, written as products of the stored tensors.
        let (dgrad_a, dgrad_b) = match (self.ta, self.tb) {
            (false, false) => (g.apply_op2_no_bwd(b, &op(false, true))?, a.apply_op2_no_bwd(&g, &op(true, false))?),
            (false, true) => (g.apply_op2_no_bwd(b, &op(false, false))?, g.apply_op2_no_bwd(a, &op(true, false))?),
            (true, false) => (b.apply_op2_no_bwd(&g, &op(false, true))?, a.apply_op2_no_bwd(&g, &op(false, false))?),
            (true, true) => (b.apply_op2_no_bwd(&g, &op(true, true))?, g.apply_op2_no_bwd(a, &op(true, true))?),
        };
        Ok((Some(dgrad_a), Some(dgrad_b)))
    }
}

/// `a · bᵀ` (when `transpose_b`) or `a · b` over the leading batch dims, f32 on the CPU
/// (elsewhere: candle's matmul).
pub(crate) fn batched_matmul(a: &Tensor, b: &Tensor, transpose_b: bool) -> Result<Tensor> {
    if super::usable(a) && super::usable(b) && a.rank() >= 3 {
        return a.contiguous()?.apply_op2(&b.contiguous()?, BatchedMatmul { ta: false, tb: transpose_b });
    }
    if transpose_b { a.matmul(&b.t()?.contiguous()?) } else { a.matmul(b) }
}

//! An optional BLAS (OpenBLAS) for the fused linear layer's matmuls.
//!
//! The `gemm` crate candle uses reaches ~110–140 GFLOP/s on this project's CPU (2 threads) for
//! the transformer's shapes; OpenBLAS's sgemm ~150–210. `plugins/vendor/vendor.sh` vendors the
//! `scipy-openblas32` wheel's library, and the first matmul loads it at run time:
//!
//! - `AUGUR_BLAS=off` disables it (the `gemm` crate is used, as without the library);
//! - `AUGUR_BLAS=/path/to/lib.so` loads another library exporting `scipy_cblas_sgemm` or
//!   `cblas_sgemm`;
//! - otherwise the vendored file is tried (its path is fixed at build time); if it is missing,
//!   the `gemm` crate is used.
//!
//! The handle is loaded once per process and never unloaded (the library keeps its own threads).
//! Results are row-local either way, so causality and masking stay bit-exact.

use std::ffi::c_int;
use std::sync::OnceLock;

const ROW_MAJOR: c_int = 101;
const NO_TRANS: c_int = 111;
const TRANS: c_int = 112;

type Sgemm = unsafe extern "C" fn(
    order: c_int,
    trans_a: c_int,
    trans_b: c_int,
    m: c_int,
    n: c_int,
    k: c_int,
    alpha: f32,
    a: *const f32,
    lda: c_int,
    b: *const f32,
    ldb: c_int,
    beta: f32,
    c: *mut f32,
    ldc: c_int,
);
type SetThreads = unsafe extern "C" fn(n: c_int);

/// Where `vendor.sh` puts the library, relative to this crate.
const VENDORED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../vendor/openblas/libscipy_openblas.so");

pub(super) struct Blas {
    sgemm: Sgemm,
    /// Keeps the library mapped for the life of the process.
    _lib: libloading::Library,
    /// Where it came from (for `describe`-style reporting).
    pub path: String,
}

/// A row-major matrix operand: its data, leading dimension and whether it is used transposed.
#[derive(Clone, Copy)]
pub(super) struct Mat<'a> {
    pub data: &'a [f32],
    pub ld: usize,
    pub transposed: bool,
}

/// Below this many multiply-adds a matmul runs as one call (splitting costs more than it saves).
const SPLIT_MIN_MACS: usize = 1 << 20;

impl Blas {
    fn open(path: &str) -> Result<Self, String> {
        // SAFETY: loading a BLAS runs its initialisers (thread pool setup), nothing else.
        let lib = unsafe { libloading::Library::new(path) }.map_err(|e| format!("{path}: {e}"))?;
        // SAFETY: the symbols have the standard CBLAS / OpenBLAS signatures.
        unsafe {
            let sgemm = lib
                .get::<Sgemm>(b"scipy_cblas_sgemm\0")
                .or_else(|_| lib.get::<Sgemm>(b"cblas_sgemm\0"))
                .map_err(|e| format!("{path}: no cblas_sgemm: {e}"))?;
            let sgemm = *sgemm;
            // One BLAS thread per call: the calls are split over augur-nn's worker pools
            // instead, because OpenBLAS's spinning pool next to candle's and rayon's pools
            // oversubscribes a small machine (4× slower policy steps on 2 cores when it ran
            // its own threads).
            if let Ok(set) = lib
                .get::<SetThreads>(b"scipy_openblas_set_num_threads\0")
                .or_else(|_| lib.get::<SetThreads>(b"openblas_set_num_threads\0"))
            {
                set(1);
            }
            Ok(Self { sgemm, _lib: lib, path: path.to_string() })
        }
    }

    /// One single-threaded call: `c[m×n] (ldc) = a·b (+ c when accumulate)`.
    ///
    /// # Safety
    /// `c` must cover `m` rows of `ldc` floats (initialised when `accumulate`); `a`/`b` start at
    /// their first element and cover their matrices.
    #[allow(clippy::too_many_arguments)] // the CBLAS call's own arguments
    pub(super) unsafe fn call(
        &self,
        m: usize,
        n: usize,
        k: usize,
        c: *mut f32,
        ldc: usize,
        accumulate: bool,
        a: (*const f32, Mat),
        b: (*const f32, Mat),
    ) {
        let t = |x: &Mat| if x.transposed { TRANS } else { NO_TRANS };
        unsafe {
            (self.sgemm)(
                ROW_MAJOR,
                t(&a.1),
                t(&b.1),
                m as c_int,
                n as c_int,
                k as c_int,
                1.0,
                a.0,
                a.1.ld as c_int,
                b.0,
                b.1.ld as c_int,
                if accumulate { 1.0 } else { 0.0 },
                c,
                ldc as c_int,
            )
        }
    }

    /// `c[m×n] = a·b (+ c when accumulate)`, `c` row-major with `n` columns, split into one
    /// block of rows (or columns, whichever is longer) per thread of the caller's pool.
    ///
    /// # Safety
    /// `c` must point to `m·n` floats (initialised when `accumulate`); `a`, `b` must cover their
    /// matrices.
    #[allow(clippy::too_many_arguments)] // the BLAS sgemm signature
    pub(super) unsafe fn sgemm(&self, m: usize, n: usize, k: usize, c: *mut f32, accumulate: bool, a: Mat, b: Mat) {
        let parts = crate::pool::threads();
        let (ap, bp) = (a.data.as_ptr(), b.data.as_ptr());
        if parts == 1 || m * n * k < SPLIT_MIN_MACS || m.max(n) < 2 * parts {
            return unsafe { self.call(m, n, k, c, n, accumulate, (ap, a), (bp, b)) };
        }
        let c = SendPtr(c);
        let (ap, bp) = (SendPtr(ap as *mut f32), SendPtr(bp as *mut f32));
        let by_rows = m >= n;
        let len = if by_rows { m } else { n };
        // One item per part; whichever worker is free takes the next (and a nested call runs
        // inline instead of deadlocking).
        crate::pool::execute_chunked(parts, |items| {
            for part in items {
                let (lo, hi) = (len * part / parts, len * (part + 1) / parts);
                if lo >= hi {
                    continue;
                }
                // SAFETY: each participant writes its own rows/columns of c; the offsets stay inside
                // the operands (row i of a: i·ld, or column i when transposed; likewise for b).
                unsafe {
                    if by_rows {
                        let a_off = if a.transposed { lo } else { lo * a.ld };
                        self.call(
                            hi - lo,
                            n,
                            k,
                            c.get().add(lo * n),
                            n,
                            accumulate,
                            (ap.get().add(a_off), a),
                            (bp.get(), b),
                        );
                    } else {
                        let b_off = if b.transposed { lo * b.ld } else { lo };
                        self.call(
                            m,
                            hi - lo,
                            k,
                            c.get().add(lo),
                            n,
                            accumulate,
                            (ap.get(), a),
                            (bp.get().add(b_off), b),
                        );
                    }
                }
            }
        });
    }
}

/// A raw pointer shared by the participants of one split matmul (each touches disjoint parts).
#[derive(Clone, Copy)]
struct SendPtr(*mut f32);
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}

impl SendPtr {
    fn get(self) -> *mut f32 {
        self.0
    }
}

/// The process's BLAS, if one is configured and loads; `None` means use the `gemm` crate.
pub(super) fn get() -> Option<&'static Blas> {
    static BLAS: OnceLock<Option<Blas>> = OnceLock::new();
    BLAS.get_or_init(|| {
        let choice = std::env::var("AUGUR_BLAS").unwrap_or_default();
        match choice.as_str() {
            "off" | "0" | "none" => None,
            "" => Blas::open(VENDORED).ok(),
            path => match Blas::open(path) {
                Ok(b) => Some(b),
                Err(e) => {
                    // An explicit choice that fails is worth a line on stderr; the run goes on.
                    eprintln!("augur-nn: AUGUR_BLAS: {e}; using the gemm crate");
                    None
                }
            },
        }
    })
    .as_ref()
}

/// Which matmul backend the fused linear layers use in this process.
pub fn backend() -> String {
    match get() {
        Some(b) => format!("openblas ({})", b.path),
        None => "gemm crate".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: &[f32], at: bool, b: &[f32], bt: bool) -> Vec<f32> {
        let ae = |i: usize, p: usize| if at { a[p * m + i] } else { a[i * k + p] };
        let be = |p: usize, j: usize| if bt { b[j * k + p] } else { b[p * n + j] };
        (0..m * n).map(|ij| (0..k).map(|p| ae(ij / n, p) as f64 * be(p, ij % n) as f64).sum::<f64>() as f32).collect()
    }

    /// The vendored library computes what a naive matmul does, for every transpose combination,
    /// both split directions (rows when m ≥ n, columns otherwise) and with accumulation.
    #[test]
    fn vendored_openblas_split_matmuls_match_a_naive_product() {
        let blas = Blas::open(VENDORED).unwrap_or_else(|e| panic!("run plugins/vendor/vendor.sh first: {e}"));
        let mut rng = augur_plugin::Rng::new(7);
        for (m, n, k) in [(300, 70, 64), (40, 300, 100), (5, 6, 7)] {
            for (at, bt) in [(false, false), (false, true), (true, false), (true, true)] {
                let a: Vec<f32> = (0..m * k).map(|_| rng.normal() as f32).collect();
                let b: Vec<f32> = (0..k * n).map(|_| rng.normal() as f32).collect();
                let ma = Mat { data: &a, ld: if at { m } else { k }, transposed: at };
                let mb = Mat { data: &b, ld: if bt { k } else { n }, transposed: bt };
                let want = naive(m, n, k, &a, at, &b, bt);
                let mut c = vec![f32::NAN; m * n];
                unsafe { blas.sgemm(m, n, k, c.as_mut_ptr(), false, ma, mb) };
                let mut acc = vec![1f32; m * n];
                unsafe { blas.sgemm(m, n, k, acc.as_mut_ptr(), true, ma, mb) };
                for i in 0..m * n {
                    assert!(
                        (c[i] - want[i]).abs() < 1e-3,
                        "{m}×{n}×{k} at={at} bt={bt} [{i}]: {} vs {}",
                        c[i],
                        want[i]
                    );
                    assert!((acc[i] - 1.0 - want[i]).abs() < 1e-3, "accumulate {m}×{n}×{k} [{i}]");
                }
            }
        }
    }
}

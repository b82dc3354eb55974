//! Branch-free `exp` and `erf` for f32 that the compiler can vectorise (libm's are scalar calls,
//! ~8% of a policy training step when GELU used them). Accuracy: `exp` within 2 ulp on its
//! range; `erf` within 1.5e-7 absolute everywhere (tested against libm below).
//!
//! [`simd_kernel!`] compiles a loop three times (AVX-512, AVX2+FMA, baseline x86-64) and picks
//! one at run time: the workspace builds for baseline x86-64, where these loops would only get
//! SSE2.

/// Defines `fn name(args)` whose body is compiled for AVX-512 and AVX2 as well as the baseline,
/// dispatching on the CPU's features at run time. The body must be safe code.
macro_rules! simd_kernel {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)] // kernels take their buffers and sizes as arguments
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn v4($($arg: $ty),*) { body($($arg),*) }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn v3($($arg: $ty),*) { body($($arg),*) }
                if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vl") {
                    // SAFETY: the CPU has the features `v4` is compiled for.
                    return unsafe { v4($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: as above, for `v3`.
                    return unsafe { v3($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
pub(crate) use simd_kernel;

const LOG2_E: f32 = std::f32::consts::LOG2_E;
// ln 2 split in two parts (Cody–Waite) so `x - n ln2` stays exact for |n| ≤ 128.
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `e^x` for finite `x`; the argument is clamped to [-87.3, 88.3], so tiny results flush to
/// ~1e-38 and huge ones saturate near 2e38.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.3, 88.3);
    // n = round(x log2 e) by the 1.5·2^23 trick: the sum's low mantissa bits hold n itself, so
    // no float → int conversion (which would not vectorise) is needed.
    let shifted = x * LOG2_E + ROUND_MAGIC;
    let n = shifted - ROUND_MAGIC;
    let n_int = (shifted.to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32);
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Taylor polynomial of e^r on |r| ≤ ln2/2 to degree 7 (truncation < 2e-9 relative).
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // 2^n from its exponent bits; n ∈ [-126, 127] after the clamp.
    p * f32::from_bits(((n_int + 127) as u32) << 23)
}

/// The error function, from the complementary-error-function fit of Numerical Recipes (§6.2,
/// Chebyshev-fitted, fractional error < 1.2e-7): erfc(z) = t·exp(−z² + P(t)), t = 1/(1 + z/2);
/// a Maclaurin series below |x| = 0.5.
#[inline(always)]
pub(crate) fn erf(x: f32) -> f32 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.265_512_2
        + t * (1.000_023_7
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_204 + t * (1.488_515_9 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * exp(-z * z + poly);
    // Near 0, 1 − erfc loses digits in f32; the Maclaurin series of erf is exact enough there
    // (truncation < 2e-8 for |x| < 0.5). Both are computed, so this stays a select.
    let x2 = x * x;
    let series = x
        * FRAC_2_SQRT_PI
        * (1.0
            + x2 * (-1.0 / 3.0 + x2 * (1.0 / 10.0 + x2 * (-1.0 / 42.0 + x2 * (1.0 / 216.0 + x2 * (-1.0 / 1320.0))))));
    if z < 0.5 { series } else { (1.0 - erfc).copysign(x) }
}

const FRAC_2_SQRT_PI: f32 = std::f32::consts::FRAC_2_SQRT_PI;

#[cfg(test)]
mod tests {
    #[test]
    fn exp_is_within_two_ulp_of_libm() {
        let mut worst = 0f32;
        let mut x = -87.0f32;
        while x < 88.2 {
            let (a, b) = (super::exp(x), x.exp());
            worst = worst.max((a - b).abs() / b);
            x += 0.0137;
        }
        assert!(worst < 2.5e-7, "worst relative error {worst}");
        assert!(super::exp(-200.0) < 1e-37 && super::exp(100.0) > 1e38 && super::exp(100.0).is_finite());
    }

    #[test]
    fn erf_is_within_1_5e_7_of_libm() {
        let mut worst = 0f64;
        let mut x = -6.0f32;
        while x < 6.0 {
            let (a, b) = (super::erf(x) as f64, libm_erf(x as f64));
            worst = worst.max((a - b).abs());
            x += 0.000_731;
        }
        assert!(worst < 1.5e-7, "worst absolute error {worst}");
        assert_eq!(super::erf(0.0), 0.0);
        assert_eq!(super::erf(9.0), 1.0);
        assert_eq!(super::erf(-9.0), -1.0);
    }

    /// Reference erf in f64 (candle's scalar implementation, accurate to f64 rounding).
    fn libm_erf(x: f64) -> f64 {
        candle_core::cpu::erf::erf_f64(x)
    }
}

//! Fixed sinusoidal positional encodings (base 10000), as `[n, dim]` tables.

use candle_core::{Device, Result, Tensor};
use serde::{Deserialize, Serialize};

/// Column layout of a sinusoidal table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeKind {
    /// `pe[p, 2i] = sin(p·ω_i)`, `pe[p, 2i+1] = cos(p·ω_i)`, `ω_i = 10000^(−2i/dim)`
    /// (the Transformer paper's layout; PCDT's encoder, plugins/models/pcdt/METHOD.md §6.1).
    Interleaved,
    /// `[sin(p·ω_0..ω_{h−1}) | cos(p·ω_0..ω_{h−1})]` with `h = dim/2`, `ω_i = 10000^(−i/h)`
    /// (the "timestep embedding" layout; PCDT's policy, plugins/models/pcdt/METHOD.md §6.7, usually scaled by 0.5).
    Halves,
}

/// The `[n, dim]` table for positions `0..n`, multiplied by `scale`.
pub fn sinusoidal(kind: PeKind, n: usize, dim: usize, scale: f64, device: &Device) -> Result<Tensor> {
    let mut out = vec![0f32; n * dim];
    for p in 0..n {
        let row = &mut out[p * dim..(p + 1) * dim];
        match kind {
            PeKind::Interleaved => {
                for (j, v) in row.iter_mut().enumerate() {
                    let i2 = (j / 2 * 2) as f64;
                    let angle = p as f64 / 10000f64.powf(i2 / dim as f64);
                    *v = (scale * if j % 2 == 0 { angle.sin() } else { angle.cos() }) as f32;
                }
            }
            PeKind::Halves => {
                let half = (dim / 2).max(1);
                for (j, v) in row.iter_mut().enumerate() {
                    let i = j % half;
                    let angle = p as f64 * (-(10000f64.ln()) * i as f64 / half as f64).exp();
                    // An odd last column (dim odd) stays 0.
                    *v = if j < half {
                        (scale * angle.sin()) as f32
                    } else if j < 2 * half {
                        (scale * angle.cos()) as f32
                    } else {
                        0.0
                    };
                }
            }
        }
    }
    Tensor::from_vec(out, (n, dim), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_match_their_formulas() {
        let d = 8;
        let t = sinusoidal(PeKind::Interleaved, 5, d, 1.0, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
        assert_eq!(t[0][0], 0.0);
        assert_eq!(t[0][1], 1.0);
        let w1 = 1.0 / 10000f64.powf(2.0 / d as f64);
        assert!((t[3][2] as f64 - (3.0 * w1).sin()).abs() < 1e-6);
        assert!((t[3][3] as f64 - (3.0 * w1).cos()).abs() < 1e-6);
        let h = sinusoidal(PeKind::Halves, 5, d, 0.5, &Device::Cpu).unwrap().to_vec2::<f32>().unwrap();
        let w1 = (-(10000f64.ln()) / 4.0).exp();
        assert!((h[3][1] as f64 - 0.5 * (3.0 * w1).sin()).abs() < 1e-6);
        assert!((h[3][5] as f64 - 0.5 * (3.0 * w1).cos()).abs() < 1e-6);
        assert_eq!(h[0][4], 0.5);
    }
}

//! A mixture-of-Gaussians action head's outputs: C diagonal Gaussians with tanh means,
//! state-dependent log-stds and softmax weights (robomimic's GMM policy, and mixture density
//! networks generally).
//!
//! Where the data continue in several ways from one state, a single Gaussian (or an MSE head)
//! puts its mean between the continuations and a cloned policy stalls there; the mixture keeps
//! each one, and [`GaussianMixture::mode`] commits to the most probable.

use candle_core::{D, Result, Tensor};

/// The mixture's log-stds are clamped to this range (the σ range SB3 / DT-style heads use).
pub const LOG_STD_RANGE: (f64, f64) = (-5.0, 2.0);

/// Raw head outputs per position for `components` Gaussians over `action_dim` dims: a mean, a
/// log-std and a weight logit each.
pub fn outputs(components: usize, action_dim: usize) -> usize {
    components * (2 * action_dim + 1)
}

/// The parts of a mixture head's output, over flattened leading positions.
pub struct GaussianMixture {
    /// tanh means [N, C, act].
    pub means: Tensor,
    /// clamped log-stds [N, C, act].
    pub log_std: Tensor,
    /// weight logits [N, C].
    pub logits: Tensor,
    /// The leading dims of the head output (`N` is their product).
    lead: Vec<usize>,
}

impl GaussianMixture {
    /// Splits a head output `[.., outputs(components, act)]` laid out as
    /// `[means (C·act) | log-stds (C·act) | logits (C)]`.
    pub fn split(out: &Tensor, components: usize) -> Result<Self> {
        let dims = out.dims();
        let (&width, lead) = dims.split_last().ok_or_else(|| candle_core::Error::Msg("empty head output".into()))?;
        let c = components;
        if c == 0 || !width.is_multiple_of(c) || (width / c).is_multiple_of(2) {
            candle_core::bail!("a head output of width {width} is not {c} components of (mean, log-std, logit)");
        }
        let a = (width / c - 1) / 2;
        let n = lead.iter().product::<usize>();
        let flat = out.reshape((n, width))?;
        Ok(Self {
            means: flat.narrow(1, 0, c * a)?.tanh()?.reshape((n, c, a))?,
            log_std: flat.narrow(1, c * a, c * a)?.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1)?.reshape((n, c, a))?,
            logits: flat.narrow(1, 2 * c * a, c)?.contiguous()?,
            lead: lead.to_vec(),
        })
    }

    fn unflatten(&self, t: Tensor, tail: &[usize]) -> Result<Tensor> {
        t.reshape([self.lead.as_slice(), tail].concat())
    }

    /// The mean of each position's most probable component, `[.., act]`.
    pub fn mode(&self) -> Result<Tensor> {
        let (n, _, a) = self.means.dims3()?;
        let best = self.logits.argmax_keepdim(D::Minus1)?.unsqueeze(2)?.broadcast_as((n, 1, a))?.contiguous()?;
        self.unflatten(self.means.gather(&best, 1)?.squeeze(1)?, &[a])
    }

    /// The mean of a component drawn by weight at each position, `[.., act]`; `uniforms` holds
    /// one U(0, 1) draw per position (robomimic's GMM acts this way, with its σ shrunk to ~0).
    pub fn sample_mean(&self, uniforms: &[f64]) -> Result<Tensor> {
        let (n, c, a) = self.means.dims3()?;
        if uniforms.len() != n {
            candle_core::bail!("{} uniform draws for {n} positions", uniforms.len());
        }
        let probs = candle_nn::ops::softmax_last_dim(&self.logits)?.to_vec2::<f32>()?;
        let picks: Vec<u32> = probs
            .iter()
            .zip(uniforms)
            .map(|(p, &u)| {
                let mut acc = 0.0;
                p.iter()
                    .position(|&w| {
                        acc += w as f64;
                        u < acc
                    })
                    .unwrap_or(c - 1) as u32
            })
            .collect();
        let idx = Tensor::from_vec(picks, (n, 1, 1), self.means.device())?.broadcast_as((n, 1, a))?.contiguous()?;
        self.unflatten(self.means.gather(&idx, 1)?.squeeze(1)?, &[a])
    }

    /// log Σ_c π_c N(a; μ_c, σ_c²) per position, `[..]`, for targets `[.., act]`.
    pub fn log_likelihood(&self, target: &Tensor) -> Result<Tensor> {
        let (n, _, a) = self.means.dims3()?;
        let target = target.reshape((n, 1, a))?;
        let z = self.means.broadcast_sub(&target)?.mul(&self.log_std.neg()?.exp()?)?;
        let log_norm = 0.5 * a as f64 * (2.0 * std::f64::consts::PI).ln();
        let log_p = ((z.sqr()?.sum(D::Minus1)? * -0.5)? - self.log_std.sum(D::Minus1)?)?.affine(1.0, -log_norm)?;
        let joint = (candle_nn::ops::log_softmax(&self.logits, D::Minus1)? + log_p)?; // [N, C]
        // log-sum-exp with the max taken out; detached, since it cancels exactly.
        let top = joint.max_keepdim(D::Minus1)?.detach();
        let ll = (joint.broadcast_sub(&top)?.exp()?.sum_keepdim(D::Minus1)?.log()? + top)?.squeeze(1)?;
        self.unflatten(ll, &[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    /// One component reduces to a diagonal Gaussian's log-density; two equal components with
    /// equal weights give the same value; the mode picks the heavier component's mean.
    #[test]
    fn mixture_density_and_mode_match_hand_computations() -> Result<()> {
        let dev = Device::Cpu;
        // One position, one component, act 2: means atanh-inverted, log-std 0.5 and -1.
        let (m, ls) = ([0.3f32, -0.6], [0.5f32, -1.0]);
        let raw = [m[0].atanh(), m[1].atanh(), ls[0], ls[1], 0.0];
        let one = GaussianMixture::split(&Tensor::new(&raw, &dev)?.reshape((1, 5))?, 1)?;
        let a = [0.1f32, -0.2];
        let want: f64 = (0..2)
            .map(|d| {
                let s = (ls[d] as f64).exp();
                -0.5 * ((a[d] - m[d]) as f64 / s).powi(2) - ls[d] as f64 - 0.5 * (2.0 * std::f64::consts::PI).ln()
            })
            .sum();
        let got = one.log_likelihood(&Tensor::new(&a, &dev)?.reshape((1, 2))?)?.to_vec1::<f32>()?[0] as f64;
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        let two_raw = [raw[0], raw[1], raw[0], raw[1], ls[0], ls[1], ls[0], ls[1], 0.3, 0.3];
        let two = GaussianMixture::split(&Tensor::new(&two_raw, &dev)?.reshape((1, 10))?, 2)?;
        let got2 = two.log_likelihood(&Tensor::new(&a, &dev)?.reshape((1, 2))?)?.to_vec1::<f32>()?[0] as f64;
        assert!((got2 - want).abs() < 1e-5, "{got2} vs {want}");
        // Leading dims [2, 1]; the second component is heavier at the second position.
        let mut rows = vec![];
        for heavy in [0.0f32, 2.0] {
            rows.extend([0.5f32, 0.5, -0.5, -0.5, 0.0, 0.0, 0.0, 0.0, 1.0, heavy]);
        }
        let mix = GaussianMixture::split(&Tensor::new(rows.as_slice(), &dev)?.reshape((2, 1, 10))?, 2)?;
        let mode = mix.mode()?;
        assert_eq!(mode.dims(), &[2, 1, 2]);
        let mode = mode.flatten_all()?.to_vec1::<f32>()?;
        let t = 0.5f32.tanh();
        assert_eq!(mode, vec![t, t, -t, -t]);
        // Sampling by weight: u below the first component's weight picks it, above picks the
        // second (weights softmax(1, 0) = 0.73 / 0.27 at the first position).
        let w0 = 1.0 / (1.0 + (-1.0f64).exp());
        let s = mix.sample_mean(&[w0 - 0.01, w0 + 0.01])?.flatten_all()?.to_vec1::<f32>()?;
        assert_eq!(s, vec![t, t, -t, -t]);
        let s = mix.sample_mean(&[w0 + 0.01, 0.99])?.flatten_all()?.to_vec1::<f32>()?;
        assert_eq!(s, vec![-t, -t, -t, -t]);
        assert!(mix.sample_mean(&[0.5]).is_err());
        assert!(GaussianMixture::split(&Tensor::zeros((1, 9), candle_core::DType::F32, &dev)?, 2).is_err());
        Ok(())
    }
}

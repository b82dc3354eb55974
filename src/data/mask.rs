//! Per-step state masks: which of the valid history positions a model is shown (`keep`).
//!
//! Generators see the window length `k` and the `valid` flags (false = padding before the
//! episode's start, at the front of the window) and return a keep mask; the sampler then ANDs it
//! with `valid`, so `keep ⊆ valid` always holds. rhai-scripted patterns implement the same trait.

use super::rng::Rng;

pub trait MaskGenerator: Send {
    /// Called once before each batch (for schemes whose parameters are drawn per batch).
    fn begin_batch(&mut self, _batch_size: usize, _rng: &mut Rng) {}
    /// The keep mask (length `k`) for one window.
    fn sample(&mut self, k: usize, valid: &[bool], rng: &mut Rng) -> Vec<bool>;
}

/// Keep every valid position (inference, models that do not mask).
#[derive(Clone, Debug, Default)]
pub struct KeepAll;

impl MaskGenerator for KeepAll {
    fn sample(&mut self, _k: usize, valid: &[bool], _rng: &mut Rng) -> Vec<bool> {
        valid.to_vec()
    }
}

fn valid_positions(valid: &[bool]) -> Vec<usize> {
    valid.iter().enumerate().filter(|(_, v)| **v).map(|(i, _)| i).collect()
}

/// Masks `round(ratio × n_valid)` uniformly chosen valid positions (MAE style), keeping at least
/// one.
#[derive(Clone, Debug)]
pub struct RandomRatio {
    pub ratio: f64,
}

impl MaskGenerator for RandomRatio {
    fn sample(&mut self, k: usize, valid: &[bool], rng: &mut Rng) -> Vec<bool> {
        let mut pos = valid_positions(valid);
        let mut keep = vec![false; k];
        if pos.is_empty() {
            return keep;
        }
        let n_mask = ((self.ratio.clamp(0.0, 1.0) * pos.len() as f64).round() as usize).min(pos.len() - 1);
        let n_keep = pos.len() - n_mask;
        rng.partial_shuffle(&mut pos, n_keep);
        for &p in &pos[..n_keep] {
            keep[p] = true;
        }
        keep
    }
}

/// Keep the last `n` valid positions (the newest), mask the older ones.
#[derive(Clone, Debug)]
pub struct KeepLast {
    pub n: usize,
}

impl MaskGenerator for KeepLast {
    fn sample(&mut self, k: usize, valid: &[bool], _rng: &mut Rng) -> Vec<bool> {
        let mut keep = vec![false; k];
        for &p in valid_positions(valid).iter().rev().take(self.n) {
            keep[p] = true;
        }
        keep
    }
}

/// Masks one contiguous span of `len ∼ U{min_len..=max_len}` valid positions at a uniform start,
/// keeping at least one valid position.
#[derive(Clone, Debug)]
pub struct Span {
    pub min_len: usize,
    pub max_len: usize,
}

impl MaskGenerator for Span {
    fn sample(&mut self, k: usize, valid: &[bool], rng: &mut Rng) -> Vec<bool> {
        let pos = valid_positions(valid);
        let mut keep = valid.to_vec();
        keep.resize(k, false);
        if pos.len() <= 1 {
            return keep;
        }
        let hi = self.max_len.min(pos.len() - 1);
        let lo = self.min_len.min(hi);
        let len = rng.range_inclusive(lo, hi);
        if len == 0 {
            return keep;
        }
        let start = rng.below(pos.len() - len + 1);
        for &p in &pos[start..start + len] {
            keep[p] = false;
        }
        keep
    }
}

/// The released code's two-level scheme (plugins/models/pcdt/METHOD.md §6.4), with both ratios drawn once per batch:
/// history ratio `ar` with probabilities `history_probs`, keep_len = max(1, ⌈k(1−ar)⌉); random
/// ratio `rnd` with `random_probs`, keeping max(1, ⌈keep_len(1−rnd)⌉) random positions of the
/// kept history per sample.
///
/// The released code keeps positions `0..keep_len` of a right-padded window (its inference
/// warm-up fills the window from the left). In this contract windows are left-padded (the last
/// position is the current step), so the equivalent "imitate an episode start" keeps the *newest*
/// `keep_len` positions.
#[derive(Clone, Debug)]
pub struct ReleasedTwoLevel {
    pub ratios: Vec<f64>,
    pub history_probs: Vec<f64>,
    pub random_probs: Vec<f64>,
    current: (f64, f64),
}

impl Default for ReleasedTwoLevel {
    /// config/model/trajnet_pcdt.yaml: ratios {0, .2, .4, .6, .8}; history p = (.8, .05 ×4);
    /// random uniform.
    fn default() -> Self {
        Self::new(vec![0.0, 0.2, 0.4, 0.6, 0.8], vec![0.8, 0.05, 0.05, 0.05, 0.05], vec![0.2; 5])
    }
}

impl ReleasedTwoLevel {
    pub fn new(ratios: Vec<f64>, history_probs: Vec<f64>, random_probs: Vec<f64>) -> Self {
        Self { ratios, history_probs, random_probs, current: (0.0, 0.0) }
    }
    /// The ratios drawn for the current batch `(ar, rnd)`.
    pub fn current(&self) -> (f64, f64) {
        self.current
    }
}

impl MaskGenerator for ReleasedTwoLevel {
    fn begin_batch(&mut self, _batch_size: usize, rng: &mut Rng) {
        let ar = self.ratios[rng.weighted(&self.history_probs)];
        let rnd = self.ratios[rng.weighted(&self.random_probs)];
        self.current = (ar, rnd);
    }

    fn sample(&mut self, k: usize, _valid: &[bool], rng: &mut Rng) -> Vec<bool> {
        let (ar, rnd) = self.current;
        let keep_len = ((k as f64 * (1.0 - ar)).ceil() as usize).clamp(1, k.max(1));
        let n_keep = ((keep_len as f64 * (1.0 - rnd)).ceil() as usize).clamp(1, keep_len);
        let mut pos: Vec<usize> = (k - keep_len..k).collect();
        rng.partial_shuffle(&mut pos, n_keep);
        let mut keep = vec![false; k];
        for &p in &pos[..n_keep] {
            keep[p] = true;
        }
        keep
    }
}

/// Picks one generator per window with probability ∝ weight.
pub struct Mixture {
    pub parts: Vec<(f64, Box<dyn MaskGenerator>)>,
    weights: Vec<f64>,
}

impl Mixture {
    pub fn new(parts: Vec<(f64, Box<dyn MaskGenerator>)>) -> Self {
        assert!(
            !parts.is_empty() && parts.iter().all(|(w, _)| *w >= 0.0) && parts.iter().any(|(w, _)| *w > 0.0),
            "mixture weights"
        );
        let weights = parts.iter().map(|(w, _)| *w).collect();
        Self { parts, weights }
    }
}

impl MaskGenerator for Mixture {
    fn begin_batch(&mut self, batch_size: usize, rng: &mut Rng) {
        for (_, g) in &mut self.parts {
            g.begin_batch(batch_size, rng);
        }
    }
    fn sample(&mut self, k: usize, valid: &[bool], rng: &mut Rng) -> Vec<bool> {
        let i = rng.weighted(&self.weights);
        self.parts[i].1.sample(k, valid, rng)
    }
}

//! Adam / AdamW over a set of named variables, with global-norm gradient clipping and state
//! that round-trips through tensors (for checkpoints that resume training exactly).

use candle_core::backprop::GradStore;
use candle_core::{DType, Result, Tensor, Var};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OptimKind {
    /// Adam; `weight_decay` (if any) is L2 added to the gradient, as in `torch.optim.Adam`.
    Adam,
    /// AdamW (`"adamw"`): decoupled weight decay `θ ← θ − lr·wd·θ`, as in `torch.optim.AdamW`.
    #[serde(rename = "adamw")]
    AdamW,
}

crate::serde_defaults! {
    d_lr: f64 = 1e-4;
    d_b1: f64 = 0.9;
    d_b2: f64 = 0.999;
    d_eps: f64 = 1e-8;
    d_kind: OptimKind = OptimKind::Adam;
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimConfig {
    #[serde(default = "d_kind")]
    pub kind: OptimKind,
    #[serde(default = "d_lr")]
    pub lr: f64,
    #[serde(default = "d_b1")]
    pub beta1: f64,
    #[serde(default = "d_b2")]
    pub beta2: f64,
    #[serde(default = "d_eps")]
    pub eps: f64,
    #[serde(default)]
    pub weight_decay: f64,
    /// Clip the global gradient norm to this value (`None`: no clipping).
    #[serde(default)]
    pub grad_clip: Option<f64>,
    /// Keep an exponential moving average of the parameters with this decay (in (0, 1); `None`:
    /// none). Inference uses the average ([`CandleModel`](crate::CandleModel) swaps it in for
    /// `act`/`predict`); training updates the raw parameters.
    #[serde(default)]
    pub ema: Option<f64>,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            kind: d_kind(),
            lr: d_lr(),
            beta1: d_b1(),
            beta2: d_b2(),
            eps: d_eps(),
            weight_decay: 0.0,
            grad_clip: None,
            ema: None,
        }
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug)]
pub struct StepStats {
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Whether clipping scaled the gradients down.
    pub clipped: bool,
}

struct Slot {
    name: String,
    var: Var,
    m: Var,
    v: Var,
    /// The parameters' moving average (with `config.ema`); it starts at the initial values.
    ema: Option<Var>,
}

pub struct Optimizer {
    pub config: OptimConfig,
    slots: Vec<Slot>,
    /// Number of steps taken.
    t: u64,
}

impl Optimizer {
    /// An optimiser over `vars` (sorted by name, so state order is stable).
    pub fn new(config: OptimConfig, mut vars: Vec<(String, Var)>) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let slots = vars
            .into_iter()
            .map(|(name, var)| {
                let m = Var::zeros(var.shape(), var.dtype(), var.device())?;
                let v = Var::zeros(var.shape(), var.dtype(), var.device())?;
                let ema = config.ema.map(|_| Var::from_tensor(&var.as_tensor().copy()?)).transpose()?;
                Ok(Slot { name, var, m, v, ema })
            })
            .collect::<Result<_>>()?;
        Ok(Self { config, slots, t: 0 })
    }

    pub fn steps(&self) -> u64 {
        self.t
    }

    pub fn var_names(&self) -> impl Iterator<Item = &str> {
        self.slots.iter().map(|s| s.name.as_str())
    }

    /// Applies one update from `grads`. Variables without a gradient are left untouched (their
    /// moments too), as PyTorch does for parameters whose `.grad` is `None`.
    pub fn step(&mut self, grads: &GradStore) -> Result<StepStats> {
        let c = self.config.clone();
        let mut sq = 0f64;
        let gs: Vec<Option<Tensor>> = self.slots.iter().map(|s| grads.get(s.var.as_tensor()).cloned()).collect();
        for g in gs.iter().flatten() {
            sq += g.to_dtype(DType::F64)?.sqr()?.sum_all()?.to_scalar::<f64>()?;
        }
        let norm = sq.sqrt();
        let scale = match c.grad_clip {
            Some(max) if norm > max => max / (norm + 1e-6),
            _ => 1.0,
        };
        self.t += 1;
        let t = self.t as i32;
        let (bc1, bc2) = (1.0 - c.beta1.powi(t), 1.0 - c.beta2.powi(t));
        for (s, g) in self.slots.iter().zip(gs) {
            let Some(mut g) = g else { continue };
            if scale != 1.0 {
                g = (g * scale)?;
            }
            let theta = s.var.as_tensor();
            if c.kind == OptimKind::Adam && c.weight_decay != 0.0 {
                g = (g + (theta * c.weight_decay)?)?;
            }
            let m = ((s.m.as_tensor() * c.beta1)? + (&g * (1.0 - c.beta1))?)?;
            let v = ((s.v.as_tensor() * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
            let update = ((&m / bc1)? / ((&v / bc2)?.sqrt()? + c.eps)?)?;
            let mut next = (theta - (update * c.lr)?)?;
            if c.kind == OptimKind::AdamW && c.weight_decay != 0.0 {
                next = (next - (theta * (c.lr * c.weight_decay))?)?;
            }
            s.m.set(&m)?;
            s.v.set(&v)?;
            s.var.set(&next)?;
        }
        if let Some(d) = c.ema {
            // The usual warm-up, so the average forgets the initial values within the first
            // few hundred steps: decay min(d, (1 + t) / (10 + t)).
            let decay = d.min((1.0 + self.t as f64) / (10.0 + self.t as f64));
            for s in &self.slots {
                if let Some(e) = &s.ema {
                    e.set(&((e.as_tensor() * decay)? + (s.var.as_tensor() * (1.0 - decay))?)?)?;
                }
            }
        }
        Ok(StepStats { grad_norm: norm, clipped: scale != 1.0 })
    }

    /// Whether this optimiser keeps a moving average of its parameters.
    pub fn has_average(&self) -> bool {
        self.slots.iter().any(|s| s.ema.is_some())
    }

    /// Exchanges the parameters' values with their moving average's (a no-op without one):
    /// called twice, everything is back where it was.
    pub fn swap_average(&self) -> Result<()> {
        for s in &self.slots {
            if let Some(e) = &s.ema {
                let raw = s.var.as_tensor().copy()?;
                s.var.set(e.as_tensor())?;
                e.set(&raw)?;
            }
        }
        Ok(())
    }

    /// The state as named tensors under `prefix`: `{prefix}.m.{var}`, `{prefix}.v.{var}`,
    /// `{prefix}.t` (an i64 `[1]` step count) and, with a moving average, `{prefix}.ema.{var}`.
    pub fn state_tensors(&self, prefix: &str) -> Result<Vec<(String, Tensor)>> {
        let dev = self.slots.first().map(|s| s.var.device().clone()).unwrap_or(candle_core::Device::Cpu);
        let mut out = vec![(format!("{prefix}.t"), Tensor::new(&[self.t as i64], &dev)?)];
        for s in &self.slots {
            out.push((format!("{prefix}.m.{}", s.name), s.m.as_tensor().clone()));
            out.push((format!("{prefix}.v.{}", s.name), s.v.as_tensor().clone()));
            if let Some(e) = &s.ema {
                out.push((format!("{prefix}.ema.{}", s.name), e.as_tensor().clone()));
            }
        }
        Ok(out)
    }

    /// Names and shapes [`state_tensors`](Self::state_tensors) produces, for validation.
    pub fn state_shapes(&self, prefix: &str) -> Vec<(String, Vec<usize>, DType)> {
        let mut out = vec![(format!("{prefix}.t"), vec![1], DType::I64)];
        for s in &self.slots {
            out.push((format!("{prefix}.m.{}", s.name), s.var.dims().to_vec(), s.var.dtype()));
            out.push((format!("{prefix}.v.{}", s.name), s.var.dims().to_vec(), s.var.dtype()));
            if s.ema.is_some() {
                out.push((format!("{prefix}.ema.{}", s.name), s.var.dims().to_vec(), s.var.dtype()));
            }
        }
        out
    }

    /// Restores what [`state_tensors`](Self::state_tensors) saved; `get` returns each tensor by
    /// name (already validated by the caller for presence and shape).
    pub fn load_state(&mut self, prefix: &str, get: &dyn Fn(&str) -> Option<Tensor>) -> Result<()> {
        let missing = |n: &str| candle_core::Error::Msg(format!("optimizer state '{n}' is missing"));
        let tn = format!("{prefix}.t");
        let t = get(&tn).ok_or_else(|| missing(&tn))?;
        self.t = t.flatten_all()?.to_vec1::<i64>()?.first().copied().unwrap_or(0).max(0) as u64;
        for s in &self.slots {
            for (kind, var) in [("m", Some(&s.m)), ("v", Some(&s.v)), ("ema", s.ema.as_ref())] {
                let Some(var) = var else { continue };
                let n = format!("{prefix}.{kind}.{}", s.name);
                var.set(&get(&n).ok_or_else(|| missing(&n))?.to_device(var.device())?)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn adam_minimises_a_quadratic_and_clipping_bounds_the_norm() {
        let x = Var::from_tensor(&Tensor::new(&[3f32, -2.0], &Device::Cpu).unwrap()).unwrap();
        let cfg = OptimConfig { lr: 0.1, grad_clip: Some(1.0), ..Default::default() };
        let mut opt = Optimizer::new(cfg, vec![("x".into(), x.clone())]).unwrap();
        let first = {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            opt.step(&loss.backward().unwrap()).unwrap()
        };
        assert!(first.clipped && (first.grad_norm - (36f64 + 16.0).sqrt()).abs() < 1e-4);
        for _ in 0..300 {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            opt.step(&loss.backward().unwrap()).unwrap();
        }
        let v = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!(v.iter().all(|a| a.abs() < 0.05), "{v:?}");
        assert_eq!(opt.steps(), 301);
        let st = opt.state_tensors("o").unwrap();
        assert_eq!(st.len(), 3);
    }

    #[test]
    fn the_moving_average_follows_the_steps_and_swaps_back_and_forth() {
        let x = Var::from_tensor(&Tensor::new(&[3f32, -2.0], &Device::Cpu).unwrap()).unwrap();
        let cfg = OptimConfig { lr: 0.1, ema: Some(0.9), ..Default::default() };
        let mut opt = Optimizer::new(cfg, vec![("x".into(), x.clone())]).unwrap();
        assert!(opt.has_average());
        let mut want = [3f64, -2.0];
        for t in 1..=10u64 {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            opt.step(&loss.backward().unwrap()).unwrap();
            let d = 0.9f64.min((1.0 + t as f64) / (10.0 + t as f64));
            let now = x.as_tensor().to_vec1::<f32>().unwrap();
            for (w, n) in want.iter_mut().zip(&now) {
                *w = d * *w + (1.0 - d) * *n as f64;
            }
        }
        let raw = x.as_tensor().to_vec1::<f32>().unwrap();
        let ema = |o: &Optimizer| o.state_tensors("o").unwrap().into_iter().find(|(n, _)| n == "o.ema.x").unwrap().1;
        let avg = ema(&opt).to_vec1::<f32>().unwrap();
        for (a, w) in avg.iter().zip(want) {
            assert!((*a as f64 - w).abs() < 1e-5, "{avg:?} against {want:?}");
        }
        // The average lags behind the descent toward 0.
        assert!(avg[0] > raw[0] && avg[1] < raw[1], "{avg:?} {raw:?}");
        opt.swap_average().unwrap();
        assert_eq!(x.as_tensor().to_vec1::<f32>().unwrap(), avg);
        assert_eq!(ema(&opt).to_vec1::<f32>().unwrap(), raw);
        opt.swap_average().unwrap();
        assert_eq!(x.as_tensor().to_vec1::<f32>().unwrap(), raw);
        // Saved and restored with the rest of the state.
        assert_eq!(opt.state_shapes("o").len(), 4);
        let saved = opt.state_tensors("o").unwrap();
        let y = Var::from_tensor(&Tensor::new(&[0f32, 0.0], &Device::Cpu).unwrap()).unwrap();
        let mut back = Optimizer::new(opt.config.clone(), vec![("x".into(), y)]).unwrap();
        back.load_state("o", &|n| saved.iter().find(|(k, _)| k == n).map(|(_, t)| t.clone())).unwrap();
        assert_eq!(ema(&back).to_vec1::<f32>().unwrap(), avg);
    }

    #[test]
    fn adamw_decays_decoupled_and_skips_vars_without_gradients() {
        let x = Var::from_tensor(&Tensor::new(&[1f32], &Device::Cpu).unwrap()).unwrap();
        let y = Var::from_tensor(&Tensor::new(&[1f32], &Device::Cpu).unwrap()).unwrap();
        let cfg = OptimConfig { kind: OptimKind::AdamW, lr: 0.1, weight_decay: 0.5, ..Default::default() };
        let mut opt = Optimizer::new(cfg, vec![("x".into(), x.clone()), ("y".into(), y.clone())]).unwrap();
        // y gets an exactly-zero gradient, (y−1)² at y = 1 (so only the decoupled decay moves it); x gets none at all.
        let loss = (y.as_tensor() - 1.0).unwrap().sqr().unwrap().sum_all().unwrap();
        opt.step(&loss.backward().unwrap()).unwrap();
        assert_eq!(x.as_tensor().to_vec1::<f32>().unwrap(), vec![1.0]);
        let yv = y.as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((yv - 0.95).abs() < 1e-6, "{yv}");
        let kinds: Vec<OptimKind> = serde_json::from_str(r#"["adam", "adamw"]"#).unwrap();
        assert_eq!(kinds, vec![OptimKind::Adam, OptimKind::AdamW]);
    }
}

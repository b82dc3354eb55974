//! Mask patterns as script values. Built-ins compile to the native generators of
//! [`crate::data::mask`]; a rhai closure `|k, rng| -> [bool; k]` is called on the script thread
//! (with the script's operation budget) to fill a pool of masks, and the sampler (which may run
//! on its own thread) draws from that pool natively. Every closure result is validated.

use super::convert::{RR, fail, want_f64};
use crate::data::Rng;
use crate::data::mask::{KeepAll, KeepLast, MaskGenerator, Mixture, RandomRatio, ReleasedTwoLevel, Span};
use rhai::{Dynamic, FnPtr, NativeCallContext};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;

#[derive(Clone)]
pub enum MaskSpec {
    All,
    Random(f64),
    KeepLast(usize),
    Span(usize, usize),
    Released(Option<(Vec<f64>, Vec<f64>, Vec<f64>)>),
    Mix(Vec<(f64, MaskSpec)>),
    Script(FnPtr),
}

/// The script-side `Mask` object.
#[derive(Clone)]
pub struct Mask(pub Rc<MaskSpec>);

/// The `rng` a mask closure receives (seeded by the host: scripts stay deterministic).
#[derive(Clone)]
pub struct ScriptRng(pub Rc<RefCell<Rng>>);

impl MaskSpec {
    pub fn describe(&self) -> String {
        match self {
            MaskSpec::All => "mask_all()".into(),
            MaskSpec::Random(r) => format!("mask_random({r})"),
            MaskSpec::KeepLast(n) => format!("mask_keep_last({n})"),
            MaskSpec::Span(a, b) => format!("mask_span({a}, {b})"),
            MaskSpec::Released(None) => "mask_released()".into(),
            MaskSpec::Released(Some(_)) => "mask_released(ratios, history_probs, random_probs)".into(),
            MaskSpec::Mix(parts) => format!(
                "mask_mix([{}])",
                parts.iter().map(|(w, m)| format!("[{w}, {}]", m.describe())).collect::<Vec<_>>().join(", ")
            ),
            MaskSpec::Script(f) => format!("mask_fn({})", f.fn_name()),
        }
    }
}

/// Calls a mask closure once and validates its result.
pub fn call_script_mask(ctx: &NativeCallContext, f: &FnPtr, k: usize, rng: &ScriptRng) -> RR<Vec<bool>> {
    let out: Dynamic = f.call_within_context(ctx, (k as i64, rng.clone()))?;
    let name = f.fn_name();
    let shown =
        if name.starts_with("anon$") { "the mask closure".to_string() } else { format!("mask function '{name}'") };
    let arr = match out.clone().into_array() {
        Ok(a) => a,
        Err(t) => {
            return fail(format!("{shown} returned a {t}; it must return an array of k = {k} bools (true = keep)"));
        }
    };
    if arr.len() != k {
        return fail(format!(
            "{shown} returned an array of {} values, but k = {k}: a mask must have exactly one bool per history position (oldest first, true = keep)",
            arr.len()
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, v)| match (v.as_bool(), v.as_int()) {
            (Ok(b), _) => Ok(b),
            (_, Ok(0)) => Ok(false),
            (_, Ok(1)) => Ok(true),
            _ => fail(format!("{shown} returned {} at position {i}; mask entries must be bools", v.type_name())),
        })
        .collect()
}

/// Draws uniformly from a pool of masks made by a script closure.
struct Pool {
    masks: Arc<Vec<Vec<bool>>>,
}

impl MaskGenerator for Pool {
    fn sample(&mut self, k: usize, valid: &[bool], rng: &mut Rng) -> Vec<bool> {
        let m = &self.masks[rng.below(self.masks.len())];
        (0..k).map(|j| m.get(j).copied().unwrap_or(false) && valid.get(j).copied().unwrap_or(false)).collect()
    }
}

fn probs(what: &str, v: &[f64], n: usize) -> RR<()> {
    if v.len() != n {
        return fail(format!("mask_released: {what} has {} entries for {n} ratios", v.len()));
    }
    if v.iter().any(|p| *p < 0.0) || v.iter().sum::<f64>() <= 0.0 {
        return fail(format!("mask_released: {what} must be non-negative with a positive sum"));
    }
    Ok(())
}

impl MaskSpec {
    /// Checks parameters at construction.
    pub fn check(&self) -> RR<()> {
        match self {
            MaskSpec::Random(r) if !(0.0..=1.0).contains(r) => {
                fail(format!("mask_random: the ratio must be in [0, 1], got {r}"))
            }
            MaskSpec::Span(a, b) if a > b => fail(format!("mask_span: min length {a} is above max length {b}")),
            MaskSpec::Released(Some((r, h, p))) => {
                if r.is_empty() || r.iter().any(|x| !(0.0..1.0).contains(x)) {
                    return fail("mask_released: ratios must be in [0, 1)");
                }
                probs("history_probs", h, r.len())?;
                probs("random_probs", p, r.len())
            }
            MaskSpec::Mix(parts) => {
                if parts.is_empty()
                    || parts.iter().any(|(w, _)| w.is_nan() || *w < 0.0)
                    || parts.iter().all(|(w, _)| *w == 0.0)
                {
                    return fail(
                        "mask_mix needs [weight, mask] pairs with non-negative weights, at least one positive",
                    );
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// A native generator; script closures are sampled `pool` times for window length `k`.
    pub fn build(&self, ctx: &NativeCallContext, k: usize, pool: usize, seed: u64) -> RR<Box<dyn MaskGenerator>> {
        Ok(self.plain(ctx, k, pool, seed)?.build())
    }

    /// The mask as plain data for a model with history length `k`: a closure is called now to
    /// fill a pool of `pool` patterns (on this thread, under the script's operation budget).
    pub fn plain(&self, ctx: &NativeCallContext, k: usize, pool: usize, seed: u64) -> RR<PlainMask> {
        Ok(match self {
            MaskSpec::All => PlainMask::All,
            MaskSpec::Random(r) => PlainMask::Random(*r),
            MaskSpec::KeepLast(n) => PlainMask::KeepLast(*n),
            MaskSpec::Span(a, b) => PlainMask::Span(*a, *b),
            MaskSpec::Released(r) => PlainMask::Released(r.clone()),
            MaskSpec::Mix(parts) => {
                let mut plain = Vec::new();
                for (i, (w, m)) in parts.iter().enumerate() {
                    plain.push((*w, m.plain(ctx, k, pool, seed.wrapping_add(i as u64 + 1))?));
                }
                PlainMask::Mix(plain)
            }
            MaskSpec::Script(f) => {
                let rng = ScriptRng(Rc::new(RefCell::new(Rng::new(seed ^ 0x6d61_736b))));
                let mut masks = Vec::with_capacity(pool.max(1));
                for _ in 0..pool.max(1) {
                    masks.push(call_script_mask(ctx, f, k, &rng)?);
                }
                PlainMask::Pool(k, Arc::new(masks))
            }
        })
    }

    /// The pattern's name for status bars and run files; a closure shows as `mask_fn(closure)`
    /// unless it is a named function.
    pub fn label(&self) -> String {
        match self {
            MaskSpec::Script(f) if f.fn_name().starts_with("anon$") => "mask_fn(closure)".into(),
            _ => self.describe(),
        }
    }
}

/// A mask as plain data (`Send`): what a training job on another thread builds its generators
/// from. A closure's patterns are a pool sampled beforehand, for one `k`.
#[derive(Clone)]
pub enum PlainMask {
    All,
    Random(f64),
    KeepLast(usize),
    Span(usize, usize),
    Released(Option<(Vec<f64>, Vec<f64>, Vec<f64>)>),
    Mix(Vec<(f64, PlainMask)>),
    Pool(usize, Arc<Vec<Vec<bool>>>),
}

impl PlainMask {
    pub fn build(&self) -> Box<dyn MaskGenerator> {
        match self {
            PlainMask::All => Box::new(KeepAll),
            PlainMask::Random(r) => Box::new(RandomRatio { ratio: *r }),
            PlainMask::KeepLast(n) => Box::new(KeepLast { n: *n }),
            PlainMask::Span(a, b) => Box::new(Span { min_len: *a, max_len: *b }),
            PlainMask::Released(None) => Box::new(ReleasedTwoLevel::default()),
            PlainMask::Released(Some((r, h, p))) => Box::new(ReleasedTwoLevel::new(r.clone(), h.clone(), p.clone())),
            PlainMask::Mix(parts) => Box::new(Mixture::new(parts.iter().map(|(w, m)| (*w, m.build())).collect())),
            PlainMask::Pool(_, masks) => Box::new(Pool { masks: masks.clone() }),
        }
    }

    /// The k a closure's pool was sampled for (`None`: any k).
    pub fn pool_k(&self) -> Option<usize> {
        match self {
            PlainMask::Pool(k, _) => Some(*k),
            PlainMask::Mix(parts) => parts.iter().find_map(|(_, m)| m.pool_k()),
            _ => None,
        }
    }
}

/// Accepts a `Mask` or a closure.
pub fn mask_from(d: &Dynamic) -> RR<Mask> {
    if let Some(m) = d.clone().try_cast::<Mask>() {
        return Ok(m);
    }
    if let Some(f) = d.clone().try_cast::<FnPtr>() {
        return Ok(Mask(Rc::new(MaskSpec::Script(f))));
    }
    fail(format!(
        "expected a mask (mask_random(..), mask_keep_last(..), ..., or a closure |k, rng| -> array of bool), got {}",
        d.type_name()
    ))
}

/// `[[w, m], ...]` → a mixture.
pub fn mix_from(parts: rhai::Array) -> RR<Mask> {
    let mut out = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        let pair = p.clone().into_array().map_err(|_| format!("mask_mix: entry {i} must be [weight, mask]"))?;
        if pair.len() != 2 {
            return fail(format!("mask_mix: entry {i} must be [weight, mask], it has {} elements", pair.len()));
        }
        let w = want_f64(&format!("mask_mix: entry {i}'s weight"), &pair[0])?;
        out.push((w, (*mask_from(&pair[1])?.0).clone()));
    }
    let spec = MaskSpec::Mix(out);
    spec.check()?;
    Ok(Mask(Rc::new(spec)))
}

/// `n` sampled masks for a full window of `k` (`#` kept, `.` masked).
pub fn preview(ctx: &NativeCallContext, m: &Mask, k: usize, n: usize, seed: u64) -> RR<Vec<String>> {
    if k == 0 {
        return fail("preview_mask: k must be positive");
    }
    if let MaskSpec::Script(f) = &*m.0 {
        let rng = ScriptRng(Rc::new(RefCell::new(Rng::new(seed))));
        return (0..n)
            .map(|_| Ok(call_script_mask(ctx, f, k, &rng)?.iter().map(|&b| if b { '#' } else { '.' }).collect()))
            .collect();
    }
    let mut g = m.0.build(ctx, k, n.max(1), seed)?;
    let mut rng = Rng::new(seed);
    let valid = vec![true; k];
    let mut rows = Vec::with_capacity(n);
    g.begin_batch(n, &mut rng);
    for _ in 0..n {
        let mask = g.sample(k, &valid, &mut rng);
        rows.push(mask.iter().map(|&b| if b { '#' } else { '.' }).collect());
    }
    Ok(rows)
}

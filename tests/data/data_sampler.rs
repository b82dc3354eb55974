//! The sampler on a crafted dataset whose observations are their own row index, so every
//! window, padding mask, goal, lookahead and return can be checked exactly.

use crate::support;
use augur::data::goal::{GoalProjection, GoalStrategy};
use augur::data::mask::{KeepLast, MaskGenerator, Mixture, RandomRatio, ReleasedTwoLevel, Span};

use augur::data::sampler::{Batch, Sampler, SamplerConfig, WindowPolicy, all_fields};
use augur::data::{Dataset, DatasetBuilder, Rng, SegmentOptions};
use augur_plugin::fields;
use augur_plugin::spec::{Dim, FieldSpec, ModelDescription, PhaseSpec};
use std::sync::Arc;
use support::batch::{bools, f32s, i64s, shape};

const LENS: [usize; 3] = [3, 12, 30];

/// obs[i] = [i, episode, step-in-episode, 0.5 i]; action[i] = [-i]; reward 1 on the last 2 steps
/// of each episode.
fn crafted() -> Arc<Dataset> {
    let mut b = DatasetBuilder::new(4, 1);
    let mut i = 0;
    for (e, &len) in LENS.iter().enumerate() {
        for t in 0..len {
            let x = i as f32;
            b.push(
                &[x, e as f32, t as f32, 0.5 * x],
                &[-x],
                if t + 2 >= len { 1.0 } else { 0.0 },
                false,
                t + 1 == len,
                &[],
            );
            i += 1;
        }
    }
    Arc::new(b.finish(&SegmentOptions::default()))
}

fn cfg(k: usize, l: usize, goal: GoalStrategy) -> SamplerConfig {
    SamplerConfig {
        batch_size: 64,
        k,
        future_len: l,
        lookahead: 4,
        goal,
        projection: GoalProjection::Identity,
        seed: 11,
        ..SamplerConfig::default()
    }
}

fn episode_of(row: usize) -> (usize, usize, usize) {
    let mut s = 0;
    for (e, &len) in LENS.iter().enumerate() {
        if row < s + len {
            return (e, s, s + len - 1);
        }
        s += len;
    }
    panic!("row {row}")
}

#[test]
fn windows_padding_future_lookahead_rtg_timesteps() {
    let ds = crafted();
    let (k, l) = (5, 6);
    let mut s = Sampler::new(ds, cfg(k, l, GoalStrategy::UniformFuture), &all_fields()).unwrap();
    let mut seen_pad = false;
    let mut seen_future_cut = false;
    for _ in 0..20 {
        let b = s.next_batch();
        assert_eq!(shape(&b, fields::STATES), vec![64, k as i64, 4]);
        assert_eq!(shape(&b, fields::FUTURE_STATES), vec![64, l as i64, 4]);
        assert_eq!(shape(&b, fields::GOALS), vec![64, 4]);
        let (st, va, ac, fu, fv, lo, rt, ts, kp, go) = (
            f32s(&b, fields::STATES),
            bools(&b, fields::VALID),
            f32s(&b, fields::ACTIONS),
            f32s(&b, fields::FUTURE_STATES),
            bools(&b, fields::FUTURE_VALID),
            f32s(&b, fields::LOOKAHEAD_STATES),
            f32s(&b, fields::RETURNS_TO_GO),
            i64s(&b, fields::TIMESTEPS),
            bools(&b, fields::KEEP),
            f32s(&b, fields::GOALS),
        );
        for i in 0..64 {
            let t = st[(i * k + k - 1) * 4] as usize; // the current step is always real
            assert_eq!(va[i * k + k - 1], 1);
            let (_, start, last) = episode_of(t);
            for j in 0..k {
                let row = t as i64 - (k - 1 - j) as i64;
                let real = row >= start as i64;
                assert_eq!(va[i * k + j], real as u8, "valid at {j} for t {t}");
                assert_eq!(kp[i * k + j], va[i * k + j], "KeepAll keeps every valid step");
                let state = &st[(i * k + j) * 4..(i * k + j + 1) * 4];
                if real {
                    let r = row as usize;
                    assert_eq!(state, &[r as f32, episode_of(r).0 as f32, (r - start) as f32, 0.5 * r as f32]);
                    assert_eq!(ac[i * k + j], -(r as f32));
                    assert_eq!(ts[i * k + j], (r - start) as i64);
                    assert_eq!(lo[(i * k + j) * 4], (r + 4).min(last) as f32, "lookahead K=4 clipped");
                    let rtg: f32 = (r..=last).map(|x| if x + 2 > last { 1.0 } else { 0.0 }).sum();
                    assert_eq!(rt[i * k + j], rtg);
                } else {
                    seen_pad = true;
                    assert_eq!(state, &[0.0; 4]);
                    assert_eq!(ac[i * k + j], 0.0);
                    assert_eq!((ts[i * k + j], rt[i * k + j], lo[(i * k + j) * 4]), (0, 0.0, 0.0));
                }
            }
            for j in 0..l {
                let row = t + 1 + j;
                let real = row <= last;
                assert_eq!(fv[i * l + j], real as u8);
                let want = if real { row as f32 } else { 0.0 };
                assert_eq!(fu[(i * l + j) * 4], want);
                if !real {
                    seen_future_cut = true;
                    assert_eq!(&fu[(i * l + j) * 4..(i * l + j + 1) * 4], &[0.0; 4]);
                }
            }
            // Uniform future goal: a state of the same episode at or after t.
            let g = go[i * 4] as usize;
            assert!(g >= t && g <= last, "goal {g} for t {t} in ..={last}");
            assert_eq!(&go[i * 4..i * 4 + 4], &[g as f32, episode_of(g).0 as f32, (g - start) as f32, 0.5 * g as f32]);
        }
    }
    assert!(seen_pad && seen_future_cut);
}

fn goals_and_t(strategy: GoalStrategy, window: WindowPolicy, n: usize) -> Vec<(usize, usize)> {
    let fields = vec![
        FieldSpec::f32(
            fields::STATES,
            &[Dim::Symbol("B".into()), Dim::Symbol("k".into()), Dim::Symbol("observation_dim".into())],
            "",
        ),
        FieldSpec::f32(fields::GOALS, &[Dim::Symbol("B".into()), Dim::Symbol("goal_dim".into())], ""),
    ];
    let mut c = cfg(3, 2, strategy);
    c.window = window;
    let mut s = Sampler::new(crafted(), c, &fields).unwrap();
    let mut out = Vec::new();
    while out.len() < n {
        let b = s.next_batch();
        let (st, go) = (f32s(&b, fields::STATES), f32s(&b, fields::GOALS));
        for i in 0..64 {
            out.push((st[(i * 3 + 2) * 4] as usize, go[i * 4] as usize));
        }
    }
    out
}

#[test]
fn goal_strategies() {
    // Final: the episode's last state.
    for (t, g) in goals_and_t(GoalStrategy::Final, WindowPolicy::AnyStep, 500) {
        assert_eq!(g, episode_of(t).2);
    }
    // Geometric(p=0.5): g = min(t + Δ, H), Δ ≥ 1; mean Δ (unclipped cases) ≈ 2.
    let pairs = goals_and_t(GoalStrategy::Geometric { p: 0.5 }, WindowPolicy::AnyStep, 4000);
    let mut deltas = Vec::new();
    for &(t, g) in &pairs {
        let last = episode_of(t).2;
        assert!(g <= last && (g > t || t == last), "t {t} g {g}");
        if t + 12 < last {
            deltas.push((g - t) as f64);
        }
    }
    let mean = deltas.iter().sum::<f64>() / deltas.len() as f64;
    assert!((mean - 2.0).abs() < 0.15, "geometric mean Δ {mean}");
    // Uniform future covers t itself and the last step.
    let pairs = goals_and_t(GoalStrategy::UniformFuture, WindowPolicy::AnyStep, 4000);
    assert!(pairs.iter().any(|&(t, g)| g == t));
    assert!(pairs.iter().any(|&(t, g)| g == episode_of(t).2 && g > t));
    // Released code: full windows (t ∈ [k−1, len−2]), g ∈ [t+1, H−1].
    let pairs = goals_and_t(GoalStrategy::ReleasedCode, WindowPolicy::FullHistory, 4000);
    let mut hit_lo = false;
    let mut hit_hi = false;
    for &(t, g) in &pairs {
        let (e, start, last) = episode_of(t);
        assert_ne!(e, 0, "episode 0 (3 steps) is too short for k=3 full windows");
        assert!(t >= start + 2 && t < last, "t {t}");
        if t < last - 1 {
            assert!(g > t && g < last, "t {t} g {g} last {last}");
            hit_lo |= g == t + 1;
            hit_hi |= g == last - 1;
        } else {
            assert_eq!(g, last);
        }
    }
    assert!(hit_lo && hit_hi);
}

#[test]
fn fixed_goal_projections_and_future_until_goal() {
    let ds = crafted();
    let spec =
        |n: &str, s: &[&str]| FieldSpec::f32(n, &s.iter().map(|x| Dim::Symbol((*x).into())).collect::<Vec<_>>(), "");
    let goal = spec(fields::GOALS, &["B", "goal_dim"]);
    // Fixed vector: goal_dim comes from the vector.
    let mut c = cfg(2, 3, GoalStrategy::Fixed(vec![7.0, 8.0, 9.0]));
    c.batch_size = 4;
    let b = Sampler::new(ds.clone(), c, std::slice::from_ref(&goal)).unwrap().next_batch();
    assert_eq!(shape(&b, fields::GOALS), vec![4, 3]);
    assert_eq!(f32s(&b, fields::GOALS), &[7.0, 8.0, 9.0].repeat(4)[..]);
    // Index subset (AntMaze xy → dims 0, 1) and masked (Kitchen-style: first `dim` dims, others 0).
    let mut c = cfg(2, 3, GoalStrategy::Final);
    c.projection = GoalProjection::Indices(vec![3, 0]);
    let b = Sampler::new(ds.clone(), c.clone(), &[goal.clone(), spec(fields::STATES, &["B", "k", "observation_dim"])])
        .unwrap()
        .next_batch();
    let (g, st) = (f32s(&b, fields::GOALS), f32s(&b, fields::STATES));
    for i in 0..64 {
        let last = episode_of(st[(i * 2 + 1) * 4] as usize).2 as f32;
        assert_eq!(&g[i * 2..i * 2 + 2], &[0.5 * last, last]);
    }
    c.projection = GoalProjection::Masked { dim: 3, keep: vec![0, 2] };
    let b = Sampler::new(ds.clone(), c.clone(), &[goal.clone(), spec(fields::STATES, &["B", "k", "observation_dim"])])
        .unwrap()
        .next_batch();
    let (g, st) = (f32s(&b, fields::GOALS), f32s(&b, fields::STATES));
    for i in 0..64 {
        let last = episode_of(st[(i * 2 + 1) * 4] as usize).2;
        let (_, start, _) = episode_of(last);
        assert_eq!(&g[i * 3..i * 3 + 3], &[last as f32, 0.0, (last - start) as f32]);
    }
    // A masked projection (Kitchen's training goal) keeps dims 11, 12, 15..=29 of the first 30.
    let keep: Vec<usize> = [11, 12].into_iter().chain(15..=29).collect();
    let kitchen = GoalProjection::Masked { dim: 30, keep };
    let state: Vec<f32> = (0..60).map(|x| x as f32 + 1.0).collect();
    let mut out = vec![-1.0; 30];
    kitchen.project(&state, &mut out);
    for (d, v) in out.iter().enumerate() {
        let kept = d == 11 || d == 12 || (15..=29).contains(&d);
        assert_eq!(*v, if kept { d as f32 + 1.0 } else { 0.0 }, "dim {d}");
    }
    // Future targets stop before the goal (released code).
    let mut c = cfg(2, 8, GoalStrategy::ReleasedCode).released_code();
    c.future_len = 8;
    let fields = [
        spec(fields::STATES, &["B", "k", "observation_dim"]),
        goal,
        spec(fields::FUTURE_STATES, &["B", "L", "observation_dim"]),
        FieldSpec {
            name: fields::FUTURE_VALID.into(),
            dtype: "bool".into(),
            shape: vec![Dim::Symbol("B".into()), Dim::Symbol("L".into())],
            description: String::new(),
        },
    ];
    let b = Sampler::new(ds, c, &fields).unwrap().next_batch();
    let (st, g, fv) = (f32s(&b, fields::STATES), f32s(&b, fields::GOALS), bools(&b, fields::FUTURE_VALID));
    for i in 0..64 {
        let (t, gi) = (st[(i * 2 + 1) * 4] as usize, g[i * 4] as usize);
        let n_valid = fv[i * 8..(i + 1) * 8].iter().filter(|&&v| v == 1).count();
        assert_eq!(n_valid, (gi - t - 1).min(8), "t {t} goal {gi}");
    }
}

#[test]
fn mask_generators() {
    let mut rng = Rng::new(3);
    let valid = [false, false, true, true, true, true, true, true, true, true];
    // keep-last-n
    assert_eq!(
        KeepLast { n: 3 }.sample(10, &valid, &mut rng),
        [false, false, false, false, false, false, false, true, true, true]
    );
    assert_eq!(KeepLast { n: 30 }.sample(10, &valid, &mut rng), valid);
    // random ratio: round(0.5 × 8) = 4 masked of the valid ones
    for _ in 0..50 {
        let m = RandomRatio { ratio: 0.5 }.sample(10, &valid, &mut rng);
        assert_eq!(m.iter().filter(|&&x| x).count(), 4);
        assert!(!m[0] && !m[1]);
    }
    assert_eq!(RandomRatio { ratio: 1.0 }.sample(10, &valid, &mut rng).iter().filter(|&&x| x).count(), 1, "keeps one");
    // span: one contiguous masked run of length 2..=3 among the valid positions
    for _ in 0..50 {
        let m = Span { min_len: 2, max_len: 3 }.sample(10, &valid, &mut rng);
        let masked: Vec<usize> = (2..10).filter(|&j| !m[j]).collect();
        assert!((2..=3).contains(&masked.len()));
        assert_eq!(masked.last().unwrap() - masked[0] + 1, masked.len(), "contiguous: {masked:?}");
    }
    // released two-level scheme: per-batch ratios; keep_len newest positions, ⌈keep_len(1−rnd)⌉ kept
    let mut r = ReleasedTwoLevel::default();
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..300 {
        r.begin_batch(8, &mut rng);
        let (ar, rnd) = r.current();
        seen.insert(((ar * 10.0) as i32, (rnd * 10.0) as i32));
        let keep_len = ((10.0 * (1.0 - ar)).ceil() as usize).max(1);
        let n_keep = ((keep_len as f64 * (1.0 - rnd)).ceil() as usize).max(1);
        for _ in 0..4 {
            let m = r.sample(10, &[true; 10], &mut rng);
            assert_eq!(m.iter().filter(|&&x| x).count(), n_keep, "ar {ar} rnd {rnd}");
            assert!(m[..10 - keep_len].iter().all(|&x| !x), "only the newest keep_len positions");
        }
    }
    assert!(seen.len() > 15, "ratio pairs seen: {seen:?}");
    // ar = 0 has probability 0.8
    let mut zero = 0;
    for _ in 0..2000 {
        r.begin_batch(1, &mut rng);
        zero += (r.current().0 == 0.0) as usize;
    }
    assert!((1500..1700).contains(&zero), "{zero}");
    // mixture: a weight-0 part is never used
    let mut mix = Mixture::new(vec![(1.0, Box::new(KeepLast { n: 1 })), (0.0, Box::new(KeepLast { n: 5 }))]);
    for _ in 0..50 {
        assert_eq!(mix.sample(10, &valid, &mut rng).iter().filter(|&&x| x).count(), 1);
    }
}

#[test]
fn keep_is_a_subset_of_valid_in_batches() {
    let c = cfg(6, 2, GoalStrategy::UniformFuture);
    let mut s = Sampler::with_mask(crafted(), c, &all_fields(), Box::new(ReleasedTwoLevel::default())).unwrap();
    for _ in 0..10 {
        let b = s.next_batch();
        let (v, k) = (bools(&b, fields::VALID), bools(&b, fields::KEEP));
        assert!(v.iter().zip(k).all(|(&v, &k)| k <= v));
    }
}

#[test]
fn deterministic_and_prefetch_identical() {
    let make = |seed| {
        let mut c = cfg(5, 7, GoalStrategy::UniformFuture);
        c.seed = seed;
        Sampler::with_mask(crafted(), c, &all_fields(), Box::new(ReleasedTwoLevel::default())).unwrap()
    };
    let a: Vec<Batch> = make(5).take(12).collect();
    let b: Vec<Batch> = make(5).take(12).collect();
    let eq = |x: &Batch, y: &Batch| x.iter().zip(y).all(|(p, q)| p.0 == q.0 && p.1 == q.1) && x.len() == y.len();
    assert!(a.iter().zip(&b).all(|(x, y)| eq(x, y)));
    let c: Vec<Batch> = make(6).take(12).collect();
    assert!(!a.iter().zip(&c).all(|(x, y)| eq(x, y)), "another seed differs");
    for depth in [1, 4] {
        let p: Vec<Batch> = make(5).prefetch(depth).take(12).collect();
        assert!(a.iter().zip(&p).all(|(x, y)| eq(x, y)), "prefetch depth {depth}");
    }
    // Dropping a prefetcher mid-stream stops its thread (the test would hang otherwise).
    let mut p = make(5).prefetch(2);
    assert!(p.next_batch().is_some());
    drop(p);
}

#[test]
fn field_spec_resolution_and_errors() {
    let ds = crafted();
    let sym = |x: &str| Dim::Symbol(x.into());
    // A model description: config gives k and L; fields use symbols and fixed dims.
    let desc = ModelDescription {
        parameters: Default::default(),
        id: "toy".into(),
        phases: vec![PhaseSpec {
            name: "policy".into(),
            fields: vec![
                FieldSpec::f32(fields::STATES, &[sym("B"), sym("k"), Dim::Fixed(4)], ""),
                FieldSpec {
                    name: fields::TIMESTEPS.into(),
                    dtype: "i64".into(),
                    shape: vec![sym("B"), sym("k")],
                    description: String::new(),
                },
            ],
        }],
        context: vec![],
        predictions: vec![],
        observation_dim: 4,
        action_dim: 1,
        config: serde_json::json!({"k": 7, "L": 3, "batch_size": 5, "observation_dim": 4}),
        ..Default::default()
    };
    let mut s =
        Sampler::for_model(ds.clone(), SamplerConfig::default(), &desc, "policy", Box::new(augur::data::mask::KeepAll))
            .unwrap();
    let b = s.next_batch();
    assert_eq!(b.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(), vec![fields::STATES, fields::TIMESTEPS]);
    assert_eq!(shape(&b, fields::STATES), vec![5, 7, 4]);
    let e = Sampler::for_model(
        ds.clone(),
        SamplerConfig::default(),
        &desc,
        "autoencoder",
        Box::new(augur::data::mask::KeepAll),
    )
    .err()
    .unwrap();
    assert_eq!(e.to_string(), "<memory>: model 'toy' has no phase 'autoencoder' (it has [\"policy\"])");
    let mut bad = desc.clone();
    bad.config["observation_dim"] = serde_json::json!(29);
    let e =
        Sampler::for_model(ds.clone(), SamplerConfig::default(), &bad, "policy", Box::new(augur::data::mask::KeepAll))
            .err()
            .unwrap();
    assert_eq!(
        e.to_string(),
        "<memory>: key 'observation_dim': model 'toy' was created with observation_dim 29, the data gives 4"
    );

    let c = cfg(3, 2, GoalStrategy::UniformFuture);
    let err = |f: FieldSpec| Sampler::new(ds.clone(), c.clone(), &[f]).err().unwrap().to_string();
    assert_eq!(
        err(FieldSpec::f32("rewards", &[sym("B")], "")),
        format!("<memory>: key 'rewards': the sampler cannot fill field 'rewards' (it fills {:?})", fields::ALL)
    );
    assert_eq!(
        err(FieldSpec::f32(fields::STATES, &[sym("B"), sym("k"), Dim::Fixed(29)], "")),
        "<memory>: key 'states': field 'states' has shape [Symbol(\"B\"), Symbol(\"k\"), Fixed(29)] = [64, 3, 29], the sampler produces [\"B\", \"k\", \"observation_dim\"] = [64, 3, 4]"
    );
    assert_eq!(
        err(FieldSpec::f32(fields::VALID, &[sym("B"), sym("k")], "")),
        "<memory>: key 'valid': field 'valid' is bool, the spec asks for f32"
    );
    assert_eq!(
        err(FieldSpec::f32(fields::STATES, &[sym("B"), sym("T"), sym("observation_dim")], "")),
        "<memory>: key 'states': unknown shape symbol 'T' in field 'states'"
    );
    // Episodes too short for full windows.
    let mut c = cfg(40, 2, GoalStrategy::ReleasedCode);
    c.window = WindowPolicy::FullHistory;
    assert_eq!(
        Sampler::new(ds, c, &[]).err().unwrap().to_string(),
        "<memory>: no episode is long enough to sample from (k = 40, window policy FullHistory)"
    );
}

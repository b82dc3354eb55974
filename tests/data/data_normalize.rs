//! Host-side state normalisation end to end without a plugin: statistics of a crafted dataset,
//! normalised sampler batches for a model that asks for `mean_std` (states, future states,
//! lookahead states, projected goals; padding stays zero), the rollout context applying the
//! identical transform, predictions mapped back; and goal indices chosen by the caller
//! (`next_batch_with_goals`, the path rhai goal functions take).

use crate::support;

use augur::data::goal::{GoalProjection, GoalStrategy};
use augur::data::mask::KeepAll;
use augur::data::normalize::Normalization;
use augur::data::sampler::{GoalIndexFn, Sampler, SamplerConfig, all_fields};
use augur::data::{Dataset, DatasetBuilder, SegmentOptions};
use augur::rollout::ContextBuffer;
use augur_plugin::spec::{Dim, FieldSpec, ModelDescription, PhaseSpec};
use augur_plugin::{Tensor, TensorData, fields};
use serde_json::json;
use std::sync::Arc;
use support::batch::{bools, f32s};

const LENS: [usize; 3] = [4, 9, 15];

/// obs[i] = [i, 10·episode, −3 + 0.5·step, 7 (constant)]: distinct per-dim scales, one constant
/// dim.
fn crafted() -> Arc<Dataset> {
    let mut b = DatasetBuilder::new(4, 1);
    let mut i = 0;
    for (e, &len) in LENS.iter().enumerate() {
        for t in 0..len {
            b.push(
                &[i as f32, 10.0 * e as f32, -3.0 + 0.5 * t as f32, 7.0],
                &[0.1 * t as f32],
                0.0,
                false,
                t + 1 == len,
                &[],
            );
            i += 1;
        }
    }
    Arc::new(b.finish(&SegmentOptions::default()))
}

/// A model description that asks for every field the sampler fills.
fn desc(normalization: &str) -> ModelDescription {
    let fs = all_fields();
    ModelDescription {
        id: "toy".into(),
        phases: vec![PhaseSpec { name: "train".into(), fields: fs.clone() }],
        context: fs
            .into_iter()
            .filter(|f| [fields::STATES, fields::GOALS, fields::VALID].contains(&f.name.as_str()))
            .collect(),
        predictions: vec![],
        observation_dim: 4,
        action_dim: 1,
        config: json!({ "k": 3, "L": 5, "K": 2, "state_normalization": normalization }),
        parameters: Default::default(),
        ..Default::default()
    }
}

fn cfg(projection: GoalProjection) -> SamplerConfig {
    SamplerConfig { batch_size: 48, goal: GoalStrategy::UniformFuture, projection, seed: 5, ..SamplerConfig::default() }
}

#[test]
fn statistics_are_the_per_dimension_mean_and_population_std() {
    let ds = crafted();
    let n = Normalization::from_dataset(&ds, &GoalProjection::Indices(vec![2, 0])).unwrap();
    let rows: Vec<&[f32]> = (0..ds.len()).map(|i| ds.observation(i)).collect();
    for d in 0..4 {
        let xs: Vec<f64> = rows.iter().map(|r| r[d] as f64).collect();
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let s = (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((n.observation_mean[d] as f64 - m).abs() < 1e-5, "mean {d}");
        let want = if s < augur::data::normalize::MIN_STD { 1.0 } else { s };
        assert!((n.observation_std[d] as f64 - want).abs() < 1e-5, "std {d}: {} vs {want}", n.observation_std[d]);
    }
    assert_eq!(n.observation_std[3], 1.0, "the constant dim is centred only");
    assert_eq!(n.goal_mean, vec![n.observation_mean[2], n.observation_mean[0]]);
    assert_eq!(n.goal_std, vec![n.observation_std[2], n.observation_std[0]]);
}

#[test]
fn a_normalising_models_batches_are_normalised_and_padding_stays_zero() {
    let ds = crafted();
    let proj = GoalProjection::Indices(vec![0, 2]);
    let raw_desc = desc("none");
    let norm_desc = desc("mean_std");
    let mut raw = Sampler::for_model(ds.clone(), cfg(proj.clone()), &raw_desc, "train", Box::new(KeepAll)).unwrap();
    let mut normed = Sampler::for_model(ds.clone(), cfg(proj.clone()), &norm_desc, "train", Box::new(KeepAll)).unwrap();
    assert!(raw.normalization().is_none());
    let n = normed.normalization().expect("computed from the dataset").clone();
    assert_eq!(*n, Normalization::from_dataset(&ds, &proj).unwrap());
    for _ in 0..3 {
        let (r, z) = (raw.next_batch(), normed.next_batch());
        let check = |name: &str, valid: &[u8], mean: &[f32], std: &[f32]| {
            let (rv, zv) = (f32s(&r, name), f32s(&z, name));
            assert_eq!(rv.len(), zv.len());
            let d = mean.len();
            for (row, (rr, zz)) in rv.chunks(d).zip(zv.chunks(d)).enumerate() {
                let is_real = valid.is_empty() || valid[row] == 1;
                for j in 0..d {
                    let want = if is_real { (rr[j] - mean[j]) / std[j] } else { 0.0 };
                    assert!(
                        (zz[j] - want).abs() < 1e-5,
                        "{name} row {row} dim {j}: {} vs {want} (raw {})",
                        zz[j],
                        rr[j]
                    );
                }
            }
        };
        let (om, os) = (&n.observation_mean, &n.observation_std);
        check(fields::STATES, bools(&r, fields::VALID), om, os);
        check(fields::FUTURE_STATES, bools(&r, fields::FUTURE_VALID), om, os);
        check(fields::LOOKAHEAD_STATES, bools(&r, fields::VALID), om, os);
        check(fields::GOALS, &[], &n.goal_mean, &n.goal_std);
        // Everything else is untouched.
        assert_eq!(f32s(&r, fields::ACTIONS), f32s(&z, fields::ACTIONS));
        assert_eq!(bools(&r, fields::VALID), bools(&z, fields::VALID));
        // Some padding was actually exercised (k = 3 over episodes of 4..15 steps).
        assert!(bools(&r, fields::VALID).contains(&0) && bools(&r, fields::FUTURE_VALID).contains(&0));
    }
}

#[test]
fn statistics_must_match_the_model_and_the_data() {
    let ds = crafted();
    let mut c = cfg(GoalProjection::Identity);
    let stats = Normalization::from_dataset(&ds, &GoalProjection::Identity).unwrap();
    c.normalization = Some(Arc::new(stats.clone()));
    let e =
        Sampler::for_model(ds.clone(), c.clone(), &desc("none"), "train", Box::new(KeepAll)).err().unwrap().to_string();
    assert!(e.contains("'toy'") && e.contains("\"none\""), "{e}");
    let mut short = stats.clone();
    short.observation_mean.pop();
    c.normalization = Some(Arc::new(short));
    let e = Sampler::for_model(ds.clone(), c, &desc("mean_std"), "train", Box::new(KeepAll)).err().unwrap().to_string();
    assert!(e.contains("observation_mean has 3 entries") && e.contains("observation dim is 4"), "{e}");
    let e = Sampler::for_model(ds, cfg(GoalProjection::Identity), &desc("zscore"), "train", Box::new(KeepAll))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("state_normalization") && e.contains("\"mean_std\""), "{e}");
}

fn spec(name: &str, rank: usize) -> FieldSpec {
    FieldSpec::f32(name, &vec![Dim::Symbol("B".into()); rank], "")
}

/// Evaluation sees the same transform as training: the newest state of a rollout context equals
/// the training batch's normalisation of the same raw state, the goal likewise, and predicted
/// states come back to raw units (normalise → model output → raw is the identity).
#[test]
fn rollout_contexts_apply_the_training_transform_and_predictions_come_back_raw() {
    let ds = crafted();
    let proj = GoalProjection::Indices(vec![0, 2]);
    let n = Arc::new(Normalization::from_dataset(&ds, &proj).unwrap());
    let mut ctx = ContextBuffer::new(2, 3, 4, 1, 2).with_normalization(Some(n.clone())).unwrap();
    let (s0, s1, g) =
        (ds.observation(5).to_vec(), ds.observation(6).to_vec(), [ds.observation(12)[0], ds.observation(12)[2]]);
    ctx.reset(0, &s0, &g, 1.0);
    ctx.reset(1, &s1, &g, 1.0);
    ctx.record_step(0, &[0.2], 0.0, &s1);
    assert_eq!(ctx.current_state(0), s1.as_slice(), "the buffer keeps raw states");
    let f = ctx.fields(&[spec(fields::STATES, 3), spec(fields::GOALS, 2)]).unwrap();
    let states = f[0].1.as_f32().unwrap();
    let goals = f[1].1.as_f32().unwrap();
    let norm = |x: &[f32], m: &[f32], s: &[f32]| -> Vec<f32> {
        x.iter().zip(m).zip(s).map(|((x, m), s)| (x - m) / s).collect()
    };
    // env 0: [pad, s0, s1]; env 1: [pad, pad, s1].
    assert_eq!(&states[0..4], &[0.0; 4]);
    assert_eq!(&states[4..8], norm(&s0, &n.observation_mean, &n.observation_std).as_slice());
    assert_eq!(&states[8..12], norm(&s1, &n.observation_mean, &n.observation_std).as_slice());
    assert_eq!(&states[12..20], &[0.0; 8]);
    assert_eq!(&goals[0..2], norm(&g, &n.goal_mean, &n.goal_std).as_slice());
    // The same raw state in a training batch gets the same numbers.
    let mut s = Sampler::for_model(ds.clone(), cfg(proj), &desc("mean_std"), "train", Box::new(KeepAll)).unwrap();
    let b = s.next_batch();
    let (raw_rows, z_rows) = (&ds.observations, f32s(&b, fields::STATES));
    let mut matched = 0;
    for z in z_rows.chunks(4).filter(|r| r.iter().any(|x| *x != 0.0)) {
        let row = (0..ds.len())
            .find(|&i| norm(&raw_rows[i * 4..i * 4 + 4], &n.observation_mean, &n.observation_std) == z)
            .expect("every batch row is a normalised dataset row");
        if row == 6 {
            assert_eq!(z, &states[8..12]);
        }
        matched += 1;
    }
    assert!(matched > 0);
    // predict outputs: a model that predicts the normalised context back shows raw states.
    let mut preds = vec![
        ("future_states".to_string(), Tensor { shape: vec![1, 1, 4], data: TensorData::F32(states[8..12].to_vec()) }),
        ("waypoint".to_string(), Tensor { shape: vec![1, 2], data: TensorData::F32(goals[0..2].to_vec()) }),
        ("action".to_string(), Tensor { shape: vec![1, 1], data: TensorData::F32(vec![0.7]) }),
    ];
    ctx.raw_predictions(&mut preds);
    let back = preds[0].1.as_f32().unwrap();
    assert!(back.iter().zip(&s1).all(|(a, b)| (a - b).abs() < 1e-4), "{back:?} vs {s1:?}");
    let wp = preds[1].1.as_f32().unwrap();
    assert!((wp[0] - g[0]).abs() < 1e-4 && (wp[1] - g[1]).abs() < 1e-4, "{wp:?}");
    assert_eq!(preds[2].1.as_f32().unwrap(), &[0.7], "actions are not states");
    // Statistics of other dims are refused by the buffer.
    assert!(
        ContextBuffer::new(1, 3, 5, 1, 2).with_normalization(Some(n)).err().unwrap().contains("observation dim is 5")
    );
}

/// Goal indices from the caller, recorded, are exactly the goals in the batch.
struct Midpoint {
    seen: Vec<(usize, usize, usize, usize)>,
}

impl GoalIndexFn for Midpoint {
    fn goal_index(&mut self, episode: usize, t: usize, len: usize) -> Result<usize, String> {
        let g = t + (len - 1 - t) / 2;
        self.seen.push((episode, t, len, g));
        Ok(g)
    }
}

struct OutOfRange;

impl GoalIndexFn for OutOfRange {
    fn goal_index(&mut self, _: usize, _: usize, len: usize) -> Result<usize, String> {
        Ok(len)
    }
}

#[test]
fn caller_chosen_goal_indices_are_the_goals_in_the_batch() {
    let ds = crafted();
    let specs: Vec<FieldSpec> = all_fields()
        .into_iter()
        .filter(|f| [fields::GOALS, fields::STATES, fields::VALID].contains(&f.name.as_str()))
        .collect();
    let c = SamplerConfig { batch_size: 40, k: 2, future_len: 0, seed: 3, ..SamplerConfig::default() };
    let mut s = Sampler::new(ds.clone(), c, &specs).unwrap();
    let mut f = Midpoint { seen: vec![] };
    let b = s.next_batch_with_goals(&mut f).unwrap();
    assert_eq!(f.seen.len(), 40, "one call per window, in batch order");
    let goals = f32s(&b, fields::GOALS);
    let states = f32s(&b, fields::STATES);
    for (i, &(ep, t, len, g)) in f.seen.iter().enumerate() {
        assert_eq!(len, LENS[ep]);
        assert!(t < len);
        let start = ds.episodes[ep].start;
        assert_eq!(&goals[i * 4..(i + 1) * 4], ds.observation(start + g), "window {i}");
        // obs[0] is the row index: the window's newest state is row start + t.
        assert_eq!(states[(i * 2 + 1) * 4], (start + t) as f32);
    }
    let e = s.next_batch_with_goals(&mut OutOfRange).unwrap_err();
    assert!(e.contains("outside") && e.contains("length"), "{e}");
}

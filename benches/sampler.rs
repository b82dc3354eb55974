//! Sampler throughput for the PCDT paper config (k = 10, L = 100, B = 256, 29-D obs, 8-D
//! actions): batches/s and samples/s, synchronous and through the prefetch thread.
//!
//! `cargo bench -p augur --bench sampler`

use augur::data::mask::ReleasedTwoLevel;
use augur::data::sampler::{Sampler, SamplerConfig};
use augur::data::{DatasetBuilder, Rng, SegmentOptions};
use augur_plugin::fields;
use augur_plugin::spec::{Dim, FieldSpec};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let n = 1_000_000;
    let mut rng = Rng::new(2);
    let mut b = DatasetBuilder::new(29, 8);
    let obs: Vec<f32> = (0..29).map(|_| rng.f64() as f32).collect();
    for i in 0..n {
        b.push(&obs, &[0.1; 8], 0.0, false, i % 1001 == 1000, &[]);
    }
    let ds = Arc::new(b.finish(&SegmentOptions::antmaze()));
    let s = |x: &str| Dim::Symbol(x.into());
    let boolf = |name: &str, shape: Vec<Dim>| FieldSpec {
        name: name.into(),
        dtype: "bool".into(),
        shape,
        description: String::new(),
    };
    // What PCDT's stage-1 + stage-2 batches need.
    let specs = vec![
        FieldSpec::f32(fields::STATES, &[s("B"), s("k"), s("observation_dim")], ""),
        boolf(fields::VALID, vec![s("B"), s("k")]),
        boolf(fields::KEEP, vec![s("B"), s("k")]),
        FieldSpec::f32(fields::ACTIONS, &[s("B"), s("k"), s("action_dim")], ""),
        FieldSpec::f32(fields::GOALS, &[s("B"), s("goal_dim")], ""),
        FieldSpec::f32(fields::FUTURE_STATES, &[s("B"), s("L"), s("observation_dim")], ""),
        boolf(fields::FUTURE_VALID, vec![s("B"), s("L")]),
        FieldSpec {
            name: fields::TIMESTEPS.into(),
            dtype: "i64".into(),
            shape: vec![s("B"), s("k")],
            description: String::new(),
        },
    ];
    let cfg = SamplerConfig { batch_size: 256, k: 10, future_len: 100, seed: 3, ..SamplerConfig::default() };
    let make =
        || Sampler::with_mask(ds.clone(), cfg.clone(), &specs, Box::new(ReleasedTwoLevel::default())).expect("sampler");

    let mut sampler = make();
    for _ in 0..20 {
        std::hint::black_box(sampler.next_batch());
    }
    let iters = 2000;
    let t = Instant::now();
    for _ in 0..iters {
        std::hint::black_box(sampler.next_batch());
    }
    let sync = iters as f64 / t.elapsed().as_secs_f64();
    println!("sync:     {:.0} batches/s, {:.0} samples/s (k=10, L=100, B=256, obs 29, act 8)", sync, sync * 256.0);

    let mut p = make().prefetch(8);
    for _ in 0..20 {
        std::hint::black_box(p.next_batch());
    }
    let t = Instant::now();
    for _ in 0..iters {
        std::hint::black_box(p.next_batch());
    }
    let pre = iters as f64 / t.elapsed().as_secs_f64();
    println!("prefetch: {:.0} batches/s, {:.0} samples/s (consumer does nothing; depth 8)", pre, pre * 256.0);
    println!(
        "one batch = {:.2} MB of tensors",
        (256 * (10 * 29 + 10 * 8 + 29 + 100 * 29) * 4 + 256 * (10 + 10 + 100) + 256 * 10 * 8) as f64 / 1e6
    );
}

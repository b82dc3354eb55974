//! Training throughput of the baselines (DT_R, DT_G, WT, GCBC, BC): policy samples per second at
//! AntMaze's dims (observation 29, action 8, full-state goal 29), batch 256, each model's default
//! config, on a synthetic batch built from its own description.
//!
//! Run: `cargo bench -p augur-model-baselines --bench train_throughput [-- --batch N --steps N]`.
//! Threads: candle's (`RAYON_NUM_THREADS`, default all cores); candle's own pool gets no workers
//! (`CANDLE_NUM_THREADS=1` unless set), as in the augur binary.

use augur_plugin::serde_json::{Value, json};
use augur_plugin::spec::{Dim, FieldSpec, ModelDescription};
use augur_plugin::{Batch, Rng, Tensor, TensorData};
use std::time::Instant;

const OBS: usize = 29;
const ACT: usize = 8;
const GOAL: usize = 29;

fn dim(d: &Dim, batch: usize, desc: &ModelDescription) -> usize {
    match d {
        Dim::Fixed(n) => *n as usize,
        Dim::Symbol(s) => match s.as_str() {
            "B" => batch,
            "observation_dim" => desc.observation_dim,
            "action_dim" => desc.action_dim,
            "goal_dim" => GOAL,
            "k" => desc.context_length(),
            other => desc.config.get(other).and_then(Value::as_u64).unwrap_or_else(|| panic!("dim {other}")) as usize,
        },
    }
}

fn synthetic(fields: &[FieldSpec], batch: usize, desc: &ModelDescription, rng: &mut Rng) -> Vec<(String, Tensor)> {
    fields
        .iter()
        .map(|f| {
            let shape: Vec<usize> = f.shape.iter().map(|d| dim(d, batch, desc)).collect();
            let n: usize = shape.iter().product();
            let data = match f.dtype.as_str() {
                "f32" => TensorData::F32((0..n).map(|_| (0.5 * rng.normal()) as f32).collect()),
                "i64" => TensorData::I64((0..n).map(|i| (i % 50) as i64).collect()),
                _ => TensorData::Bool(vec![1; n]),
            };
            (f.name.clone(), Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data })
        })
        .collect()
}

fn main() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        // As the augur binary runs its plugins (src/priority.rs): candle's own pool without
        // workers, augur-nn's pools doing the splitting. SAFETY: no other thread exists yet.
        unsafe { std::env::set_var("CANDLE_NUM_THREADS", "1") };
    }
    let mut args = std::env::args().skip(1);
    let (mut batch, mut steps, mut only) = (256usize, 10usize, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--batch" => batch = args.next().and_then(|v| v.parse().ok()).expect("--batch N"),
            "--steps" => steps = args.next().and_then(|v| v.parse().ok()).expect("--steps N"),
            "--only" => only = args.next(),
            _ => {}
        }
    }
    println!(
        "baseline   phase     samples/s   (batch {batch}, median of {steps} steps, backend {})",
        augur_nn::matmul_backend()
    );
    for id in ["dt-return", "dt-goal", "wt", "gcbc", "bc"] {
        if only.as_deref().is_some_and(|o| o != id) {
            continue;
        }
        let config = json!({"observation_dim": OBS, "action_dim": ACT, "goal_dim": GOAL, "seed": 0});
        let mut model = augur_model_baselines::create(id, &config).unwrap_or_else(|e| panic!("{id}: {e}"));
        let desc = model.describe();
        let mut rng = Rng::new(1);
        for phase in &desc.phases {
            let items = synthetic(&phase.fields, batch, &desc, &mut rng);
            let b = Batch { fields: items.iter().map(|(n, t)| (n.as_str(), t.view())).collect() };
            for _ in 0..2 {
                model.train_step(&phase.name, &b).unwrap();
            }
            let mut times: Vec<f64> = (0..steps)
                .map(|_| {
                    let t = Instant::now();
                    model.train_step(&phase.name, &b).unwrap();
                    t.elapsed().as_secs_f64()
                })
                .collect();
            times.sort_by(f64::total_cmp);
            let med = times[times.len() / 2];
            println!("{id:<10} {:<9} {:>9.0}", phase.name, batch as f64 / med);
        }
    }
}

//! PCDT training throughput (samples/s) for both phases and single-context act latency, at the
//! paper config (AntMaze dims obs 29, act 8, goal 29; hidden 256, k 10, L 100), batch 256.
//!
//! `cargo bench -p augur-model-pcdt --bench train_throughput -- [options]`
//!
//! Options (all optional):
//!   --batch N          training batch size (256)
//!   --hidden N         hidden size of every transformer (256, the paper's)
//!   --obs N --act N    state (= goal) and action sizes (29, 8: AntMaze; Kitchen is 60, 9)
//!   --k N --L N        history and future lengths (10, 100: AntMaze; Kitchen 5, 40)
//!   --layers N         policy layers (4; the paper's Kitchen recipes use 5 or 6)
//!   --steps N          timed steps per phase; the median is reported (5)
//!   --warmup N         untimed steps first (2)
//!   --act-steps N      timed act calls (50, after 5 warmup calls)
//!   --threads N        CPU threads for candle's matmuls and rayon (2; sets RAYON_NUM_THREADS
//!                      unless it is already set in the environment; candle's own pool gets
//!                      no workers, CANDLE_NUM_THREADS=1, as in the augur binary, unless set)
//!   --no-action-tokens (z_t, s_t) tokens, the layout torch_pcdt.py uses without --action-tokens
//!   --act-batch N      contexts of the batched act call timed beside the single one (100):
//!                      `act_batch_ms` and `act_batch_speedup` (contexts/s batched over single)
//!   --phase ae|policy|act|all   what to time (all)
//!   --background-train the workbench's normal state: act latency is timed once idle and once
//!                      while a second PCDT trains (policy phase, batch 64) on a thread of this
//!                      process at the priority the workbench's job threads have (nice
//!                      `AUGUR_TRAIN_NICE`, 10), and the training rate alone and beside 10 Hz act calls
//!                      (`act_latency_loaded_ms`, `act_loaded_over_idle`, `background_train_*`)
//!
//! The roofline: the bench also times augur-nn's fused linear on a large square product
//! (`gemm_peak_gflops`, the most this machine's matmul path reaches, measured in the same run)
//! and counts each phase's matmul work from the config (`*_gflop_per_sample`, forward + backward;
//! the policy phase includes the frozen encoder's forward pass), so `*_gflops` and `*_of_peak`
//! say how close a phase is to what the arithmetic allows: a speed target whose GFLOP/s exceeds
//! `gemm_peak_gflops` cannot be met without doing less arithmetic.
//!
//! Prints one JSON line (plus `ae_cpu_ms` / `policy_cpu_ms`: median CPU time per step over all
//! threads, steadier than wall time on a loaded machine) in the same shape as the PyTorch yardstick `torch_pcdt.py` (kept outside this repository), so the two can be
//! compared directly (run torch_pcdt.py with `--threads` equal to this bench's `--threads`, and
//! with `--action-tokens` unless `--no-action-tokens` is given here).
//!
//! To match torch_pcdt.py the policy phase uses AdamW (lr 1e-4, weight decay 1e-4); the
//! autoencoder phase uses Adam 1e-4 with gradient clipping 1.0 (the crate defaults). Dropout is
//! 0.1 everywhere, as in both models' defaults.

use augur_plugin::serde_json::json;
use augur_plugin::{Batch, Model, Rng, Tensor, TensorData};
use std::time::Instant;

struct Args {
    batch: usize,
    steps: usize,
    warmup: usize,
    act_steps: usize,
    threads: usize,
    action_tokens: bool,
    phase: String,
    background_train: bool,
    act_batch: usize,
    hidden: usize,
    obs: usize,
    act: usize,
    k: usize,
    l: usize,
    layers: usize,
}

fn parse_args() -> Args {
    let mut a = Args {
        batch: 256,
        steps: 5,
        warmup: 2,
        act_steps: 50,
        threads: 2,
        action_tokens: true,
        phase: "all".into(),
        background_train: false,
        act_batch: 100,
        hidden: 256,
        obs: 29,
        act: 8,
        k: 10,
        l: 100,
        layers: 4,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut num = |name: &str| -> usize {
            it.next().and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{name} needs a number"))
        };
        match arg.as_str() {
            "--batch" => a.batch = num("--batch"),
            "--steps" => a.steps = num("--steps").max(1),
            "--warmup" => a.warmup = num("--warmup"),
            "--act-steps" => a.act_steps = num("--act-steps").max(1),
            "--threads" => a.threads = num("--threads").max(1),
            "--no-action-tokens" => a.action_tokens = false,
            "--background-train" => a.background_train = true,
            "--act-batch" => a.act_batch = num("--act-batch").max(1),
            "--hidden" => a.hidden = num("--hidden").max(1),
            "--obs" => a.obs = num("--obs").max(1),
            "--act" => a.act = num("--act").max(1),
            "--k" => a.k = num("--k").max(1),
            "--L" => a.l = num("--L"),
            "--layers" => a.layers = num("--layers").max(1),
            "--phase" => a.phase = it.next().expect("--phase needs ae|policy|act|all"),
            // `cargo bench` passes `--bench`; ignore it and anything unknown.
            _ => {}
        }
    }
    a
}

fn f32t(shape: &[usize], data: Vec<f32>) -> Tensor {
    Tensor::f32(shape.iter().map(|&d| d as i64).collect(), data)
}

fn boolt(shape: &[usize], data: Vec<u8>) -> Tensor {
    Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data: TensorData::Bool(data) }
}

/// A synthetic batch like torch_pcdt.py's: normal states/goals, uniform actions in [-1, 1],
/// ~70% of history states kept, everything valid.
fn synthetic(b: usize, a: &Args, rng: &mut Rng) -> Vec<(String, Tensor)> {
    let (obs, act, k, l) = (a.obs, a.act, a.k, a.l);
    let mut normal = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.normal() as f32).collect() };
    let states = normal(b * k * obs);
    let future = normal(b * l * obs);
    let goals = normal(b * obs);
    let actions: Vec<f32> = (0..b * k * act).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
    let keep: Vec<u8> = (0..b * k).map(|_| u8::from(rng.next_f64() > 0.3)).collect();
    vec![
        ("states".into(), f32t(&[b, k, obs], states)),
        ("valid".into(), boolt(&[b, k], vec![1; b * k])),
        ("keep".into(), boolt(&[b, k], keep)),
        ("goals".into(), f32t(&[b, obs], goals)),
        ("future_states".into(), f32t(&[b, l, obs], future)),
        ("future_valid".into(), boolt(&[b, l], vec![1; b * l])),
        ("actions".into(), f32t(&[b, k, act], actions)),
    ]
}

fn as_batch(items: &[(String, Tensor)]) -> Batch<'_> {
    Batch { fields: items.iter().map(|(n, t)| (n.as_str(), t.view())).collect() }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// CPU time of the whole process so far (all threads, user + system), in seconds, from each
/// thread's `/proc/self/task/*/schedstat` (ns); `None` where that is unavailable (non-Linux).
/// On a loaded machine this is a steadier measure of the work done than wall time.
fn cpu_seconds() -> Option<f64> {
    let mut ns = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        ns += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

/// Seconds per call: `warmup` untimed calls, then the median of `steps` timed calls; also the
/// median CPU seconds per call (all threads), where available.
fn time_it(warmup: usize, steps: usize, mut f: impl FnMut()) -> (f64, f64, f64, Option<f64>) {
    for _ in 0..warmup {
        f();
    }
    let (times, cpu): (Vec<f64>, Vec<Option<f64>>) = (0..steps)
        .map(|_| {
            let c = cpu_seconds();
            let t = Instant::now();
            f();
            let wall = t.elapsed().as_secs_f64();
            (wall, c.zip(cpu_seconds()).map(|(a, b)| b - a))
        })
        .unzip();
    let (lo, hi) = times.iter().fold((f64::MAX, 0f64), |(lo, hi), &t| (lo.min(t), hi.max(t)));
    let cpu: Option<Vec<f64>> = cpu.into_iter().collect();
    (median(times), lo, hi, cpu.map(median))
}

/// A second PCDT trains (policy phase, batch 64) on a thread of this process, as a workbench job
/// does. Returns the median act latency (s) while it trains, and its training rate (steps/s)
/// alone and while act is called at 10 Hz.
fn background(
    config: &augur_plugin::serde_json::Value,
    model: &mut impl Model,
    ctx: &Batch,
    a: &Args,
) -> (f64, f64, f64) {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    let stop = Arc::new(AtomicBool::new(false));
    let steps = Arc::new(AtomicU64::new(0));
    let (s2, n2, cfg) = (stop.clone(), steps.clone(), config.clone());
    let data = synthetic(64, a, &mut Rng::new(9));
    let trainer = std::thread::spawn(move || {
        // As the workbench's job thread: training yields to interactive work.
        augur_nn::pool::lower_thread_priority(augur_nn::pool::train_nice());
        let mut other = augur_model_pcdt::build(&cfg).expect("build pcdt");
        let batch = as_batch(&data);
        while !s2.load(Ordering::SeqCst) {
            other.train_step(augur_model_pcdt::PHASE_POLICY, &batch).expect("background step");
            n2.fetch_add(1, Ordering::SeqCst);
        }
    });
    while steps.load(Ordering::SeqCst) < 2 {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let rate = |secs: f64, during: &mut dyn FnMut()| {
        let (t0, n0) = (Instant::now(), steps.load(Ordering::SeqCst));
        while t0.elapsed().as_secs_f64() < secs {
            during();
        }
        (steps.load(Ordering::SeqCst) - n0) as f64 / t0.elapsed().as_secs_f64()
    };
    let alone = rate(4.0, &mut || std::thread::sleep(std::time::Duration::from_millis(20)));
    let mut action = vec![0f32; a.act];
    let mut times = Vec::new();
    let beside = rate(4.0, &mut || {
        let t = Instant::now();
        model.act(ctx, &mut action).expect("act");
        times.push(t.elapsed().as_secs_f64());
        std::thread::sleep(std::time::Duration::from_millis(100).saturating_sub(t.elapsed()));
    });
    let (loaded, _, _, _) = time_it(0, a.act_steps, || model.act(ctx, &mut action).expect("act"));
    times.push(loaded);
    stop.store(true, Ordering::SeqCst);
    trainer.join().unwrap();
    (median(times), alone, beside)
}

/// Multiply-adds of one transformer layer over `n` tokens of width `h` with feed-forward width
/// `f`: the four attention projections, the MLP, and the n×n scores and weighted sum.
fn layer_macs(n: usize, h: usize, f: usize) -> f64 {
    (n * (4 * h * h + 2 * h * f) + 2 * n * n * h) as f64
}

/// Matmul FLOPs per sample of (autoencoder step, policy step, one act), counted from the bench's
/// config (the PCDT defaults: 2 encoder layers, 1 decoder layer, feed-forward 4·hidden, no latent
/// projection). A training step costs 3× its forward pass (forward, and two products per layer
/// backward); the policy step also runs the frozen encoder forward. Elementwise work (LayerNorm,
/// softmax, GELU, the optimizer) is not counted: it is a few per cent of the FLOPs here.
fn matmul_flops(a: &Args) -> (f64, f64, f64) {
    let (h, f, k, l, o) = (a.hidden, 4 * a.hidden, a.k, a.l, a.obs);
    // Encoder: [g, E_1..E_k, s_1..s_k], 2 layers; goal and state embeddings.
    let encoder = 2.0 * layer_macs(1 + 2 * k, h, f) + ((1 + k) * o * h) as f64;
    // Decoder: k codes + k+L mask tokens, 1 layer; the state head on the k+L targets.
    let decoder = layer_macs(2 * k + l, h, f) + ((k + l) * h * o) as f64;
    // Policy: (z, s[, a]) tokens per step, `layers` layers; embeddings and the action head.
    let per_step = if a.action_tokens { 3 } else { 2 };
    let policy = a.layers as f64 * layer_macs(per_step * k, h, f)
        + (k * (o * h + if a.action_tokens { a.act * h } else { 0 } + h * a.act)) as f64;
    let fwd = |macs: f64| 2.0 * macs;
    (3.0 * fwd(encoder + decoder), fwd(encoder) + 3.0 * fwd(policy), fwd(encoder + policy))
}

/// GFLOP/s of augur-nn's fused linear (the path every layer's matmuls take, on its worker
/// threads) on a 1536² × 1536² product: the ceiling for this machine's matmuls.
fn gemm_peak_gflops() -> f64 {
    use augur_nn::candle_core::{Device, Tensor as T};
    let n = 1536;
    let w = T::randn(0f32, 1.0, (n, n), &Device::Cpu).expect("weight");
    let x = T::randn(0f32, 1.0, (n, n), &Device::Cpu).expect("input");
    let layer = augur_nn::candle_nn::Linear::new(w, None);
    let (t, _, _, _) = time_it(2, 7, || {
        augur_nn::linear_forward(&layer, &x).expect("matmul");
    });
    2.0 * (n * n * n) as f64 / t / 1e9
}

fn main() {
    let a = parse_args();
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: single-threaded here, before candle or rayon start any thread.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", a.threads.to_string()) };
    }
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        // As the augur binary runs its plugins (src/priority.rs): candle's own pool without
        // workers, augur-nn's pools doing the splitting. SAFETY: as above.
        unsafe { std::env::set_var("CANDLE_NUM_THREADS", "1") };
    }
    let threads = candle_core::utils::get_num_threads();

    let config = json!({
        "observation_dim": a.obs, "action_dim": a.act, "goal_dim": a.obs,
        "k": a.k, "L": a.l, "hidden": a.hidden, "policy_layers": a.layers,
        "action_tokens": a.action_tokens,
        "policy_optimizer": "adamw", "policy_weight_decay": 1e-4,
        "seed": 0,
    });
    let mut model = augur_model_pcdt::build(&config).expect("build pcdt");
    let mut rng = Rng::new(0);
    let data = synthetic(a.batch, &a, &mut rng);
    let batch = as_batch(&data);
    let b = a.batch as f64;
    let want = |p: &str| a.phase == "all" || a.phase == p;

    let mut out = json!({
        "candle": "0.11", "threads": threads, "candle_pool_threads": std::env::var("CANDLE_NUM_THREADS").ok(), "batch": a.batch, "obs": a.obs, "act": a.act, "k": a.k, "L": a.l, "layers": a.layers, "hidden": a.hidden,
        "action_tokens": a.action_tokens, "steps": a.steps,
    });
    let peak = gemm_peak_gflops();
    let (ae_flop, policy_flop, act_flop) = matmul_flops(&a);
    out["gemm_peak_gflops"] = json!(peak);
    out["ae_gflop_per_sample"] = json!(ae_flop / 1e9);
    out["policy_gflop_per_sample"] = json!(policy_flop / 1e9);
    out["act_gflop"] = json!(act_flop / 1e9);
    // What a phase achieves at `samples_per_s`, and its share of the measured ceiling.
    let roofline = |out: &mut augur_plugin::serde_json::Value, phase: &str, samples_per_s: f64, flop: f64| {
        let gflops = samples_per_s * flop / 1e9;
        out[format!("{phase}_gflops")] = json!(gflops);
        out[format!("{phase}_of_peak")] = json!(gflops / peak);
    };
    if want("ae") {
        let (t, lo, hi, cpu) = time_it(a.warmup, a.steps, || {
            model.train_step(augur_model_pcdt::PHASE_AUTOENCODER, &batch).expect("autoencoder step");
        });
        out["ae_samples_per_s"] = json!(b / t);
        out["ae_step_ms"] = json!({"median": t * 1e3, "min": lo * 1e3, "max": hi * 1e3});
        out["ae_cpu_ms"] = json!(cpu.map(|c| c * 1e3));
        roofline(&mut out, "ae", b / t, ae_flop);
    }
    if want("policy") {
        let (t, lo, hi, cpu) = time_it(a.warmup, a.steps, || {
            model.train_step(augur_model_pcdt::PHASE_POLICY, &batch).expect("policy step");
        });
        out["policy_samples_per_s"] = json!(b / t);
        out["policy_step_ms"] = json!({"median": t * 1e3, "min": lo * 1e3, "max": hi * 1e3});
        out["policy_cpu_ms"] = json!(cpu.map(|c| c * 1e3));
        roofline(&mut out, "policy", b / t, policy_flop);
    }
    if want("act") {
        // One context (B = 1): the last window of the batch, all history valid and kept.
        let mut one = synthetic(1, &a, &mut rng);
        for (name, t) in one.iter_mut() {
            if name == "keep" {
                *t = boolt(&[1, a.k], vec![1; a.k]);
            }
        }
        let ctx = as_batch(&one);
        let mut action = vec![0f32; a.act];
        let (t, lo, hi, _) = time_it(5, a.act_steps, || model.act(&ctx, &mut action).expect("act"));
        out["act_latency_ms"] = json!(t * 1e3);
        out["act_latency_ms_range"] = json!([lo * 1e3, hi * 1e3]);
        roofline(&mut out, "act", 1.0 / t, act_flop);
        // N contexts in one call, as parallel evaluation episodes are acted on.
        let n = a.act_batch;
        let mut many = synthetic(n, &a, &mut rng);
        for (name, t) in many.iter_mut() {
            if name == "keep" {
                *t = boolt(&[n, a.k], vec![1; n * a.k]);
            }
        }
        let ctxs = as_batch(&many);
        let mut actions = vec![0f32; n * a.act];
        let (tb, _, _, _) = time_it(2, (a.act_steps / 5).max(3), || model.act(&ctxs, &mut actions).expect("act"));
        out["act_batch"] = json!(n);
        out["act_batch_ms"] = json!(tb * 1e3);
        out["act_batch_speedup"] = json!(n as f64 * t / tb);
        roofline(&mut out, "act_batch", n as f64 / tb, act_flop);
        if a.background_train {
            let (loaded, alone, beside) = background(&config, &mut model, &ctx, &a);
            out["act_latency_loaded_ms"] = json!(loaded * 1e3);
            out["act_loaded_over_idle"] = json!(loaded / t);
            out["background_train_steps_per_s_alone"] = json!(alone);
            out["background_train_steps_per_s_beside_act"] = json!(beside);
        }
    }
    out["matmul"] = json!(augur_nn::matmul_backend());
    println!("{out}");
}

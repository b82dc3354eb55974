// Kitchen on a CPU: GCBC and PCDT on the generated kitchen-mixed-v0 (D4RL's size, 136,950
// transitions, from `augur collect --suite d4rl` or `augur collect kitchen-mixed-v0 --steps
// 136950`), each evaluated over 50 episodes of 280 steps with D4RL's observation noise. Score =
// target tasks completed / 4 × 100 (D4RL's normalised score).
//
//   augur collect kitchen-mixed-v0 --steps 136950 --out DIR/kitchen-mixed-v0.hdf5
//   AUGUR_DATA_PATH=DIR augur run scripts/kitchen_cpu.rhai      (release: about 50 min on 2 cores)
//
// Hyperparameters, in one place: GCBC as RvS-G's Kitchen setting at a CPU size (hidden
// [256, 256], dropout 0.1, batch 256, lr 1e-3, conditioned on the full 60-D observation: the
// "all tasks complete" state at evaluation); PCDT with the paper's Kitchen horizons (k 5,
// L 40) and policy depth/dropout (5 layers, 0.05; plugins/models/pcdt/METHOD.md §7) at hidden 64,
// with mean/std inputs (raw states beside it, the paper's default).

let smoke = is_def_var("AUGUR_SMOKE");
let id = "kitchen-mixed-v0";
// Smoke runs (tests) use the shipped small file.
let ds = dataset(if smoke { "kitchen-mixed-v0-small" } else { id }, #{ env: id });
let e = if smoke { env(id, #{ max_steps: 5 }) } else { env(id) };
let episodes = if smoke { 1 } else { 50 };
let rows = [];

let g = model("gcbc", #{ hidden: if smoke { [16] } else { [256, 256] }, dropout: 0.1, seed: 0 });
let full_observation = [];
for i in 0..60 { full_observation.push(i); }
train(g, ds, #{ steps: if smoke { 2 } else { 6000 }, batch: 256, lr: 1e-3, seed: 0, goal_dims: full_observation, name: "kitchen-cpu-gcbc" });
let ev = evaluate(g, e, #{ episodes: episodes, seed: 1000, name: "kitchen-cpu-eval-gcbc" });
rows.push(#{ method: "GCBC", score: fmt(ev.mean, 1), std: fmt(ev.std, 1), samples: "1.5M" });

for norm in ["mean_std", "none"] {
    let p = model("pcdt", #{ k: 5, L: if smoke { 8 } else { 40 }, hidden: if smoke { 16 } else { 64 },
                             policy_layers: if smoke { 1 } else { 5 }, policy_dropout: 0.05,
                             state_normalization: norm, seed: 0 });
    train(p, ds, #{ steps: if smoke { 2 } else { 1500 }, batch: 128, lr: 1e-3, seed: 0, name: `kitchen-cpu-pcdt-${norm}` });
    let ev = evaluate(p, e, #{ episodes: episodes, seed: 1000, name: `kitchen-cpu-eval-pcdt-${norm}` });
    rows.push(#{ method: `PCDT (${norm})`, score: fmt(ev.mean, 1), std: fmt(ev.std, 1), samples: "0.19M per phase" });
    if norm == "mean_std" && !smoke { save(p, `${runs_dir()}/pcdt-kitchen-mixed-v0.augur`); }
}
// The mean/std PCDT with a moving average of its policy's weights (`policy_ema`, not one of the
// paper's knobs) and twice the steps: without it the final checkpoint's score swings from
// 0 to 40 between checkpoints 250 steps apart, so it differs wildly from seed to seed
// (29.2 ± 21.0 over seeds 0-2 at 1500 + 1500; with the average 35.0, 36.0, 48.0 at 3000 + 3000,
// 39.7 ± 5.9; datasets/README.md).
let p = model("pcdt", #{ k: 5, L: if smoke { 8 } else { 40 }, hidden: if smoke { 16 } else { 64 },
                         policy_layers: if smoke { 1 } else { 5 }, policy_dropout: 0.05, policy_ema: 0.999,
                         state_normalization: "mean_std", seed: 0 });
train(p, ds, #{ steps: if smoke { 2 } else { 3000 }, batch: 128, lr: 1e-3, seed: 0, name: "kitchen-cpu-pcdt-ema" });
let ev = evaluate(p, e, #{ episodes: episodes, seed: 1000, name: "kitchen-cpu-eval-pcdt-ema" });
rows.push(#{ method: "PCDT (mean_std, policy EMA 0.999)", score: fmt(ev.mean, 1), std: fmt(ev.std, 1), samples: "0.38M per phase" });
// The same with a mixture-of-Gaussians action head (`action_head: "mixture"`, 5 components, not
// in the paper): after the microwave and the kettle the data go on to one of four subtasks.
// Acting with a component drawn by weight (with the most probable component the arm stops at
// the first handle: 0.0). At 3000 + 3000 steps it scored 42.0, 37.5 and 35.0 with seeds 0-2;
// the score follows the policy's steps, not the autoencoder's (1000 + 5500 steps: 49.5), so
// this row is table1.rhai's cpu recipe for Kitchen: 4 minutes of autoencoder, 11 of policy
// (about 2,700 + 8,500 steps × 128 on 2 cores; datasets/README.md has the seeds' scores).
let p = model("pcdt", #{ k: 5, L: if smoke { 8 } else { 40 }, hidden: if smoke { 16 } else { 64 },
                         policy_layers: if smoke { 1 } else { 5 }, policy_dropout: 0.05, policy_ema: 0.999,
                         action_head: "mixture", state_normalization: "mean_std", seed: 0 });
let budget = if smoke { #{ steps: 2 } } else { #{ seconds: 240.0 } };
train(p, ds, budget + #{ phase: "autoencoder", batch: 128, lr: 1e-3, seed: 0, name: "kitchen-cpu-pcdt-mixture-ae" });
let budget = if smoke { #{ steps: 2 } } else { #{ seconds: 660.0 } };
let r = train(p, ds, budget + #{ phase: "policy", batch: 128, lr: 1e-3, seed: 0, name: "kitchen-cpu-pcdt-mixture" });
let ev = evaluate(p, e, #{ episodes: episodes, seed: 1000, name: "kitchen-cpu-eval-pcdt-mixture" });
rows.push(#{ method: "PCDT (mean_std, policy EMA 0.999, mixture head, 4 + 11 min)", score: fmt(ev.mean, 1), std: fmt(ev.std, 1),
             samples: `${fmt(r.samples.to_float() / 1e6, 2)}M policy` });
print(table(rows, ["method", "score", "std", "samples"]));

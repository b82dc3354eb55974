// The pretrained PCDT checkpoints in the box (datasets/pretrained/): what the workbench's model
// picker offers as "pcdt · pretrained", so a newcomer can press Space and watch a trained policy
// with its predicted future path. Each checkpoint records its evaluation (shown in the picker).
//
//   augur run scripts/pretrain.rhai      release build: about 15 minutes on 2 cores
//
// Both recipes feed the networks states scaled by the data's mean/std (state_normalization:
// "mean_std"): at these CPU budgets it decides whether PCDT learns (the paper's default is raw
// states; scripts/sawyer_quick.rhai has both rows). Kitchen is not here: the generated Kitchen
// data does not yet support learning (see datasets/README.md).

let out = "datasets/pretrained";
// tests/scripts/script_experiments.rs defines AUGUR_SMOKE to make every run a few steps long.
let smoke = is_def_var("AUGUR_SMOKE");
if smoke { out = `${runs_dir()}/pretrained`; }

// Sawyer reach: the shipped dataset, the tutorial's model (k 3, L 8: the paper's Sawyer horizons).
let e = env("sawyer-reach-v0");
let m = model("pcdt", #{ k: 3, L: 8, hidden: 32, encoder_layers: 2, decoder_layers: 1, ae_heads: 2, policy_layers: 2,
                         state_normalization: "mean_std", seed: 0 });
train(m, dataset("sawyer-reach-v0"), #{ steps: if smoke { 2 } else { 300 }, batch: 64, lr: 1e-3, seed: 0,
                                        name: "pretrain-sawyer" });
let ev = evaluate(m, e, #{ episodes: if smoke { 2 } else { 50 }, seed: 1000 });
save(m, `${out}/pcdt-sawyer-reach-v0.augur`);
print(`sawyer-reach-v0: success ${fmt(ev.success_rate, 3)} over ${ev.episodes.len()} episodes`);

// AntMaze umaze: 500k transitions from the scripted demonstrator (written to the runs folder,
// not shipped: 60 MB), the paper's AntMaze horizons k 10, L 100, on a hidden-64 model. The
// shipped checkpoint was trained on the collector's earlier default, which is the variant
// named here (a new target after each reach, committed waypoints; datasets/README.md).
let ant = env("antmaze-umaze-v2");
let data = collect("antmaze-umaze-v2", #{ steps: if smoke { 3000 } else { 500000 }, seed: 0, force: true,
                                          variant: "fixed-retarget-committed",
                                          out: `${runs_dir()}/antmaze-umaze-v2-500k.hdf5` });
let a = model("pcdt", #{ k: 10, L: if smoke { 8 } else { 100 }, hidden: if smoke { 16 } else { 64 },
                         state_normalization: "mean_std", seed: 0 });
train(a, data, #{ steps: if smoke { 2 } else { 1500 }, batch: 128, lr: 1e-3, seed: 0, name: "pretrain-antmaze" });
let ev = evaluate(a, if smoke { env("antmaze-umaze-v2", #{ max_steps: 5 }) } else { ant },
                  #{ episodes: if smoke { 2 } else { 30 }, seed: 1000 });
save(a, `${out}/pcdt-antmaze-umaze-v2.augur`);
print(`antmaze-umaze-v2: success ${fmt(ev.success_rate, 3)} over ${ev.episodes.len()} episodes`);

// The pretrained Kitchen checkpoint in the box (datasets/pretrained/pcdt-kitchen-mixed-v0.augur):
// what the workbench's model picker offers as "pcdt · pretrained · mixed score N" for
// kitchen-mixed-v0. It is table1.rhai's cpu recipe for Kitchen PCDT at fixed step counts, so the
// same build on the same data writes the same checkpoint (the recipe's 4 + 11 minutes made about
// 2,500-2,700 autoencoder and 7,700-8,600 policy steps on 2 cores).
//
//   augur collect kitchen-mixed-v0 --steps 136950 --seed 0 --out DIR/kitchen-mixed-v0.hdf5   (6 min)
//   AUGUR_DATA_PATH=DIR augur run scripts/pretrain_kitchen.rhai      (release: about 16 min on 2 cores)
//
// Hyperparameters, in one place: the paper's Kitchen horizons (k 5, L 40) and policy depth and
// dropout (5 layers, 0.05; plugins/models/pcdt/METHOD.md §7) at hidden 64, mean/std inputs, and
// two options that are not in the paper: a mixture-of-Gaussians action head (the data go on to
// one of several subtasks after the kettle) acting with a component drawn by weight, and a moving
// average of the policy's weights (it steadies the grasps; datasets/README.md, "Kitchen on a CPU").

let smoke = is_def_var("AUGUR_SMOKE");
let out = if smoke { `${runs_dir()}/pretrained` } else { "datasets/pretrained" };
let id = "kitchen-mixed-v0";
// Smoke runs (tests) use the shipped small file.
let ds = dataset(if smoke { "kitchen-mixed-v0-small" } else { id }, #{ env: id });
let e = if smoke { env(id, #{ max_steps: 5 }) } else { env(id) };

let p = model("pcdt", #{ k: 5, L: if smoke { 8 } else { 40 }, hidden: if smoke { 16 } else { 64 },
                         policy_layers: if smoke { 1 } else { 5 }, policy_dropout: 0.05, policy_ema: 0.999,
                         action_head: "mixture", state_normalization: "mean_std", seed: 0 });
train(p, ds, #{ phase: "autoencoder", steps: if smoke { 2 } else { 2600 }, batch: 128, lr: 1e-3, seed: 0,
                name: "pretrain-kitchen-ae" });
train(p, ds, #{ phase: "policy", steps: if smoke { 2 } else { 8200 }, batch: 128, lr: 1e-3, seed: 0,
                name: "pretrain-kitchen-policy" });
// 50 episodes of 280 steps with D4RL's observation noise; the checkpoint records this evaluation.
let ev = evaluate(p, e, #{ episodes: if smoke { 1 } else { 50 }, seed: 1000, name: "pretrain-kitchen-eval" });
save(p, `${out}/pcdt-kitchen-mixed-v0.augur`);
print(`${id}: score ${fmt(ev.mean, 1)} ± ${fmt(ev.std, 1)} over ${ev.episodes.len()} episodes`);

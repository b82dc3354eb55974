// augur tutorial: load data and an env, look at a masking pattern, train a tiny PCDT, then step
// a rollout and look at what the model predicts. Takes well under a minute on a laptop CPU.
//
//   augur run scripts/tutorial.rhai
//
// Every call here also works line by line in the TUI's REPL (tab completes names and fields).

// 1. Data and env. A shipped dataset is found by name in datasets/ (or pass a path).
let ds = dataset("sawyer-reach-v0");
print(ds);                       // transitions, episodes, dims
let e = env("sawyer-reach-v0");
print(e);
print(`goal dims ${e.goal_dim}, episode limit ${e.max_steps} steps`);

// 2. A model. k (history) and L (future) are the paper's knobs; set them now, they are fixed
//    once the model is trained. state_normalization: "mean_std" feeds the networks states
//    scaled by the dataset's mean/std (as DT does). This is what makes a short CPU run learn:
//    on raw Sawyer states (positions of a few centimetres, the paper's default) the same
//    budget ends short of the goal (scripts/sawyer_quick.rhai has both rows).
let m = model("pcdt", #{ k: 3, L: 8, hidden: 32, encoder_layers: 2, decoder_layers: 1, ae_heads: 2, policy_layers: 2,
                         state_normalization: "mean_std" });
m.L = 6;                         // fine before training
print(m);

// 3. Masks: which of the k history states the encoder sees (# kept, . masked).
let mask = mask_mix([[0.5, mask_released()], [0.5, |k, rng| { let m = []; for i in 0..k { m.push(i == k - 1 || rng.chance(0.5)); } m }]]);
preview_mask(mask, 3, 6);

// 3b. Goals: which later state of its trajectory each training window is conditioned on. The
//     default is the paper's g ~ U(s_t..s_H) (goal_uniform_future()); goal_fn takes a rhai
//     function of (t, len, rng) that returns an index in t..len-1 (pass it as train's `goal`).
preview_goals(goal_uniform_future(), ds, 3);
preview_goals(goal_fn(|t, len, rng| { if rng.chance(0.5) { len - 1 } else { t + rng.below(len - t) } }), ds, 3);

// 4. Train both phases (autoencoder, then policy). Each train() writes a run directory with
//    metrics.csv, TensorBoard events and last/best checkpoints. train() is start().wait():
//    in the workbench, `let j = start(m, ds, #{...})` trains in the background (the Training
//    pane shows it; j.progress, j.wait(), j.cancel()) and show(m) steps the model in the panes.
let r = train(m, ds, #{ steps: 300, batch: 64, lr: 1e-3, seed: 0, mask: mask });
print(`final loss ${fmt(r.loss, 4)}, run in ${r.run_dir}`);

// 5. Roll the policy out towards a goal you pick, one step at a time.
let ro = rollout(m, e, #{ goal: goal_xyz(0.05, 0.85, 0.2), seed: 1 });
let p = ro.predictions();
print(`first action ${p.action}; PCDT predicts ${p.future_states.len()} future states`);
ro.step();
ro.run(30);                      // stops at the episode end
let s = ro.state();
print(`after ${s.t} steps: distance to goal ${fmt(s.distance, 3)} m, success ${s.success}`);

// 6. Save, reload, evaluate over seeds (mean ± std).
save(m, `${runs_dir()}/tutorial.augur`);
let m2 = load(`${runs_dir()}/tutorial.augur`);
let ev = evaluate(m2, e, #{ episodes: 10, seeds: 2 });
print(`success ${fmt(ev.success_rate, 2)} ± ${fmt(ev.success_std, 2)}`);

// Sawyer reach: PCDT vs DT_G vs DT_R (paper §V, "Sawyer"): success rate and final distance.
//
//   augur run scripts/sawyer_quick.rhai          quick CPU settings (about 40 s in a release build,
//                                                5-10 minutes in a debug build, on 2 cores)
//
// Set `full = true` below for the paper's settings (hidden 256, batch 1024, 80 epochs per
// stage, lr 1e-4; many hours on a CPU). k = 3 and L = 8 are the paper's Sawyer horizons; PCDT
// takes Kitchen's 5 policy layers and dropout 0.05 (plugins/models/pcdt/METHOD.md §7); DT keeps its gym settings
// apart from k (the same 3-step context as PCDT, so the comparison is about conditioning).

let full = false;
// tests/scripts/script_experiments.rs defines AUGUR_SMOKE to make every run a few steps long.
let smoke = is_def_var("AUGUR_SMOKE");

let ds = dataset("sawyer-reach-v0");
let e = env("sawyer-reach-v0");
print(`${ds}`);

let hidden = if full { 256 } else if smoke { 16 } else { 32 };
let batch = if full { 1024 } else if smoke { 8 } else { 64 };
let lr = if full { 1e-4 } else { 1e-3 };
let steps = if full { 0 } else if smoke { 2 } else { 400 };   // per phase; full: 80 epochs
let episodes = if full { 100 } else if smoke { 2 } else { 50 };
let seeds = if full { 5 } else if smoke { 1 } else { 3 };

// DT_R and DT_G normalise states by the dataset mean/std, as the original DT does (plugins/models/pcdt/METHOD.md §8).
// PCDT's paper default is raw states (plugins/models/pcdt/METHOD.md §7); the comparison row gives PCDT the same mean/std
// inputs, so the three differ only in how they are conditioned, and the "raw states" row keeps
// the paper-default PCDT in the table too.
let pcdt_cfg = #{ k: 3, L: 8, hidden: hidden, encoder_layers: 2, decoder_layers: 1, ae_heads: if full { 4 } else { 2 },
                  policy_layers: if full { 5 } else { 2 }, policy_dropout: 0.05, state_normalization: "mean_std" };
let pcdt_raw_cfg = pcdt_cfg;
pcdt_raw_cfg.state_normalization = "none";

let methods = [
    #{ name: "PCDT", id: "pcdt", cfg: pcdt_cfg },
    #{ name: "PCDT (raw states)", id: "pcdt", cfg: pcdt_raw_cfg, tag: "-raw" },
    #{ name: "DT_G", id: "dt-goal", cfg: #{ k: 3, hidden: hidden, layers: if full { 3 } else { 2 }, heads: 1, dropout: 0.1, warmup_steps: if full { 10000 } else { 50 } } },
    #{ name: "DT_R", id: "dt-return", cfg: #{ k: 3, hidden: hidden, layers: if full { 3 } else { 2 }, heads: 1, dropout: 0.1, warmup_steps: if full { 10000 } else { 50 } },
       target_return: 15.0 },
];

// Full mode: 5 training seeds (the paper's std is over them), one evaluation seed each. Quick:
// one training seed, std over 3 evaluation seeds.
let train_seeds = if full { [0, 1, 2, 3, 4] } else { [0] };
let eval_seeds = if full { 1 } else { seeds };

fn mean_std(xs) {
    let n = xs.len();
    let m = 0.0;
    for x in xs { m += x; }
    m /= n.to_float();
    let v = 0.0;
    for x in xs { v += (x - m) * (x - m); }
    [m, if n > 1 { (v / n.to_float()).sqrt() } else { 0.0 }]
}

let rows = [];
for m in methods {
    if !has_model(m.id) {
        print(`skipping ${m.name}: no '${m.id}' model plugin is installed`);
        continue;
    }
    let tag = if "tag" in m { m.tag } else { "" };
    let successes = [];
    let distances = [];
    let steps_done = 0;
    for ts in train_seeds {
        let cfg = m.cfg;
        cfg.seed = ts;
        let net = model(m.id, cfg);
        let opts = #{ batch: batch, lr: lr, seed: ts, name: `sawyer-${m.id}${tag}-s${ts}` };
        // PCDT trains two phases of `steps`; the single-phase DTs get the same total number of updates.
        if full { opts.epochs = 80; } else { opts.steps = if m.id == "pcdt" { steps } else { 2 * steps }; }
        train(net, ds, opts);
        let eopts = #{ episodes: episodes, seeds: eval_seeds, name: `sawyer-eval-${m.id}${tag}-s${ts}` };
        if "target_return" in m { eopts.target_return = m.target_return; }
        let r = evaluate(net, e, eopts);
        if train_seeds.len() > 1 {
            successes.push(r.success_rate * 100.0);
            distances.push(r.final_distance);
        } else {
            // One training seed: the spread is over evaluation seeds.
            for p in r.per_seed { successes.push(p.success_rate * 100.0); distances.push(p.mean_final_distance); }
        }
        steps_done = net.step;
    }
    let s = mean_std(successes);
    let d = mean_std(distances);
    rows.push(#{ method: m.name, success: `${fmt(s[0], 1)} ± ${fmt(s[1], 1)}`,
                 final_distance: `${fmt(d[0], 3)} ± ${fmt(d[1], 3)}`, steps: steps_done });
}

print("");
let over = if train_seeds.len() > 1 { `${train_seeds.len()} training seeds (${episodes} episodes each)` }
           else { `${seeds} evaluation seeds × ${episodes} episodes (one training seed)` };
print(`Sawyer reach: success rate (%) and final distance (m), mean ± std over ${over}`);
print(table(rows, ["method", "success", "final_distance", "steps"]));

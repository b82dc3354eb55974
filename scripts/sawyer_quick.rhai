// Sawyer reach: PCDT vs DT_G vs DT_R (paper §V, "Sawyer"): success rate and final distance.
//
//   augur run scripts/sawyer_quick.rhai          quick CPU settings (about 40 s in a release build,
//                                                5-10 minutes in a debug build, on 2 cores)
//
// Set `full = true` below for the paper's settings (hidden 256, batch 1024, 80 epochs per
// stage, lr 1e-4; many hours on a CPU). k = 3 and L = 8 are the paper's Sawyer horizons; PCDT
// takes Kitchen's 5 policy layers and dropout 0.05 (pcdt.md §7); DT keeps its gym settings
// apart from k (the same 3-step context as PCDT, so the comparison is about conditioning).

let full = false;
// tests/script_experiments.rs defines AUGUR_SMOKE to make every run a few steps long.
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

// DT_R and DT_G normalise states by the dataset mean/std, as the original DT does (pcdt.md §8).
// PCDT's paper default is raw states (§7); the comparison row gives PCDT the same mean/std
// inputs, so the three differ only in how they are conditioned, and the "raw states" row keeps
// the paper-default PCDT in the table too.
let pcdt_cfg = #{ k: 3, L: 8, hidden: hidden, encoder_layers: 2, decoder_layers: 1, ae_heads: 2,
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

let rows = [];
for m in methods {
    if !has_model(m.id) {
        print(`skipping ${m.name}: no '${m.id}' model plugin is installed`);
        continue;
    }
    let net = model(m.id, m.cfg);
    let opts = #{ batch: batch, lr: lr, seed: 0, name: `sawyer-${m.id}${if "tag" in m { m.tag } else { "" }}` };
    // PCDT trains two phases of `steps`; the single-phase DTs get the same total number of updates.
    if full { opts.epochs = 80; } else { opts.steps = if m.id == "pcdt" { steps } else { 2 * steps }; }
    train(net, ds, opts);
    let eopts = #{ episodes: episodes, seeds: seeds, name: `sawyer-eval-${m.id}` };
    if "target_return" in m { eopts.target_return = m.target_return; }
    let r = evaluate(net, e, eopts);
    rows.push(#{ method: m.name, success: `${fmt(r.success_rate * 100.0, 1)} ± ${fmt(r.success_std * 100.0, 1)}`,
                 final_distance: `${fmt(r.final_distance, 3)} ± ${fmt(r.final_distance_std, 3)}`,
                 steps: net.step });
}

print("");
print(`Sawyer reach: success rate (%) and final distance (m), mean ± std over ${seeds} seeds × ${episodes} episodes`);
print(table(rows, ["method", "success", "final_distance", "steps"]));

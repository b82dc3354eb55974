// Ablation of PCDT's policy depth N (paper Table II, lower half): N ∈ {1, ..., 7} policy layers,
// everything else at the dataset's settings.
//
//   augur run scripts/ablation_layers.rhai
//
// Quick mode (`full = false`, the default): the shipped datasets/antmaze-umaze-v2-small.hdf5, a
// tiny PCDT (hidden 32) and 300 updates per stage, 1 training seed, 3 evaluation seeds × 10
// episodes; the paper's Table II is printed beside it for reference (other datasets).
// Full mode (`full = true`): antmaze-medium-diverse-v2, antmaze-large-play-v2 and
// kitchen-mixed-v0 as in the paper, hidden 256, batch 1024, 80 epochs per stage, lr 1e-4,
// k / L = 10 / 100 and 5 / 40, dropout 0.1 (AntMaze) / 0.05 (Kitchen), 100 / 50 evaluation
// episodes per training seed, mean ± std over 5 training seeds. Point `data` at your D4RL files.

let full = false;
// tests/scripts/script_experiments.rs defines AUGUR_SMOKE to make every run a few steps long.
let smoke = is_def_var("AUGUR_SMOKE");

let data = #{
    "antmaze-medium-diverse-v2": "d4rl/antmaze-medium-diverse-v2.hdf5",
    "antmaze-large-play-v2": "d4rl/antmaze-large-play-v2.hdf5",
    "kitchen-mixed-v0": "d4rl/kitchen-mixed-v0.hdf5",
};
let quick_data = #{ "antmaze-umaze-v2": "antmaze-umaze-v2-small" };
let values = [1, 2, 3, 4, 5, 6, 7];

// The paper's Table II (plugins/models/pcdt/METHOD.md §5.2), N rows.
let paper = #{
    "antmaze-medium-diverse-v2": ["70.8±3.9", "74.0±5.8", "83.2±4.8", "72.4±6.5", "72.0±3.1", "75.2±4.3", "64.0±5.8"],
    "antmaze-large-play-v2":     ["24.0±1.8", "49.5±5.7", "61.5±6.3", "74.8±6.2", "63.3±8.1", "58.5±8.4", "58.0±3.9"],
    "kitchen-mixed-v0":          ["52.8±7.9", "62.3±3.9", "52.3±6.0", "70.1±5.1", "75.6±4.7", "70.3±4.9", "73.8±1.4"],
};

if !has_model("pcdt") {
    print("skipping the layers ablation: no 'pcdt' model plugin is installed");
    return;
}

fn mean_std(xs) {
    let n = xs.len();
    if n == 0 { return [0.0, 0.0]; }
    let m = 0.0;
    for x in xs { m += x; }
    m /= n.to_float();
    let v = 0.0;
    for x in xs { v += (x - m) * (x - m); }
    [m, if n > 1 { (v / n.to_float()).sqrt() } else { 0.0 }]
}

let sources = if full { data } else { quick_data };
let datasets = sources.keys();
datasets.sort();
let train_seeds = if full { [0, 1, 2, 3, 4] } else { [0] };

// Each dataset is loaded once, then the values are swept over it.
let rows = [];
for ds_id in datasets {
  let ant = ds_id.starts_with("antmaze");
  let ds = dataset(sources[ds_id], #{ env: ds_id });
  let e = if smoke { env(ds_id, #{ max_steps: 5 }) } else { env(ds_id) };
  rows += sweep(#{ dataset: [ds_id], N: values }, |p| {
    let dropout = if ant { 0.1 } else { 0.05 };
    let cfg = if full {
        #{ k: if ant { 10 } else { 5 }, L: if ant { 100 } else { 40 }, hidden: 256, encoder_layers: 2, decoder_layers: 1, ae_heads: 4,
           policy_layers: p.N, policy_dropout: dropout }
    } else {
        #{ k: if ant { 10 } else { 5 }, L: if smoke { 8 } else if ant { 100 } else { 40 }, hidden: if smoke { 16 } else { 32 },
           encoder_layers: 1, decoder_layers: 1, ae_heads: 2, policy_layers: p.N, policy_dropout: dropout }
    };
    let t = if full { #{ epochs: 80, batch: 1024, lr: 1e-4 } } else if smoke { #{ steps: 2, batch: 8, lr: 1e-3 } } else { #{ steps: 300, batch: 64, lr: 1e-3 } };
    let episodes = if smoke { 1 } else if full { if ant { 100 } else { 50 } } else { 10 };
    let scores = [];
    let last = ();
    for seed in train_seeds {
        let net = model("pcdt", cfg);
        t.seed = seed;
        t.name = `ablation-N${p.N}-${ds_id}-s${seed}`;
        train(net, ds, t);
        last = evaluate(net, e, #{ episodes: episodes, seeds: if full { [seed] } else if smoke { 1 } else { 3 }, name: `ablation-N${p.N}-eval-${ds_id}-s${seed}` });
        scores.push(last.mean);
    }
    let ms = if scores.len() > 1 { mean_std(scores) } else { [last.mean, last.std] };
    #{ score: ms[0], std: ms[1] }
  });
}

// N down, datasets across; the paper's value in brackets where it has the dataset.
let pivot = [];
for i in 0..values.len() {
    let row = #{ N: values[i] };
    for d in datasets {
        let r = rows.filter(|x| x.dataset == d && x.N == values[i])[0];
        row[d] = `${fmt(r.score, 1)}±${fmt(r.std, 1)}` + if d in paper { ` (${paper[d][i]})` } else { "" };
    }
    pivot.push(row);
}
print("");
print(`Policy layers N: D4RL normalised score, mean ± std over ${if full { "5 training seeds, ours (paper)" } else { "evaluation seeds (quick mode)" }}`);
print(table(pivot, ["N"] + datasets));
if !full {
    let ref_rows = [];
    let cols = paper.keys();
    for i in 0..values.len() {
        let row = #{ N: values[i] };
        for d in cols { row[d] = paper[d][i]; }
        ref_rows.push(row);
    }
    print("");
    print("The paper's Table II (for reference):");
    print(table(ref_rows, ["N"] + cols));
}

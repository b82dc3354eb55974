// Ablation of PCDT's policy dropout p (paper Table II, upper half): p ∈ {0, .05, .1, .15, .2, .25},
// everything else at the dataset's settings (policy layers 3 medium-diverse, 4 large-play, 5 Kitchen).
//
//   augur run scripts/ablation_layers.rhai
//
// Quick mode (`full = false`, the default): the shipped datasets/antmaze-umaze-v2-small.hdf5, a
// tiny PCDT (hidden 32) and 300 updates per stage, 1 training seed, 3 evaluation seeds × 10
// episodes; the paper's Table II is printed beside it for reference (other datasets).
// Full mode (`full = true`): antmaze-medium-diverse-v2, antmaze-large-play-v2 and
// kitchen-mixed-v0 as in the paper, hidden 256, batch 1024, 80 epochs per stage, lr 1e-4,
// k / L = 10 / 100 and 5 / 40, the per-dataset policy layers above, 100 / 50 evaluation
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
let values = [0.0, 0.05, 0.1, 0.15, 0.2, 0.25];

// The paper's Table II (plugins/models/pcdt/METHOD.md §5.2), p_drop rows.
let paper = #{
    "antmaze-medium-diverse-v2": ["74.0±8.8", "73.2±5.2", "83.2±4.8", "80.4±7.1", "76.0±5.2", "70.0±5.2"],
    "antmaze-large-play-v2":     ["68.0±10", "70.7±6.4", "74.8±6.2", "62.5±3.4", "59.8±4.9", "48.9±8.4"],
    "kitchen-mixed-v0":          ["72.0±2.3", "75.6±4.7", "70.0±5.2", "71.0±2.9", "69.8±2.2", "66.0±7.1"],
};

if !has_model("pcdt") {
    print("skipping the dropout ablation: no 'pcdt' model plugin is installed");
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
  rows += sweep(#{ dataset: [ds_id], p_drop: values }, |p| {
    let layers = if !ant { 5 } else if ds_id == "antmaze-medium-diverse-v2" { 3 } else { 4 };
    let cfg = if full {
        #{ k: if ant { 10 } else { 5 }, L: if ant { 100 } else { 40 }, hidden: 256, encoder_layers: 2, decoder_layers: 1, ae_heads: 4,
           policy_layers: layers, policy_dropout: p.p_drop }
    } else {
        #{ k: if ant { 10 } else { 5 }, L: if smoke { 8 } else if ant { 100 } else { 40 }, hidden: if smoke { 16 } else { 32 },
           encoder_layers: 1, decoder_layers: 1, ae_heads: 2, policy_layers: if smoke { 1 } else { 2 }, policy_dropout: p.p_drop }
    };
    let t = if full { #{ epochs: 80, batch: 1024, lr: 1e-4 } } else if smoke { #{ steps: 2, batch: 8, lr: 1e-3 } } else { #{ steps: 300, batch: 64, lr: 1e-3 } };
    let episodes = if smoke { 1 } else if full { if ant { 100 } else { 50 } } else { 10 };
    let scores = [];
    let last = ();
    for seed in train_seeds {
        let net = model("pcdt", cfg);
        t.seed = seed;
        t.name = `ablation-p${p.p_drop}-${ds_id}-s${seed}`;
        train(net, ds, t);
        last = evaluate(net, e, #{ episodes: episodes, seeds: if full { [seed] } else if smoke { 1 } else { 3 }, name: `ablation-p${p.p_drop}-eval-${ds_id}-s${seed}` });
        scores.push(last.mean);
    }
    let ms = if scores.len() > 1 { mean_std(scores) } else { [last.mean, last.std] };
    #{ score: ms[0], std: ms[1] }
  });
}

// p_drop down, datasets across; the paper's value in brackets where it has the dataset.
let pivot = [];
for i in 0..values.len() {
    let row = #{ p_drop: fmt(values[i], 2) };
    for d in datasets {
        let r = rows.filter(|x| x.dataset == d && x.p_drop == values[i])[0];
        row[d] = `${fmt(r.score, 1)}±${fmt(r.std, 1)}` + if d in paper { ` (${paper[d][i]})` } else { "" };
    }
    pivot.push(row);
}
print("");
print(`Policy dropout p_drop: D4RL normalised score, mean ± std over ${if full { "5 training seeds, ours (paper)" } else { "evaluation seeds (quick mode)" }}`);
print(table(pivot, ["p_drop"] + datasets));
if !full {
    let ref_rows = [];
    let cols = paper.keys();
    for i in 0..values.len() {
        let row = #{ p_drop: fmt(values[i], 2) };
        for d in cols { row[d] = paper[d][i]; }
        ref_rows.push(row);
    }
    print("");
    print("The paper's Table II (for reference):");
    print(table(ref_rows, ["p_drop"] + cols));
}

// Ablation of PCDT's future length L (paper Fig. 5): L ∈ {0, 10, 30, 50, 100, 150}. L = 0 is
// reconstruction only (no future prediction); everything else stays at the dataset's settings.
//
//   augur run scripts/ablation_future_length.rhai
//
// Quick mode (`full = false`, the default): the shipped datasets/antmaze-umaze-v2-small.hdf5, a
// tiny PCDT (hidden 32) and 300 updates per stage, 1 training seed, 3 evaluation seeds × 10
// episodes: it exercises the sweep on a CPU; the curve needs the full settings.
// Full mode (`full = true`): antmaze-large-play-v2 and kitchen-mixed-v0 as in the paper, hidden
// 256, batch 1024, 80 epochs per stage, lr 1e-4, k = 10 / 5, policy layers / dropout 4 / 0.1
// (large-play) and 5 / 0.05 (kitchen-mixed), 100 / 50 evaluation episodes per training seed,
// mean ± std over 5 training seeds. Point `data` at your D4RL files.
// CPU mode (`cpu = true`): the generated antmaze-umaze-v2 (D4RL's protocol, from `augur collect
// --suite d4rl` or `augur collect antmaze-umaze-v2`, found by name in the data folders),
// L ∈ {0, 10, 30, 50, 100}, PCDT hidden 64 with the paper's AntMaze layer counts and mean/std
// inputs, 500 + 500 updates × 128, lr 1e-3, 1 training seed, 30 evaluation episodes: about
// 45 min on 2 cores. Results in scripts/README.md.

let full = false;
let cpu = false;
// tests/scripts/script_experiments.rs defines AUGUR_SMOKE to make every run a few steps long.
let smoke = is_def_var("AUGUR_SMOKE");

let data = #{
    "antmaze-large-play-v2": "d4rl/antmaze-large-play-v2.hdf5",
    "kitchen-mixed-v0": "d4rl/kitchen-mixed-v0.hdf5",
};
let quick_data = #{ "antmaze-umaze-v2": "antmaze-umaze-v2-small" };
let cpu_data = #{ "antmaze-umaze-v2": "antmaze-umaze-v2" };
let lengths = if cpu { [0, 10, 30, 50, 100] } else { [0, 10, 30, 50, 100, 150] };

// The paper gives the curve only as a figure (plugins/models/pcdt/METHOD.md §5.3); its findings, for reference:
let paper_note = [
    "paper (Fig. 5): AntMaze Large is best near L = 100; Kitchen does well for L >= 30;",
    "with L <= 10 the score collapses, 16.3x (AntMaze Large) and 2.1x (Kitchen) below the best L.",
];

if !has_model("pcdt") {
    print("skipping the L ablation: no 'pcdt' model plugin is installed");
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

let sources = if full { data } else if cpu { cpu_data } else { quick_data };
let datasets = sources.keys();
datasets.sort();
let train_seeds = if full { [0, 1, 2, 3, 4] } else { [0] };

// Each dataset is loaded once, then the values are swept over it.
let rows = [];
for ds_id in datasets {
  let ant = ds_id.starts_with("antmaze");
  let ds = dataset(sources[ds_id], #{ env: ds_id });
  let e = if smoke { env(ds_id, #{ max_steps: 5 }) } else { env(ds_id) };
  rows += sweep(#{ dataset: [ds_id], L: lengths }, |p| {
    let cfg = if full {
        #{ k: if ant { 10 } else { 5 }, L: p.L, hidden: 256, encoder_layers: 2, decoder_layers: 1, ae_heads: 4,
           policy_layers: if ant { 4 } else { 5 }, policy_dropout: if ant { 0.1 } else { 0.05 } }
    } else if cpu {
        #{ k: 10, L: p.L, hidden: 64, encoder_layers: 2, decoder_layers: 1, ae_heads: 4, policy_layers: 4, policy_dropout: 0.1,
           state_normalization: "mean_std", seed: 0 }
    } else {
        #{ k: if ant { 10 } else { 5 }, L: p.L, hidden: if smoke { 16 } else { 32 }, encoder_layers: 1, decoder_layers: 1, ae_heads: 2,
           policy_layers: if smoke { 1 } else { 2 }, policy_dropout: 0.1 }
    };
    let t = if full { #{ epochs: 80, batch: 1024, lr: 1e-4 } } else if cpu { #{ steps: 500, batch: 128, lr: 1e-3 } } else if smoke { #{ steps: 2, batch: 8, lr: 1e-3 } } else { #{ steps: 300, batch: 64, lr: 1e-3 } };
    let episodes = if smoke { 1 } else if full { if ant { 100 } else { 50 } } else if cpu { 30 } else { 10 };
    let scores = [];
    let last = ();
    for seed in train_seeds {
        let net = model("pcdt", cfg);
        t.seed = seed;
        t.name = `ablation-L${p.L}-${ds_id}-s${seed}`;
        train(net, ds, t);
        last = evaluate(net, e, #{ episodes: episodes, seeds: if full || cpu { [seed] } else if smoke { 1 } else { 3 }, name: `ablation-L${p.L}-eval-${ds_id}-s${seed}` });
        scores.push(last.mean);
    }
    let ms = if scores.len() > 1 { mean_std(scores) } else { [last.mean, last.std] };
    #{ score: ms[0], std: ms[1], success: last.success_rate }
  });
}

// L down, datasets across.
let pivot = [];
for l in lengths {
    let row = #{ L: l };
    for d in datasets {
        let r = rows.filter(|x| x.dataset == d && x.L == l)[0];
        row[d] = `${fmt(r.score, 1)}±${fmt(r.std, 1)}`;
    }
    pivot.push(row);
}
print("");
print(`Future length L: D4RL normalised score, mean ± std over ${if full { "5 training seeds" } else if cpu { "30 episodes of one training seed (cpu mode)" } else { "evaluation seeds (quick mode)" }}`);
print(table(pivot, ["L"] + datasets));
for line in paper_note { print(line); }

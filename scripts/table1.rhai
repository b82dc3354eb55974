// Table I (paper §V-B): average D4RL normalised scores of PCDT and the baselines DT_R, DT_G, WT,
// GCBC and BC on six AntMaze and two FrankaKitchen datasets, printed beside the paper's numbers.
//
//   augur run scripts/table1.rhai
//
// Quick mode (`full = false`, the default): the shipped small datasets
// (datasets/antmaze-umaze-v2-small.hdf5, datasets/kitchen-mixed-v0-small.hdf5), tiny models and a
// few hundred updates per model, 1 training seed, 3 evaluation seeds: a smoke test of the whole
// pipeline on a CPU (see scripts/README.md for the time), not a reproduction of the numbers.
//
// CPU mode (`cpu = true`): the generated D4RL-scale suite (`make suite` writes it to the user
// data folder, which `dataset(name)` searches; `AUGUR_DATA_PATH=DIR` adds another), and every
// method gets the same wall-clock training budget per (dataset, seed), `budget_min` minutes on
// this machine (train's `seconds` option; a two-phase method splits it), so each does what it
// can in that time. PCDT's recipe: hidden 64, the paper's layer counts and per-dataset policy
// depth/dropout, batch 128, lr 1e-3, states scaled by the data's mean/std; on Kitchen also a
// mixture action head and a moving average of the policy's weights, with 4 minutes for the
// autoencoder and the rest for the policy (see `cpu_plan`). PCDT with raw states (the paper's
// default) runs beside it, the same otherwise. The baselines' sizes are in `cpu_plan` (WT narrower
// than the released code's, which saw a tenth of the samples in the budget). 3 training seeds, 100 (AntMaze) / 50 (Kitchen)
// evaluation episodes; the table shows the training samples each method saw. At 15 minutes the
// whole table is 8 datasets x 8 rows x 3 seeds, about 4.5 days; set `only` to run some datasets.
//
// Full mode (`full = true`): the paper's settings (plugins/models/pcdt/METHOD.md §4 and §7): hidden 256, batch 1024,
// 80 epochs per stage, lr 1e-4, k / L = 10 / 100 (AntMaze) and 5 / 40 (Kitchen), per-dataset
// policy layers and dropout, 100 (AntMaze) / 50 (Kitchen) evaluation episodes per training seed,
// mean ± std over 5 training seeds. The baselines take their own papers' settings (plugins/models/pcdt/METHOD.md §8).
// Point `data` below at your D4RL files (`augur collect` writes D4RL-sized stand-ins, see
// datasets/README.md). Expect days of CPU time; a GPU build of the model plugins helps.

let full = false;
let cpu = false;
let budget_min = 15.0;
// CPU mode: the datasets and rows (method keys, e.g. "pcdt", "pcdt-raw", "gcbc") to run
// (empty: all), and the training seeds.
let only = [];
let only_methods = [];
let cpu_seeds = [0, 1, 2];
// The test suite (tests/scripts/script_experiments.rs) defines AUGUR_SMOKE before running a script to
// make every run a few steps long; its presence is the flag.
let smoke = is_def_var("AUGUR_SMOKE");

// Full mode: dataset id -> D4RL file. Edit these paths.
let data = #{
    "antmaze-umaze-v2": "d4rl/antmaze-umaze-v2.hdf5",
    "antmaze-umaze-diverse-v2": "d4rl/antmaze-umaze-diverse-v2.hdf5",
    "antmaze-medium-play-v2": "d4rl/antmaze-medium-play-v2.hdf5",
    "antmaze-medium-diverse-v2": "d4rl/antmaze-medium-diverse-v2.hdf5",
    "antmaze-large-play-v2": "d4rl/antmaze-large-play-v2.hdf5",
    "antmaze-large-diverse-v2": "d4rl/antmaze-large-diverse-v2.hdf5",
    "kitchen-partial-v0": "d4rl/kitchen-partial-v0.hdf5",
    "kitchen-mixed-v0": "d4rl/kitchen-mixed-v0.hdf5",
};
// CPU mode: the generated suite's files, found by name in the dataset folders.
let cpu_data = #{};
for id in data.keys() { cpu_data[id] = id; }
// Quick mode: the shipped small datasets (found by name in datasets/).
let quick_data = #{
    "antmaze-umaze-v2": "antmaze-umaze-v2-small",
    "kitchen-mixed-v0": "kitchen-mixed-v0-small",
};

// The paper's Table I (plugins/models/pcdt/METHOD.md §5.1), for reference.
let paper = #{
    "antmaze-umaze-v2":          #{ "dt-return": "53.6±7.3", "dt-goal": "61.2±5.8", wt: "64.9±6.1", gcbc: "65.6±9.9",  bc: "54.6", pcdt: "70.8±3.9" },
    "antmaze-umaze-diverse-v2":  #{ "dt-return": "42.2±5.4", "dt-goal": "66.0±5.3", wt: "71.5±7.6", gcbc: "60.9±11.2", bc: "45.6", pcdt: "71.5±3.0" },
    "antmaze-medium-play-v2":    #{ "dt-return": "0.0±0.0",  "dt-goal": "56.0±9.4", wt: "62.8±5.8", gcbc: "71.9±16.2", bc: "0.0",  pcdt: "75.2±5.7" },
    "antmaze-medium-diverse-v2": #{ "dt-return": "0.0±0.0",  "dt-goal": "59.5±7.6", wt: "66.7±3.9", gcbc: "67.3±10.1", bc: "0.0",  pcdt: "83.2±4.8" },
    "antmaze-large-play-v2":     #{ "dt-return": "0.0±0.0",  "dt-goal": "22.0±7.5", wt: "72.5±2.8", gcbc: "23.1±15.6", bc: "0.0",  pcdt: "74.8±6.2" },
    "antmaze-large-diverse-v2":  #{ "dt-return": "0.0±0.0",  "dt-goal": "21.0±6.6", wt: "72.0±3.4", gcbc: "20.2±9.1",  bc: "0.0",  pcdt: "73.6±5.7" },
    "kitchen-partial-v0":        #{ "dt-return": "31.4±19.5", "dt-goal": "65.2±1.9", wt: "63.8±3.5", gcbc: "38.5±11.8", bc: "38.0", pcdt: "74.5±5.0" },
    "kitchen-mixed-v0":          #{ "dt-return": "25.8±5.0", "dt-goal": "55.4±3.8", wt: "70.9±2.1", gcbc: "46.7±20.1", bc: "51.5", pcdt: "75.6±4.7" },
    "antmaze average":           #{ "dt-return": "16.0", "dt-goal": "47.6", wt: "68.4", gcbc: "51.5", bc: "16.7", pcdt: "74.9" },
    "kitchen average":           #{ "dt-return": "28.6", "dt-goal": "60.3", wt: "67.4", gcbc: "42.6", bc: "44.8", pcdt: "75.1" },
    "overall average":           #{ "dt-return": "19.1", "dt-goal": "50.8", wt: "68.1", gcbc: "49.3", bc: "23.7", pcdt: "74.9" },
};

// `key` names a row (a method or a variant of one), `id` its model plugin, `paper` (if set) the
// paper's row it is compared with.
let methods = [
    #{ key: "pcdt", id: "pcdt", name: "PCDT" },
    #{ key: "dt-return", id: "dt-return", name: "DT_R" },
    #{ key: "dt-goal", id: "dt-goal", name: "DT_G" },
    #{ key: "wt", id: "wt", name: "WT" },
    #{ key: "gcbc", id: "gcbc", name: "GCBC" },
    #{ key: "bc", id: "bc", name: "BC" },
];
// The paper's default (raw states) beside the CPU recipe's mean/std inputs.
if cpu { methods.insert(1, #{ key: "pcdt-raw", id: "pcdt", name: "PCDT (raw)" }); }
// DT_G sized for the budget, with GCBC's and WT's xy goal on AntMaze (cpu_plan says why).
if cpu { methods.insert(4, #{ key: "dt-goal-narrow", id: "dt-goal", name: "DT_G (narrow)", paper: "dt-goal" }); }

// ---------------------------------------------------------------------------------------------
// Settings per method and dataset. `size` is "full", "cpu", "quick" or "smoke".

// Policy layers / dropout per dataset (plugins/models/pcdt/METHOD.md §7).
fn pcdt_policy(ds_id) {
    if ds_id.starts_with("kitchen") { [5, 0.05] } else if ds_id == "antmaze-medium-diverse-v2" { [3, 0.1] } else { [4, 0.1] }
}

// Kitchen's goal space for GCBC and WT: the full 60-D observation, as RvS-G and the Waypoint
// Transformer condition (PCDT and DT_G use the 30-D masked goal). Evaluation fills in the "all
// tasks complete" state: the training data's first (reset) state with the tasks' goal values.
fn kitchen_full_observation() {
    let dims = [];
    for i in 0..60 { dims.push(i); }
    dims
}

// CPU mode: the same wall-clock budget for every method, `secs` seconds per (dataset, seed).
fn cpu_plan(key, ds_id, secs) {
    let ant = ds_id.starts_with("antmaze");
    let p = pcdt_policy(ds_id);
    switch key {
        "pcdt" | "pcdt-raw" => {
            let cfg = #{ k: if ant { 10 } else { 5 }, L: if ant { 100 } else { 40 }, hidden: 64, encoder_layers: 2, decoder_layers: 1,
                         ae_heads: 4, policy_layers: p[0], policy_dropout: p[1],
                         state_normalization: if key == "pcdt" { "mean_std" } else { "none" } };
            if ant {
                // One call, both phases: `seconds` is per phase, half the budget each.
                return #{ cfg: cfg, phases: [["", #{ seconds: secs / 2.0, batch: 128, lr: 1e-3 }]] };
            }
            // Kitchen: the policy's steps are what the score follows most (datasets/README.md,
            // "Kitchen on a CPU"), so the autoencoder gets 4 minutes and the policy the rest; a
            // mixture-of-Gaussians action head for the data's several continuations and a
            // moving average of the policy's weights, which steadies its grasps (neither is in
            // the paper; plugins/models/pcdt/METHOD.md §7).
            cfg.action_head = "mixture";
            cfg.policy_ema = 0.999;
            let ae = (secs / 2.0).min(240.0);
            #{ cfg: cfg, phases: [["autoencoder", #{ seconds: ae, batch: 128, lr: 1e-3 }],
                                  ["policy", #{ seconds: secs - ae, batch: 128, lr: 1e-3 }]] }
        }
        "dt-return" | "dt-goal" => {
            let cfg = #{ k: 20, hidden: 128, layers: 3, heads: 1, dropout: 0.1, warmup_steps: 1000 };
            let r = #{ cfg: cfg, phases: [["", #{ seconds: secs, batch: 64, lr: 1e-4 }]] };
            if key == "dt-return" { r.target_return = if ant { 1.0 } else { "data" }; }
            r
        }
        "dt-goal-narrow" => {
            // At the DT paper's size DT saw 0.3M samples in 15 min and scored 0 past umaze, so
            // this row is narrowed as WT is (6x the samples; on umaze that alone gave 16 against
            // 18). On AntMaze its goal is xy, as GCBC's and WT's: the default full-state goal is
            // at evaluation a data state with xy overwritten (its joints are the start's), and
            // with xy the same DT scores 64 on umaze (scripts/README.md).
            let t = #{ seconds: secs, batch: 128, lr: 1e-3 };
            if ant { t.goal_dims = [0, 1]; }
            #{ cfg: #{ k: 10, hidden: 64, layers: 2, heads: 4, dropout: 0.1, warmup_steps: 1000 }, phases: [["", t]] }
        }
        "wt" => {
            let w = #{ seconds: secs * 0.4, batch: 256 };
            let pol = #{ seconds: secs * 0.6, batch: 256 };
            let g = if ant { [0, 1] } else { kitchen_full_observation() };
            w.goal_dims = g; pol.goal_dims = g;
            // Narrower than the released code's (a 4 x 1024 waypoint MLP, 16 heads of 128, a
            // 1024 action MLP), which saw 0.39M samples in 15 min and scored 1.5 on kitchen-mixed.
            let cfg = #{ hidden: 64, heads: 4, layers: 2, waypoint_hidden: [256, 256], head_hidden: 128, head_mlp: [256] };
            #{ cfg: cfg, phases: [["waypoint", w], ["policy", pol]] }
        }
        "gcbc" | "bc" => {
            // mean/std inputs: at this budget they help GCBC as they help PCDT (generated
            // medium-play, 300 episodes, 4 min: 40 % against 0-20 % success at goals 2-4 cells away).
            let t = #{ seconds: secs, batch: if ant { 1024 } else { 256 }, lr: 1e-3 };
            if key == "gcbc" { t.goal_dims = if ant { [0, 1] } else { kitchen_full_observation() }; }
            #{ cfg: #{ hidden: [256, 256], dropout: if ant { 0.0 } else { 0.1 }, state_normalization: "mean_std" }, phases: [["", t]] }
        }
        _ => { throw `no cpu plan for '${key}'`; }
    }
}

// #{ cfg: model config, phases: [[phase ("" = all), train options]], target_return } for one method.
fn plan(id, ds_id, size) {
    let ant = ds_id.starts_with("antmaze");
    let full = size == "full";
    let smoke = size == "smoke";
    // Quick / smoke: updates per phase, batch, lr.
    let steps = if smoke { 2 } else { 300 };
    let batch = if smoke { 8 } else { 64 };
    let qlr = 1e-3;
    let p = pcdt_policy(ds_id);
    switch id {
        "pcdt" => {
            let cfg = if full {
                #{ k: if ant { 10 } else { 5 }, L: if ant { 100 } else { 40 }, hidden: 256, encoder_layers: 2, decoder_layers: 1, ae_heads: 4,
                   policy_layers: p[0], policy_dropout: p[1] }
            } else {
                #{ k: if ant { 10 } else { 5 }, L: if smoke { 8 } else if ant { 100 } else { 40 }, hidden: if smoke { 16 } else { 32 },
                   encoder_layers: 1, decoder_layers: 1, ae_heads: 2, policy_layers: if smoke { 1 } else { 2 }, policy_dropout: p[1] }
            };
            let t = if full { #{ epochs: 80, batch: 1024, lr: 1e-4 } } else { #{ steps: steps, batch: batch, lr: qlr } };
            #{ cfg: cfg, phases: [["", t]] }
        }
        "dt-return" | "dt-goal" => {
            // kzl/decision-transformer gym settings: K 20, hidden 128, 3 layers, 1 head,
            // batch 64, lr 1e-4, 10k warmup, 10 iterations x 10k steps.
            let cfg = if full { #{ k: 20, hidden: 128, layers: 3, heads: 1, dropout: 0.1, warmup_steps: 10000 } }
                      else { #{ k: 10, hidden: if smoke { 16 } else { 32 }, layers: if smoke { 1 } else { 2 }, heads: 1, dropout: 0.1, warmup_steps: if smoke { 1 } else { 50 } } };
            let t = if full { #{ steps: 100000, batch: 64, lr: 1e-4 } } else { #{ steps: 2 * steps, batch: batch, lr: qlr } };
            let r = #{ cfg: cfg, phases: [["", t]] };
            // AntMaze: 1 (the evaluation episode ends at the first reach); Kitchen: the best
            // episode return in the training data (DT conditions on the data's top returns).
            if id == "dt-return" { r.target_return = if ant { 1.0 } else { "data" }; }
            r
        }
        "wt" => {
            // The released WT code: waypoint net 40k steps, policy 30k steps, batch 1024, lr 1e-3
            // (the plugin's defaults); the goal space is xy on AntMaze, the full observation on Kitchen.
            let cfg = if full { #{} }
                      else { #{ hidden: if smoke { 16 } else { 32 }, heads: 2, layers: 1, waypoint_hidden: if smoke { [16] } else { [128, 128] },
                                head_hidden: if smoke { 16 } else { 64 }, head_mlp: if smoke { [16] } else { [128] } } };
            let w = if full { #{ steps: 40000, batch: 1024 } } else { #{ steps: steps, batch: batch } };
            let pol = if full { #{ steps: 30000, batch: 1024 } } else { #{ steps: steps, batch: batch } };
            let g = if ant { [0, 1] } else { kitchen_full_observation() };
            w.goal_dims = g; pol.goal_dims = g;
            #{ cfg: cfg, phases: [["waypoint", w], ["policy", pol]] }
        }
        "gcbc" | "bc" => {
            // RvS-G: AntMaze batch 16384, 20k steps, dropout 0; Kitchen batch 256, 50 epochs, dropout 0.1.
            let cfg = if full { #{ hidden: [1024, 1024], dropout: if ant { 0.0 } else { 0.1 } } }
                      else { #{ hidden: if smoke { [16] } else { [128, 128] }, dropout: if ant { 0.0 } else { 0.1 } } };
            let t = if full { if ant { #{ steps: 20000, batch: 16384, lr: 1e-3 } } else { #{ epochs: 50, batch: 256, lr: 1e-3 } } }
                    else { #{ steps: 2 * steps, batch: if smoke { 8 } else { 256 }, lr: qlr } };
            if id == "gcbc" { t.goal_dims = if ant { [0, 1] } else { kitchen_full_observation() }; }
            #{ cfg: cfg, phases: [["", t]] }
        }
        _ => { throw `no plan for model '${id}'`; }
    }
}

// The paper's cell (a dataset or an average) for a row, "–" for a row the paper does not have
// (PCDT with raw states).
fn paper_avg(paper, row, key) {
    if key in paper[row] { paper[row][key] } else { "–" }
}

fn paper_key(m) {
    if "paper" in m { m.paper } else { m.key }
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

// ---------------------------------------------------------------------------------------------

let size = if smoke { "smoke" } else if full { "full" } else if cpu { "cpu" } else { "quick" };
let sources = if full { data } else if cpu && !smoke { cpu_data } else { quick_data };
let datasets = sources.keys();
if cpu && !only.is_empty() { datasets = datasets.filter(|d| d in only); }
datasets.sort();
let train_seeds = if full { [0, 1, 2, 3, 4] } else if cpu && !smoke { cpu_seeds } else { [0] };
if cpu && !only_methods.is_empty() { methods = methods.filter(|m| m.key in only_methods); }

let available = [];
for m in methods {
    if has_model(m.id) { available.push(m); } else { print(`skipping ${m.name}: no '${m.id}' model plugin is installed`); }
}
let keys = available.map(|m| m.key);

// One cell of the table: train one model per training seed, evaluate each. Each dataset is
// loaded once, then the methods are swept over it.
let rows = [];
for ds_id in datasets {
  let ant = ds_id.starts_with("antmaze");
  let ds = dataset(sources[ds_id], #{ env: ds_id });
  let e = if smoke { env(ds_id, #{ max_steps: 5 }) } else { env(ds_id) };
  rows += sweep(#{ dataset: [ds_id], method: keys }, |p| {
    let per_seed = size == "full" || size == "cpu";
    let episodes = if smoke { 1 } else if per_seed { if ant { 100 } else { 50 } } else { if ant { 10 } else { 5 } };
    let m = available.filter(|x| x.key == p.method)[0];
    let pl = if size == "cpu" { cpu_plan(m.key, ds_id, budget_min * 60.0) } else { plan(m.id, ds_id, size) };
    let scores = [];
    let samples = 0;
    let last = ();
    for seed in train_seeds {
        let net = model(m.id, pl.cfg);
        for ph in pl.phases {
            let t = ph[1];
            t.seed = seed;
            t.name = `table1-${ds_id}-${m.key}-s${seed}`;
            if ph[0] != "" { t.phase = ph[0]; }
            samples += train(net, ds, t).samples;
        }
        let eo = #{ episodes: episodes, seeds: if per_seed { [seed] } else if smoke { 1 } else { 3 }, name: `table1-eval-${ds_id}-${m.key}-s${seed}` };
        if "target_return" in pl { eo.target_return = if pl.target_return == "data" { ds.max_return } else { pl.target_return }; }
        last = evaluate(net, e, eo);
        scores.push(last.mean);
    }
    // Full and cpu: spread over training seeds; quick (one training seed): over evaluation seeds.
    let ms = if scores.len() > 1 { mean_std(scores) } else { [last.mean, last.std] };
    let paper_cell = paper_avg(paper, ds_id, paper_key(m));
    #{ score: ms[0], std: ms[1], paper: paper_cell, samples: `${fmt(samples.to_float() / train_seeds.len().to_float() / 1e6, 2)}M` }
  });
}

// Long format: one row per (dataset, method).
for i in 0..rows.len() { rows[i].ours = `${fmt(rows[i].score, 1)}±${fmt(rows[i].std, 1)}`; }
print("");
print(table(rows, ["dataset", "method", "ours", "paper", "samples"]));
print("(samples: training windows per seed, all phases)");

// Table I layout: datasets down, methods across, "ours (paper)" per cell, with averages.
let pivot = [];
let families = [["antmaze", "antmaze average"], ["kitchen", "kitchen average"]];
let all_means = #{};
for fam in families {
    let fam_rows = datasets.filter(|d| d.starts_with(fam[0]));
    if fam_rows.is_empty() { continue; }
    let sums = #{};
    for d in fam_rows {
        let row = #{ dataset: d };
        for m in available {
            let r = rows.filter(|x| x.dataset == d && x.method == m.key)[0];
            row[m.name] = `${fmt(r.score, 1)}±${fmt(r.std, 1)} (${r.paper})`;
            sums[m.key] = (if m.key in sums { sums[m.key] } else { [] }) + [r.score];
            all_means[m.key] = (if m.key in all_means { all_means[m.key] } else { [] }) + [r.score];
        }
        pivot.push(row);
    }
    let avg = #{ dataset: fam[1] };
    for m in available { avg[m.name] = `${fmt(mean_std(sums[m.key])[0], 1)} (${paper_avg(paper, fam[1], paper_key(m))})`; }
    pivot.push(avg);
}
let overall = #{ dataset: "overall average" };
for m in available { overall[m.name] = `${fmt(mean_std(all_means[m.key])[0], 1)} (${paper_avg(paper, "overall average", paper_key(m))})`; }
pivot.push(overall);

let note = if full { "mean ± std over 5 training seeds" } else if cpu && !smoke { `mean ± std over ${train_seeds.len()} training seed(s), ${budget_min} min of training per method, dataset and seed` } else { "quick mode: small shipped datasets, tiny models, mean ± std over evaluation seeds" };
print("");
print(`Table I: D4RL normalised score, ours (paper); ${note}`);
print("(the paper's averages are over all 6 AntMaze / 2 Kitchen datasets; ours over the datasets run)");
print(table(pivot, ["dataset"] + available.map(|m| m.name)));

//! Fuzzing on stable Rust (no nightly, so no libFuzzer): a small mutational fuzzer in the spirit
//! of AFL's havoc stage, with the outcome's kind (which error, or success) as its only feedback:
//! an input that gives a message not seen before joins the corpus. Harnesses:
//!
//! - `d4rl`: the HDF5 dataset loader on D4RL files (seeds: a tiny file from the project's writer,
//!   gzip and plain, and the shipped sawyer-reach-v0.hdf5);
//! - `minari`: the loader on a Minari folder (main_data.hdf5 and metadata.json mutated);
//! - `checkpoint`: the checkpoint reader, then the GCBC plugin's `load` of what it read;
//! - `descriptor`: the plugin descriptor reader (versions, sizes, counts, strings, null pointers);
//! - `rhai`: every API function that takes an options map, called with random maps of its keys
//!   (and unknown ones) holding values of every rhai type.
//!
//! Every input runs under `catch_unwind`; a panic (or an input slower than 10 s) is a finding,
//! written to `target/fuzz-findings/<harness>/` to become a regression test. Loaders must answer
//! bad bytes with an error, never a panic.
//!
//! Run: `make fuzz` (FUZZ_SECONDS per harness, default 30), or
//! `cargo bench --bench fuzz -- [HARNESS...] [--seconds N]`.

use augur::data::minari::{self, EpisodeData};
use augur::data::{DatasetBuilder, LoadOptions, d4rl};
use augur::plugin_host::{ModelInstance, Registry, fuzz_descriptor};
use augur::scripting::{Session, SessionOptions};
use augur_plugin::Rng;
use serde_json::json;
use std::collections::HashSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const SLOW: Duration = Duration::from_secs(10);
const MAX_CORPUS: usize = 256;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn plugin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf()
}

/// Numbers that break parsers: sizes, signs, limits.
const INTERESTING: [u64; 10] = [0, 1, 7, 8, 0x7f, 0x80, 0xff, 0xffff, 0x7fff_ffff, u64::MAX];

/// One havoc round: 1–8 stacked mutations of `input`, sometimes spliced with `other`.
fn mutate(rng: &mut Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut d = input.to_vec();
    for _ in 0..1 + rng.below(8) {
        let len = d.len().max(1);
        let at = rng.below(len as u64) as usize;
        match rng.below(9) {
            0 if !d.is_empty() => {
                let i = at.min(d.len() - 1);
                d[i] ^= 1 << rng.below(8);
            }
            1 if !d.is_empty() => {
                let i = at.min(d.len() - 1);
                d[i] = rng.below(256) as u8;
            }
            2 | 3 if d.len() >= 8 => {
                let v = INTERESTING[rng.below(INTERESTING.len() as u64) as usize];
                let w = [1usize, 2, 4, 8][rng.below(4) as usize];
                let at = at.min(d.len() - w);
                d[at..at + w].copy_from_slice(&v.to_le_bytes()[..w]);
            }
            4 => d.truncate(at),
            5 if d.len() > 1 => {
                let end = (at + 1 + rng.below(64) as usize).min(d.len());
                d.drain(at.min(end)..end);
            }
            6 if !d.is_empty() => {
                let at = at.min(d.len() - 1);
                let end = (at + 1 + rng.below(64) as usize).min(d.len());
                let copy = d[at..end].to_vec();
                let to = rng.below(d.len() as u64) as usize;
                d.splice(to..to, copy);
            }
            7 => {
                let junk: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.below(256) as u8).collect();
                d.splice(at.min(d.len())..at.min(d.len()), junk);
            }
            _ if !other.is_empty() => {
                let from = rng.below(other.len() as u64) as usize;
                d.truncate(at.min(d.len()));
                d.extend_from_slice(&other[from..]);
            }
            _ => {}
        }
    }
    d
}

/// An outcome's kind, for the corpus's feedback: the message with numbers blanked.
fn signature(r: &Result<String, String>) -> String {
    let s = match r {
        Ok(s) => format!("ok {s}"),
        Err(e) => format!("err {e}"),
    };
    s.chars().map(|c| if c.is_ascii_digit() { '#' } else { c }).take(120).collect()
}

struct Report {
    harness: &'static str,
    execs: u64,
    crashes: u64,
    slow: u64,
    corpus: usize,
    kinds: usize,
}

/// Runs `target` on mutations of `seeds` for `budget`; returns what happened.
fn fuzz(
    harness: &'static str,
    seeds: Vec<Vec<u8>>,
    budget: Duration,
    mut target: impl FnMut(&[u8]) -> Result<String, String>,
) -> Report {
    let findings = repo().join("target/fuzz-findings").join(harness);
    let mut rng = Rng::new(0x5eed);
    let mut corpus = seeds;
    let mut seen = HashSet::new();
    let (mut execs, mut crashes, mut slow) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    let mut i = 0usize;
    while start.elapsed() < budget {
        // Seeds run once as they are, then mutations of corpus entries.
        let input = if i < corpus.len() {
            corpus[i].clone()
        } else {
            let a = rng.below(corpus.len() as u64) as usize;
            let b = rng.below(corpus.len() as u64) as usize;
            mutate(&mut rng, &corpus[a], &corpus[b])
        };
        i += 1;
        let t = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| target(&input)));
        execs += 1;
        let took = t.elapsed();
        let save = |why: &str| {
            let _ = std::fs::create_dir_all(&findings);
            let name = format!("{why}-{:016x}", augur::runs::fnv1a(&input));
            let _ = std::fs::write(findings.join(&name), &input);
            eprintln!("  {harness}: {why} on {} bytes -> target/fuzz-findings/{harness}/{name}", input.len());
        };
        match r {
            Err(_) => {
                crashes += 1;
                save("panic");
            }
            Ok(r) => {
                if took > SLOW {
                    slow += 1;
                    save("slow");
                }
                if seen.insert(signature(&r)) && corpus.len() < MAX_CORPUS {
                    corpus.push(input);
                }
            }
        }
    }
    Report { harness, execs, crashes, slow, corpus: corpus.len(), kinds: seen.len() }
}

/// A tiny D4RL-layout dataset from the project's writer.
fn tiny_d4rl(dir: &Path, gzip: bool) -> Vec<u8> {
    let mut b = DatasetBuilder::new(3, 2);
    for ep in 0..2 {
        for t in 0..4 {
            let x = (ep * 4 + t) as f32;
            b.push(&[x, -x, 0.5], &[0.1, -0.1], t as f64, false, t == 3, &[("goal", &[1.0, 2.0])]);
        }
    }
    let ds = b.finish(&Default::default());
    let path = dir.join(if gzip { "tiny-gz.hdf5" } else { "tiny.hdf5" });
    let opts = d4rl::WriteOptions { gzip: gzip.then_some(4), chunk_rows: 4, ..Default::default() };
    d4rl::write(&path, &ds, &opts).unwrap();
    std::fs::read(path).unwrap()
}

fn harness_d4rl(dir: &Path, budget: Duration) -> Report {
    let seeds = vec![
        tiny_d4rl(dir, false),
        tiny_d4rl(dir, true),
        std::fs::read(repo().join("datasets/sawyer-reach-v0.hdf5")).unwrap(),
    ];
    let file = dir.join("input.hdf5");
    fuzz("d4rl", seeds, budget, |bytes| {
        std::fs::write(&file, bytes).unwrap();
        let ds = augur::data::load(&file, &LoadOptions::default()).map_err(|e| e.to_string())?;
        let _ = augur::data::stats::DatasetStats::compute(&ds);
        ds.check_meaning("sawyer-reach-v0").map_err(|e| e.to_string())?;
        Ok(format!("{} rows", ds.len()))
    })
}

fn harness_minari(dir: &Path, budget: Duration) -> Report {
    let root = dir.join("minari-seed");
    let ep = |t: usize, base: f32| EpisodeData {
        observations: vec![(String::new(), 2, (0..=t).flat_map(|i| [base + i as f32, 1.0]).collect())],
        action_dim: 1,
        actions: (0..t).map(|i| i as f32).collect(),
        rewards: vec![0.5; t],
        terminations: (0..t).map(|i| i + 1 == t).collect(),
        truncations: vec![false; t],
        infos: vec![("success".into(), 1, vec![0.0; t + 1])],
    };
    let meta = json!({"dataset_id": "fuzz/point-v0", "total_episodes": 2, "total_steps": 7});
    minari::write(&root, &[ep(3, 0.0), ep(4, 10.0)], &meta).unwrap();
    let data = std::fs::read(root.join("data/main_data.hdf5")).unwrap();
    let meta_text = std::fs::read(root.join("metadata.json")).unwrap();
    // Input: one flag byte (which file the mutations went to), then the bytes.
    let seed = |flag: u8, bytes: &[u8]| [&[flag][..], bytes].concat();
    let seeds = vec![seed(0, &data), seed(1, &meta_text)];
    let case = dir.join("minari-case");
    std::fs::create_dir_all(case.join("data")).unwrap();
    fuzz("minari", seeds, budget, |input| {
        let (flag, bytes) = input.split_first().map(|(f, b)| (*f, b)).unwrap_or((0, &[]));
        let (d, m) = if flag % 2 == 0 { (bytes, &meta_text[..]) } else { (&data[..], bytes) };
        std::fs::write(case.join("data/main_data.hdf5"), d).unwrap();
        std::fs::write(case.join("metadata.json"), m).unwrap();
        let ds = augur::data::load(&case, &LoadOptions::default()).map_err(|e| e.to_string())?;
        ds.check_meaning("antmaze-umaze-v2").map_err(|e| e.to_string())?;
        Ok(format!("{} rows", ds.len()))
    })
}

/// A session with the shipped Sawyer data and the GCBC plugin, in `dir`.
fn session(dir: &Path) -> Session {
    let reg = Registry::from_files(&[
        plugin_dir().join("libaugur_env_sawyer.so"),
        plugin_dir().join("libaugur_model_baselines.so"),
    ])
    .unwrap();
    let opts = SessionOptions {
        runs_dir: dir.join("runs"),
        datasets_dir: repo().join("datasets"),
        max_operations: 2_000_000,
        mask_pool: 16,
        output: std::sync::Arc::new(|_, _| {}),
        progress: Some(std::sync::Arc::new(|_| {})),
        ..Default::default()
    };
    Session::with_registry(reg, opts)
}

fn harness_checkpoint(dir: &Path, budget: Duration) -> Report {
    let mut s = session(dir);
    let _ = s.eval_line(
        r#"let m = model("gcbc", #{hidden: [8]}); train(m, dataset("sawyer-reach-v0"), #{steps: 2, batch: 8, name: "seed"});"#,
    )
    .unwrap();
    let run = std::fs::read_dir(dir.join("runs")).unwrap().flatten().next().unwrap().path();
    let seed = std::fs::read(run.join("checkpoints/last.augur")).unwrap();
    let (header, _) = augur::checkpoint::read(&run.join("checkpoints/last.augur")).unwrap();
    let reg = Registry::from_files(&[plugin_dir().join("libaugur_model_baselines.so")]).unwrap();
    let mut model = ModelInstance::create(reg.model("gcbc").unwrap(), &header.config).unwrap();
    let file = dir.join("input.augur");
    fuzz("checkpoint", vec![seed], budget, |bytes| {
        std::fs::write(&file, bytes).unwrap();
        let (h, payload) = augur::checkpoint::read(&file).map_err(|e| e.to_string())?;
        if model.is_unusable() {
            model = ModelInstance::create(reg.model("gcbc").unwrap(), &header.config).unwrap();
        }
        model.load(&payload).map_err(|e| e.to_string())?;
        Ok(format!("step {}", h.training_step))
    })
}

fn harness_descriptor(budget: Duration) -> Report {
    let seeds = vec![vec![0u8; 64], (0..=255u8).collect(), vec![1u8; 200]];
    fuzz("descriptor", seeds, budget, |bytes| fuzz_descriptor(bytes).map(|n| format!("{n} factories")))
}

/// A rhai value of a random type, as source text.
fn random_value(rng: &mut Rng, depth: u32) -> String {
    const PICKS: [&str; 24] = [
        "0",
        "1",
        "-1",
        "3",
        "100000000000",
        "9223372036854775807",
        "-9223372036854775808",
        "0.5",
        "-0.0",
        "1e300",
        "(0.0/0.0)",
        "true",
        "()",
        "\"\"",
        "\"policy\"",
        "\"sawyer-reach-v0\"",
        "\"antmaze-umaze-v2\"",
        "\"x.hdf5\"",
        "\"../\"",
        "\"\u{1F600}\"",
        "|k, rng| []",
        "|t, len, rng| t",
        "[]",
        "#{}",
    ];
    match rng.below(if depth > 1 { 24 } else { 27 }) {
        n @ 0..24 => PICKS[n as usize].to_string(),
        24 => format!("[{}, {}]", random_value(rng, depth + 1), random_value(rng, depth + 1)),
        25 => format!("#{{a: {}}}", random_value(rng, depth + 1)),
        _ => format!("[{}]", random_value(rng, depth + 1)),
    }
}

fn harness_rhai(dir: &Path, budget: Duration) -> Report {
    // `collect(..., #{out: ...})` writes where it is told: keep it in the scratch folder.
    std::env::set_current_dir(dir).unwrap();
    let mut s = session(dir);
    let _ = s.eval_line(r#"let e = env("sawyer-reach-v0"); let ds = dataset("sawyer-reach-v0"); let m = model("gcbc", #{hidden: [8]});"#)
        .unwrap();
    let cancel = s.cancel_flag();
    let maps = augur::scripting::api::option_maps();
    let calls: Vec<(&str, String)> = maps
        .iter()
        .map(|(f, _)| {
            let call = match *f {
                "train" => "train(m, ds, MAP)",
                "start" => "start(m, ds, MAP).wait()",
                "evaluate" => "evaluate(m, e, MAP)",
                "collect" => "collect(\"sawyer-reach-v0\", MAP)",
                "rollout" => "rollout(m, e, MAP).step()",
                "dataset" => "dataset(\"sawyer-reach-v0\", MAP)",
                other => panic!("no call template for {other}"),
            };
            (*f, call.to_string())
        })
        .collect();
    // Inputs are seeds for the map builder: bytes pick the function, keys and values.
    let seeds: Vec<Vec<u8>> = (0..calls.len() as u8).map(|i| vec![i, 1, 2, 3, 4, 5, 6, 7]).collect();
    fuzz("rhai", seeds, budget, |bytes| {
        let mut rng = Rng::new(augur::runs::fnv1a(bytes));
        let pick = bytes.first().copied().unwrap_or(0) as usize % calls.len();
        let (name, template) = &calls[pick];
        let keys = &maps[pick].1;
        let mut entries = Vec::new();
        for _ in 0..rng.below(5) {
            let key = if rng.below(10) == 0 { "no_such_key" } else { keys[rng.below(keys.len() as u64) as usize] };
            entries.push(format!("{key}: {}", random_value(&mut rng, 0)));
        }
        let src = template.replace("MAP", &format!("#{{{}}}", entries.join(", ")));
        // A watchdog: long training or collection is cancelled after a second.
        cancel.store(false, std::sync::atomic::Ordering::SeqCst);
        let c = cancel.clone();
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let d = done.clone();
        let dog = std::thread::spawn(move || {
            let t = Instant::now();
            while !d.load(std::sync::atomic::Ordering::SeqCst) {
                if t.elapsed() > Duration::from_secs(1) {
                    c.store(true, std::sync::atomic::Ordering::SeqCst);
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        let r = match catch_unwind(AssertUnwindSafe(|| s.eval_line(&src))) {
            Ok(r) => r,
            Err(p) => {
                eprintln!("  rhai: the panicking call was: {src}");
                done.store(true, std::sync::atomic::Ordering::SeqCst);
                std::panic::resume_unwind(p);
            }
        };
        s.finish_jobs();
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        let _ = dog.join();
        r.map(|_| format!("{name} ok")).map_err(|e| format!("{name}: {}", e.message))
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut seconds: f64 = std::env::var("FUZZ_SECONDS").ok().and_then(|v| v.parse().ok()).unwrap_or(30.0);
    let mut only = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--seconds" {
            seconds = it.next().and_then(|v| v.parse().ok()).expect("--seconds N");
        } else {
            only.push(a.as_str());
        }
    }
    let budget = Duration::from_secs_f64(seconds);
    let tmp = std::env::temp_dir().join(format!("augur-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let want = |h: &str| only.is_empty() || only.contains(&h);
    // Panics are findings, not noise: keep their messages short.
    std::panic::set_hook(Box::new(|info| eprintln!("  panic: {info}")));
    let mut reports = Vec::new();
    if want("d4rl") {
        reports.push(harness_d4rl(&tmp, budget));
    }
    if want("minari") {
        reports.push(harness_minari(&tmp, budget));
    }
    for sub in ["ckpt", "rhai"] {
        std::fs::create_dir_all(tmp.join(sub)).unwrap();
    }
    if want("checkpoint") {
        reports.push(harness_checkpoint(&tmp.join("ckpt"), budget));
    }
    if want("descriptor") {
        reports.push(harness_descriptor(budget));
    }
    if want("rhai") {
        reports.push(harness_rhai(&tmp.join("rhai"), budget));
    }
    println!("fuzz: {seconds:.0} s per harness");
    println!("{:<11} {:>9} {:>8} {:>5} {:>7} {:>14}", "harness", "execs", "crashes", "slow", "corpus", "outcome kinds");
    for r in &reports {
        println!("{:<11} {:>9} {:>8} {:>5} {:>7} {:>14}", r.harness, r.execs, r.crashes, r.slow, r.corpus, r.kinds);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    if reports.iter().any(|r| r.crashes > 0) {
        std::process::exit(1);
    }
}

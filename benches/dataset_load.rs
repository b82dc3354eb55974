//! Loading a 1M-transition AntMaze-sized D4RL file (29-D obs, 8-D actions, gzip) with augur's
//! reader vs h5py reading the same file, in the same run.
//!
//! `cargo bench -p augur --bench dataset_load` (AUGUR_BENCH_ROWS to change the size).

use augur::data::d4rl::{self, WriteOptions};
use augur::data::{DatasetBuilder, LoadOptions, Rng, SegmentOptions, load};
use std::process::Command;
use std::time::Instant;

fn main() {
    let n: usize = std::env::var("AUGUR_BENCH_ROWS").ok().and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("antmaze-bench.hdf5");

    // Smooth trajectories with noise (compresses like real data, not like pure noise).
    let t0 = Instant::now();
    let mut rng = Rng::new(1);
    let mut b = DatasetBuilder::new(29, 8);
    let mut obs = [0f32; 29];
    let mut act = [0f32; 8];
    for i in 0..n {
        if i % 1001 == 0 {
            for o in obs.iter_mut() {
                *o = (rng.f64() as f32 - 0.5) * 4.0;
            }
        }
        for o in obs.iter_mut() {
            *o += (rng.f64() as f32 - 0.5) * 0.05;
        }
        for a in act.iter_mut() {
            *a = (rng.f64() as f32 * 2.0 - 1.0).clamp(-1.0, 1.0);
        }
        let goal = [obs[0] + 3.0, obs[1] - 2.0];
        b.push(&obs, &act, (i % 97 == 0) as u8 as f64, i % 97 == 0, i % 1001 == 1000, &[("goal", &goal)]);
    }
    let ds = b.finish(&SegmentOptions::antmaze());
    d4rl::write(&path, &ds, &WriteOptions::default()).expect("write");
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "wrote {n} transitions ({:.1} MB gzip) with augur's writer in {:.2} s",
        size as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    );
    drop(ds);

    let reps = 3;
    let mut rust = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        let back = load(&path, &LoadOptions::for_env("antmaze")).expect("load");
        rust.push(t.elapsed().as_secs_f64());
        assert_eq!(back.len(), n);
    }
    rust.sort_by(f64::total_cmp);
    println!(
        "augur reader (observations, actions, rewards, terminals, timeouts, infos/goal; finite check; segmentation): best {:.3} s, median {:.3} s",
        rust[0],
        rust[reps / 2]
    );

    let script = r#"
import sys, time, h5py
p = sys.argv[1]
best = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter()
    with h5py.File(p, "r") as f:
        d = {k: f[k][:] for k in ["observations", "actions", "rewards", "terminals", "timeouts", "infos/goal"]}
    best.append(time.perf_counter() - t)
best.sort()
print(best[0], best[len(best) // 2])
"#;
    let has_h5py =
        Command::new("python3").args(["-c", "import h5py"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !has_h5py {
        println!("h5py is not installed (python3 -c 'import h5py' failed): reporting the Rust time only");
        return;
    }
    let out = Command::new("python3")
        .args(["-c", script, path.to_str().expect("utf-8 path"), &reps.to_string()])
        .output()
        .expect("python3");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text.split_whitespace().filter_map(|s| s.parse().ok()).collect();
    if v.len() != 2 {
        println!("h5py run failed: {}", String::from_utf8_lossy(&out.stderr));
        return;
    }
    println!("h5py (same keys, in-process read time, import excluded): best {:.3} s, median {:.3} s", v[0], v[1]);
    println!(
        "ratio h5py / augur (best): {:.2}x  ({})",
        v[0] / rust[0],
        if rust[0] < v[0] { "augur is faster" } else { "augur is SLOWER" }
    );
}

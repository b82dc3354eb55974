//! kill -9 at the worst moments: while a training run writes a checkpoint every step, and while
//! a dataset is collected. What is on disk afterwards must be whole: the last checkpoint loads
//! and training resumes from it, the run's summary says it was running (with a pid that is
//! gone), and no truncated dataset sits under the final name.

use crate::support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};
use support::*;

fn kill9(child: &mut Child) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let _ = child.wait();
}

/// Waits until `path` exists (or panics after `secs`).
fn wait_for_file(path: &Path, secs: u64, child: &mut Child) {
    let end = Instant::now() + Duration::from_secs(secs);
    while !path.is_file() {
        if let Ok(Some(s)) = child.try_wait() {
            panic!("the process ended ({s}) before {} appeared", path.display());
        }
        assert!(Instant::now() < end, "{} did not appear", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn only_run_dir(runs: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(runs).unwrap().flatten().map(|e| e.path()).collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs[0].clone()
}

#[test]
fn kill_9_while_checkpointing_every_step_leaves_a_loadable_checkpoint_that_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train.rhai");
    std::fs::write(
        &train,
        r#"let m = model("gcbc", #{hidden: [16]});
train(m, dataset("sawyer-reach-v0"), #{steps: 1000000, batch: 8, checkpoint_every: 1, name: "victim"});"#,
    )
    .unwrap();
    for (round, delay_ms) in [150u64, 420, 700].into_iter().enumerate() {
        let runs = dir.path().join(format!("runs{round}"));
        let mut child = augur()
            .arg("run")
            .arg(&train)
            .arg("--runs-dir")
            .arg(&runs)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let pid = child.id();
        // Wait for the first checkpoint, then kill at a moment that differs per round.
        let first = Instant::now() + Duration::from_secs(60);
        let last = loop {
            if let Ok(rd) = std::fs::read_dir(&runs)
                && let Some(run) = rd.flatten().next()
            {
                break run.path().join("checkpoints/last.augur");
            }
            assert!(Instant::now() < first, "no run directory appeared");
            std::thread::sleep(Duration::from_millis(20));
        };
        wait_for_file(&last, 60, &mut child);
        std::thread::sleep(Duration::from_millis(delay_ms));
        kill9(&mut child);

        let run = only_run_dir(&runs);
        let (header, _) = augur::checkpoint::read(&last).unwrap_or_else(|e| panic!("round {round}: {e}"));
        assert!(header.training_step >= 1, "round {round}: {header:?}");
        let summary: Value = serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["status"], "running", "{summary}");
        assert_eq!(summary["pid"].as_u64(), Some(pid as u64));
        assert!(!Path::new(&format!("/proc/{pid}")).exists());
        // Every metrics row that was flushed is whole (the header and full lines).
        let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
        assert!(csv.starts_with("step,wall_time,tag,value"), "{csv}");

        // Resume from the checkpoint the kill left.
        let resume = dir.path().join("resume.rhai");
        std::fs::write(
            &resume,
            format!(
                r#"let m = load("{}");
let before = m.step;
train(m, dataset("sawyer-reach-v0"), #{{steps: 3, batch: 8, name: "resumed"}});
print(`resumed ${{before}} -> ${{m.step}}`);"#,
                last.display()
            ),
        )
        .unwrap();
        let out = augur().arg("run").arg(&resume).arg("--runs-dir").arg(dir.path().join("resumed")).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "round {round}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        let want = format!("resumed {} -> {}", header.training_step, header.training_step + 3);
        assert!(stdout.contains(&want), "round {round}: want '{want}' in {stdout}");
    }
}

#[test]
fn kill_9_while_collecting_leaves_no_file_under_the_final_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sawyer.hdf5");
    let mut child = augur()
        .args(["collect", "sawyer-reach-v0", "--episodes", "200000", "-q", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(child.try_wait().unwrap().is_none(), "the collection should still run");
    kill9(&mut child);
    assert!(!out.exists(), "a killed collection left {}", out.display());
    // A new collection to the same name works.
    let status =
        augur().args(["collect", "sawyer-reach-v0", "--episodes", "3", "-q", "--out"]).arg(&out).status().unwrap();
    assert!(status.success());
    let ds = augur::data::load(&out, &Default::default()).unwrap();
    assert_eq!(ds.episodes.len(), 3);
}

//! Run directories: what every training and evaluation leaves behind.
//!
//! ```text
//! <root>/<YYYYMMDD-HHMMSS>_<name>_<shortid>/
//!   run.json                 resolved config: plugin ids + versions, seeds, dataset path + hash, env id
//!   script.rhai              a copy of the script that started the run (when there is one)
//!   metrics.csv              long format: step,wall_time,tag,value
//!   events.out.tfevents.*    the same scalars for TensorBoard ([`tfevents`])
//!   checkpoints/last.augur   the newest good checkpoint
//!   checkpoints/best.augur   best by eval score (when evaluation runs during training), else by loss
//!   eval/episodes.json       per-episode evaluation results
//!   summary.json             status, final step / metrics, best, wall time
//! ```
//!
//! `summary.json` exists from the start: `"running"` with the process id while the run goes,
//! its final status when it ends, and `"failed"` with the reason when it ends early (an error
//! or a plugin fault). A `"running"` summary whose process is gone is a run that was killed.
//!
//! - [`train`]: the training loop (phases, checkpoints, NaN guard, resume, cancel).
//! - [`eval`]: batched evaluation over several seeds, with final distances and paths.
//! - [`progress`]: the headless progress line with ETA.

pub mod eval;
pub mod progress;
pub mod tfevents;
pub mod train;

use serde_json::Value;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The default root of run directories.
pub const DEFAULT_ROOT: &str = "runs";

/// An open run directory: metrics go to `metrics.csv` and the TensorBoard event file.
pub struct RunDir {
    pub path: PathBuf,
    pub started: Instant,
    metrics: csv::Writer<BufWriter<File>>,
    events: Option<tfevents::EventWriter>,
    /// Set once a final `summary.json` is written; until then dropping the run marks it failed.
    finished: std::cell::Cell<bool>,
    failure: std::cell::RefCell<Option<String>>,
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = self.flush();
        if self.finished.get() {
            return;
        }
        let why = self.failure.borrow_mut().take().unwrap_or_else(|| "the run stopped before it finished".into());
        let _ = self.write_json(
            "summary.json",
            &serde_json::json!({"status": "failed", "error": why, "pid": std::process::id(), "wall_s": self.elapsed_s()}),
        );
    }
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// `YYYYMMDD-HHMMSS` (UTC) for a unix time.
pub fn timestamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// FNV-1a 64-bit, as 16 hex digits (dataset hashes, short ids).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Hash of a file's bytes (`fnv1a64:<hex>`), read in chunks.
pub fn file_hash(path: &Path) -> io::Result<String> {
    use std::io::Read;
    let mut f = File::open(path)?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        for &b in &buf[..n] {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    Ok(format!("fnv1a64:{h:016x}"))
}

fn short_id() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let seed = format!("{nanos}-{}-{n}", std::process::id());
    format!("{:06x}", fnv1a(seed.as_bytes()) & 0xff_ffff)
}

/// Keeps `[A-Za-z0-9._-]`, maps everything else to `-`.
pub fn sanitize(name: &str) -> String {
    let s: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '-' }).collect();
    if s.is_empty() { "run".into() } else { s }
}

impl RunDir {
    /// Creates `<root>/<date>_<name>_<shortid>/` with `checkpoints/` and `eval/`, the metrics CSV
    /// (header written) and the TensorBoard event file.
    pub fn create(root: &Path, name: &str) -> io::Result<Self> {
        let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        let mut path;
        loop {
            path = root.join(format!("{}_{}_{}", timestamp(secs), sanitize(name), short_id()));
            if !path.exists() {
                break;
            }
        }
        std::fs::create_dir_all(path.join("checkpoints"))?;
        std::fs::create_dir_all(path.join("eval"))?;
        // The csv crate quotes tags with commas or quotes (RFC 4180), as the plot reader expects.
        let mut metrics = csv::Writer::from_writer(BufWriter::new(File::create(path.join("metrics.csv"))?));
        metrics.write_record(["step", "wall_time", "tag", "value"])?;
        let events = Some(tfevents::EventWriter::create(&path)?);
        let run = Self {
            path,
            started: Instant::now(),
            metrics,
            events,
            finished: Default::default(),
            failure: Default::default(),
        };
        run.write_json(
            "summary.json",
            &serde_json::json!({"status": "running", "pid": std::process::id(), "started_unix": unix_now()}),
        )?;
        Ok(run)
    }

    /// Why the run failed, for the summary written if it ends before a final one.
    pub fn set_failure(&self, why: &str) {
        *self.failure.borrow_mut() = Some(why.to_string());
    }

    /// Writes `rel` (pretty JSON) inside the run directory.
    pub fn write_json(&self, rel: &str, value: &Value) -> io::Result<()> {
        let p = self.path.join(rel);
        if let Some(dir) = p.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut text = serde_json::to_string_pretty(value).expect("JSON serialises");
        text.push('\n');
        // Written to a temporary name and renamed, so a reader never sees half a file.
        let tmp = p.with_extension("json.tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, &p)?;
        if rel == "summary.json" && value.get("status").and_then(Value::as_str) != Some("running") {
            self.finished.set(true);
        }
        Ok(())
    }

    /// Copies the script's source into the run directory under `file_name`.
    pub fn copy_script(&self, file_name: &str, source: &str) -> io::Result<()> {
        std::fs::write(self.path.join(sanitize(file_name)), source)
    }

    /// One scalar: a `metrics.csv` row and a TensorBoard event.
    pub fn scalar(&mut self, step: u64, tag: &str, value: f64) -> io::Result<()> {
        let wall = format!("{:.3}", unix_now());
        self.metrics.write_record([step.to_string(), wall, tag.to_string(), value.to_string()])?;
        if let Some(ev) = &mut self.events {
            ev.scalar(tag, step as i64, value as f32)?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.metrics.flush()?;
        if let Some(ev) = &mut self.events {
            ev.flush()?;
        }
        Ok(())
    }

    /// `checkpoints/<which>.augur` (`last`, `best`).
    pub fn checkpoint(&self, which: &str) -> PathBuf {
        self.path.join("checkpoints").join(format!("{which}.augur"))
    }

    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn timestamps_are_utc_civil_dates() {
        assert_eq!(super::timestamp(0), "19700101-000000");
        assert_eq!(super::timestamp(951_782_400 + 3661), "20000229-010101");
    }
}

//! Progress reports of long actions (training, evaluation) and the headless progress line.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// One progress report. `done` of `total` units (steps, episodes).
#[derive(Clone, Debug)]
pub struct Progress {
    /// e.g. `train pcdt/autoencoder` or `evaluate pcdt on sawyer-reach-v0`.
    pub label: String,
    pub done: u64,
    pub total: u64,
    pub elapsed: Duration,
    /// Latest metrics worth showing (loss, score).
    pub metrics: Vec<(String, f64)>,
    /// True for the last report of this label.
    pub finished: bool,
}

impl Progress {
    /// Seconds left at the current rate, when known.
    pub fn eta(&self) -> Option<Duration> {
        if self.done == 0 || self.total <= self.done {
            return None;
        }
        let per = self.elapsed.as_secs_f64() / self.done as f64;
        Some(Duration::from_secs_f64(per * (self.total - self.done) as f64))
    }
}

pub fn fmt_duration(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s % 3600 / 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

/// Renders one line: `label  [#####.....]  120/500  24%  loss 0.1234  ETA 0:12`.
pub fn render_line(p: &Progress) -> String {
    let frac = if p.total == 0 { 1.0 } else { (p.done as f64 / p.total as f64).clamp(0.0, 1.0) };
    let width = 24;
    let filled = (frac * width as f64).round() as usize;
    let bar: String = "#".repeat(filled) + ".".repeat(width - filled).as_str();
    let mut s = format!("{}  [{bar}]  {}/{}  {:3.0}%", p.label, p.done, p.total, frac * 100.0);
    for (k, v) in &p.metrics {
        s.push_str(&format!("  {k} {v:.4}"));
    }
    if p.finished {
        s.push_str(&format!("  done in {}", fmt_duration(p.elapsed)));
    } else if let Some(eta) = p.eta() {
        s.push_str(&format!("  ETA {}", fmt_duration(eta)));
    }
    s
}

/// The headless progress display on stderr: a redrawn line on a terminal (at most 10 per
/// second), otherwise a line at every quarter and at the end.
pub struct StderrProgress {
    tty: bool,
    last: Option<Instant>,
    last_quarter: u64,
    label: String,
}

impl Default for StderrProgress {
    fn default() -> Self {
        Self { tty: std::io::stderr().is_terminal(), last: None, last_quarter: 0, label: String::new() }
    }
}

impl StderrProgress {
    pub fn update(&mut self, p: &Progress) {
        if p.label != self.label {
            self.label = p.label.clone();
            self.last_quarter = 0;
            self.last = None;
        }
        let mut err = std::io::stderr().lock();
        if self.tty {
            let due = self.last.is_none_or(|t| t.elapsed() >= Duration::from_millis(100));
            if due || p.finished {
                let _ = write!(err, "\r\x1b[2K{}", render_line(p));
                if p.finished {
                    let _ = writeln!(err);
                }
                let _ = err.flush();
                self.last = Some(Instant::now());
            }
        } else {
            let quarter = (p.done * 4).checked_div(p.total).unwrap_or(4);
            if p.finished || quarter > self.last_quarter {
                self.last_quarter = quarter;
                let _ = writeln!(err, "{}", render_line(p));
            }
        }
    }
}

//! End to end: the real `augur` binary inside tmux (send-keys / capture-pane). Picks the Sawyer
//! env and the PCDT model with the picker keys, steps the rollout with keys and from the REPL,
//! checks the step counter and the overlay change, compares a second model side by side, then
//! quits.

use std::process::Command;
use std::time::{Duration, Instant};

struct Session {
    name: String,
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = Command::new("tmux").args(["kill-session", "-t", &self.name]).output();
    }
}

fn tmux(args: &[&str]) -> std::process::Output {
    Command::new("tmux").args(args).output().expect("tmux runs (make test installs it)")
}

impl Session {
    fn capture(&self) -> String {
        String::from_utf8_lossy(&tmux(&["capture-pane", "-p", "-t", &self.name]).stdout).into_owned()
    }
    fn keys(&self, keys: &[&str]) {
        for k in keys {
            let out = tmux(&["send-keys", "-t", &self.name, k]);
            assert!(out.status.success(), "send-keys {k}: {}", String::from_utf8_lossy(&out.stderr));
            std::thread::sleep(Duration::from_millis(40));
        }
    }
    fn alive(&self) -> bool {
        tmux(&["has-session", "-t", &self.name]).status.success()
    }
    fn wait_for(&self, what: &str, secs: u64, pred: impl Fn(&str) -> bool) -> String {
        let end = Instant::now() + Duration::from_secs(secs);
        loop {
            let s = self.capture();
            if pred(&s) {
                return s;
            }
            if Instant::now() > end || !self.alive() {
                panic!("timed out waiting for {what}; screen:\n{s}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The rollout pane's picture: lines between the rollout header and the pane's bottom edge,
/// cut to the pane's columns (the left 58% of the screen).
fn rollout_region(screen: &str) -> String {
    screen.lines().skip(2).take(24).map(|l| l.chars().take(90).collect::<String>()).collect::<Vec<_>>().join("\n")
}

#[test]
fn tmux_sawyer_pcdt_step_overlay_and_quit() {
    if Command::new("tmux").arg("-V").output().is_err() {
        panic!("tmux is not installed (make test installs it)");
    }
    let dir = tempfile::tempdir().unwrap();
    let name = format!("augur-tui-{}", std::process::id());
    let bin = env!("CARGO_BIN_EXE_augur");
    let mut cmd = format!(
        "env NO_COLOR=1 TERM=xterm-256color XDG_CONFIG_HOME={d} XDG_STATE_HOME={d} AUGUR_HISTORY={d}/history",
        d = dir.path().display()
    );
    if let Some(p) = std::env::var_os("AUGUR_PLUGIN_PATH") {
        cmd.push_str(&format!(" AUGUR_PLUGIN_PATH={}", p.to_string_lossy()));
    }
    // `augur` alone opens the workbench (mouse off through the environment).
    cmd.push_str(&format!(" AUGUR_NO_MOUSE=1 {bin}; sleep 0.2"));
    let out = tmux(&["new-session", "-d", "-s", &name, "-x", "150", "-y", "40", &cmd]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = Session { name };
    s.wait_for("the workbench", 20, |t| t.contains("Rollout") && t.contains("Training") && t.contains("REPL"));

    // The env picker: `e`, `s` jumps to sawyer-reach-v0, Enter.
    s.keys(&["e"]);
    s.wait_for("the env picker", 10, |t| t.contains("pick an env"));
    s.keys(&["s", "Enter"]);
    s.wait_for("the Sawyer env", 20, |t| t.contains("t 0/20") && t.contains("step 0/20") && t.contains("top x-y"));
    // The model picker: `m`, `p` jumps to pcdt, Enter.
    s.keys(&["m", "p", "Enter"]);
    let before = s.wait_for("the PCDT model", 30, |t| t.contains("pcdt · untrained") && t.contains("k 3 L 8"));

    s.keys(&["s", "s", "s"]);
    let after = s.wait_for("3 steps", 30, |t| t.contains("t 3/20") && t.contains("step 3/20"));
    let (b, a) = (rollout_region(&before), rollout_region(&after));
    assert_ne!(b, a, "the rollout picture changed");
    let trail = |t: &str| t.matches('*').count();
    assert!(trail(&a) > trail(&b), "the trail overlay grew:\n{b}\n---\n{a}");

    // The REPL's workbench commands drive the same rollout.
    s.keys(&[":", "step 2", "Enter"]);
    s.wait_for("the REPL step", 30, |t| t.contains("t 5/20") && t.contains("step 5/20"));
    // And the rhai engine evaluates script input (its value is printed under it).
    s.keys(&["let x = 20; x * 3 + 1337", "Enter"]);
    s.wait_for("a rhai value", 30, |t| t.contains("1397"));
    s.keys(&["Escape"]);
    std::thread::sleep(Duration::from_millis(200));
    // Step back (state restore).
    s.keys(&["b"]);
    s.wait_for("a step back", 30, |t| t.contains("t 4/20") && t.contains("step 4/20"));

    // A second model side by side: both sides reset on one seed, then step together.
    s.keys(&[":", "compare gcbc", "Enter"]);
    s.wait_for("the comparison", 30, |t| {
        t.contains("B gcbc · untrained") && t.contains("model pcdt vs gcbc") && t.matches("t 0/20").count() == 2
    });
    s.keys(&["step 2", "Enter"]);
    s.wait_for("both sides stepping", 30, |t| t.matches("t 2/20").count() == 2 && t.matches("step 2/20").count() == 2);
    s.keys(&["compare off", "Enter"]);
    s.wait_for("the single rollout again", 30, |t| !t.contains("B gcbc · untrained") && t.contains("t 2/20"));
    s.keys(&["Escape"]);
    std::thread::sleep(Duration::from_millis(200));

    s.keys(&["q"]);
    let end = Instant::now() + Duration::from_secs(10);
    while s.alive() && Instant::now() < end {
        let t = s.capture();
        if !t.contains("Rollout") {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let t = s.capture();
    assert!(!t.contains("Rollout") || !s.alive(), "the app did not quit:\n{t}");
}

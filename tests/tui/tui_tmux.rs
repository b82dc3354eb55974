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

/// Opens the workbench in a fresh tmux session (150×40, no colour, mouse off, config and
/// history in `dir`, run directories under `dir/runs`).
fn open_workbench(dir: &std::path::Path, tag: &str) -> Session {
    open_workbench_with(dir, tag, "")
}

/// [`open_workbench`] with extra `NAME=value` settings in the workbench's environment.
fn open_workbench_with(dir: &std::path::Path, tag: &str, extra_env: &str) -> Session {
    if Command::new("tmux").arg("-V").output().is_err() {
        panic!("tmux is not installed (make test installs it)");
    }
    let name = format!("augur-tui-{tag}-{}", std::process::id());
    let bin = env!("CARGO_BIN_EXE_augur");
    let mut cmd = format!(
        // Away from the repository: shipped datasets and plugins are found beside the binary.
        "cd {d} && env NO_COLOR=1 TERM=xterm-256color XDG_CONFIG_HOME={d} XDG_STATE_HOME={d} AUGUR_HISTORY={d}/history",
        d = dir.display()
    );
    if let Some(p) = std::env::var_os("AUGUR_PLUGIN_PATH") {
        cmd.push_str(&format!(" AUGUR_PLUGIN_PATH={}", p.to_string_lossy()));
    }
    // `augur` alone opens the workbench (mouse off through the environment).
    cmd.push_str(&format!(" {extra_env} AUGUR_NO_MOUSE=1 {bin} tui --runs-dir {}/runs; sleep 0.2", dir.display()));
    let out = tmux(&["new-session", "-d", "-s", &name, "-x", "150", "-y", "40", &cmd]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = Session { name };
    s.wait_for("the workbench", 20, |t| t.contains("Rollout") && t.contains("Training") && t.contains("REPL"));
    s
}

/// The REPL printed `value` as a line of its own within three lines under the input
/// `> input`, in the same column (printed messages may come first).
fn answered(screen: &str, input: &str, value: &str) -> bool {
    let lines: Vec<Vec<char>> = screen.lines().map(|l| l.chars().collect()).collect();
    let want: Vec<char> = value.chars().collect();
    (0..lines.len()).any(|i| {
        let line: String = lines[i].iter().collect();
        line.find(&format!("> {input}")).is_some_and(|b| {
            let col = line[..b].chars().count();
            lines[i + 1..].iter().take(3).any(|l| {
                l.get(col..col + want.len()) == Some(&want[..])
                    && l.get(col + want.len()).is_none_or(|c| c.is_whitespace() || *c == '│')
            })
        })
    })
}

fn quit(s: &Session) {
    s.keys(&["q"]);
    std::thread::sleep(Duration::from_millis(300));
    if s.capture().contains("quit anyway?") {
        panic!("quitting asked for confirmation: something still runs:\n{}", s.capture());
    }
    let end = Instant::now() + Duration::from_secs(10);
    while s.alive() && Instant::now() < end {
        if !s.capture().contains("Rollout") {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let t = s.capture();
    assert!(!t.contains("Rollout") || !s.alive(), "the app did not quit:\n{t}");
}

/// The mission's loop in the workbench itself: a mask closure, a PCDT with k = 3 and L = 8 and
/// a goal function scripted in the REPL; `start` trains in the background while the REPL keeps
/// answering and the Training pane counts this job's steps; `show(m)` puts the model on the
/// Rollout pane, whose steps (keys) show its predicted future; the status bar names the mask.
#[test]
fn tmux_repl_starts_a_job_and_shows_its_model() {
    let dir = tempfile::tempdir().unwrap();
    let s = open_workbench(dir.path(), "core");
    s.keys(&[":"]);
    s.keys(&[
        "let recent = |k, rng| { let m = []; for i in 0..k { m.push(i + 2 >= k || rng.chance(0.5)); } m }",
        "Enter",
    ]);
    s.keys(&[
        "let m = model(\"pcdt\", #{k: 3, L: 8, hidden: 32, encoder_layers: 1, decoder_layers: 1, policy_layers: 1})",
        "Enter",
    ]);
    s.keys(&["let g = goal_fn(|t, len, rng| t + rng.below(len - t))", "Enter"]);
    s.keys(&[
        "let j = start(m, dataset(\"sawyer-reach-v0\"), #{steps: 150, batch: 16, mask: recent, goal: g})",
        "Enter",
    ]);
    // While the job runs the REPL answers at once, and the Training pane shows its steps rising.
    s.wait_for("the job running", 60, |t| t.contains("train running"));
    s.keys(&["1 + 1", "Enter"]);
    let screen = s.wait_for("the REPL's answer", 20, |t| answered(t, "1 + 1", "2"));
    assert!(screen.contains("train running"), "the job still runs while the REPL answers:\n{screen}");
    let step = |t: &str| -> Option<u64> {
        let i = t.find("train running ")?;
        t[i + 14..].split('/').next()?.trim().parse().ok()
    };
    let first = step(&s.capture()).expect("a step count");
    s.wait_for("the step count rising", 60, |t| step(t).is_some_and(|n| n > first));
    // show(m): the Rollout pane steps this model; the status bar names its k, L and mask.
    s.keys(&["show(m)", "Enter"]);
    s.wait_for("the shown model", 60, |t| {
        t.contains("t 0/20") && t.contains("k 3 L 8") && t.contains("mask_fn(closure)")
    });
    s.keys(&["Escape"]);
    std::thread::sleep(Duration::from_millis(200));
    s.keys(&["s", "s", "s", "s", "s"]);
    let t = s.wait_for("5 steps of m", 60, |t| t.contains("t 5/20"));
    assert!(t.contains("predicted path: 8 states (L = 8)"), "the Predictions pane shows m's future states:\n{t}");
    assert!(t.contains("goal goal_fn(closure)"), "the status bar names the goal sampler:\n{t}");
    // The job leaves a complete run directory.
    s.keys(&[":", "j.wait().steps", "Enter"]);
    s.wait_for("the job's result", 240, |t| answered(t, "j.wait().steps", "300"));
    s.keys(&["Escape"]);
    quit(&s);
    let runs: Vec<_> = std::fs::read_dir(dir.path().join("runs")).unwrap().flatten().collect();
    assert_eq!(runs.len(), 1, "one run directory");
    let run = runs[0].path();
    for f in ["run.json", "metrics.csv", "summary.json", "checkpoints/last.augur"] {
        assert!(run.join(f).is_file(), "{f} in {}", run.display());
    }
}

#[test]
fn tmux_sawyer_pcdt_step_overlay_and_quit() {
    let dir = tempfile::tempdir().unwrap();
    let s = open_workbench(dir.path(), "keys");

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

    quit(&s);
}

/// A plugin that segfaults in `step` runs isolated (it is outside the build folder): the REPL
/// shows the fault with the plugin, call and moment named, and the workbench goes on.
#[test]
fn tmux_a_segfaulting_plugin_is_reported_and_the_workbench_lives_on() {
    let dir = tempfile::tempdir().unwrap();
    let plugins = dir.path().join("plugins");
    std::fs::create_dir_all(&plugins).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
        .args(["-std=c99", "-O1", "-shared", "-fPIC", "-I"])
        .arg(root.join("plugins/sdk/include"))
        .arg(root.join("tests/fixtures/c/faulty_env.c"))
        .arg("-o")
        .arg(plugins.join("libaugur_faulty.so"))
        .arg("-lm")
        .status()
        .unwrap();
    assert!(status.success());
    let s = open_workbench_with(
        dir.path(),
        "fault",
        &format!("AUGUR_FAULT=segv_step3 AUGUR_PLUGIN_PATH={}", plugins.display()),
    );
    s.keys(&[":"]);
    s.keys(&["let e = env(\"faulty-v0\"); e.reset(1); for i in 0..4 { e.step([0.1, 0.0]); }", "Enter"]);
    let t = s.wait_for("the fault in the REPL", 30, |t| t.contains("crashed (SIGSEGV)"));
    assert!(t.contains("faulty-v0.step crashed (SIGSEGV) in libaugur_fau"), "{t}");
    s.keys(&["40 + 2", "Enter"]);
    s.wait_for("the REPL's answer after the fault", 20, |t| answered(t, "40 + 2", "42"));
    s.keys(&["Escape"]);
    quit(&s);
}

/// The pid of the `augur` process running in the session's pane.
fn workbench_pid(s: &Session) -> u32 {
    let out = tmux(&["list-panes", "-t", &s.name, "-F", "#{pane_pid}"]);
    let shell: u32 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
    let children = std::fs::read_to_string(format!("/proc/{shell}/task/{shell}/children")).unwrap_or_default();
    let found = children
        .split_whitespace()
        .filter_map(|c| c.parse::<u32>().ok())
        .find(|c| std::fs::read_to_string(format!("/proc/{c}/comm")).is_ok_and(|n| n.trim() == "augur"));
    // `env` may have exec'd augur in the shell's own process.
    found.unwrap_or(shell)
}

/// Starts a GCBC job on the Sawyer data from the REPL that trains until stopped, checkpointing
/// every `checkpoint_every` steps, and waits until it runs.
fn start_endless_job(s: &Session, checkpoint_every: u32) {
    s.keys(&[":"]);
    s.keys(&["let m = model(\"gcbc\", #{hidden: [16]})", "Enter"]);
    let start = format!(
        "let j = start(m, dataset(\"sawyer-reach-v0\"), #{{steps: 1000000, batch: 8, checkpoint_every: {checkpoint_every}}})"
    );
    s.keys(&[start.as_str(), "Enter"]);
    s.wait_for("the job running", 60, |t| t.contains("train running"));
}

/// The terminal goes away while a training job runs (the tmux session is killed): the workbench
/// stops the job, which writes its checkpoint and marks its run cancelled, and exits at once.
#[test]
fn tmux_a_killed_terminal_stops_the_job_saves_it_and_exits() {
    let dir = tempfile::tempdir().unwrap();
    let s = open_workbench(dir.path(), "hangup");
    start_endless_job(&s, 50);
    std::thread::sleep(Duration::from_millis(500));
    let pid = workbench_pid(&s);
    assert!(std::path::Path::new(&format!("/proc/{pid}")).exists());
    let killed = Instant::now();
    let out = tmux(&["kill-session", "-t", &s.name]);
    assert!(out.status.success());
    while std::path::Path::new(&format!("/proc/{pid}")).exists() {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        if stat.contains(") Z ") {
            break; // exited, not yet reaped by the dead shell's reaper
        }
        assert!(
            killed.elapsed() < Duration::from_secs(5),
            "the workbench still runs {:?} after its terminal went",
            killed.elapsed()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let gone_after = killed.elapsed();
    let runs: Vec<_> = std::fs::read_dir(dir.path().join("runs")).unwrap().flatten().collect();
    assert_eq!(runs.len(), 1);
    let run = runs[0].path();
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    assert!(summary.contains("\"cancelled\""), "the run is marked stopped: {summary}");
    augur::checkpoint::read(&run.join("checkpoints/last.augur")).unwrap();
    assert!(gone_after < Duration::from_millis(2500), "exited after {gone_after:?}");
}

/// kill -9 of the workbench while a job it started trains: the run directory stays consistent
/// (summary "running" with the dead pid, a last checkpoint that loads and resumes).
#[test]
fn tmux_kill_9_mid_training_leaves_a_resumable_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = open_workbench(dir.path(), "kill9");
    start_endless_job(&s, 1);
    let runs = dir.path().join("runs");
    let end = Instant::now() + Duration::from_secs(30);
    let last = loop {
        let found = std::fs::read_dir(&runs)
            .ok()
            .and_then(|mut rd| rd.next())
            .and_then(|e| e.ok())
            .map(|e| e.path().join("checkpoints/last.augur"))
            .filter(|p| p.is_file());
        if let Some(p) = found {
            break p;
        }
        assert!(Instant::now() < end, "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300));
    let pid = workbench_pid(&s);
    // SAFETY: kill(2) on the workbench's pid.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    std::thread::sleep(Duration::from_millis(300));
    let summary = std::fs::read_to_string(last.parent().unwrap().parent().unwrap().join("summary.json")).unwrap();
    assert!(summary.contains("\"running\"") && summary.contains(&format!("\"pid\": {pid}")), "{summary}");
    let (header, bytes) = augur::checkpoint::read(&last).unwrap();
    assert!(header.training_step >= 1);
    // The checkpoint loads into a fresh model of its plugin (what `load` and a resume do).
    let reg = augur::plugin_host::Registry::discover(&[]).unwrap();
    let mut m =
        augur::plugin_host::ModelInstance::create(reg.model(&header.plugin_id).unwrap(), &header.config).unwrap();
    m.load(&bytes).unwrap();
}

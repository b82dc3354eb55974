//! Whole-app tests with live workers: the REPL against a fake script backend, and the real
//! Sawyer env + PCDT model driven by keys (picker, step, step back, goal cursor, training).

use augur::plugin_host::Registry;
use augur::tui::app::{App, AppConfig, Pane, ReplKind};
use augur::tui::keys::Keymap;
use augur::tui::script::{BackendCtx, ScriptBackend, ScriptFailure, WorkbenchCmd, default_backend};
use augur::tui::theme::Theme;
use augur::tui::worker::TrainState;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::sync::Arc;
use std::time::{Duration, Instant};

struct Fake {
    ctx: BackendCtx,
}

impl ScriptBackend for Fake {
    fn eval(&mut self, src: &str) -> Result<String, ScriptFailure> {
        if let Some(rest) = src.strip_prefix("print ") {
            self.ctx.print.print(rest);
            return Ok(String::new());
        }
        if src == "loop" {
            while !self.ctx.cancel.load(std::sync::atomic::Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(2));
            }
            return Err(ScriptFailure { line: 1, column: 1, message: "interrupted".into(), snippet: src.into() });
        }
        if src == "go" {
            self.ctx.workbench.send(WorkbenchCmd::Step(2));
            return Ok("stepping".into());
        }
        if let Some(col) = src.find('!') {
            return Err(ScriptFailure { line: 1, column: col + 1, message: "unexpected '!'".into(), snippet: src.into() });
        }
        Ok(format!("=> {}", src.replace('\n', " ")))
    }
    fn completions(&mut self, prefix: &str) -> Vec<String> {
        ["env_reset", "env_step", "model_act"].iter().filter(|s| s.starts_with(prefix)).map(|s| s.to_string()).collect()
    }
    fn name(&self) -> String {
        "fake".into()
    }
}

fn cfg(registry: Registry, fake: bool) -> AppConfig {
    AppConfig {
        registry: Arc::new(registry),
        theme: Theme::dark(),
        keymap: Keymap::default(),
        mouse: true,
        backend: if fake { Box::new(|ctx| Box::new(Fake { ctx }) as Box<dyn ScriptBackend>) } else { default_backend() },
        history_path: None,
        workers: true,
        train_steps: 30,
    }
}

fn key(app: &mut App, code: KeyCode) {
    app.handle_key(KeyEvent::new(code, KeyModifiers::NONE));
}

fn typ(app: &mut App, s: &str) {
    for c in s.chars() {
        key(app, KeyCode::Char(c));
    }
}

/// Pumps and draws (as the real loop does) until `done` or the timeout.
fn wait(app: &mut App, term: &mut Terminal<TestBackend>, secs: u64, mut done: impl FnMut(&App) -> bool) -> bool {
    let end = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < end {
        app.pump();
        term.draw(|f| app.draw(f)).unwrap();
        if done(app) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn repl_evaluates_on_the_script_thread_with_errors_completion_history_and_interrupt() {
    let mut app = App::new(cfg(Registry::default(), true));
    let mut term = Terminal::new(TestBackend::new(100, 30)).unwrap();
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.engine == "fake"));
    key(&mut app, KeyCode::Char(':'));
    assert_eq!(app.focus, Pane::Repl);
    // Multi-line: an open bracket continues the input.
    typ(&mut app, "f(1,");
    key(&mut app, KeyCode::Enter);
    typ(&mut app, "2)");
    assert_eq!(app.repl.lines, ["f(1,", "2)"]);
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.output.iter().any(|(k, s)| *k == ReplKind::Value && s == "=> f(1, 2)")));
    // Errors show the caret at the column.
    typ(&mut app, "abc!def");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.output.iter().any(|(_, s)| s == "     ^")));
    assert!(app.repl.output.iter().any(|(k, s)| *k == ReplKind::Error && s.contains("1:4") && s.contains("unexpected")));
    // Print goes to the REPL and the log.
    typ(&mut app, "print hello");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.log.iter().any(|(_, s)| s == "hello")));
    // Tab completion: common prefix, then the candidates.
    typ(&mut app, "en");
    key(&mut app, KeyCode::Tab);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.lines[0] == "env_"));
    assert_eq!(app.repl.completions, ["env_reset", "env_step"]);
    typ(&mut app, "s");
    key(&mut app, KeyCode::Tab);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.lines[0] == "env_step"));
    // History.
    key(&mut app, KeyCode::Char('u'));
    app.handle_key(KeyEvent::new(KeyCode::Char('u'), KeyModifiers::CONTROL));
    assert_eq!(app.repl.lines[0], "");
    key(&mut app, KeyCode::Up);
    assert_eq!(app.repl.lines[0], "print hello");
    key(&mut app, KeyCode::Up);
    assert_eq!(app.repl.lines[0], "abc!def");
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    assert_eq!(app.repl.lines[0], "");
    // Ctrl-C interrupts the running script, not the app.
    typ(&mut app, "loop");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.running.is_some()));
    app.handle_key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.running.is_none() && a.repl.output.iter().any(|(_, s)| s.contains("interrupted"))));
    assert!(!app.quit);
    // Esc leaves the REPL; q then quits (nothing running).
    key(&mut app, KeyCode::Esc);
    assert_ne!(app.focus, Pane::Repl);
    key(&mut app, KeyCode::Char('q'));
    assert!(app.quit);
}

#[test]
fn sawyer_and_pcdt_through_picker_keys_step_back_goal_and_training() {
    let reg = Registry::discover(&[]).unwrap();
    assert!(reg.find_env("sawyer-reach-v0").is_some() && reg.find_model("pcdt").is_some(), "build the plugins first (make build)");
    let mut app = App::new(cfg(reg, false));
    let mut term = Terminal::new(TestBackend::new(160, 45)).unwrap();
    wait(&mut app, &mut term, 1, |_| false);
    // Picker: `e`, jump to the first id starting with `s`, Enter.
    key(&mut app, KeyCode::Char('e'));
    key(&mut app, KeyCode::Char('s'));
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.env_id.as_deref() == Some("sawyer-reach-v0") && !a.rollout.text.is_empty()));
    key(&mut app, KeyCode::Char('m'));
    key(&mut app, KeyCode::Char('p'));
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.model_id.as_deref() == Some("pcdt")));
    assert_eq!((app.rollout.k, app.rollout.horizon), (3, 8));
    assert_eq!(app.rollout.predicted_path.len(), 8, "PCDT's L predicted states are drawn");
    let before = app.rollout.text.clone();
    for _ in 0..3 {
        key(&mut app, KeyCode::Char('s'));
    }
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 3));
    assert!(app.rollout.text.contains("step 3/20"), "{}", app.rollout.text);
    assert_ne!(app.rollout.text, before);
    assert_eq!(app.rollout.trail_len, 4);
    let screen = format!("{}", term.backend());
    assert!(screen.contains("t 3/20"), "{screen}");
    // Step back restores the env state.
    key(&mut app, KeyCode::Char('b'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 2 && a.rollout.text.contains("step 2/20")));
    // Goal cursor, then set the goal.
    let goal = app.rollout.goal.clone();
    key(&mut app, KeyCode::Char('l'));
    key(&mut app, KeyCode::Char('l'));
    key(&mut app, KeyCode::Char('k'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.cursor.is_some()));
    key(&mut app, KeyCode::Char('g'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.cursor.is_none() && a.rollout.goal != goal));
    // Reset with a new seed.
    let seed = app.rollout.seed;
    key(&mut app, KeyCode::Char('r'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.seed == seed + 1 && a.rollout.t == 0));
    // Train: curves stream in, the rollout model receives the weights.
    key(&mut app, KeyCode::Char('t'));
    assert!(wait(&mut app, &mut term, 120, |a| a.train.state == TrainState::Done), "training state {:?}", app.train.state);
    assert_eq!(app.train.phases, ["autoencoder", "policy"]);
    assert!(app.train.curves.iter().all(|c| !c.is_empty()));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.weights.starts_with("trained")), "{}", app.rollout.weights);
    key(&mut app, KeyCode::Char('q'));
    assert!(app.quit);
}

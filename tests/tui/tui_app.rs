//! Whole-app tests with live workers: the REPL against a fake script backend, and the real
//! Sawyer env + PCDT model driven by keys (picker, step, step back, goal cursor, training).

use augur::plugin_host::Registry;
use augur::tui::app::{App, AppConfig, Modal, Pane, QUIT_NOTHING_RUNS, ReplKind, Side};
use augur::tui::keys::Keymap;
use augur::tui::script::{BackendCtx, ScriptBackend, ScriptFailure, WorkbenchCmd, default_backend};
use augur::tui::theme::Theme;
use augur::tui::worker::TrainState;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers, MouseButton, MouseEvent, MouseEventKind};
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
            return Err(ScriptFailure {
                line: 1,
                column: col + 1,
                message: "unexpected '!'".into(),
                snippet: src.into(),
            });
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
        backend: if fake {
            Box::new(|ctx| Box::new(Fake { ctx }) as Box<dyn ScriptBackend>)
        } else {
            default_backend()
        },
        history_path: None,
        workers: true,
        train_steps: 30,
        runs_root: std::env::temp_dir().join("augur-test-runs"),
    }
}

/// The built plugins, which must include env `env` (and model `model`).
fn built_plugins(env: &str, model: Option<&str>) -> Registry {
    let reg = Registry::discover(&[]).unwrap();
    assert!(
        reg.find_env(env).is_some() && model.is_none_or(|m| reg.find_model(m).is_some()),
        "build the plugins first (make build): need {env} and {model:?}"
    );
    reg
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

/// The REPL's input is a full editor widget: word deletion, undo and redo, selection with
/// Shift and cut, and a multi-line paste (CRLF line ends included) become lines.
#[test]
fn repl_input_edits_with_words_undo_selection_and_multi_line_paste() {
    let mut app = App::new(cfg(Registry::default(), true));
    key(&mut app, KeyCode::Char(':'));
    let ctrl = |app: &mut App, c: char| app.handle_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::CONTROL));
    typ(&mut app, "abc def");
    ctrl(&mut app, 'w');
    assert_eq!(app.repl.lines(), ["abc "]);
    ctrl(&mut app, 'z');
    assert_eq!(app.repl.lines(), ["abc def"]);
    ctrl(&mut app, 'r');
    assert_eq!(app.repl.lines(), ["abc "]);
    ctrl(&mut app, 'z');
    for _ in 0..3 {
        app.handle_key(KeyEvent::new(KeyCode::Left, KeyModifiers::SHIFT));
    }
    ctrl(&mut app, 'x');
    assert_eq!(app.repl.lines(), ["abc "]);
    app.handle_event(Event::Paste("let x = [1,\r\n  2];".into()));
    assert_eq!(app.repl.lines(), ["abc let x = [1,", "  2];"]);
    assert_eq!(app.repl.cursor(), (1, 5));
    ctrl(&mut app, 'u');
    assert_eq!(app.repl.lines(), ["abc let x = [1,", ""]);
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
    assert_eq!(app.repl.lines(), ["f(1,", "2)"]);
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a
        .repl
        .output
        .iter()
        .any(|(k, s)| *k == ReplKind::Value && s == "=> f(1, 2)")));
    // Errors show the caret at the column.
    typ(&mut app, "abc!def");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.output.iter().any(|(_, s)| s == "     ^")));
    assert!(
        app.repl.output.iter().any(|(k, s)| *k == ReplKind::Error && s.contains("1:4") && s.contains("unexpected"))
    );
    // Print goes to the REPL and the log.
    typ(&mut app, "print hello");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.log.iter().any(|(_, s)| s == "hello")));
    // Tab completion: common prefix, then the candidates.
    typ(&mut app, "en");
    key(&mut app, KeyCode::Tab);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.lines()[0] == "env_"));
    assert_eq!(app.repl.completions, ["env_reset", "env_step"]);
    typ(&mut app, "s");
    key(&mut app, KeyCode::Tab);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.lines()[0] == "env_step"));
    // History.
    key(&mut app, KeyCode::Char('u'));
    app.handle_key(KeyEvent::new(KeyCode::Char('u'), KeyModifiers::CONTROL));
    assert_eq!(app.repl.lines()[0], "");
    key(&mut app, KeyCode::Up);
    assert_eq!(app.repl.lines()[0], "print hello");
    key(&mut app, KeyCode::Up);
    assert_eq!(app.repl.lines()[0], "abc!def");
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    assert_eq!(app.repl.lines()[0], "");
    // Ctrl-C interrupts the running script, not the app.
    typ(&mut app, "loop");
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.running.is_some()));
    app.handle_key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL));
    assert!(wait(&mut app, &mut term, 5, |a| a.repl.running.is_none()
        && a.repl.output.iter().any(|(_, s)| s.contains("interrupted"))));
    assert!(!app.quit);
    // Esc leaves the REPL; q then quits (nothing running).
    key(&mut app, KeyCode::Esc);
    assert_ne!(app.focus, Pane::Repl);
    key(&mut app, KeyCode::Char('q'));
    assert!(app.quit);
}

#[test]
fn sawyer_and_pcdt_through_picker_keys_step_back_goal_and_training() {
    let reg = built_plugins("sawyer-reach-v0", Some("pcdt"));
    let mut app = App::new(cfg(reg, false));
    let mut term = Terminal::new(TestBackend::new(160, 45)).unwrap();
    wait(&mut app, &mut term, 1, |_| false);
    // Picker: `e`, jump to the first id starting with `s`, Enter.
    key(&mut app, KeyCode::Char('e'));
    key(&mut app, KeyCode::Char('s'));
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.env_id.as_deref() == Some("sawyer-reach-v0")
        && !a.rollout.text.is_empty()));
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
    assert!(
        wait(&mut app, &mut term, 120, |a| a.train.state == TrainState::Done),
        "training state {:?}",
        app.train.state
    );
    assert_eq!(app.train.phases, ["autoencoder", "policy"]);
    assert!(app.train.curves.iter().all(|c| !c.is_empty()));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.weights.starts_with("trained")), "{}", app.rollout.weights);
    // The run was evaluated at its end with rollout::evaluate (10 episodes, scores × 100).
    let e = app.train.last_eval.expect("an evaluation after training");
    assert_eq!((e.episodes, e.step), (10, 60));
    assert!((0.0..=100.0).contains(&e.score) && (e.score - 100.0 * e.success_rate).abs() < 1e-9, "{e:?}");
    assert!(app.train.best_eval.is_some_and(|b| b.score >= e.score), "{:?}", app.train.best_eval);
    // The status bar shows what the session really uses: PCDT's config device, the TUI mask.
    assert_eq!(app.rollout.device.as_deref(), Some("cpu"));
    assert_eq!(app.train.mask, "mask_random(0.3)");
    let screen = format!("{}", term.backend());
    assert!(screen.contains(&format!("eval {:.1} @60", e.score)), "{screen}");
    assert!(screen.contains("mask mask_random(0.3) │ goal goal_uniform_future() │ device cpu │"), "{screen}");
    // The key-started job went through the run-directory training: metrics rows, run.json,
    // summary.json and a last checkpoint that loads with the real step.
    let run = app.train.run_dir.clone().expect("the job's run directory");
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert!(metrics.lines().filter(|l| l.contains(",policy/loss,")).count() >= 30, "{metrics}");
    for f in ["run.json", "summary.json", "checkpoints/best.augur"] {
        assert!(run.join(f).is_file(), "{f} in {}", run.display());
    }
    let (h, _) = augur::checkpoint::read(&run.join("checkpoints/last.augur")).unwrap();
    assert_eq!((h.training_step, h.mask.as_deref()), (60, Some("mask_random(0.3)")));
    assert_eq!(h.env_id, "sawyer-reach-v0");
    // Quitting while a job runs asks first; when the job ends under the question, it says so.
    key(&mut app, KeyCode::Char('t'));
    assert!(app.training_active());
    key(&mut app, KeyCode::Char('q'));
    assert!(!app.quit);
    assert!(matches!(&app.modal, Some(Modal::ConfirmQuit(w)) if w.contains("running")), "{:?}", app.modal);
    assert!(
        wait(&mut app, &mut term, 120, |a| !a.training_active()
            && matches!(&a.modal, Some(Modal::ConfirmQuit(w)) if w == QUIT_NOTHING_RUNS)),
        "{:?}",
        app.modal
    );
    key(&mut app, KeyCode::Char('y'));
    assert!(app.quit);
}

fn click(app: &mut App, column: u16, row: u16) {
    app.handle_event(Event::Mouse(MouseEvent {
        kind: MouseEventKind::Down(MouseButton::Left),
        column,
        row,
        modifiers: KeyModifiers::NONE,
    }));
}

/// The screen position of picture cell (c, r) of `side`, as the last frame laid it out.
fn screen_pos(app: &App, side: Side, c: u16, r: u16) -> (u16, u16) {
    let pane = app.rects.iter().find(|(p, _)| *p == Pane::Rollout).expect("the rollout pane is on screen").1;
    let areas = augur::tui::layout::rollout_text_areas(pane, if app.comparing() { 2 } else { 1 });
    let a = areas[if side == Side::A { 0 } else { 1 }];
    (a.x + c, a.y + r)
}

fn char_at(text: &str, c: u16, r: u16) -> Option<char> {
    text.lines().nth(r as usize)?.chars().nth(c as usize)
}

/// A blank arena cell of the picture at least 4 columns from the goal and the agent.
fn blank_cell(text: &str) -> (u16, u16) {
    let find = |ch: char| {
        text.lines().enumerate().find_map(|(r, l)| l.chars().position(|x| x == ch).map(|c| (c as i32, r as i32)))
    };
    let (g, a) = (find('G').unwrap_or((-9, -9)), find('@').unwrap_or((-9, -9)));
    for (r, l) in text.lines().enumerate().skip(1) {
        for (c, ch) in l.chars().enumerate().skip(1) {
            let far = |p: (i32, i32)| (p.0 - c as i32).abs() >= 4 || (p.1 - r as i32).abs() >= 2;
            if ch == ' ' && far(g) && far(a) && c + 1 < l.chars().count() {
                return (c as u16, r as u16);
            }
        }
    }
    panic!("no blank cell in\n{text}");
}

#[test]
fn clicking_the_arena_sets_the_goal_there_and_the_mouse_opt_out_is_respected() {
    let reg = built_plugins("c-pointmass-v0", None);
    let mut app = App::new(cfg(reg, true));
    let mut term = Terminal::new(TestBackend::new(120, 36)).unwrap();
    app.pick_env("c-pointmass-v0");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.text.contains('G') && a.rollout.size.0 > 20));
    let before = app.rollout.goal.clone();
    let (c, r) = blank_cell(&app.rollout.text);
    let (x, y) = screen_pos(&app, Side::A, c, r);
    click(&mut app, x, y);
    // The env draws the new goal exactly in the clicked cell.
    assert!(
        wait(&mut app, &mut term, 20, |a| a.rollout.goal != before && char_at(&a.rollout.text, c, r) == Some('G')),
        "goal {:?}; picture:\n{}",
        app.rollout.goal,
        app.rollout.text
    );
    assert!(app.rollout.goal_set_by_user);
    let screen = format!("{}", term.backend());
    assert_eq!(screen.lines().nth(y as usize).and_then(|l| l.chars().nth(x as usize + 1)), Some('G'), "{screen}");
    // A click on the border or the header is not a goal.
    let goal = app.rollout.goal.clone();
    let (bx, by) = screen_pos(&app, Side::A, 0, 0);
    click(&mut app, bx, by - 1);
    click(&mut app, bx - 1, by + 3);
    wait(&mut app, &mut term, 1, |_| false);
    assert_eq!(app.rollout.goal, goal);
    // With the mouse turned off, the same click does nothing.
    app.mouse = false;
    let (c2, r2) = blank_cell(&app.rollout.text);
    let (x2, y2) = screen_pos(&app, Side::A, c2, r2);
    click(&mut app, x2, y2);
    wait(&mut app, &mut term, 1, |_| false);
    assert_eq!(app.rollout.goal, goal, "mouse opt-out");
}

#[test]
fn two_models_side_by_side_on_the_same_seed_in_lockstep() {
    let reg = built_plugins("c-pointmass-v0", Some("gcbc"));
    let mut app = App::new(cfg(reg, true));
    let mut term = Terminal::new(TestBackend::new(120, 36)).unwrap();
    // Comparing needs an env; an unknown model or file is an error that names both readings.
    app.workbench(WorkbenchCmd::Compare("gcbc".into()));
    assert!(!app.comparing() && app.log.iter().any(|(_, m)| m.contains("load an env")));
    app.pick_env("c-pointmass-v0");
    app.pick_model("pcdt");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.model_id.as_deref() == Some("pcdt")));
    app.workbench(WorkbenchCmd::Compare("no-such-model".into()));
    assert!(!app.comparing() && app.log.iter().any(|(_, m)| m.contains("'no-such-model' is neither a model id")));
    key(&mut app, KeyCode::Char('s'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 1));
    // `compare gcbc` from the REPL's command path: B gets its own env and worker, both reset.
    app.workbench(WorkbenchCmd::Compare("gcbc".into()));
    let same = |a: &App| {
        a.compare.as_ref().is_some_and(|b| {
            b.model_id.as_deref() == Some("gcbc")
                && b.t == a.rollout.t
                && b.seed == a.rollout.seed
                && b.goal == a.rollout.goal
                && !b.text.is_empty()
        })
    };
    assert!(
        wait(&mut app, &mut term, 20, |a| same(a) && a.rollout.t == 0),
        "{:?}",
        app.compare.as_ref().map(|b| (b.t, b.seed))
    );
    let screen = format!("{}", term.backend());
    assert!(
        screen.contains("A pcdt") && screen.contains("B gcbc · untrained") && screen.contains("model pcdt vs gcbc"),
        "{screen}"
    );
    // Step, step back and reset drive both sides.
    for _ in 0..3 {
        key(&mut app, KeyCode::Char('s'));
    }
    assert!(wait(&mut app, &mut term, 20, |a| same(a) && a.rollout.t == 3));
    assert_ne!(
        app.rollout.executed_action,
        app.compare.as_ref().unwrap().executed_action,
        "two different policies act"
    );
    key(&mut app, KeyCode::Char('b'));
    assert!(wait(&mut app, &mut term, 20, |a| same(a) && a.rollout.t == 2));
    let seed = app.rollout.seed;
    key(&mut app, KeyCode::Char('r'));
    assert!(wait(&mut app, &mut term, 20, |a| same(a) && a.rollout.t == 0 && a.rollout.seed == seed + 1));
    // Play fast: the sides never drift more than a step apart.
    for _ in 0..3 {
        key(&mut app, KeyCode::Char('+'));
    }
    key(&mut app, KeyCode::Char('p'));
    let mut max_gap = 0;
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end && app.rollout.t < 30 && !app.rollout.done {
        app.pump();
        term.draw(|f| app.draw(f)).unwrap();
        let b = app.compare.as_ref().unwrap();
        if !b.done && !app.rollout.done {
            max_gap = max_gap.max((app.rollout.t as i64 - b.t as i64).abs());
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    key(&mut app, KeyCode::Char('p'));
    assert!(app.rollout.t >= 30 || app.rollout.done, "playing advanced A to {}", app.rollout.t);
    assert!(max_gap <= 2, "the sides drifted {max_gap} steps apart");
    assert!(wait(&mut app, &mut term, 20, |a| !a.rollout.playing && a.compare.as_ref().is_some_and(|b| !b.playing)));
    // A click on B's half sets the same goal on both.
    let goal = app.rollout.goal.clone();
    let text_b = app.compare.as_ref().unwrap().text.clone();
    let (c, r) = blank_cell(&text_b);
    let (x, y) = screen_pos(&app, Side::B, c, r);
    assert_eq!(app.rollout_cell_at(x, y), Some((Side::B, c, r)));
    click(&mut app, x, y);
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.goal != goal
        && a.compare.as_ref().is_some_and(|b| b.goal == a.rollout.goal && char_at(&b.text, c, r) == Some('G'))));
    // Leaving comparison mode: one rollout again, on the whole pane.
    app.workbench(WorkbenchCmd::CompareOff);
    assert!(!app.comparing());
    let t = app.rollout.t;
    key(&mut app, KeyCode::Char('s'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.size.0 > 60 && a.rollout.t == t + 1));
    assert!(!format!("{}", term.backend()).contains("B gcbc · untrained"), "the split is gone");
    // The key opens a picker for the second model; picking starts the comparison again.
    key(&mut app, KeyCode::Char('c'));
    assert!(matches!(app.modal, Some(augur::tui::app::Modal::Picker { kind: augur::tui::app::PickKind::Compare, .. })));
    key(&mut app, KeyCode::Char('g'));
    key(&mut app, KeyCode::Enter);
    assert!(wait(&mut app, &mut term, 20, |a| a
        .compare
        .as_ref()
        .is_some_and(|b| b.model_id.as_deref() == Some("gcbc") && b.t == 0)));
    key(&mut app, KeyCode::Char('c'));
    assert!(!app.comparing());
}

#[test]
fn clicking_sawyers_top_view_sets_x_and_y_and_keeps_z() {
    let reg = built_plugins("sawyer-reach-v0", None);
    let mut app = App::new(cfg(reg, true));
    let mut term = Terminal::new(TestBackend::new(120, 36)).unwrap();
    app.pick_env("sawyer-reach-v0");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.text.contains("top x-y") && a.rollout.size.0 > 60));
    // At 120×36 the picture is 68 columns: the top x-y view in columns 0..34, the side y-z view
    // in 34..68 (see the README capture). Click inside the top view, away from the goal ring.
    let before = app.rollout.goal.clone();
    let (x, y) = screen_pos(&app, Side::A, 25, 12);
    click(&mut app, x, y);
    assert!(
        wait(&mut app, &mut term, 20, |a| a.rollout.goal != before && char_at(&a.rollout.text, 25, 12) == Some('G')),
        "goal {:?}:\n{}",
        app.rollout.goal,
        app.rollout.text
    );
    let top = app.rollout.goal.clone();
    assert_eq!(top[2], before[2], "the top view does not show z, so z stays");
    assert!(top[0] != before[0] && top[1] != before[1], "{before:?} -> {top:?}");
    // Now the side view: y and z move, x stays.
    let (x, y) = screen_pos(&app, Side::A, 45, 5);
    click(&mut app, x, y);
    assert!(
        wait(&mut app, &mut term, 20, |a| a.rollout.goal != top && char_at(&a.rollout.text, 45, 5) == Some('G')),
        "goal {:?}:\n{}",
        app.rollout.goal,
        app.rollout.text
    );
    assert_eq!(app.rollout.goal[0], top[0], "the side view does not show x, so x stays");
    // A click on the frame's margin (outside the goal box) is refused with a message.
    let goal = app.rollout.goal.clone();
    let (x, y) = screen_pos(&app, Side::A, 1, 1);
    click(&mut app, x, y);
    assert!(wait(&mut app, &mut term, 20, |a| a.log.iter().any(|(_, m)| m.contains("no goal there"))));
    assert_eq!(app.rollout.goal, goal);
}

/// Whether every entry of `a` is within `tol` of `b`'s (same length).
fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// DT_G normalises states (`state_normalization: "mean_std"` by default): a model trained in the
/// TUI is rolled out, evaluated, saved and compared on the training sampler's statistics.
#[test]
fn dt_goal_trained_in_the_tui_rolls_out_evaluates_and_saves_on_the_samplers_normalisation() {
    use augur::checkpoint;
    use augur::data::goal::GoalProjection;
    use augur::data::normalize::{Normalization, StateNormalization};
    use augur::plugin_host::{EnvInstance, ModelInstance};
    use augur::rollout::ContextBuffer;
    use augur::tui::worker;
    use serde_json::json;

    let reg = built_plugins("c-pointmass-v0", Some("dt-goal"));
    let env_f = reg.env("c-pointmass-v0").unwrap().clone();
    let model_f = reg.model("dt-goal").unwrap().clone();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("dt.augur");
    let mut app = App::new(AppConfig { train_steps: 10, ..cfg(reg, true) });
    let mut term = Terminal::new(TestBackend::new(160, 45)).unwrap();
    app.pick_env("c-pointmass-v0");
    app.pick_model("dt-goal");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.model_id.as_deref() == Some("dt-goal")));
    // Untrained: the mode is known, there are no statistics, and saving says why it cannot.
    assert_eq!(app.rollout.state_normalization, Some(StateNormalization::MeanStd));
    assert_eq!(app.rollout.normalization, None);
    assert!(format!("{}", term.backend()).contains("states: mean/std, no statistics yet"));
    let save = |app: &mut App| {
        key(app, KeyCode::Char('w'));
        for _ in 0.."model.augur".len() {
            key(app, KeyCode::Backspace);
        }
        typ(app, &ckpt.display().to_string());
        key(app, KeyCode::Enter);
    };
    save(&mut app);
    assert!(wait(&mut app, &mut term, 20, |a| a
        .log
        .iter()
        .any(|(_, m)| m.contains("save checkpoint") && m.contains("no statistics yet"))));
    assert!(!ckpt.exists());

    // What the sampler computes: the mean/std of the TUI's demo data (40 episodes, seed 1000),
    // goal dims from the position dims (c-pointmass's goal is its (x, y)).
    let ds = worker::collect_demos(&env_f, 40, 1000).unwrap();
    let mut env = EnvInstance::create(&env_f, &json!({})).unwrap();
    let expected = Normalization::from_dataset(&ds, &GoalProjection::Indices(vec![0, 1])).unwrap();
    assert!(
        expected.observation_std.iter().any(|&s| (s - 1.0).abs() > 0.05),
        "the statistics must matter: {}",
        expected.summary()
    );

    key(&mut app, KeyCode::Char('t'));
    assert!(
        wait(&mut app, &mut term, 300, |a| a.train.state == TrainState::Done),
        "training state {:?}; log {:?}",
        app.train.state,
        app.log
    );
    // The end-of-training evaluation ran on the same statistics (without them it is refused).
    let e = app.train.last_eval.unwrap_or_else(|| panic!("an evaluation after training; log {:?}", app.log));
    assert_eq!((e.episodes, e.step), (10, app.train.total));
    let errors = |a: &App| {
        a.log
            .iter()
            .filter(|(l, m)| *l == worker::Level::Error && !m.contains("no statistics yet"))
            .map(|x| x.1.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(errors(&app), Vec::<String>::new());
    // The rollout worker got the weights with the sampler's statistics.
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.weights.starts_with("trained")), "{}", app.rollout.weights);
    assert_eq!(app.rollout.normalization.as_deref(), Some(&expected));
    assert!(format!("{}", term.backend()).contains("states: mean/std normalised (4 dims)"));

    // Saved from the TUI, the checkpoint carries the statistics.
    save(&mut app);
    assert!(
        wait(&mut app, &mut term, 20, |a| a.log.iter().any(|(_, m)| m.contains("checkpoint written"))),
        "{:?}",
        app.log
    );
    let (h, bytes) = checkpoint::read(&ckpt).unwrap();
    assert_eq!(h.normalization.as_ref(), Some(&expected));

    // The rollout's action at the start of an episode is the model's on the normalised
    // context (and not what it would do on raw states).
    let seed = app.rollout.seed;
    key(&mut app, KeyCode::Char('r'));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.seed == seed + 1 && a.rollout.t == 0));
    let mut model = ModelInstance::create(&model_f, &h.config).unwrap();
    model.load(&bytes).unwrap();
    let (obs, _) = env.reset(seed + 1, &serde_json::Value::Null).unwrap();
    let goal = env.goal().unwrap();
    let k = h.config["k"].as_u64().unwrap() as usize;
    let act_on = |model: &mut ModelInstance, norm: Option<Arc<Normalization>>| {
        let mut c = ContextBuffer::new(1, k, 4, 2, 2).with_normalization(norm).unwrap();
        c.reset(0, &obs, &goal, 1.0);
        model.act(&c.fields(&model.description().context.clone()).unwrap(), 1).unwrap()
    };
    let normalised = act_on(&mut model, Some(Arc::new(expected.clone())));
    let raw = act_on(&mut model, None);
    assert!(!close(&normalised, &raw, 1e-4), "normalisation changes the action: {normalised:?} vs {raw:?}");
    assert!(
        close(&app.rollout.predicted_action, &normalised, 1e-4),
        "rollout {:?}, normalised {normalised:?}, raw {raw:?}",
        app.rollout.predicted_action
    );

    // Compare with the checkpoint: side B loads its statistics and, on the same seed and
    // goal, acts exactly as A.
    app.workbench(WorkbenchCmd::Compare(ckpt.display().to_string()));
    let b_ready = |a: &App| {
        a.compare.as_ref().is_some_and(|b| {
            b.weights.starts_with("dt.augur") && b.t == 0 && b.seed == a.rollout.seed && !b.predicted_action.is_empty()
        })
    };
    assert!(wait(&mut app, &mut term, 30, b_ready), "{:?}", app.compare);
    let b = app.compare.clone().unwrap();
    assert_eq!(b.normalization.as_deref(), Some(&expected));
    assert!(
        close(&b.predicted_action, &app.rollout.predicted_action, 1e-5),
        "B {:?} vs A {:?}",
        b.predicted_action,
        app.rollout.predicted_action
    );
    // A fresh dt-goal beside it has no statistics (it is untrained), whatever A has.
    app.workbench(WorkbenchCmd::Compare("dt-goal".into()));
    assert!(wait(&mut app, &mut term, 30, |a| a
        .compare
        .as_ref()
        .is_some_and(|b| b.weights == "untrained" && b.model_id.as_deref() == Some("dt-goal"))));
    assert_eq!(app.compare.as_ref().unwrap().normalization, None);
    assert_eq!(app.rollout.normalization.as_deref(), Some(&expected));
}

/// A script rollout on the panes: after `show(m)` a new `rollout(m, e)` is mirrored step by
/// step (the pane's t, return and distance match the script's), and `show(ro)` of a rollout
/// that already ran replays it to the same point.
#[test]
fn script_rollouts_of_the_shown_model_step_on_the_rollout_pane() {
    let reg = built_plugins("sawyer-reach-v0", Some("pcdt"));
    let mut app = App::new(cfg(reg, false));
    let mut term = Terminal::new(TestBackend::new(160, 45)).unwrap();
    assert!(wait(&mut app, &mut term, 10, |a| a.repl.engine != "fake" && !a.repl.engine.is_empty()));
    key(&mut app, KeyCode::Char(':'));
    let run = |app: &mut App, term: &mut Terminal<TestBackend>, line: &str, want: &str| {
        typ(app, line);
        key(app, KeyCode::Enter);
        let ok = wait(app, term, 120, |a| a.repl.output.iter().any(|(_, s)| s.contains(want)));
        assert!(ok, "`{line}` never printed `{want}`: {:?}", app.repl.output);
    };
    run(&mut app, &mut term, "let e = env(\"sawyer-reach-v0\"); 1", "1");
    run(
        &mut app,
        &mut term,
        "let m = model(\"pcdt\", #{k: 3, L: 4, hidden: 16, encoder_layers: 1, decoder_layers: 1, policy_layers: 1}); train(m, dataset(\"sawyer-reach-v0\"), #{steps: 5, quiet: true}); \"trained\"",
        "trained",
    );
    run(&mut app, &mut term, "show(m)", "showing pcdt");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.model_id.as_deref() == Some("pcdt")));
    run(&mut app, &mut term, "let ro = rollout(m, e, #{seed: 3}); ro.run(6); `${ro.t} ${ro.state().distance}`", "6 ");
    let script_distance: f64 = app
        .repl
        .output
        .iter()
        .rev()
        .find_map(|(_, s)| s.trim_matches('"').strip_prefix("6 ").and_then(|d| d.parse().ok()))
        .unwrap_or_else(|| panic!("the script's distance: {:?}", app.repl.output));
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 6), "the pane followed to t = {}", app.rollout.t);
    let pane_distance = app.rollout.distance.expect("Sawyer's goal is a position");
    assert!(
        (pane_distance - script_distance).abs() < 1e-4,
        "pane {pane_distance} vs script {script_distance}: the pane's episode drifted from the script's"
    );
    // A rollout of another model ran off the panes: show(r2) replays it there, then follows.
    run(
        &mut app,
        &mut term,
        "let m2 = model(\"pcdt\", #{k: 2, L: 2, hidden: 16, encoder_layers: 1, decoder_layers: 1, policy_layers: 1}); train(m2, dataset(\"sawyer-reach-v0\"), #{steps: 3, quiet: true}); let r2 = rollout(m2, e, #{seed: 5}); r2.run(4); \"ran\"",
        "ran",
    );
    assert_eq!(app.rollout.t, 6, "a rollout of a model not on the panes stays off them");
    run(&mut app, &mut term, "show(r2)", "showing the rollout");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 4 && a.rollout.seed == 5 && a.rollout.k == 2));
    run(&mut app, &mut term, "r2.run(3); `t=${r2.t}`", "t=7");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.t == 7), "t = {}", app.rollout.t);
}

/// A pretrained checkpoint on the pane, then `t`: the job trains a model built like the
/// checkpoint (its config), so every weights update fits the pane's model and it follows the
/// job (with the preset's config the updates were refused: "checkpoint config differs").
#[test]
fn training_after_a_pretrained_checkpoint_trains_a_model_the_pane_can_follow() {
    let reg = built_plugins("sawyer-reach-v0", Some("pcdt"));
    let mut app = App::new(cfg(reg, false));
    let mut term = Terminal::new(TestBackend::new(160, 45)).unwrap();
    app.pick_env("sawyer-reach-v0");
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.env_id.as_deref() == Some("sawyer-reach-v0")));
    let ckpt = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/pretrained/pcdt-sawyer-reach-v0.augur");
    app.pick_pretrained(&ckpt);
    assert!(
        wait(&mut app, &mut term, 20, |a| a.rollout.weights.contains("pcdt-sawyer-reach-v0")),
        "{}",
        app.rollout.weights
    );
    key(&mut app, KeyCode::Char('t'));
    assert!(
        wait(&mut app, &mut term, 180, |a| a.train.state == TrainState::Done),
        "training did not finish: {:?}",
        app.train.state
    );
    assert!(wait(&mut app, &mut term, 20, |a| a.rollout.weights.starts_with("trained")), "{}", app.rollout.weights);
    let log: Vec<&String> = app.log.iter().map(|(_, m)| m).collect();
    assert!(log.iter().any(|m| m.contains("built like the checkpoint on the pane")), "{log:?}");
    assert!(!log.iter().any(|m| m.contains("load weights")), "{log:?}");
}

//! Frame render time of the full workbench layout at 200×50 while training runs, key-to-screen
//! latency (key → UI → rollout worker → mailbox → drawn frame) while two training jobs keep
//! both cores busy (one started with `t`, one with `start(...)` in the REPL, which the Training
//! pane streams), and step-to-screen latency with a paper-size PCDT (hidden 256, k 10, L 100,
//! 4 layers) put on the Rollout pane by `show(m)` while those jobs train.
//! `cargo bench --bench tui_render`.

use augur::plugin_host::Registry;
use augur::tui::app::{App, AppConfig};
use augur::tui::keys::Keymap;
use augur::tui::script::default_backend;
use augur::tui::theme::Theme;
use augur::tui::worker::TrainState;
use ratatui::backend::{CrosstermBackend, TestBackend};
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::layout::Rect;
use ratatui::{Terminal, TerminalOptions, Viewport};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn report(name: &str, v: &mut [f64]) {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "{name:<46} n {:>4}  mean {:>7.3} ms  p50 {:>7.3} ms  p99 {:>7.3} ms  max {:>7.3} ms",
        v.len(),
        mean,
        pct(v, 0.5),
        pct(v, 0.99),
        pct(v, 1.0)
    );
}

fn key(app: &mut App, c: char) {
    app.handle_key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
}

/// Types one line into the REPL and submits it (focus returns to the Rollout pane after).
fn repl(app: &mut App, line: &str) {
    app.handle_key(KeyEvent::new(KeyCode::Char(':'), KeyModifiers::NONE));
    app.handle_event(ratatui::crossterm::event::Event::Paste(line.to_string()));
    app.handle_key(KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE));
    app.handle_key(KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE));
}

/// Pumps and draws until the predicate holds or `secs` pass.
type Settle = dyn Fn(&mut App, &mut Terminal<TestBackend>, u64, &dyn Fn(&App) -> bool);

/// `n` step keys, each timed until a frame showing the new step is drawn.
fn step_latency(app: &mut App, term: &mut Terminal<TestBackend>, n: usize, settle: &Settle) -> Vec<f64> {
    let mut lat = vec![];
    for i in 0..n {
        if app.rollout.done || app.rollout.t >= 19 {
            key(app, 'r');
            settle(app, term, 5, &|a| a.rollout.t == 0);
        }
        let want = app.rollout.t + 1;
        let t0 = Instant::now();
        key(app, 's');
        loop {
            app.pump();
            if app.rollout.t >= want {
                term.draw(|f| app.draw(f)).unwrap();
                break;
            }
            if t0.elapsed() > Duration::from_secs(5) {
                panic!("no frame for step {want} (iteration {i})");
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        lat.push(t0.elapsed().as_secs_f64() * 1e3);
        let screen = format!("{}", term.backend());
        assert!(screen.contains(&format!("t {want}/20")));
        std::thread::sleep(Duration::from_millis(10));
    }
    lat
}

fn main() {
    let reg = Registry::discover(&[]).expect("plugins");
    if reg.find_env("sawyer-reach-v0").is_none() || reg.find_model("pcdt").is_none() {
        eprintln!("tui_render: the Sawyer env and PCDT plugins are not built (make build-release); skipped");
        return;
    }
    let cfg = AppConfig {
        registry: Arc::new(reg),
        theme: Theme::dark(),
        keymap: Keymap::default(),
        mouse: true,
        backend: default_backend(),
        history_path: None,
        workers: true,
        train_steps: 1_000_000,
        runs_root: std::env::temp_dir().join("augur-bench-runs"),
    };
    let mut app = App::new(cfg);
    let mut term = Terminal::new(TestBackend::new(200, 50)).unwrap();
    let settle = |app: &mut App, term: &mut Terminal<TestBackend>, secs: u64, f: &dyn Fn(&App) -> bool| {
        let end = Instant::now() + Duration::from_secs(secs);
        while Instant::now() < end && !f(app) {
            app.pump();
            term.draw(|fr| app.draw(fr)).unwrap();
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    app.pick_env("sawyer-reach-v0");
    settle(&mut app, &mut term, 30, &|a| !a.rollout.text.is_empty());
    app.pick_model("pcdt");
    settle(&mut app, &mut term, 30, &|a| a.rollout.model_id.is_some());
    // Job 1: the app's own training job (its curves feed the training pane).
    key(&mut app, 't');
    settle(&mut app, &mut term, 60, &|a| a.train.state == TrainState::Running && a.train.step > 20);
    // Job 2: started in the REPL, so that both cores are busy; the Training pane shows it.
    repl(
        &mut app,
        "let j = start(model(\"pcdt\", #{k: 3, L: 8, hidden: 32, encoder_layers: 1, decoder_layers: 1, policy_layers: 1}), dataset(\"sawyer-reach-v0\"), #{steps: 1000000, batch: 32, quiet: true})",
    );
    settle(&mut app, &mut term, 60, &|a| a.core.board.jobs().len() == 2 && a.train.step > 20);
    assert_eq!(app.core.board.active(), 2, "two jobs train: {:?}", app.log);
    for _ in 0..20 {
        key(&mut app, 's');
    }
    settle(&mut app, &mut term, 10, &|a| a.rollout.t >= 10);
    println!(
        "training: {:.1} it/s (job 1) with a second job running; rollout t = {}",
        app.train.steps_per_sec, app.rollout.t
    );

    // 1. Frame render time, full layout 200×50, training curves streaming in.
    let mut times = vec![];
    for i in 0..400 {
        app.pump();
        app.dirty = true;
        if i % 50 == 0 {
            key(&mut app, 's');
        }
        let t0 = Instant::now();
        term.draw(|f| app.draw(f)).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        std::thread::sleep(Duration::from_millis(4));
    }
    report("frame render 200x50, TestBackend", &mut times);
    // The same through crossterm's escape-sequence encoder into a sink (a real terminal's cost
    // minus the tty write).
    let mut ct = Terminal::with_options(
        CrosstermBackend::new(std::io::sink()),
        TerminalOptions { viewport: Viewport::Fixed(Rect::new(0, 0, 200, 50)) },
    )
    .unwrap();
    let mut times = vec![];
    for _ in 0..400 {
        app.pump();
        app.dirty = true;
        let t0 = Instant::now();
        ct.draw(|f| app.draw(f)).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        std::thread::sleep(Duration::from_millis(4));
    }
    report("frame render 200x50, crossterm -> sink", &mut times);
    let curves: usize = app.train.curves.iter().map(|c| c.len()).sum();
    println!("(training pane held {curves} curve points, training at step {})", app.train.step);

    // 2. Key-to-screen latency: `s` (step) until a frame showing the new step is drawn.
    let mut lat = step_latency(&mut app, &mut term, 200, &settle);
    report("key-to-screen (step), 2 training jobs", &mut lat);

    // 3. Step-to-screen with a paper-size PCDT on the pane (show(m)), the jobs still training.
    repl(
        &mut app,
        "let big = model(\"pcdt\", #{hidden: 256, k: 10, L: 100, encoder_layers: 4, decoder_layers: 4, policy_layers: 4}); train(big, dataset(\"sawyer-reach-v0\"), #{steps: 1, batch: 2, quiet: true}); show(big)",
    );
    settle(&mut app, &mut term, 300, &|a| a.rollout.k == 10 && a.rollout.horizon == 100 && a.rollout.model_uid != 0);
    assert_eq!((app.rollout.k, app.rollout.horizon), (10, 100), "the paper-size PCDT is on the pane: {:?}", app.log);
    let mut lat = step_latency(&mut app, &mut term, 60, &settle);
    report("step-to-screen, paper-size PCDT, 2 jobs", &mut lat);
    println!(
        "(the app's loop polls worker mailboxes every {} ms (tui::MAILBOX_POLL), so add up to that to a worker-mediated key in the shipped loop; keys handled on the UI thread draw at once)",
        augur::tui::MAILBOX_POLL.as_millis()
    );
    app.shutdown();
}

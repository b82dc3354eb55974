//! Snapshot tests of every pane, the full layout, modals and tiny terminals, drawn by the real
//! app on ratatui's TestBackend from fixed worker views (no workers run).

use augur::plugin_host::Registry;
use augur::tui::app::{App, AppConfig, Modal, Pane};
use augur::tui::keys::Keymap;
use augur::tui::script::default_backend;
use augur::tui::theme::Theme;
use augur::tui::worker::{Level, RolloutView, TrainState, TrainView, ZStats};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::sync::Arc;

fn app() -> App {
    let cfg = AppConfig {
        registry: Arc::new(Registry::default()),
        theme: Theme::dark(),
        keymap: Keymap::default(),
        mouse: true,
        backend: default_backend(),
        history_path: None,
        workers: false,
        train_steps: 100,
    };
    App::new(cfg)
}

const PICTURE: &str = "\
+- top x-y ---------+ +- side y-z --------+
|                   | |                   |
|   *  *  @ . .     | |    * @ .  .       |
|           .  G    | |          G        |
|                   | | _________________ |
+-------------------+ +-------------------+
step 3/20  dist 0.081 m";

pub fn rollout_view() -> RolloutView {
    RolloutView {
        env_id: Some("sawyer-reach-v0".into()),
        model_id: Some("pcdt".into()),
        weights: "training step 50".into(),
        text: PICTURE.into(),
        size: (60, 8),
        t: 3,
        max_steps: 20,
        seed: 4,
        reward: 0.0,
        ret: 0.0,
        distance: Some(0.081),
        distances: vec![0.2, 0.17, 0.12, 0.081],
        predicted_action: vec![0.5, -0.25, 0.1],
        executed_action: vec![0.4, -0.3, 0.0],
        action_names: vec!["dx".into(), "dy".into(), "dz".into()],
        predicted_path: vec![[0.1, 0.6, 0.2]; 8],
        trail_len: 4,
        z_stats: Some(ZStats { mean: 0.01, std: 0.9, min: -2.1, max: 2.4, norm: 9.6 }),
        goal: vec![0.1, 0.8, 0.2],
        speed: 10.0,
        history: 3,
        k: 3,
        horizon: 8,
        ..Default::default()
    }
}

pub fn train_view() -> TrainView {
    let curve = |a: f64, n: usize, off: f64| (0..n).map(|i| (off + i as f64, a / (1.0 + i as f64 * 0.1))).collect::<Vec<_>>();
    TrainView {
        run: "pcdt@sawyer-reach-v0".into(),
        phases: vec!["autoencoder".into(), "policy".into()],
        curves: vec![curve(1.0, 100, 1.0), curve(0.6, 40, 101.0)],
        phase: 1,
        step: 140,
        total: 200,
        steps_per_sec: 42.0,
        eta_s: Some(1.4),
        lr: Some(3e-3),
        last_loss: Some(0.1234),
        last_eval: None,
        state: TrainState::Running,
        dataset: "demo:40xsawyer-reach-v0".into(),
    }
}

fn full_app() -> App {
    let mut a = app();
    a.set_rollout_view(rollout_view());
    a.set_train_view(train_view());
    a.push_log(Level::Info, "env sawyer-reach-v0 loaded (obs 6, act 3, goal 3, max 20)");
    a.push_log(Level::Warn, "a warning");
    a.push_log(Level::Error, "a plugin error");
    a.push_log(Level::Print, "printed by a script");
    a
}

fn render(app: &mut App, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| app.draw(f)).unwrap();
    format!("{}", t.backend())
}

#[test]
fn full_layout_120x36() {
    insta::assert_snapshot!(render(&mut full_app(), 120, 36));
}

#[test]
fn empty_app_80x24() {
    insta::assert_snapshot!(render(&mut app(), 80, 24));
}

#[test]
fn each_pane_zoomed() {
    for p in Pane::ALL {
        let mut a = full_app();
        a.focus = p;
        a.zoomed = true;
        insta::assert_snapshot!(format!("pane_{}", p.title().to_lowercase()), render(&mut a, 80, 20));
    }
}

#[test]
fn other_layouts() {
    for l in 1..augur::tui::panes::LAYOUTS {
        let mut a = full_app();
        a.layout = l;
        insta::assert_snapshot!(format!("layout_{l}"), render(&mut a, 100, 30));
    }
}

#[test]
fn minimum_size_40x12() {
    insta::assert_snapshot!(render(&mut full_app(), 40, 12));
}

#[test]
fn below_minimum_says_too_small() {
    let s = render(&mut full_app(), 39, 11);
    assert!(s.contains("terminal too small"), "{s}");
    insta::assert_snapshot!(s);
}

#[test]
fn every_size_down_to_1x1_draws_without_panicking() {
    let mut a = full_app();
    a.modal = Some(Modal::Help);
    for w in (1..=130).step_by(7) {
        for h in (1..=45).step_by(4) {
            for l in 0..augur::tui::panes::LAYOUTS {
                a.layout = l;
                render(&mut a, w, h);
            }
        }
    }
    // (0×0 is left out: TestBackend itself cannot print an empty buffer.)
    for (w, h) in [(40, 12), (41, 12), (40, 13), (1, 1), (1, 50), (200, 1), (200, 50)] {
        render(&mut a, w, h);
    }
}

#[test]
fn help_modal() {
    let mut a = full_app();
    a.modal = Some(Modal::Help);
    insta::assert_snapshot!(render(&mut a, 100, 40));
}

#[test]
fn picker_modal() {
    let mut a = full_app();
    a.modal = Some(Modal::Picker {
        kind: augur::tui::app::PickKind::Env,
        items: vec![("c-pointmass-v0".into(), "a point mass".into()), ("sawyer-reach-v0".into(), "Sawyer reach".into())],
        selected: 1,
    });
    insta::assert_snapshot!(render(&mut a, 90, 24));
}

#[test]
fn quit_confirmation_modal() {
    let mut a = full_app();
    a.modal = Some(Modal::ConfirmQuit("a training job is running".into()));
    insta::assert_snapshot!(render(&mut a, 80, 20));
}

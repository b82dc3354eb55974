//! Snapshot tests of every pane, the full layout, modals and tiny terminals, drawn by the real
//! app on ratatui's TestBackend from fixed worker views (no workers run).

use augur::plugin_host::Registry;
use augur::tui::app::{App, AppConfig, Modal, Pane, Side};
use augur::tui::keys::Keymap;
use augur::tui::script::default_backend;
use augur::tui::theme::Theme;
use augur::tui::worker::{EvalScore, Level, RolloutView, TrainState, TrainView, ZStats};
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
        runs_root: std::env::temp_dir().join("augur-test-runs"),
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
        device: Some("cpu".into()),
        ..Default::default()
    }
}

pub fn train_view() -> TrainView {
    let curve =
        |a: f64, n: usize, off: f64| (0..n).map(|i| (off + i as f64, a / (1.0 + i as f64 * 0.1))).collect::<Vec<_>>();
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
        best_eval: None,
        evaluating: false,
        state: TrainState::Running,
        dataset: "sawyer-reach-v0".into(),
        mask: "mask_random(0.3)".into(),
        ..Default::default()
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
    for l in 1..augur::tui::layout::LAYOUTS {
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
            for l in 0..augur::tui::layout::LAYOUTS {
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

/// `show(mask)`: the patterns as the encoder sees them (kept █, hidden ·), one row per window.
fn mask_modal_app() -> App {
    let mut a = full_app();
    let rows = vec![vec![true, false, true], vec![false, true, true], vec![true, true, true], vec![false, false, true]];
    a.modal = Some(Modal::Mask { label: "mask_fn(closure)".into(), rows });
    a
}

#[test]
fn mask_modal_120x36() {
    let s = render(&mut mask_modal_app(), 120, 36);
    assert!(s.contains("window  4  · · █"), "{s}");
    insta::assert_snapshot!(s);
}

#[test]
fn mask_modal_40x12() {
    let s = render(&mut mask_modal_app(), 40, 12);
    assert!(s.contains("window  1  █ · █"), "{s}");
    insta::assert_snapshot!(s);
}

#[test]
fn picker_modal() {
    let mut a = full_app();
    a.modal = Some(Modal::Picker {
        kind: augur::tui::app::PickKind::Env,
        items: vec![
            ("c-pointmass-v0".into(), "a point mass".into()),
            ("sawyer-reach-v0".into(), "Sawyer reach".into()),
        ],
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

// ------------------------------------------------------------ comparison, eval, status bar

const PICTURE_B: &str = "\
+- top x-y ---------+ +- side y-z --------+
|                   | |                   |
|   *  *    . @     | |    *   .@         |
|           .  G    | |          G        |
|                   | | _________________ |
+-------------------+ +-------------------+
step 3/20  dist 0.142 m";

/// The comparison side: another model on the same env, seed and goal, a different path.
fn compare_view() -> RolloutView {
    RolloutView {
        model_id: Some("gcbc".into()),
        weights: "untrained".into(),
        text: PICTURE_B.into(),
        reward: 0.0,
        distance: Some(0.142),
        distances: vec![0.2, 0.19, 0.16, 0.142],
        predicted_action: vec![0.9, 0.1, -0.6],
        executed_action: vec![0.8, 0.2, -0.5],
        predicted_path: vec![],
        z_stats: None,
        k: 1,
        horizon: 0,
        ..rollout_view()
    }
}

fn comparing_app() -> App {
    let mut a = full_app();
    a.set_compare_view(Some(compare_view()));
    a
}

fn evaluated_train_view() -> TrainView {
    TrainView {
        state: TrainState::Done,
        step: 200,
        phase: 1,
        eta_s: Some(0.0),
        last_eval: Some(EvalScore { score: 60.0, success_rate: 0.6, episodes: 10, step: 200 }),
        best_eval: Some(EvalScore { score: 80.0, success_rate: 0.8, episodes: 10, step: 150 }),
        ..train_view()
    }
}

/// The last line of a rendered screen (the status bar).
fn status_line(app: &mut App, w: u16, h: u16) -> String {
    render(app, w, h).lines().last().unwrap_or_default().to_string()
}

#[test]
fn comparison_splits_the_rollout_and_predictions_panes() {
    insta::assert_snapshot!("compare_full_layout_120x36", render(&mut comparing_app(), 120, 36));
    for p in [Pane::Rollout, Pane::Predictions] {
        let mut a = comparing_app();
        a.focus = p;
        a.zoomed = true;
        insta::assert_snapshot!(format!("compare_pane_{}", p.title().to_lowercase()), render(&mut a, 100, 20));
    }
}

#[test]
fn comparison_at_the_minimum_size_40x12() {
    insta::assert_snapshot!("compare_minimum_size_40x12", render(&mut comparing_app(), 40, 12));
}

#[test]
fn comparison_draws_at_every_size_without_panicking() {
    let mut a = comparing_app();
    for w in (1..=130).step_by(3) {
        for h in (1..=45).step_by(2) {
            for l in 0..augur::tui::layout::LAYOUTS {
                a.layout = l;
                a.zoomed = false;
                render(&mut a, w, h);
                a.zoomed = true;
                a.focus = Pane::Predictions;
                render(&mut a, w, h);
                a.focus = Pane::Rollout;
                render(&mut a, w, h);
            }
        }
    }
}

#[test]
fn training_pane_shows_the_last_and_best_eval_score() {
    let mut a = full_app();
    a.set_train_view(evaluated_train_view());
    a.past_runs.push(TrainView {
        best_eval: Some(EvalScore { score: 40.0, success_rate: 0.4, episodes: 10, step: 200 }),
        ..train_view()
    });
    a.focus = Pane::Training;
    a.zoomed = true;
    let s = render(&mut a, 100, 20);
    assert!(s.contains("eval 60.0 @200 (6/10 success)"), "{s}");
    assert!(s.contains("best 80.0 @150") && s.contains("earlier runs: 40.0"), "{s}");
    insta::assert_snapshot!("pane_training_eval", s);
    // While an evaluation runs and none is done yet.
    a.set_train_view(TrainView { evaluating: true, ..train_view() });
    assert!(render(&mut a, 100, 20).contains("eval running…"));
}

#[test]
fn status_bar_shows_the_real_mask_and_device() {
    // Nothing known yet: dashes, not made-up values.
    let s = status_line(&mut app(), 160, 20);
    assert!(s.contains("mask — │ device — │"), "{s}");
    // A model whose config says cpu, trained here with the random-ratio mask.
    let mut a = full_app();
    let s = status_line(&mut a, 160, 20);
    assert!(s.contains("mask mask_random(0.3) │ device cpu │"), "{s}");
    insta::assert_snapshot!("status_bar_training", s);
    // Checkpoint-only session: the mask is unknown.
    a.set_train_view(TrainView::default());
    assert!(status_line(&mut a, 160, 20).contains("mask — │ device cpu │"));
    // Comparing: both models; the devices when they differ.
    let mut a = comparing_app();
    a.set_compare_view(Some(RolloutView { device: Some("cuda:0".into()), ..compare_view() }));
    let s = status_line(&mut a, 180, 20);
    assert!(s.contains("model pcdt vs gcbc") && s.contains("device cpu/cuda:0"), "{s}");
    insta::assert_snapshot!("status_bar_comparing", s);
}

/// The screen character at (x, y).
fn screen_char(screen: &str, x: u16, y: u16) -> Option<char> {
    screen.lines().nth(y as usize)?.chars().nth(x as usize + 1)
}

#[test]
fn a_screen_cell_maps_to_the_picture_cell_drawn_there() {
    for comparing in [false, true] {
        let mut a = if comparing { comparing_app() } else { full_app() };
        // TestBackend's Display quotes each line: `"…"`, hence the +1s in `screen_char`.
        let screen = render(&mut a, 120, 36);
        let mut seen = 0;
        for y in 0..36 {
            for x in 0..120 {
                let Some((side, c, r)) = a.rollout_cell_at(x, y) else { continue };
                let picture = if side == Side::A { PICTURE } else { PICTURE_B };
                if let Some(want) = picture.lines().nth(r as usize).and_then(|l| l.chars().nth(c as usize)) {
                    assert_eq!(
                        screen_char(&screen, x, y),
                        Some(want),
                        "({x}, {y}) -> {side:?} ({c}, {r}), comparing {comparing}"
                    );
                    seen += 1;
                }
            }
        }
        // Every drawn picture cell (the fixed pictures are wider than a comparison half, which
        // clips them; a worker renders at the half's size) is reachable by the mouse.
        let pane = a.rects.iter().find(|(p, _)| *p == Pane::Rollout).unwrap().1;
        let areas = augur::tui::layout::rollout_text_areas(pane, if comparing { 2 } else { 1 });
        let drawn = |p: &str, r: ratatui::layout::Rect| {
            p.lines().take(r.height as usize).map(|l| l.chars().count().min(r.width as usize)).sum::<usize>()
        };
        let want: usize = [PICTURE, PICTURE_B].iter().zip(&areas).map(|(p, r)| drawn(p, *r)).sum();
        assert_eq!(seen, want, "every drawn picture cell is reachable by the mouse");
    }
}

#[test]
fn the_mouse_mapping_knows_the_borders_headers_and_the_rule() {
    let mut a = full_app();
    render(&mut a, 120, 36);
    // Layout 0 at 120×36: the rollout pane is 70×22 at the top left; its picture starts below
    // the border and one header line.
    assert_eq!(a.rollout_cell_at(1, 2), Some((Side::A, 0, 0)));
    assert_eq!(a.rollout_cell_at(0, 2), None, "the border");
    assert_eq!(a.rollout_cell_at(1, 1), None, "the header line");
    assert_eq!(a.rollout_cell_at(68, 20), Some((Side::A, 67, 18)));
    assert_eq!(a.rollout_cell_at(69, 20), None);
    assert_eq!(a.rollout_cell_at(80, 5), None, "another pane");
    let mut a = comparing_app();
    render(&mut a, 120, 36);
    // Two halves of 33 and 34 columns with a rule at column 34; two header lines each.
    assert_eq!(a.rollout_cell_at(1, 3), Some((Side::A, 0, 0)));
    assert_eq!(a.rollout_cell_at(1, 2), None);
    assert_eq!(a.rollout_cell_at(33, 3), Some((Side::A, 32, 0)));
    assert_eq!(a.rollout_cell_at(34, 3), None, "the rule between the halves");
    assert_eq!(a.rollout_cell_at(35, 3), Some((Side::B, 0, 0)));
    assert_eq!(a.rollout_cell_at(68, 20), Some((Side::B, 33, 17)));
    // Below the minimum size nothing is laid out, so nothing maps.
    render(&mut a, 30, 10);
    assert_eq!(a.rollout_cell_at(1, 3), None);
}

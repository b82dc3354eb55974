//! Drawing: layouts, each pane, the status bar and the modals. Every function takes the area
//! it may draw in and never writes outside it (ratatui clamps; our own arithmetic saturates).

use super::app::App;
use super::keys::Action;
use super::layout::{self, MIN_H, MIN_W, below, rollout_columns, rollout_text_areas, split};
use super::state::{Modal, Pane, PickKind, ReplKind, Side};
use super::theme::Theme;
use super::worker::{Level, RolloutView, TrainState, TrainView};
use ratatui::Frame;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{Axis, Block, Borders, Chart, Clear, Dataset, GraphType, Paragraph, Sparkline, Wrap};

pub fn too_small(f: &mut Frame, area: Rect, theme: &Theme) {
    let msg = format!("terminal too small: {}×{} (need {}×{})", area.width, area.height, MIN_W, MIN_H);
    let y = area.height / 2;
    let r = Rect { x: area.x, y: area.y + y, width: area.width, height: 1.min(area.height) };
    f.render_widget(Paragraph::new(msg).style(theme.warn).wrap(Wrap { trim: true }), r);
}

fn block<'a>(app: &App, p: Pane, extra: String) -> Block<'a> {
    let focused = app.focus == p;
    let title = if extra.is_empty() { format!(" {} ", p.title()) } else { format!(" {} · {} ", p.title(), extra) };
    Block::default()
        .borders(Borders::ALL)
        .border_style(if focused { app.theme.border_focused } else { app.theme.border })
        .title(Span::styled(title, if focused { app.theme.title } else { app.theme.dim }))
}

pub fn draw_pane(f: &mut Frame, app: &App, p: Pane, r: Rect) {
    match p {
        Pane::Rollout => rollout(f, app, r),
        Pane::Predictions => predictions(f, app, r),
        Pane::Training => training(f, app, r),
        Pane::Log => log(f, app, r),
        Pane::Repl => repl(f, app, r),
    }
}

fn rollout(f: &mut Frame, app: &App, r: Rect) {
    let v = &app.rollout;
    let th = &app.theme;
    let sides = app.sides();
    let mut extra = v.env_id.clone().unwrap_or_default();
    if let Some(b) = &app.compare {
        extra.push_str(&format!(" · A {} vs B {}", model_label(v), model_label(b)));
    }
    let b = block(app, Pane::Rollout, extra);
    let inner = b.inner(r);
    f.render_widget(b, r);
    if inner.height == 0 {
        return;
    }
    if v.env_id.is_none() {
        let hint = vec![
            Line::styled("no env loaded", th.dim),
            Line::from(vec![
                Span::styled(app.keymap.hint(Action::PickEnv), th.accent),
                Span::raw(" pick an env, "),
                Span::styled(app.keymap.hint(Action::PickModel), th.accent),
                Span::raw(" a model"),
            ]),
        ];
        f.render_widget(Paragraph::new(hint), inner);
        return;
    }
    let columns = rollout_columns(r, sides.len());
    let pictures = rollout_text_areas(r, sides.len());
    let comparing = sides.len() > 1;
    for (((side, view), col), pic) in sides.iter().zip(&columns).zip(&pictures) {
        let mut header = *col;
        if comparing {
            f.render_widget(Paragraph::new(side_title(*side, view, th)), Rect { height: 1.min(col.height), ..*col });
            header = below(*col, 1);
        }
        f.render_widget(
            Paragraph::new(rollout_header(view, th, comparing)),
            Rect { height: 1.min(header.height), ..header },
        );
        rollout_picture(f, view, th, *pic);
    }
    if comparing && let [left, _] = columns.as_slice() {
        let rule = Rect { x: left.x + left.width, width: 1.min(inner.width), ..inner };
        let lines: Vec<Line> = (0..rule.height).map(|_| Line::styled("│", th.dim)).collect();
        f.render_widget(Paragraph::new(lines), rule);
    }
}

/// A model's name for titles: its id, or what runs without one.
fn model_label(v: &RolloutView) -> String {
    v.model_id.clone().unwrap_or_else(|| "random actions".into())
}

/// "A pcdt · trained 400 steps": which side, which model, which weights.
fn side_title<'a>(side: Side, v: &RolloutView, th: &Theme) -> Line<'a> {
    let (letter, st) = match side {
        Side::A => ("A ", th.phase(0)),
        Side::B => ("B ", th.phase(1)),
    };
    let weights = if v.weights.is_empty() { String::new() } else { format!(" · {}", v.weights) };
    Line::from(vec![
        Span::styled(letter, st.add_modifier(Modifier::BOLD)),
        Span::styled(model_label(v), th.title),
        Span::styled(weights, th.dim),
    ])
}

/// Step counter, reward, return, success, seed and play state of one rollout. `compact` (a
/// comparison half) leads with what differs between the sides: step, success, return.
fn rollout_header<'a>(v: &RolloutView, th: &Theme, compact: bool) -> Line<'a> {
    let play = if v.playing { format!("▶ {:.0}/s", v.speed) } else { format!("⏸ {:.0}/s", v.speed) };
    let t = Span::styled(format!("t {}/{}", v.t, v.max_steps), th.accent.add_modifier(Modifier::BOLD));
    let success = if v.success { Span::styled("✓ success", th.ok) } else { Span::styled("· no success", th.dim) };
    let mut head = if compact {
        vec![
            t,
            Span::raw(" "),
            success,
            Span::raw(format!("  r {:+.2} R {:.2}  seed {}  {}", v.reward, v.ret, v.seed, play)),
        ]
    } else {
        vec![
            t,
            Span::raw(format!("  r {:+.2}  R {:.2}  ", v.reward, v.ret)),
            success,
            Span::raw(format!("  seed {}  {}", v.seed, play)),
        ]
    };
    if let Some(c) = &v.cursor {
        head.push(Span::styled(format!("  cursor {}", super::worker::fmt_vec(c)), th.cursor));
    }
    if v.done {
        head.push(Span::styled("  done", th.warn));
    }
    Line::from(head)
}

/// The env's own picture (trail, predicted future, goal, cursor), or the worker's error.
fn rollout_picture(f: &mut Frame, v: &RolloutView, th: &Theme, area: Rect) {
    if let Some(e) = &v.error {
        f.render_widget(Paragraph::new(Span::styled(e.clone(), th.error)).wrap(Wrap { trim: true }), area);
        return;
    }
    let text: Vec<Line> = v.text.lines().take(area.height as usize).map(|l| color_render_line(l, th)).collect();
    f.render_widget(Paragraph::new(text), area);
}

/// Colours the env's picture: agent, goal, the predicted path and the trail distinctly.
fn color_render_line<'a>(l: &str, th: &Theme) -> Line<'a> {
    let mut spans: Vec<Span> = vec![];
    let mut cur = String::new();
    let mut cur_style = Style::default();
    for ch in l.chars() {
        let st = match ch {
            '@' => th.agent,
            'G' | 'g' => th.goal,
            '.' => th.predicted,
            '*' => th.trail,
            '+' => th.cursor,
            _ => th.text,
        };
        if st != cur_style && !cur.is_empty() {
            spans.push(Span::styled(std::mem::take(&mut cur), cur_style));
        }
        cur_style = st;
        cur.push(ch);
    }
    if !cur.is_empty() {
        spans.push(Span::styled(cur, cur_style));
    }
    Line::from(spans)
}

fn bar(v: f32, half: usize) -> (String, String) {
    let n = ((v.abs().min(1.0)) * half as f32).round() as usize;
    let fill = "█".repeat(n);
    if v < 0.0 { (format!("{fill:>half$}"), " ".repeat(half)) } else { (" ".repeat(half), format!("{fill:<half$}")) }
}

fn predictions(f: &mut Frame, app: &App, r: Rect) {
    let v: &RolloutView = &app.rollout;
    let th = &app.theme;
    let title = match &app.compare {
        Some(b) => format!("A {} vs B {}", model_label(v), model_label(b)),
        None => v.model_id.clone().map(|m| format!("{m} · {}", v.weights)).unwrap_or_default(),
    };
    let b = block(app, Pane::Predictions, title);
    let inner = b.inner(r);
    f.render_widget(b, r);
    if inner.height == 0 || inner.width < 4 {
        return;
    }
    let sides = app.sides();
    if sides.len() < 2 {
        return predictions_body(f, v, th, inner);
    }
    // Side by side when there is room for two sets of bars, else one above the other.
    let dir = if inner.width >= 40 { Direction::Horizontal } else { Direction::Vertical };
    let halves = split(dir, inner, &[Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)]);
    for ((side, view), half) in sides.iter().zip(halves) {
        // Side by side, B's half starts with a rule column.
        let area = if dir == Direction::Horizontal && *side == Side::B {
            let rule = Rect { width: 1.min(half.width), ..half };
            let lines: Vec<Line> = (0..rule.height).map(|_| Line::styled("│", th.dim)).collect();
            f.render_widget(Paragraph::new(lines), rule);
            Rect { x: half.x + rule.width, width: half.width - rule.width, ..half }
        } else {
            half
        };
        if area.height == 0 || area.width == 0 {
            continue;
        }
        f.render_widget(Paragraph::new(side_title(*side, view, th)), Rect { height: 1, ..area });
        let body = below(area, 1);
        if body.height > 0 && body.width >= 4 {
            predictions_body(f, view, th, body);
        }
    }
}

/// Predicted vs executed action bars, z statistics, the predicted path, Kitchen tasks and the
/// distance-to-goal sparkline of one rollout.
fn predictions_body(f: &mut Frame, v: &RolloutView, th: &Theme, inner: Rect) {
    let dims = v.executed_action.len().max(v.predicted_action.len());
    let mut lines: Vec<Line> = vec![];
    let label_w = 5usize;
    let half = (inner.width as usize).saturating_sub(label_w + 9) / 2;
    if dims == 0 {
        lines.push(Line::styled("no actions yet", th.dim));
    } else {
        lines.push(Line::from(vec![
            Span::styled("pred ", th.predicted),
            Span::raw("vs "),
            Span::styled("exec", th.trail),
            Span::styled(" (−1 … +1)", th.dim),
        ]));
    }
    for i in 0..dims {
        let name = v.action_names.get(i).cloned().unwrap_or_else(|| format!("a{i}"));
        let name: String = format!("{name:<w$}", w = label_w).chars().take(label_w).collect();
        for (j, (vals, st)) in
            [(&v.predicted_action, th.predicted), (&v.executed_action, th.trail)].into_iter().enumerate()
        {
            let x = vals.get(i).copied().unwrap_or(0.0);
            let (l, rr) = bar(x, half);
            lines.push(Line::from(vec![
                Span::raw(if j == 0 { name.clone() } else { " ".repeat(label_w) }),
                Span::styled(l, st),
                Span::styled("│", th.dim),
                Span::styled(rr, st),
                Span::styled(format!(" {x:+.2}"), st),
            ]));
        }
    }
    if let Some(z) = v.z_stats {
        lines.push(Line::styled(
            format!("z: mean {:+.2} std {:.2} min {:+.2} max {:+.2} |z| {:.1}", z.mean, z.std, z.min, z.max, z.norm),
            th.text,
        ));
    }
    if !v.predicted_path.is_empty() {
        lines.push(Line::styled(
            format!("predicted path: {} states (L = {})", v.predicted_path.len(), v.horizon),
            th.predicted,
        ));
    }
    if let Some(l) = normalization_line(v, th) {
        lines.push(l);
    }
    if !v.tasks.is_empty() {
        let spans: Vec<Span> = v
            .tasks
            .iter()
            .map(|(t, d)| {
                Span::styled(format!("{}{} ", if *d { "✓" } else { "·" }, t), if *d { th.ok } else { th.dim })
            })
            .collect();
        lines.push(Line::from(spans));
    }
    let spark_h: u16 = if inner.height as usize > lines.len() + 2 && !v.distances.is_empty() {
        3.min(inner.height - lines.len() as u16)
    } else {
        0
    };
    let text_h = inner.height.saturating_sub(spark_h);
    f.render_widget(Paragraph::new(lines), Rect { height: text_h, ..inner });
    if spark_h > 0 {
        let sr = Rect { y: inner.y + text_h, height: spark_h, ..inner };
        let title = format!("dist {:.3}", v.distance.unwrap_or(0.0));
        let [lab, sp] =
            ratatui::layout::Layout::horizontal([Constraint::Length(title.len() as u16 + 1), Constraint::Min(1)])
                .areas(sr);
        f.render_widget(Paragraph::new(Span::styled(title, th.goal)), lab);
        let w = sp.width as usize;
        let data: Vec<u64> = v.distances.iter().rev().take(w).rev().map(|d| (d * 1000.0).round() as u64).collect();
        f.render_widget(Sparkline::default().data(&data).style(th.goal), sp);
    }
}

/// What the model is shown of the states, for models that normalise them (`mean_std`): the
/// statistics in use, or a warning that there are none yet (an untrained model sees raw states).
fn normalization_line<'a>(v: &RolloutView, th: &Theme) -> Option<Line<'a>> {
    if v.state_normalization != Some(crate::data::normalize::StateNormalization::MeanStd) {
        return None;
    }
    Some(match &v.normalization {
        Some(n) => Line::styled(format!("states: mean/std normalised ({} dims)", n.observation_dim()), th.dim),
        None => Line::styled("states: mean/std, no statistics yet (train or load a checkpoint)", th.warn),
    })
}

fn fmt_eta(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
    } else {
        format!("{}:{:02}", s / 60, s % 60)
    }
}

/// The run's evaluations: the last score (mean normalised score × 100 over the episodes, with
/// the success rate), the best when it was an earlier one, and earlier runs' best scores.
pub fn eval_text(t: &TrainView, past: &[TrainView]) -> String {
    let mut s = match (t.last_eval, t.evaluating) {
        (Some(e), _) => format!(
            "eval {:.1} @{} ({}/{} success)",
            e.score,
            e.step,
            (e.success_rate * e.episodes as f64).round(),
            e.episodes
        ),
        (None, true) => "eval running…".into(),
        (None, false) => "eval —".into(),
    };
    if t.evaluating && t.last_eval.is_some() {
        s.push_str(" · evaluating…");
    }
    if let Some(b) = t.best_eval
        && Some(b) != t.last_eval
    {
        s.push_str(&format!(" · best {:.1} @{}", b.score, b.step));
    }
    let earlier: Vec<String> = past.iter().filter_map(|p| p.best_eval.map(|b| format!("{:.1}", b.score))).collect();
    if !earlier.is_empty() {
        s.push_str(&format!(" · earlier runs: {}", earlier.join(", ")));
    }
    s
}

fn training(f: &mut Frame, app: &App, r: Rect) {
    let t: &TrainView = &app.train;
    let th = &app.theme;
    let b = block(app, Pane::Training, if t.run.is_empty() { String::new() } else { t.run.clone() });
    let inner = b.inner(r);
    f.render_widget(b, r);
    if inner.height == 0 {
        return;
    }
    if t.phases.is_empty() && t.state == TrainState::Idle {
        let l = Line::from(vec![
            Span::styled("no training job; ", th.dim),
            Span::styled(app.keymap.hint(Action::Train), th.accent),
            Span::raw(" trains the picked model"),
        ]);
        f.render_widget(Paragraph::new(l), inner);
        return;
    }
    let pct = if t.total > 0 { 100.0 * t.step as f64 / t.total as f64 } else { 0.0 };
    let progress = format!(
        "{:?} {} {}/{} ({pct:.0}%) · {:.1} it/s · ETA {}",
        t.state,
        t.phases.get(t.phase).cloned().unwrap_or_default(),
        t.step,
        t.total,
        t.steps_per_sec,
        t.eta_s.map(fmt_eta).unwrap_or_else(|| "—".into()),
    );
    let optim = format!(
        "lr {} · loss {}",
        t.lr.map(|x| format!("{x:.1e}")).unwrap_or_else(|| "—".into()),
        t.last_loss.map(|x| format!("{x:.4}")).unwrap_or_else(|| "—".into()),
    );
    let eval_style = if t.last_eval.is_some() { th.ok } else { th.dim };
    // Progress and optimiser stats (wrapped over two rows when there is room), then the
    // evaluation on a row of its own so that it never wraps out of sight.
    let stats = format!("{progress} · {optim}");
    let stats_h = if inner.height >= 7 && stats.chars().count() > inner.width as usize { 2 } else { 1 };
    let stats = Paragraph::new(Span::styled(stats, th.text)).wrap(Wrap { trim: true });
    f.render_widget(stats, Rect { height: stats_h.min(inner.height), ..inner });
    let eval_row = below(inner, stats_h);
    f.render_widget(
        Paragraph::new(Span::styled(eval_text(t, &app.past_runs), eval_style)),
        Rect { height: 1.min(eval_row.height), ..eval_row },
    );
    let stats_h = stats_h + 1;
    let cr = Rect { y: inner.y + stats_h.min(inner.height), height: inner.height.saturating_sub(stats_h), ..inner };
    if cr.height < 3 || cr.width < 10 {
        return;
    }
    let mut sets: Vec<Dataset> = vec![];
    let (mut xmax, mut ymin, mut ymax) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    let names: Vec<String> =
        app.past_runs.iter().flat_map(|p| p.phases.iter().map(move |ph| format!("{} {}", p.run, ph))).collect();
    let mut k = 0;
    for p in &app.past_runs {
        for c in &p.curves {
            for &(x, y) in c {
                xmax = xmax.max(x);
                ymin = ymin.min(y);
                ymax = ymax.max(y);
            }
            sets.push(
                Dataset::default()
                    .name(names[k].clone())
                    .marker(Marker::Dot)
                    .graph_type(GraphType::Line)
                    .style(th.dim)
                    .data(c),
            );
            k += 1;
        }
    }
    for (i, c) in t.curves.iter().enumerate() {
        for &(x, y) in c {
            xmax = xmax.max(x);
            ymin = ymin.min(y);
            ymax = ymax.max(y);
        }
        sets.push(
            Dataset::default()
                .name(t.phases.get(i).cloned().unwrap_or_default())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(th.phase(i))
                .data(c),
        );
    }
    if !ymin.is_finite() {
        ymin = 0.0;
        ymax = 1.0;
    }
    if ymax - ymin < 1e-9 {
        ymax = ymin + 1.0;
    }
    let chart = Chart::new(sets)
        .x_axis(
            Axis::default()
                .style(th.dim)
                .bounds([0.0, xmax])
                .labels(vec![Span::raw("0"), Span::raw(format!("{xmax:.0}"))]),
        )
        .y_axis(
            Axis::default()
                .style(th.dim)
                .bounds([ymin, ymax])
                .labels(vec![Span::raw(format!("{ymin:.3}")), Span::raw(format!("{ymax:.3}"))]),
        )
        .hidden_legend_constraints((Constraint::Percentage(50), Constraint::Percentage(50)));
    f.render_widget(chart, cr);
}

fn log(f: &mut Frame, app: &App, r: Rect) {
    let th = &app.theme;
    let b = block(app, Pane::Log, if app.log_scroll > 0 { format!("↑{}", app.log_scroll) } else { String::new() });
    let inner = b.inner(r);
    f.render_widget(b, r);
    let h = inner.height as usize;
    let n = app.log.len();
    let end = n.saturating_sub(app.log_scroll.min(n.saturating_sub(h.min(n))));
    let start = end.saturating_sub(h);
    let lines: Vec<Line> = app
        .log
        .range(start..end)
        .map(|(l, m)| {
            let (tag, st) = match l {
                Level::Info => ("", th.text),
                Level::Warn => ("warn: ", th.warn),
                Level::Error => ("error: ", th.error),
                Level::Print => ("| ", th.accent),
            };
            Line::styled(format!("{tag}{m}"), st)
        })
        .collect();
    f.render_widget(Paragraph::new(lines), inner);
}

fn repl(f: &mut Frame, app: &App, r: Rect) {
    let th = &app.theme;
    let rp = &app.repl;
    let state = if rp.running.is_some() { format!("{} · running (C-c)", rp.engine) } else { rp.engine.clone() };
    let b = block(app, Pane::Repl, state);
    let inner = b.inner(r);
    f.render_widget(b, r);
    if inner.height == 0 || inner.width == 0 {
        return;
    }
    let input_h = (rp.lines().len() as u16).min(inner.height.saturating_sub(1).max(1)).min(6);
    let comp_h: u16 = if !rp.completions.is_empty() && inner.height > input_h + 1 { 1 } else { 0 };
    let out_h = inner.height.saturating_sub(input_h + comp_h);
    let out: Vec<Line> = rp
        .output
        .iter()
        .rev()
        .take(out_h as usize)
        .rev()
        .map(|(k, s)| {
            let st = match k {
                ReplKind::Input => th.dim,
                ReplKind::Value => th.ok,
                ReplKind::Error => th.error,
                ReplKind::Print => th.accent,
            };
            Line::styled(s.clone(), st)
        })
        .collect();
    f.render_widget(Paragraph::new(out), Rect { height: out_h, ..inner });
    if comp_h > 0 {
        f.render_widget(
            Paragraph::new(Span::styled(rp.completions.join("  "), th.accent)),
            Rect { y: inner.y + out_h, height: 1, ..inner },
        );
    }
    let ir = Rect { y: inner.y + out_h + comp_h, height: input_h, ..inner };
    let focused = app.focus == Pane::Repl;
    if !focused && rp.lines().len() == 1 && rp.lines()[0].is_empty() {
        let hint = Line::from(vec![
            Span::styled("» ", th.accent),
            Span::styled(
                format!("{} to type (env ID, model ID, step N, train N, ...)", app.keymap.hint(Action::FocusRepl)),
                th.dim,
            ),
        ]);
        f.render_widget(Paragraph::new(hint), ir);
        return;
    }
    // A prompt gutter ("»" on the first line, "…" on continuations), then the editor widget,
    // which scrolls itself to keep the cursor in view.
    let (row, _) = rp.cursor();
    let first = (row + 1).saturating_sub(input_h as usize);
    let gutter: Vec<Line> = (first..first + input_h as usize)
        .take_while(|&i| i < rp.lines().len())
        .map(|i| Line::styled(if i == 0 { "» " } else { "… " }, th.accent))
        .collect();
    f.render_widget(Paragraph::new(gutter), Rect { width: 2.min(ir.width), ..ir });
    let er = Rect { x: ir.x + 2.min(ir.width), width: ir.width.saturating_sub(2), ..ir };
    if focused {
        f.render_widget(&rp.editor, er);
    } else {
        let mut quiet = rp.editor.clone();
        quiet.set_cursor_style(Style::default());
        f.render_widget(&quiet, er);
    }
}

pub fn status_bar(f: &mut Frame, app: &App, r: Rect) {
    let v = &app.rollout;
    let t = &app.train;
    let k = &app.keymap;
    let dash = || "—".to_string();
    // Where the rollout model runs, from its resolved config (both sides when they differ).
    let device = match (&v.device, app.compare.as_ref().map(|b| &b.device)) {
        (a, Some(b)) if a != b => format!("{}/{}", a.clone().unwrap_or_else(dash), b.clone().unwrap_or_else(dash)),
        (a, _) => a.clone().unwrap_or_else(dash),
    };
    // The mask of training started here (the sampler's pattern), else the one the rollout's
    // weights record (a checkpoint's header), else unknown.
    // A scripted model on show (`show(m)`) names its own mask and goal sampler.
    let mask = match (&v.mask, t.mask.is_empty()) {
        (Some(m), _) if v.model_uid != 0 => m.clone(),
        (_, false) => t.mask.clone(),
        (m, true) => m.clone().unwrap_or_else(dash),
    };
    let goal = match &v.goal_sampler {
        Some(g) if v.model_uid != 0 => Some(g.clone()),
        _ => (!t.goal.is_empty()).then(|| t.goal.clone()),
    };
    let mask = match goal {
        Some(g) => format!("{mask} │ goal {g}"),
        None => mask,
    };
    let run = match t.state {
        TrainState::Idle => "idle".to_string(),
        s => format!("{s:?} {}/{}", t.step, t.total).to_lowercase(),
    };
    let playing = v.playing || app.compare.as_ref().is_some_and(|b| b.playing);
    let rollout = if playing { "▶" } else { "⏸" };
    let mut model = v.model_id.clone().or(app.model_id.clone()).unwrap_or_else(dash);
    if let Some(b) = &app.compare {
        model = format!("{model} vs {}", model_label(b));
    }
    let mut s = format!(
        " env {} │ data {} │ model {model} │ k {} L {} │ mask {mask} │ device {device} │ train {run} │ {rollout} ",
        v.env_id.as_deref().or(app.env_id.as_deref()).unwrap_or("—"),
        if t.dataset.is_empty() { "—" } else { &t.dataset },
        if v.k > 0 { v.k.to_string() } else { "—".into() },
        if v.horizon > 0 { v.horizon.to_string() } else { "—".into() },
    );
    let hints = format!(
        "│ {} env {} model {} step {} play {} train {} repl {} keys {} quit",
        k.hint(Action::PickEnv),
        k.hint(Action::PickModel),
        k.hint(Action::Step),
        k.hint(Action::PlayPause),
        k.hint(Action::Train),
        k.hint(Action::FocusRepl),
        k.hint(Action::Help),
        k.hint(Action::Quit)
    );
    s.push_str(&hints);
    f.render_widget(Paragraph::new(Span::raw(s)).style(app.theme.status), r);
}

fn centered(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect { x: area.x + (area.width - w) / 2, y: area.y + (area.height - h) / 2, width: w, height: h }
}

pub fn modal(f: &mut Frame, app: &App, m: &Modal, area: Rect) {
    let th = &app.theme;
    let frame = |title: String| {
        Block::default().borders(Borders::ALL).border_style(th.border_focused).title(Span::styled(title, th.title))
    };
    match m {
        Modal::Picker { kind, items, selected } => {
            let title = match kind {
                PickKind::Env => " pick an env (↑↓ Enter, Esc) ",
                PickKind::Model => " pick a model (↑↓ Enter, Esc) ",
                PickKind::Compare => " compare with which model? (↑↓ Enter, Esc) ",
            };
            let r = centered(area, 72, items.len() as u16 + 2);
            f.render_widget(Clear, r);
            let b = frame(title.into());
            let inner = b.inner(r);
            f.render_widget(b, r);
            let h = inner.height as usize;
            let first = (selected + 1).saturating_sub(h.max(1));
            let lines: Vec<Line> = items
                .iter()
                .enumerate()
                .skip(first)
                .take(h)
                .map(|(i, (id, d))| {
                    let s = format!("{} {:<26} {}", if i == *selected { "›" } else { " " }, id, d);
                    if i == *selected {
                        Line::styled(s, th.accent.add_modifier(Modifier::REVERSED))
                    } else {
                        Line::styled(s, th.text)
                    }
                })
                .collect();
            f.render_widget(Paragraph::new(lines), inner);
        }
        Modal::Prompt { title, input, .. } => {
            let r = centered(area, 60, 3);
            f.render_widget(Clear, r);
            let b = frame(format!(" {title} (Enter, Esc) "));
            let inner = b.inner(r);
            f.render_widget(b, r);
            f.render_widget(
                Paragraph::new(Line::from(vec![
                    Span::raw(input.clone()),
                    Span::styled(" ", Style::default().add_modifier(Modifier::REVERSED)),
                ])),
                inner,
            );
        }
        Modal::ConfirmQuit(what) => {
            let r = centered(area, 50, 4);
            f.render_widget(Clear, r);
            let b = frame(" quit? ".into());
            let inner = b.inner(r);
            f.render_widget(b, r);
            f.render_widget(
                Paragraph::new(Text::from(vec![
                    Line::styled(format!("{what}."), th.warn),
                    Line::raw("quit anyway? y / n"),
                ])),
                inner,
            );
        }
        Modal::Help => {
            let lines: Vec<Line> = Action::ALL
                .iter()
                .map(|a| {
                    let keys: Vec<String> = app.keymap.keys_for(*a).iter().map(|k| k.label()).collect();
                    Line::from(vec![
                        Span::styled(format!("{:<14}", keys.join(" ")), th.accent),
                        Span::raw(format!("{:<16}", a.name())),
                        Span::styled(a.help(), th.dim),
                    ])
                })
                .collect();
            let r = centered(area, 76, lines.len() as u16 + 2);
            f.render_widget(Clear, r);
            let b = frame(" keys (any key closes) ".into());
            let inner = b.inner(r);
            f.render_widget(b, r);
            f.render_widget(Paragraph::new(lines), inner);
        }
        Modal::Mask { label, rows } => {
            let lines = mask_lines(rows, th);
            let width = rows.iter().map(Vec::len).max().unwrap_or(0) as u16 * 2 + 14;
            let r =
                centered(area, width.max(label.chars().count() as u16 + 24).min(area.width), lines.len() as u16 + 2);
            f.render_widget(Clear, r);
            let b = frame(format!(" {label}: kept █ hidden · (any key closes) "));
            let inner = b.inner(r);
            f.render_widget(b, r);
            f.render_widget(Paragraph::new(lines), inner);
        }
    }
}

/// Mask patterns as the encoder sees them: one row per sampled window, oldest history step
/// first, a block for a kept state and a dot for a hidden one.
pub fn mask_lines(rows: &[Vec<bool>], th: &Theme) -> Vec<Line<'static>> {
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let mut spans = vec![Span::styled(format!("window {:>2}  ", i + 1), th.dim)];
            spans.extend(
                row.iter().map(|&keep| if keep { Span::styled("█ ", th.accent) } else { Span::styled("· ", th.dim) }),
            );
            Line::from(spans)
        })
        .collect()
}

impl App {
    /// Draws every pane, the status bar and the open modal; remembers where the panes went.
    pub fn draw(&mut self, f: &mut Frame) {
        let area = f.area();
        if area.width < MIN_W || area.height < MIN_H {
            too_small(f, area, &self.theme);
            self.rects.clear();
            return;
        }
        let [main, status] = Layout::vertical([Constraint::Min(1), Constraint::Length(1)]).areas(area);
        self.rects = if self.zoomed { vec![(self.focus, main)] } else { layout::layout(self.layout, main) };
        for (p, r) in self.rects.clone() {
            draw_pane(f, self, p, r);
        }
        status_bar(f, self, status);
        if let Some(m) = &self.modal {
            modal(f, self, m, main);
        }
        self.send_render_sizes();
        self.dirty = false;
    }
}

//! Where the panes go: the three layouts, the rollout pane's picture areas (the mouse →
//! picture-cell mapping uses them too) and the smallest usable terminal. Geometry only.

use super::state::Pane;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::widgets::{Block, Borders};

/// The smallest terminal the workbench draws in.
pub const MIN_W: u16 = 40;
pub const MIN_H: u16 = 12;

pub const LAYOUTS: usize = 3;

/// Pane rectangles for layout `i` inside `area`.
pub fn layout(i: usize, area: Rect) -> Vec<(Pane, Rect)> {
    use Constraint::*;
    match i % LAYOUTS {
        // Rollout big top-left; predictions + training at right; REPL + log at the bottom.
        0 => {
            let rows = split(Direction::Vertical, area, &[Percentage(62), Percentage(38)]);
            let top = split(Direction::Horizontal, rows[0], &[Percentage(58), Percentage(42)]);
            let right = split(Direction::Vertical, top[1], &[Percentage(50), Percentage(50)]);
            let bottom = split(Direction::Horizontal, rows[1], &[Percentage(55), Percentage(45)]);
            vec![
                (Pane::Rollout, top[0]),
                (Pane::Predictions, right[0]),
                (Pane::Training, right[1]),
                (Pane::Repl, bottom[0]),
                (Pane::Log, bottom[1]),
            ]
        }
        // Training-centred: curves wide on top.
        1 => {
            let rows = split(Direction::Vertical, area, &[Percentage(45), Percentage(55)]);
            let top = split(Direction::Horizontal, rows[0], &[Percentage(65), Percentage(35)]);
            let bottom = split(Direction::Horizontal, rows[1], &[Percentage(50), Percentage(50)]);
            let right = split(Direction::Vertical, bottom[1], &[Percentage(50), Percentage(50)]);
            vec![
                (Pane::Training, top[0]),
                (Pane::Log, top[1]),
                (Pane::Rollout, bottom[0]),
                (Pane::Predictions, right[0]),
                (Pane::Repl, right[1]),
            ]
        }
        // REPL-centred: a tall REPL on the left.
        _ => {
            let cols = split(Direction::Horizontal, area, &[Percentage(45), Percentage(55)]);
            let left = split(Direction::Vertical, cols[0], &[Percentage(70), Percentage(30)]);
            let right = split(Direction::Vertical, cols[1], &[Percentage(55), Percentage(25), Percentage(20)]);
            vec![
                (Pane::Repl, left[0]),
                (Pane::Log, left[1]),
                (Pane::Rollout, right[0]),
                (Pane::Predictions, right[1]),
                (Pane::Training, right[2]),
            ]
        }
    }
}

/// `r` without its first `n` lines.
pub fn below(r: Rect, n: u16) -> Rect {
    let n = n.min(r.height);
    Rect { y: r.y + n, height: r.height - n, ..r }
}

/// The columns of the rollout pane's sides: the whole inside for one, two halves with a
/// one-column rule between them for a comparison.
pub fn rollout_columns(r: Rect, sides: usize) -> Vec<Rect> {
    let inner = Block::default().borders(Borders::ALL).inner(r);
    if sides < 2 {
        return vec![inner];
    }
    let left = inner.width.saturating_sub(1) / 2;
    let right = inner.width.saturating_sub(left + 1);
    vec![Rect { width: left, ..inner }, Rect { x: inner.x + (inner.width - right), width: right, ..inner }]
}

/// Where each side's picture goes: below one header line alone, below a title line and a
/// header line per half when comparing. The mouse → picture-cell mapping uses these too.
pub fn rollout_text_areas(r: Rect, sides: usize) -> Vec<Rect> {
    let header = if sides < 2 { 1 } else { 2 };
    rollout_columns(r, sides).into_iter().map(|c| below(c, header)).collect()
}

pub fn split(dir: Direction, area: Rect, c: &[Constraint]) -> Vec<Rect> {
    Layout::default().direction(dir).constraints(c.to_vec()).split(area).to_vec()
}

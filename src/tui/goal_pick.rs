//! Mouse goal placement: from a clicked cell of the env's text picture back to a goal point.
//!
//! The picture is drawn by the plugin, and the ABI carries no inverse of its world → cell
//! projection (it may even draw several views, like Sawyer's top and side panels). So the
//! inverse is found through the plugin's own renderer: draw the picture with nothing but a goal
//! cursor at a trial point, see which cells changed, and search the goal box for the point whose
//! cursor lands nearest the click. Whatever projection the env uses, the goal ends up where the
//! user clicked (to within a cell), and the keyboard cursor's overlay is the probe.

/// The goal a click maps to, and how far (in cell widths) its cursor is drawn from the click.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalPick {
    pub goal: Vec<f32>,
    pub miss: f64,
}

/// A click counts as "on the arena" when the best cursor lands within this many cell widths.
pub const MAX_MISS: f64 = 1.5;

/// Trial values per axis in the coarse scan, then in the refinement around the best one.
const COARSE: usize = 48;
const FINE: usize = 16;

/// Cells (col, row) that differ between the plain picture and the one with a probe cursor.
pub fn changed_cells(plain: &str, probe: &str) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut plain_lines = plain.lines();
    for (row, line) in probe.lines().enumerate() {
        let before: Vec<char> = plain_lines.next().unwrap_or("").chars().collect();
        for (col, ch) in line.chars().enumerate() {
            if before.get(col) != Some(&ch) {
                out.push((col, row));
            }
        }
    }
    out
}

/// Distance between two cells in cell widths (a terminal cell is about twice as tall as wide).
fn cell_distance(a: (usize, usize), b: (usize, usize)) -> f64 {
    let dx = a.0 as f64 - b.0 as f64;
    let dy = 2.0 * (a.1 as f64 - b.1 as f64);
    (dx * dx + dy * dy).sqrt()
}

/// How far the nearest drawn copy of the cursor is from `target` (infinite when not drawn).
fn miss_of(cells: &[(usize, usize)], target: (usize, usize)) -> f64 {
    cells.iter().map(|&c| cell_distance(c, target)).fold(f64::INFINITY, f64::min)
}

/// Searches the box `bounds` (one `(low, high)` per goal dim) for the point whose cursor is
/// drawn nearest `target`, starting from `base`. `cursor_cells(p)` returns the cells the
/// cursor at `p` occupies (one per view it shows in). Coordinate scans keep an axis at its
/// current value on ties, so axes the clicked view does not show (Sawyer's x in the side
/// view) stay where they were. `None` when the cursor never shows.
pub fn find_goal_at(
    target: (usize, usize),
    base: &[f32],
    bounds: &[(f32, f32)],
    mut cursor_cells: impl FnMut(&[f32]) -> Vec<(usize, usize)>,
) -> Option<GoalPick> {
    let mut best = base.to_vec();
    let mut best_miss = miss_of(&cursor_cells(&best), target);
    for _round in 0..2 {
        for axis in 0..best.len().min(bounds.len()) {
            let (lo, hi) = bounds[axis];
            let span = hi - lo;
            if !(span.is_finite() && span > 0.0) {
                continue;
            }
            let coarse: Vec<f32> = (0..=COARSE).map(|i| lo + span * i as f32 / COARSE as f32).collect();
            best_miss = scan_axis(&mut best, best_miss, axis, &coarse, target, &mut cursor_cells);
            let step = span / COARSE as f32;
            let centre = best[axis];
            let fine: Vec<f32> =
                (0..=FINE).map(|i| (centre - step + 2.0 * step * i as f32 / FINE as f32).clamp(lo, hi)).collect();
            best_miss = scan_axis(&mut best, best_miss, axis, &fine, target, &mut cursor_cells);
        }
    }
    best_miss.is_finite().then_some(GoalPick { goal: best, miss: best_miss })
}

/// Tries each value for one axis; keeps a strictly better one (so ties keep the current value).
fn scan_axis(
    best: &mut [f32],
    best_miss: f64,
    axis: usize,
    values: &[f32],
    target: (usize, usize),
    cursor_cells: &mut impl FnMut(&[f32]) -> Vec<(usize, usize)>,
) -> f64 {
    let mut miss = best_miss;
    let mut trial = best.to_vec();
    for &v in values {
        trial[axis] = v;
        let m = miss_of(&cursor_cells(&trial), target);
        if m + 1e-9 < miss {
            miss = m;
            best[axis] = v;
        }
    }
    miss
}

/// The box the search runs in: the env's goal box, or ±5 around the current point where the
/// box is unbounded.
pub fn search_bounds(low: &[f32], high: &[f32], base: &[f32]) -> Vec<(f32, f32)> {
    base.iter()
        .enumerate()
        .map(|(i, &b)| {
            let (lo, hi) =
                (low.get(i).copied().unwrap_or(f32::NEG_INFINITY), high.get(i).copied().unwrap_or(f32::INFINITY));
            (if lo.is_finite() { lo } else { b - 5.0 }, if hi.is_finite() { hi } else { b + 5.0 })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D arena [0, 2] × [0, 1] drawn on `cols × rows` cells, +y up, like the env canvases.
    fn arena(p: &[f32], cols: usize, rows: usize) -> Option<(usize, usize)> {
        let c = (p[0] / 2.0 * cols as f32).floor();
        let r = ((1.0 - p[1]) * rows as f32).floor();
        (c >= 0.0 && r >= 0.0 && (c as usize) < cols && (r as usize) < rows).then_some((c as usize, r as usize))
    }

    #[test]
    fn changed_cells_finds_only_the_probe() {
        let plain = "+---+\n|   |\n+---+";
        let probe = "+---+\n| + |\n+---+";
        assert_eq!(changed_cells(plain, probe), vec![(2, 1)]);
        assert!(changed_cells(plain, plain).is_empty());
    }

    #[test]
    fn a_click_in_a_2d_arena_maps_back_to_its_cell() {
        let bounds = [(0.0, 2.0), (0.0, 1.0)];
        for target in [(0, 0), (5, 3), (39, 9), (20, 5)] {
            let pick = find_goal_at(target, &[1.0, 0.5], &bounds, |p| arena(p, 40, 10).into_iter().collect()).unwrap();
            assert_eq!(pick.miss, 0.0, "{target:?}: {pick:?}");
            assert_eq!(arena(&pick.goal, 40, 10), Some(target));
            // The point is inside that cell's world rectangle: x ≈ (c + ½)/20, y ≈ 1 − (r + ½)/10.
            assert!((pick.goal[0] - (target.0 as f32 + 0.5) / 20.0).abs() <= 0.5 / 20.0 + 1e-4, "{pick:?}");
            assert!((pick.goal[1] - (1.0 - (target.1 as f32 + 0.5) / 10.0)).abs() <= 0.5 / 10.0 + 1e-4, "{pick:?}");
        }
    }

    #[test]
    fn a_click_in_the_side_view_of_a_3d_picture_keeps_the_hidden_axis() {
        // Top view x-y in columns 0..20, side view y-z in columns 22..42, both 10 rows.
        let views = |p: &[f32]| -> Vec<(usize, usize)> {
            let top = arena(&[p[0], p[1]], 20, 10);
            let side = arena(&[p[1], p[2]], 20, 10).map(|(c, r)| (c + 22, r));
            top.into_iter().chain(side).collect()
        };
        let bounds = [(0.0, 2.0), (0.0, 2.0), (0.0, 1.0)];
        let base = [0.3, 1.0, 0.5];
        let pick = find_goal_at((30, 2), &base, &bounds, views).unwrap();
        assert_eq!(pick.miss, 0.0);
        assert_eq!(pick.goal[0], 0.3, "x is not shown in the side view, so it stays");
        assert_eq!(arena(&[pick.goal[1], pick.goal[2]], 20, 10), Some((8, 2)));
        // And in the top view z stays.
        let pick = find_goal_at((4, 7), &base, &bounds, views).unwrap();
        assert_eq!(pick.goal[2], 0.5);
        assert_eq!(arena(&[pick.goal[0], pick.goal[1]], 20, 10), Some((4, 7)));
    }

    #[test]
    fn a_click_off_the_arena_is_a_miss_and_no_cursor_is_none() {
        let bounds = [(0.0, 2.0), (0.0, 1.0)];
        let pick = find_goal_at((60, 5), &[1.0, 0.5], &bounds, |p| arena(p, 40, 10).into_iter().collect()).unwrap();
        assert!(pick.miss > MAX_MISS, "{pick:?}");
        assert_eq!(find_goal_at((1, 1), &[1.0, 0.5], &bounds, |_| vec![]), None);
    }

    #[test]
    fn unbounded_axes_search_around_the_current_point() {
        assert_eq!(
            search_bounds(&[0.0, f32::NEG_INFINITY], &[1.0, f32::INFINITY], &[0.5, 2.0]),
            vec![(0.0, 1.0), (-3.0, 7.0)]
        );
    }
}

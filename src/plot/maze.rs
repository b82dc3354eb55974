//! Top-down maze drawings with evaluation trajectories (the paper's Fig. 6 a–c).
//!
//! The grid uses the antmaze env's characters (`#` wall; `.`, `g` free; `R` reset; `E`/`G` goal)
//! and D4RL's frame: cell (row i, col j) is centred at `x = s·(j − j_R)`, `y = s·(i − i_R)` where
//! (i_R, j_R) is the `R` cell and `s` the cell size (4 m). The picture has +x to the right and +y
//! up, so row 0 is at the bottom.

use super::canvas::{Canvas, Marker, Rect, Rgb, text_height, text_width};
use super::chart::TEXT;

pub const WALL: Rgb = Rgb(70, 70, 80);
pub const FLOOR: Rgb = Rgb(245, 242, 235);
pub const SUCCESS: Rgb = Rgb(0, 114, 178);
pub const FAILURE: Rgb = Rgb(213, 94, 0);
pub const GOAL: Rgb = Rgb(0, 158, 115);
pub const START: Rgb = Rgb(20, 20, 20);

/// A parsed maze grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MazeGrid {
    /// Row-major: `true` for a wall.
    walls: Vec<bool>,
    rows: usize,
    cols: usize,
    reset: (usize, usize),
    goals: Vec<(usize, usize)>,
    cell_size: f64,
}

impl MazeGrid {
    /// Parses rows of the grid. Errors name the row and column of the problem.
    pub fn parse<S: AsRef<str>>(rows: &[S], cell_size: f64) -> Result<Self, String> {
        let nrows = rows.len();
        let ncols = rows.first().map(|r| r.as_ref().chars().count()).unwrap_or(0);
        if nrows == 0 || ncols == 0 {
            return Err("maze grid is empty".into());
        }
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(format!("maze cell size must be positive, got {cell_size}"));
        }
        let (mut walls, mut reset, mut goals) = (Vec::with_capacity(nrows * ncols), None, Vec::new());
        for (i, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            if row.chars().count() != ncols {
                return Err(format!("maze row {i} has {} columns, row 0 has {ncols}", row.chars().count()));
            }
            for (j, ch) in row.chars().enumerate() {
                walls.push(match ch {
                    '#' => true,
                    '.' | 'g' => false,
                    'R' => {
                        reset = Some((i, j));
                        false
                    }
                    'E' | 'G' => {
                        goals.push((i, j));
                        false
                    }
                    other => return Err(format!("maze: unknown character {other:?} at row {i}, col {j}")),
                });
            }
        }
        let reset = reset.ok_or("maze has no reset cell 'R'")?;
        Ok(Self { walls, rows: nrows, cols: ncols, reset, goals, cell_size })
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn cols(&self) -> usize {
        self.cols
    }
    pub fn cell_size(&self) -> f64 {
        self.cell_size
    }
    pub fn reset_cell(&self) -> (usize, usize) {
        self.reset
    }
    pub fn goal_cells(&self) -> &[(usize, usize)] {
        &self.goals
    }
    pub fn is_wall(&self, row: usize, col: usize) -> bool {
        row < self.rows && col < self.cols && self.walls[row * self.cols + col]
    }

    /// The world (x, y) of a cell's centre.
    pub fn cell_to_xy(&self, row: usize, col: usize) -> (f64, f64) {
        (self.cell_size * (col as f64 - self.reset.1 as f64), self.cell_size * (row as f64 - self.reset.0 as f64))
    }

    /// World bounds `(x_min, x_max, y_min, y_max)` of the whole grid.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let h = self.cell_size / 2.0;
        let (x0, y0) = self.cell_to_xy(0, 0);
        let (x1, y1) = self.cell_to_xy(self.rows - 1, self.cols - 1);
        (x0 - h, x1 + h, y0 - h, y1 + h)
    }
}

/// One evaluation episode's path over the maze.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub path: Vec<(f64, f64)>,
    pub goal: Option<(f64, f64)>,
    pub success: bool,
}

/// Maps world coordinates to pixels of the maze panel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MazeView {
    /// The grid's pixel rectangle.
    pub area: Rect,
    /// Pixels per metre.
    pub scale: f64,
    x_min: f64,
    y_max: f64,
}

impl MazeView {
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        (self.area.x0 as f64 + (x - self.x_min) * self.scale, self.area.y0 as f64 + (self.y_max - y) * self.scale)
    }
    /// The pixel rectangle of cell (row, col) of `maze`.
    pub fn cell_rect(&self, maze: &MazeGrid, row: usize, col: usize) -> Rect {
        let (cx, cy) = maze.cell_to_xy(row, col);
        let h = maze.cell_size / 2.0;
        let (x0, y0) = self.to_pixel(cx - h, cy + h);
        let (x1, y1) = self.to_pixel(cx + h, cy - h);
        Rect::new(x0.round() as i32, y0.round() as i32, x1.round() as i32, y1.round() as i32)
    }
}

/// Draws `maze` with `trajectories` into `area` of `c` (with `title` above it); returns the view.
/// Successful episodes are blue, failed ones vermilion, drawn translucent so that many overlap
/// visibly; each path starts with a black dot, each goal is a green star inside a ring of radius
/// `goal_radius` metres (the success threshold) when given.
pub fn draw_maze(
    c: &mut Canvas,
    area: Rect,
    maze: &MazeGrid,
    trajectories: &[Trajectory],
    goal_radius: Option<f64>,
    title: &str,
) -> MazeView {
    let title_h = if title.is_empty() { 0 } else { text_height(2) as i32 + 16 };
    let legend_h = text_height(1) as i32 + 12;
    let inner = Rect::new(area.x0 + 10, area.y0 + 10 + title_h, area.x1 - 10, area.y1 - 10 - legend_h);
    let (x_min, x_max, y_min, y_max) = maze.bounds();
    let scale = (inner.width() as f64 / (x_max - x_min)).min(inner.height() as f64 / (y_max - y_min)).max(0.01);
    let (w, h) = (((x_max - x_min) * scale).round() as i32, ((y_max - y_min) * scale).round() as i32);
    let grid = Rect::new(inner.x0 + (inner.width() - w) / 2, inner.y0 + (inner.height() - h) / 2, 0, 0);
    let grid = Rect::new(grid.x0, grid.y0, grid.x0 + w, grid.y0 + h);
    let view = MazeView { area: grid, scale, x_min, y_max };

    c.set_clip(area);
    if !title.is_empty() {
        let tw = text_width(title, 2) as i32;
        c.text(area.x0 + (area.width() - tw).max(0) / 2, area.y0 + 12, title, TEXT, 2);
    }
    c.fill_rect(grid, FLOOR);
    for i in 0..maze.rows {
        for j in 0..maze.cols {
            if maze.is_wall(i, j) {
                c.fill_rect(view.cell_rect(maze, i, j), WALL);
            }
        }
    }
    c.set_clip(grid);
    // Failures first so that successes stay on top.
    let alpha = if trajectories.len() > 20 { 0.35 } else { 0.7 };
    let width = if trajectories.len() > 20 { 1 } else { 2 };
    for t in trajectories.iter().filter(|t| !t.success).chain(trajectories.iter().filter(|t| t.success)) {
        let pts: Vec<(f64, f64)> = t.path.iter().map(|&(x, y)| view.to_pixel(x, y)).collect();
        c.polyline(&pts, if t.success { SUCCESS } else { FAILURE }, width, alpha);
    }
    let mut goals: Vec<(f64, f64)> = Vec::new();
    for g in trajectories.iter().filter_map(|t| t.goal) {
        if !goals.iter().any(|q| (q.0 - g.0).abs() < 1e-6 && (q.1 - g.1).abs() < 1e-6) {
            goals.push(g);
        }
    }
    let marker = (scale * maze.cell_size * 0.3).clamp(6.0, 18.0);
    for &(gx, gy) in &goals {
        let (px, py) = view.to_pixel(gx, gy);
        if let Some(r) = goal_radius.filter(|r| r.is_finite() && *r > 0.0) {
            c.stroke_circle(px, py, r * scale, GOAL, 2.0);
        }
        c.marker(Marker::Star, px, py, marker, GOAL);
    }
    for t in trajectories {
        if let Some(&(x, y)) = t.path.first() {
            let (px, py) = view.to_pixel(x, y);
            c.fill_circle(px, py, (marker / 4.0).max(2.5), START, 1.0);
        }
    }
    // Legend under the grid.
    c.set_clip(area);
    let n_ok = trajectories.iter().filter(|t| t.success).count();
    let items = [
        (SUCCESS, format!("success ({n_ok})")),
        (FAILURE, format!("failure ({})", trajectories.len() - n_ok)),
        (START, "start".to_string()),
        (GOAL, "goal".to_string()),
    ];
    let total: i32 = items.iter().map(|(_, s)| text_width(s, 1) as i32 + 34).sum();
    let mut x = area.x0 + (area.width() - total).max(0) / 2;
    let y = grid.y1 + 10;
    for (color, label) in &items {
        c.fill_rect(Rect::new(x, y, x + 18, y + text_height(1) as i32), *color);
        c.text(x + 22, y, label, TEXT, 1);
        x += text_width(label, 1) as i32 + 34;
    }
    c.reset_clip();
    view
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn d4rl_frame() {
        let m = MazeGrid::parse(&["#####", "#R..#", "###.#", "#E..#", "#####"], 4.0).unwrap();
        assert_eq!(m.cell_to_xy(1, 1), (0.0, 0.0));
        assert_eq!(m.cell_to_xy(3, 1), (0.0, 8.0));
        assert_eq!(m.bounds(), (-6.0, 14.0, -6.0, 14.0));
        assert!(MazeGrid::parse(&["#.#", "##"], 4.0).unwrap_err().contains("row 1"));
        assert!(MazeGrid::parse(&["#x#"], 4.0).unwrap_err().contains("'x'"));
    }
}

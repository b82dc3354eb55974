//! Maze figures: the top-down grid of an AntMaze-style env (its spec's `extra.maze`) with
//! evaluation paths, starts, goals and the goal radius, drawn with plotters in the world frame
//! (D4RL: cell (i, j) at x = 4j − 4, y = 4i − 4; row 0 at the bottom, as the world's y axis runs).

use super::chart::{Rgb, font};
use plotters::coord::Shift;
use plotters::prelude::*;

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

/// Draws the maze with `trajs` into `area`: wall cells, every path (blue: success, vermilion:
/// failure), each start (black dot), each goal (green cross) and its success radius (ring).
pub fn draw_maze<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    grid: &MazeGrid,
    trajs: &[Trajectory],
    goal_radius: Option<f64>,
    title: &str,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing the maze: {e}");
    let (x0, x1, y0, y1) = grid.bounds();
    // Square cells: widen the side (or top/bottom) margins until the plot area has the grid's
    // aspect. The caption and label areas are the fixed sizes below.
    const MARGIN: u32 = 12;
    const X_LABELS: u32 = 36;
    const Y_LABELS: u32 = 48;
    const CAPTION: u32 = 34;
    let (w, h) = area.dim_in_pixel();
    let avail_w = w.saturating_sub(2 * MARGIN + Y_LABELS) as f64;
    let avail_h = h.saturating_sub(2 * MARGIN + X_LABELS + CAPTION) as f64;
    let aspect = (x1 - x0) / (y1 - y0);
    let (extra_w, extra_h) = if avail_w > avail_h * aspect {
        (((avail_w - avail_h * aspect) / 2.0) as u32, 0)
    } else {
        (0, ((avail_h - avail_w / aspect) / 2.0) as u32)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, font(20))
        .margin_left(MARGIN + extra_w)
        .margin_right(MARGIN + extra_w)
        .margin_top(MARGIN + extra_h)
        .margin_bottom(MARGIN + extra_h)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(font(13))
        .axis_desc_style(font(14))
        .draw()
        .map_err(err)?;
    chart.plotting_area().fill(&FLOOR.color()).map_err(err)?;
    let h = grid.cell_size() / 2.0;
    let walls =
        (0..grid.rows()).flat_map(|r| (0..grid.cols()).map(move |c| (r, c))).filter(|&(r, c)| grid.is_wall(r, c));
    chart
        .draw_series(walls.map(|(r, c)| {
            let (x, y) = grid.cell_to_xy(r, c);
            Rectangle::new([(x - h, y - h), (x + h, y + h)], WALL.color().filled())
        }))
        .map_err(err)?;
    for t in trajs {
        let color = if t.success { SUCCESS } else { FAILURE };
        chart
            .draw_series(LineSeries::new(t.path.iter().copied(), color.color().mix(0.8).stroke_width(2)))
            .map_err(err)?;
        if let Some(&start) = t.path.first() {
            chart.draw_series(std::iter::once(Circle::new(start, 4, START.color().filled()))).map_err(err)?;
        }
    }
    let goals: Vec<(f64, f64)> = {
        let mut g: Vec<(f64, f64)> = trajs.iter().filter_map(|t| t.goal).collect();
        g.dedup();
        g
    };
    for &(gx, gy) in &goals {
        chart.draw_series(std::iter::once(Cross::new((gx, gy), 7, GOAL.color().stroke_width(3)))).map_err(err)?;
        if let Some(r) = goal_radius.filter(|r| *r > 0.0) {
            let ring: Vec<(f64, f64)> = (0..=48)
                .map(|k| {
                    let a = k as f64 / 48.0 * std::f64::consts::TAU;
                    (gx + r * a.cos(), gy + r * a.sin())
                })
                .collect();
            chart.draw_series(std::iter::once(PathElement::new(ring, GOAL.color().stroke_width(1)))).map_err(err)?;
        }
    }
    Ok(())
}

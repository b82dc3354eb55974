//! Maze grids and the D4RL AntMaze frame (D4RL's `locomotion/maze_env.py` maps and its cell-to-world frame).
//!
//! A [`Maze`] is a rectangular grid of cells parsed from strings, one string a row:
//! `#` wall, `.` free, `R` the reset (start) cell, `E` or `G` a goal cell, and `g` (a
//! data-collection goal of the D4RL maps), which is treated as free. Row `i` grows along +y and
//! column `j` along +x; the origin is the centre of the `R` cell, so with cell size `s` (4 m in
//! D4RL) cell (i, j) is centred at `x = s·(j − j_R)`, `y = s·(i − i_R)`. On the built-in maps
//! `R` is (1, 1), which gives D4RL's `x = 4j − 4`, `y = 4i − 4`.
//!
//! Everything here is pure Rust (no MuJoCo), so the rest of the app can use it for planning,
//! drawing and frame conversions.

use augur_plugin::{Error, Result, Rng};
use std::collections::VecDeque;

/// D4RL's `maze_size_scaling`: metres per cell.
pub const CELL_SIZE: f64 = 4.0;
/// Largest accepted grid side (a bound on the model size a config can ask for).
pub const MAX_SIDE: usize = 64;

/// D4RL `U_MAZE_TEST` (antmaze-umaze-v2, antmaze-umaze-diverse-v2).
pub const U_MAZE_TEST: [&str; 5] = ["#####", "#R..#", "###.#", "#E..#", "#####"];
/// D4RL `BIG_MAZE_TEST` (antmaze-medium-*-v2).
pub const BIG_MAZE_TEST: [&str; 8] =
    ["########", "#R.##..#", "#..#...#", "##...###", "#..#...#", "#.#..#.#", "#...#.E#", "########"];
/// D4RL `HARDEST_MAZE_TEST` (antmaze-large-*-v2), 9 rows × 12 columns.
pub const HARDEST_MAZE_TEST: [&str; 9] = [
    "############",
    "#R...#.....#",
    "#.##.#.#.#.#",
    "#......#...#",
    "#.####.###.#",
    "#..#.#.....#",
    "##.#.#.#.###",
    "#..#...#.E.#",
    "############",
];

/// A (row, column) pair.
pub type CellIndex = (usize, usize);

/// What one grid cell holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    Wall,
    Free,
    /// The reset cell (free); the frame's origin.
    Reset,
    /// An evaluation goal cell (free).
    Goal,
}

impl Cell {
    pub fn is_free(self) -> bool {
        self != Cell::Wall
    }

    pub fn to_char(self) -> char {
        match self {
            Cell::Wall => '#',
            Cell::Free => '.',
            Cell::Reset => 'R',
            Cell::Goal => 'E',
        }
    }
}

/// A validated maze grid with exactly one reset cell and at least one goal cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Maze {
    rows: usize,
    cols: usize,
    cells: Vec<Cell>,
    reset: CellIndex,
    goals: Vec<CellIndex>,
    scale: f64,
}

impl Maze {
    /// Parses rows of `#`, `.`, `R`, `E`/`G` (and `g`, read as free). Errors name the row and
    /// column of the first problem: ragged rows, unknown characters, zero or several `R`, no goal.
    pub fn parse<S: AsRef<str>>(lines: &[S]) -> Result<Self> {
        if lines.is_empty() {
            return Err(Error::invalid("maze: the grid has no rows"));
        }
        if lines.len() > MAX_SIDE {
            return Err(Error::invalid(format!("maze: {} rows, at most {MAX_SIDE} are allowed", lines.len())));
        }
        let cols = lines[0].as_ref().chars().count();
        if cols == 0 {
            return Err(Error::invalid("maze: row 0 is empty"));
        }
        if cols > MAX_SIDE {
            return Err(Error::invalid(format!("maze: {cols} columns, at most {MAX_SIDE} are allowed")));
        }
        let mut cells = Vec::with_capacity(lines.len() * cols);
        let mut reset: Option<CellIndex> = None;
        let mut goals = Vec::new();
        for (i, line) in lines.iter().enumerate() {
            let line = line.as_ref();
            let n = line.chars().count();
            if n != cols {
                return Err(Error::invalid(format!(
                    "maze: row {i} has {n} columns but row 0 has {cols} (the grid must be rectangular)"
                )));
            }
            for (j, ch) in line.chars().enumerate() {
                let cell = match ch {
                    '#' => Cell::Wall,
                    '.' | 'g' => Cell::Free,
                    'R' => Cell::Reset,
                    'E' | 'G' => Cell::Goal,
                    other => {
                        return Err(Error::invalid(format!(
                            "maze: unknown character {other:?} at row {i}, col {j} (known: '#' wall, '.' free, 'R' reset, 'E'/'G' goal, 'g' free)"
                        )));
                    }
                };
                if cell == Cell::Reset {
                    if let Some((r, c)) = reset {
                        return Err(Error::invalid(format!(
                            "maze: a second reset cell 'R' at row {i}, col {j} (the first is at row {r}, col {c}); exactly one is needed"
                        )));
                    }
                    reset = Some((i, j));
                }
                if cell == Cell::Goal {
                    goals.push((i, j));
                }
                cells.push(cell);
            }
        }
        let reset = reset.ok_or_else(|| Error::invalid("maze: no reset cell 'R' (exactly one is needed)"))?;
        if goals.is_empty() {
            return Err(Error::invalid("maze: no goal cell ('E' or 'G'; at least one is needed)"));
        }
        Ok(Self { rows: lines.len(), cols, cells, reset, goals, scale: CELL_SIZE })
    }

    /// Parses a newline-separated grid (surrounding blank lines and per-line whitespace ignored).
    pub fn from_text(text: &str) -> Result<Self> {
        let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        Self::parse(&lines)
    }

    /// D4RL's U_MAZE_TEST.
    pub fn umaze() -> Self {
        Self::parse(&U_MAZE_TEST).expect("built-in maze parses")
    }
    /// D4RL's BIG_MAZE_TEST (the "medium" maze).
    pub fn medium() -> Self {
        Self::parse(&BIG_MAZE_TEST).expect("built-in maze parses")
    }
    /// D4RL's HARDEST_MAZE_TEST (the "large" maze).
    pub fn large() -> Self {
        Self::parse(&HARDEST_MAZE_TEST).expect("built-in maze parses")
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Metres per cell.
    pub fn scale(&self) -> f64 {
        self.scale
    }
    /// The `R` cell.
    pub fn reset_cell(&self) -> CellIndex {
        self.reset
    }
    /// The goal cells, in row-major order.
    pub fn goal_cells(&self) -> &[CellIndex] {
        &self.goals
    }

    /// The cell at (row, col), or `None` outside the grid.
    pub fn cell(&self, row: usize, col: usize) -> Option<Cell> {
        (row < self.rows && col < self.cols).then(|| self.cells[row * self.cols + col])
    }

    /// Whether (row, col) is inside the grid and not a wall.
    pub fn is_free(&self, row: usize, col: usize) -> bool {
        self.cell(row, col).is_some_and(Cell::is_free)
    }

    /// The grid as strings (`#`, `.`, `R`, `E`), one a row.
    pub fn to_strings(&self) -> Vec<String> {
        self.cells.chunks(self.cols).map(|r| r.iter().map(|c| c.to_char()).collect()).collect()
    }

    /// A stable 64-bit FNV-1a hash of the grid and scale (used to tag saved states).
    pub fn fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |b: u8| {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        };
        for b in (self.rows as u32).to_le_bytes().into_iter().chain((self.cols as u32).to_le_bytes()) {
            eat(b);
        }
        for c in &self.cells {
            eat(c.to_char() as u8);
        }
        for b in self.scale.to_le_bytes() {
            eat(b);
        }
        h
    }

    /// The centre of cell (row, col) in the D4RL frame: `(s·(col − col_R), s·(row − row_R))`.
    /// Defined for any indices (also outside the grid).
    pub fn cell_to_xy(&self, row: usize, col: usize) -> [f64; 2] {
        [self.scale * (col as f64 - self.reset.1 as f64), self.scale * (row as f64 - self.reset.0 as f64)]
    }

    /// The cell whose `s × s` square contains (x, y) (nearest centre), or `None` outside the
    /// grid or for non-finite input. This is the exact inverse of [`Maze::cell_to_xy`].
    pub fn xy_to_cell(&self, x: f64, y: f64) -> Option<CellIndex> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let c = (x / self.scale + self.reset.1 as f64 + 0.5).floor();
        let r = (y / self.scale + self.reset.0 as f64 + 0.5).floor();
        (c >= 0.0 && r >= 0.0 && (c as usize) < self.cols && (r as usize) < self.rows)
            .then_some((r as usize, c as usize))
    }

    /// D4RL's own `_xy_to_rowcol` (maze_env.py): `(int(1 + y/s), int(1 + x/s))` with x and y
    /// first clamped to ≥ 1e-4 (generalised to `row_R + …`, `col_R + …`). Note that it is not
    /// the inverse of the cell centres: it maps `[s(i−1), s·i)` to row i, a half-cell shift.
    /// Kept for fidelity with D4RL's navigation code; prefer [`Maze::xy_to_cell`].
    pub fn d4rl_xy_to_rowcol(&self, x: f64, y: f64) -> CellIndex {
        let x = if x.is_finite() { x.max(1e-4) } else { 1e-4 };
        let y = if y.is_finite() { y.max(1e-4) } else { 1e-4 };
        ((self.reset.0 as f64 + y / self.scale) as usize, (self.reset.1 as f64 + x / self.scale) as usize)
    }

    /// Whether the point (x, y) lies in a wall cell (or outside the grid).
    pub fn is_wall_at(&self, x: f64, y: f64) -> bool {
        match self.xy_to_cell(x, y) {
            Some((r, c)) => !self.is_free(r, c),
            None => true,
        }
    }

    /// The grid's extent in the D4RL frame: `[xmin, xmax, ymin, ymax]` (cell edges).
    pub fn bounds(&self) -> [f64; 4] {
        let h = self.scale / 2.0;
        let [x0, y0] = self.cell_to_xy(0, 0);
        let [x1, y1] = self.cell_to_xy(self.rows - 1, self.cols - 1);
        [x0 - h, x1 + h, y0 - h, y1 + h]
    }

    /// Every non-wall cell, in row-major order.
    pub fn free_cells(&self) -> Vec<CellIndex> {
        (0..self.rows).flat_map(|r| (0..self.cols).map(move |c| (r, c))).filter(|&(r, c)| self.is_free(r, c)).collect()
    }

    /// A uniformly drawn non-wall cell (there is always one: the `R` cell).
    pub fn sample_free_cell(&self, rng: &mut Rng) -> CellIndex {
        let free = self.free_cells();
        free[rng.below(free.len() as u64) as usize]
    }

    /// A target in cell (row, col) drawn as D4RL's `set_target` does: the cell centre plus
    /// U(0, 1) plus U(0, 0.5) on each axis, then `max(·, 0)`, so it lies in
    /// `[cx, cx + 1.5] × [cy, cy + 1.5]`. Draws x's two values, then y's.
    pub fn sample_goal_in_cell(&self, row: usize, col: usize, rng: &mut Rng) -> [f64; 2] {
        let [cx, cy] = self.cell_to_xy(row, col);
        let x = (cx + rng.uniform(0.0, 1.0) + rng.uniform(0.0, 0.5)).max(0.0);
        let y = (cy + rng.uniform(0.0, 1.0) + rng.uniform(0.0, 0.5)).max(0.0);
        [x, y]
    }

    /// A shortest 4-connected path of free cells from `from` to `to`, both ends included, or
    /// `None` when either end is a wall / outside the grid or `to` is unreachable. Ties are
    /// broken in the neighbour order +row, −row, +col, −col, so the result is deterministic.
    pub fn bfs_path(&self, from: CellIndex, to: CellIndex) -> Option<Vec<CellIndex>> {
        if !self.is_free(from.0, from.1) || !self.is_free(to.0, to.1) {
            return None;
        }
        let idx = |(r, c): CellIndex| r * self.cols + c;
        let mut prev = vec![usize::MAX; self.cells.len()];
        let mut queue = VecDeque::new();
        prev[idx(from)] = idx(from);
        queue.push_back(from);
        while let Some((r, c)) = queue.pop_front() {
            if (r, c) == to {
                let mut path = vec![to];
                let mut i = idx(to);
                while i != idx(from) {
                    i = prev[i];
                    path.push((i / self.cols, i % self.cols));
                }
                path.reverse();
                return Some(path);
            }
            let neighbours = [(r + 1, c), (r.wrapping_sub(1), c), (r, c + 1), (r, c.wrapping_sub(1))];
            for n in neighbours {
                if self.is_free(n.0, n.1) && prev[idx(n)] == usize::MAX {
                    prev[idx(n)] = idx((r, c));
                    queue.push_back(n);
                }
            }
        }
        None
    }

    /// D4RL's `_get_best_next_rowcol` (maze_env.py): the next cell from `current` toward
    /// `target`, found by a breadth-first search outward from `target` over free cells that
    /// returns the first visited cell with `current` as a neighbour (neighbours in D4RL's order:
    /// left, right, up, down). `current` may be a wall cell: D4RL's half-cell-shifted
    /// [`Maze::d4rl_xy_to_rowcol`] puts a torso near a wall in one, and the search then returns
    /// a free cell beside it. `target` itself when `current == target`; `None` when no free
    /// cell next to `current` connects to `target`.
    pub fn d4rl_next_cell(&self, current: CellIndex, target: CellIndex) -> Option<CellIndex> {
        if current == target {
            return Some(target);
        }
        if !self.is_free(target.0, target.1) {
            return None;
        }
        let mut visited = vec![false; self.cells.len()];
        let mut to_visit = vec![target];
        while !to_visit.is_empty() {
            // D4RL's list may hold a cell twice; only its first place in the order matters.
            let mut queued = vec![false; self.cells.len()];
            let mut next_visit = Vec::new();
            for &(r, c) in &to_visit {
                visited[r * self.cols + c] = true;
                let neighbours = [(r, c.wrapping_sub(1)), (r, c + 1), (r.wrapping_sub(1), c), (r + 1, c)];
                for n in neighbours {
                    if n == current {
                        return Some((r, c));
                    }
                    if self.is_free(n.0, n.1) && !visited[n.0 * self.cols + n.1] && !queued[n.0 * self.cols + n.1] {
                        queued[n.0 * self.cols + n.1] = true;
                        next_visit.push(n);
                    }
                }
            }
            to_visit = next_visit;
        }
        None
    }

    /// The number of moves on a shortest path (0 when `from == to`).
    pub fn bfs_distance(&self, from: CellIndex, to: CellIndex) -> Option<usize> {
        self.bfs_path(from, to).map(|p| p.len() - 1)
    }

    /// D4RL frame → Gymnasium-Robotics frame for this grid (centred, y flipped):
    /// `x_g = x_d + s·col_R + s/2 − W·s/2`, `y_g = H·s/2 − s·row_R − s/2 − y_d`. For the
    /// built-in maps (s = 4, R at (1, 1)) this is [`d4rl_to_gymnasium`].
    pub fn d4rl_to_gymnasium(&self, xy: [f64; 2]) -> [f64; 2] {
        let s = self.scale;
        let (w, h) = (self.cols as f64, self.rows as f64);
        [
            xy[0] + s * self.reset.1 as f64 + s / 2.0 - w * s / 2.0,
            h * s / 2.0 - s * self.reset.0 as f64 - s / 2.0 - xy[1],
        ]
    }

    /// The inverse of [`Maze::d4rl_to_gymnasium`].
    pub fn gymnasium_to_d4rl(&self, xy: [f64; 2]) -> [f64; 2] {
        let s = self.scale;
        let (w, h) = (self.cols as f64, self.rows as f64);
        [
            xy[0] - s * self.reset.1 as f64 - s / 2.0 + w * s / 2.0,
            h * s / 2.0 - s * self.reset.0 as f64 - s / 2.0 - xy[1],
        ]
    }
}

/// The frame change for a `width × height` map with 4 m cells and R at (1, 1):
/// `x_g = x_d + 6 − 2W`, `y_g = 2H − 6 − y_d`.
pub fn d4rl_to_gymnasium(xy: [f64; 2], width: usize, height: usize) -> [f64; 2] {
    [xy[0] + 6.0 - 2.0 * width as f64, 2.0 * height as f64 - 6.0 - xy[1]]
}

/// The inverse of [`d4rl_to_gymnasium`]: `x_d = x_g − 6 + 2W`, `y_d = 2H − 6 − y_g`.
pub fn gymnasium_to_d4rl(xy: [f64; 2], width: usize, height: usize) -> [f64; 2] {
    [xy[0] - 6.0 + 2.0 * width as f64, 2.0 * height as f64 - 6.0 - xy[1]]
}

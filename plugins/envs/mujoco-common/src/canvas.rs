//! A character grid for `render_text`: draw into cells, project world points onto it, and
//! render at most `rows` lines of at most `cols` characters. Never panics, whatever the size.

use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint};

/// Sizes above this are clamped, to bound the work a host can ask for.
pub const MAX_SIDE: u32 = 4096;

/// Maps a world rectangle onto a region of the canvas, keeping the aspect ratio (a terminal cell
/// is about twice as tall as it is wide) and putting +y up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    x0: f64,
    y1: f64,
    /// Cells per metre, horizontally; vertically it is half of this.
    scale: f64,
    col0: f64,
    row0: f64,
    cols: usize,
    rows: usize,
}

impl Projection {
    #[allow(clippy::too_many_arguments)] // a world box and a cell region, spelled out
    /// Fits `[xmin, xmax] × [ymin, ymax]` into the `cols × rows` region at (`col0`, `row0`).
    pub fn fit(xmin: f64, xmax: f64, ymin: f64, ymax: f64, col0: usize, row0: usize, cols: usize, rows: usize) -> Self {
        let w = (xmax - xmin).max(1e-9);
        let h = (ymax - ymin).max(1e-9);
        let scale = (cols as f64 / w).min(2.0 * rows as f64 / h).max(0.0);
        // Centre the drawing in the region.
        let used_cols = w * scale;
        let used_rows = h * scale / 2.0;
        Self {
            x0: xmin,
            y1: ymax,
            scale,
            col0: col0 as f64 + (cols as f64 - used_cols) / 2.0,
            row0: row0 as f64 + (rows as f64 - used_rows) / 2.0,
            cols: col0 + cols,
            rows: row0 + rows,
        }
    }

    /// The cell of a world point, or `None` outside the region or for non-finite input.
    pub fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let c = self.col0 + (x - self.x0) * self.scale;
        let r = self.row0 + (self.y1 - y) * self.scale / 2.0;
        if c < 0.0 || r < 0.0 {
            return None;
        }
        let (c, r) = (c.floor() as usize, r.floor() as usize);
        (c < self.cols && r < self.rows).then_some((c, r))
    }

    /// World size of one cell, horizontally (vertically it is twice this).
    pub fn cell_width(&self) -> f64 {
        if self.scale > 0.0 { 1.0 / self.scale } else { f64::INFINITY }
    }
}

/// The character an overlay point of `kind` is drawn with.
pub fn overlay_char(kind: AugurOverlayKind) -> char {
    match kind {
        AugurOverlayKind::PREDICTED => '.',
        AugurOverlayKind::TRAIL => '*',
        AugurOverlayKind::GOAL => 'g',
        AugurOverlayKind::CURSOR => '+',
        _ => '?',
    }
}

/// A `cols × rows` grid of characters.
#[derive(Clone, Debug)]
pub struct Canvas {
    cols: usize,
    rows: usize,
    cells: Vec<char>,
}

impl Canvas {
    pub fn new(cols: u32, rows: u32) -> Self {
        let (cols, rows) = (cols.min(MAX_SIDE) as usize, rows.min(MAX_SIDE) as usize);
        Self { cols, rows, cells: vec![' '; cols * rows] }
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Sets one cell; out-of-range cells are ignored.
    pub fn put(&mut self, col: usize, row: usize, ch: char) {
        if col < self.cols && row < self.rows {
            self.cells[row * self.cols + col] = ch;
        }
    }

    pub fn get(&self, col: usize, row: usize) -> Option<char> {
        (col < self.cols && row < self.rows).then(|| self.cells[row * self.cols + col])
    }

    /// Writes `text` from (`col`, `row`), cut at the right edge.
    pub fn text(&mut self, col: usize, row: usize, text: &str) {
        for (i, ch) in text.chars().enumerate() {
            self.put(col + i, row, ch);
        }
    }

    /// A box outline around the region.
    pub fn frame(&mut self, col0: usize, row0: usize, cols: usize, rows: usize) {
        if cols < 2 || rows < 2 {
            return;
        }
        let (c1, r1) = (col0 + cols - 1, row0 + rows - 1);
        for c in col0..=c1 {
            self.put(c, row0, '-');
            self.put(c, r1, '-');
        }
        for r in row0..=r1 {
            self.put(col0, r, '|');
            self.put(c1, r, '|');
        }
        for (c, r) in [(col0, row0), (c1, row0), (col0, r1), (c1, r1)] {
            self.put(c, r, '+');
        }
    }

    /// Draws a world point through `proj`; returns whether it landed on the canvas.
    pub fn plot(&mut self, proj: &Projection, x: f64, y: f64, ch: char) -> bool {
        match proj.cell(x, y) {
            Some((c, r)) => {
                self.put(c, r, ch);
                true
            }
            None => false,
        }
    }

    /// Draws host overlay points (x, y taken as the projection's axes) in a fixed order, so
    /// goals and cursors stay visible over trails and predictions.
    pub fn overlay(
        &mut self,
        proj: &Projection,
        points: &[AugurOverlayPoint],
        axes: fn(&AugurOverlayPoint) -> (f64, f64),
    ) {
        for kind in
            [AugurOverlayKind::TRAIL, AugurOverlayKind::PREDICTED, AugurOverlayKind::GOAL, AugurOverlayKind::CURSOR]
        {
            for p in points.iter().filter(|p| p.kind == kind) {
                let (x, y) = axes(p);
                self.plot(proj, x, y, overlay_char(kind));
            }
        }
    }

    /// The picture: `rows` lines joined by '\n', trailing spaces trimmed.
    pub fn render(&self) -> String {
        let mut out = String::with_capacity(self.cells.len() + self.rows);
        for r in 0..self.rows {
            if r > 0 {
                out.push('\n');
            }
            let line: String = self.cells[r * self.cols..(r + 1) * self.cols].iter().collect();
            out.push_str(line.trim_end());
        }
        out
    }
}

/// A progress bar such as `[#####.....]` of `width` characters for `fraction` in [0, 1].
pub fn bar(fraction: f64, width: usize) -> String {
    if width < 3 {
        return String::new();
    }
    let inner = width - 2;
    let f = if fraction.is_finite() { fraction.clamp(0.0, 1.0) } else { 0.0 };
    let filled = (f * inner as f64).round() as usize;
    format!("[{}{}]", "#".repeat(filled), ".".repeat(inner - filled))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_keeps_points_inside_and_up_is_up() {
        let p = Projection::fit(0.0, 10.0, 0.0, 10.0, 0, 0, 40, 20);
        let (c_lo, r_lo) = p.cell(0.1, 0.1).unwrap();
        let (c_hi, r_hi) = p.cell(9.9, 9.9).unwrap();
        assert!(c_hi > c_lo && r_hi < r_lo, "+x right, +y up");
        assert!(p.cell(-1.0, 5.0).is_none() && p.cell(f64::NAN, 1.0).is_none());
    }

    #[test]
    fn tiny_canvases_never_panic_and_respect_size() {
        for (c, r) in [(0, 0), (1, 1), (2, 2), (40, 12), (5000, 3)] {
            let mut cv = Canvas::new(c, r);
            cv.frame(0, 0, cv.cols(), cv.rows());
            cv.text(1, 1, "hello world");
            let p = Projection::fit(0.0, 1.0, 0.0, 1.0, 0, 0, cv.cols(), cv.rows());
            cv.plot(&p, 0.5, 0.5, '@');
            let s = cv.render();
            let lines: Vec<&str> = if s.is_empty() { vec![] } else { s.split('\n').collect() };
            assert!(lines.len() <= r as usize);
            assert!(lines.iter().all(|l| l.chars().count() <= c.min(MAX_SIDE) as usize));
        }
        assert_eq!(bar(0.5, 12), "[#####.....]");
        assert_eq!(bar(2.0, 4), "[##]");
    }
}

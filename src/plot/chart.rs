//! Line charts: axes with "nice" ticks (linear or log10 y), tick labels, axis labels, a title,
//! and a legend to the right of the plot area.

use super::canvas::{Canvas, Marker, Rect, Rgb, text_height, text_width};

/// Series colours, in order (a colour-blind-friendly qualitative palette).
pub const PALETTE: [Rgb; 8] = [
    Rgb(0, 114, 178),   // blue
    Rgb(213, 94, 0),    // vermilion
    Rgb(0, 158, 115),   // bluish green
    Rgb(204, 121, 167), // reddish purple
    Rgb(230, 159, 0),   // orange
    Rgb(86, 180, 233),  // sky blue
    Rgb(120, 120, 120), // grey
    Rgb(240, 228, 66),  // yellow
];

pub const AXIS: Rgb = Rgb(40, 40, 40);
pub const GRID: Rgb = Rgb(225, 225, 225);
pub const TEXT: Rgb = Rgb(20, 20, 20);
pub const BACKGROUND: Rgb = Rgb::WHITE;

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: Rgb,
    /// Pen width in pixels.
    pub width: u32,
    /// Opacity in [0, 1].
    pub alpha: f32,
    /// A marker at every point (for sparse series such as evaluation scores).
    pub marker: Option<Marker>,
    /// Whether the series gets a legend entry.
    pub in_legend: bool,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, color: Rgb) -> Self {
        Self { name: name.into(), points, color, width: 2, alpha: 1.0, marker: None, in_legend: true }
    }
    pub fn with_marker(mut self, m: Marker) -> Self {
        self.marker = Some(m);
        self
    }
    pub fn with_width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
    pub fn with_alpha(mut self, a: f32) -> Self {
        self.alpha = a;
        self
    }
    pub fn without_legend(mut self) -> Self {
        self.in_legend = false;
        self
    }
}

/// A line chart to render.
#[derive(Clone, Debug)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// log10 y axis (non-positive values are left out).
    pub log_y: bool,
    /// Fixed y range instead of the data's (in data units, before the log).
    pub y_range: Option<(f64, f64)>,
    pub width: u32,
    pub height: u32,
}

/// Where a rendered chart put things.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartLayout {
    /// The plot area: every data pixel lies inside it.
    pub plot: Rect,
    /// The legend box, if one was drawn.
    pub legend: Option<Rect>,
    pub x_range: (f64, f64),
    /// In axis units (log10 of the data if `log_y`).
    pub y_range: (f64, f64),
    pub log_y: bool,
}

impl ChartLayout {
    /// The pixel a data point maps to (fractional), or `None` if it is not drawable (non-finite,
    /// or ≤ 0 on a log axis).
    pub fn to_pixel(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let y = if self.log_y { (y > 0.0).then(|| y.log10())? } else { y };
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let p = &self.plot;
        let fx = (x - self.x_range.0) / (self.x_range.1 - self.x_range.0);
        let fy = (y - self.y_range.0) / (self.y_range.1 - self.y_range.0);
        Some((p.x0 as f64 + fx * (p.width() - 1) as f64 + 0.5, p.y1 as f64 - 1.0 - fy * (p.height() - 1) as f64 + 0.5))
    }
}

impl LineChart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            log_y: false,
            y_range: None,
            width: 800,
            height: 500,
        }
    }

    /// Adds a series with the next palette colour.
    pub fn add(&mut self, name: impl Into<String>, points: Vec<(f64, f64)>) -> &mut Series {
        let color = PALETTE[self.series.len() % PALETTE.len()];
        self.series.push(Series::new(name, points, color));
        self.series.last_mut().unwrap()
    }

    /// Draws the chart on a new canvas.
    pub fn render(&self) -> (Canvas, ChartLayout) {
        let mut c = Canvas::new(self.width, self.height, BACKGROUND);
        let area = c.bounds();
        let layout = self.render_into(&mut c, area);
        (c, layout)
    }

    /// Draws the chart into `area` of an existing canvas.
    pub fn render_into(&self, c: &mut Canvas, area: Rect) -> ChartLayout {
        let (x_range, y_range) = self.ranges();
        let x_ticks = nice_ticks(x_range.0, x_range.1, 7);
        let y_ticks = if self.log_y { log_ticks(y_range.0, y_range.1) } else { nice_ticks(y_range.0, y_range.1, 6) };
        let y_labels: Vec<String> = y_ticks.iter().map(|&t| self.y_tick_label(t, &y_ticks)).collect();
        let x_labels: Vec<String> = x_ticks.iter().map(|&t| format_tick(t, tick_step(&x_ticks))).collect();

        // Layout: title on top, y label and tick labels left, x labels below, legend right.
        let legend_items: Vec<&Series> = self.series.iter().filter(|s| s.in_legend).collect();
        let legend_w = legend_items.iter().map(|s| text_width(&s.name, 1)).max().map(|w| w as i32 + 34).unwrap_or(0);
        let ylab_w = y_labels.iter().map(|l| text_width(l, 1)).max().unwrap_or(0) as i32;
        let left = area.x0 + 8 + if self.y_label.is_empty() { 0 } else { text_height(1) as i32 + 8 } + ylab_w + 6;
        let top = area.y0 + if self.title.is_empty() { 12 } else { 12 + text_height(2) as i32 + 10 };
        let right = area.x1 - 14 - if legend_w > 0 { legend_w + 12 } else { 0 };
        let bottom = area.y1
            - 10
            - if self.x_label.is_empty() { 0 } else { text_height(1) as i32 + 8 }
            - text_height(1) as i32
            - 8;
        let plot = Rect::new(left, top, right.max(left + 10), bottom.max(top + 10));
        let layout = ChartLayout { plot, legend: None, x_range, y_range, log_y: self.log_y };

        // Title.
        if !self.title.is_empty() {
            let tw = text_width(&self.title, 2) as i32;
            c.text(area.x0 + (area.width() - tw).max(0) / 2, area.y0 + 12, &self.title, TEXT, 2);
        }
        // Grid and ticks.
        let xpix = |t: f64| plot.x0 as f64 + (t - x_range.0) / (x_range.1 - x_range.0) * (plot.width() - 1) as f64;
        let ypix =
            |t: f64| plot.y1 as f64 - 1.0 - (t - y_range.0) / (y_range.1 - y_range.0) * (plot.height() - 1) as f64;
        c.set_clip(area);
        for (t, label) in x_ticks.iter().zip(&x_labels) {
            let px = xpix(*t).round() as i32;
            c.fill_rect(Rect::new(px, plot.y0, px + 1, plot.y1), GRID);
            c.fill_rect(Rect::new(px, plot.y1, px + 1, plot.y1 + 5), AXIS);
            let lw = text_width(label, 1) as i32;
            c.text(px - lw / 2, plot.y1 + 8, label, TEXT, 1);
        }
        for (t, label) in y_ticks.iter().zip(&y_labels) {
            let py = ypix(*t).round() as i32;
            c.fill_rect(Rect::new(plot.x0, py, plot.x1, py + 1), GRID);
            c.fill_rect(Rect::new(plot.x0 - 5, py, plot.x0, py + 1), AXIS);
            let lw = text_width(label, 1) as i32;
            c.text(plot.x0 - 8 - lw, py - text_height(1) as i32 / 2, label, TEXT, 1);
        }
        // Axis labels.
        if !self.x_label.is_empty() {
            let lw = text_width(&self.x_label, 1) as i32;
            c.text(plot.x0 + (plot.width() - lw) / 2, plot.y1 + 8 + text_height(1) as i32 + 8, &self.x_label, TEXT, 1);
        }
        if !self.y_label.is_empty() {
            let lw = text_width(&self.y_label, 1) as i32;
            c.text_vertical(area.x0 + 8, plot.y0 + (plot.height() - lw).max(0) / 2, &self.y_label, TEXT, 1);
        }
        // Frame.
        c.stroke_rect(Rect::new(plot.x0 - 1, plot.y0 - 1, plot.x1 + 1, plot.y1 + 1), AXIS);

        // Data, clipped to the plot area.
        c.set_clip(plot);
        for s in &self.series {
            let pts: Vec<(f64, f64)> =
                s.points.iter().map(|&(x, y)| layout.to_pixel(x, y).unwrap_or((f64::NAN, f64::NAN))).collect();
            c.polyline(&pts, s.color, s.width, s.alpha);
            if let Some(m) = s.marker {
                for &(px, py) in pts.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
                    c.marker(m, px, py, 7.0, s.color);
                }
            }
        }
        c.set_clip(area);

        // Legend.
        let mut layout = layout;
        if !legend_items.is_empty() {
            let row_h = 14;
            let box_r = Rect::new(
                plot.x1 + 12,
                plot.y0,
                plot.x1 + 12 + legend_w,
                plot.y0 + 8 + row_h * legend_items.len() as i32,
            );
            c.fill_rect(box_r, BACKGROUND);
            c.stroke_rect(box_r, GRID);
            for (k, s) in legend_items.iter().enumerate() {
                let y = box_r.y0 + 4 + row_h * k as i32 + row_h / 2;
                c.line((box_r.x0 as f64 + 6.0, y as f64), (box_r.x0 as f64 + 24.0, y as f64), s.color, 3);
                if let Some(m) = s.marker {
                    c.marker(m, box_r.x0 as f64 + 15.0, y as f64, 7.0, s.color);
                }
                c.text(box_r.x0 + 30, y - text_height(1) as i32 / 2, &s.name, TEXT, 1);
            }
            layout.legend = Some(box_r);
        }
        c.reset_clip();
        layout
    }

    fn y_tick_label(&self, t: f64, ticks: &[f64]) -> String {
        if self.log_y {
            let v = 10f64.powf(t);
            // Ticks at whole decades print as 1e-3 ... 1e3 compactly; others as numbers.
            if (t - t.round()).abs() < 1e-9 && !(-2.0..=3.0).contains(&t.round()) {
                format!("1e{}", t.round() as i64)
            } else {
                format_tick(v, v * 1e-3)
            }
        } else {
            format_tick(t, tick_step(ticks))
        }
    }

    /// The x range and the y range in axis units (padded 5 %, degenerate ranges widened).
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for &(x, y) in &s.points {
                let y = if self.log_y { if y > 0.0 { y.log10() } else { f64::NAN } } else { y };
                if x.is_finite() && y.is_finite() {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if let Some((a, b)) = self.y_range {
            let (a, b) =
                if self.log_y { (a.max(f64::MIN_POSITIVE).log10(), b.max(f64::MIN_POSITIVE).log10()) } else { (a, b) };
            if a.is_finite() && b.is_finite() && b > a {
                (y0, y1) = (a, b);
            }
        } else {
            let pad = (y1 - y0) * 0.05;
            (y0, y1) = (y0 - pad, y1 + pad);
        }
        if self.series.iter().any(|s| s.marker.is_some()) && x1 > x0 {
            // Room for the markers at the ends.
            let pad = (x1 - x0) * 0.03;
            (x0, x1) = (x0 - pad, x1 + pad);
        }
        if x1 - x0 <= 0.0 {
            (x0, x1) = (x0 - 1.0, x1 + 1.0);
        }
        if y1 - y0 <= 0.0 {
            let d = if self.log_y { 0.5 } else { y0.abs().max(1.0) * 0.1 };
            (y0, y1) = (y0 - d, y1 + d);
        }
        ((x0, x1), (y0, y1))
    }
}

fn tick_step(ticks: &[f64]) -> f64 {
    if ticks.len() >= 2 { ticks[1] - ticks[0] } else { 1.0 }
}

/// Ticks at multiples of 1, 2 or 5 × 10^k inside [lo, hi], about `target` of them.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let count = |s: f64| ((hi / s).floor() - (lo / s).ceil() + 1.0).max(0.0);
    let target = target.max(1) as f64;
    let step = [0.5, 1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .min_by(|&a, &b| (count(a) - target).abs().total_cmp(&(count(b) - target).abs()).then(b.total_cmp(&a)))
        .unwrap();
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).map(|t| if t.abs() < step * 1e-9 { 0.0 } else { t }).collect()
}

/// Ticks for a log10 axis (axis units): whole decades, or nice linear ticks of the exponent when
/// the range spans under two decades.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if hi - lo < 2.0 {
        // Within a couple of decades: data-unit ticks mapped to the axis.
        let (a, b) = (10f64.powf(lo), 10f64.powf(hi));
        return nice_ticks(a, b, 5).into_iter().filter(|&v| v > 0.0).map(f64::log10).collect();
    }
    let step = ((hi - lo) / 8.0).ceil().max(1.0);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: plain decimals with as many digits as the step needs, or scientific notation
/// for very large or small magnitudes.
pub fn format_tick(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let decimals = if step > 0.0 && step.is_finite() { (-step.log10().floor()).max(0.0) as usize } else { 2 };
    let s = format!("{v:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks_are_round() {
        assert_eq!(nice_ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(nice_ticks(0.03, 0.97, 4), vec![0.2, 0.4, 0.6000000000000001, 0.8]);
        assert_eq!(format_tick(0.6000000000000001, 0.2), "0.6");
        assert_eq!(format_tick(25000.0, 5000.0), "25000");
        assert_eq!(format_tick(2.5e6, 5e5), "2.5e6");
        assert_eq!(log_ticks(-3.2, 1.1), vec![-3.0, -2.0, -1.0, 0.0, 1.0]);
    }
}

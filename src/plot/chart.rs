//! Line charts drawn with plotters: axes with labels, a title, a legend, optional markers,
//! shaded ±std bands (evaluation scores over seeds), and a log10 y axis. The same drawing goes
//! to a PNG (bitmap backend, text in DejaVu Sans through ab_glyph) or an SVG ([`super::output`]).

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;
use plotters::style::FontFamily;

/// An RGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub const WHITE: Rgb = Rgb(255, 255, 255);
    pub const BLACK: Rgb = Rgb(0, 0, 0);

    pub fn color(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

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

pub const TEXT: Rgb = Rgb(20, 20, 20);
pub const BACKGROUND: Rgb = Rgb::WHITE;

/// The one font family of every figure (DejaVu Sans, registered by [`super::output`]).
pub const FONT_FAMILY: &str = "sans-serif";

/// The figures' text style at `size` pixels.
pub fn font(size: u32) -> TextStyle<'static> {
    (FontFamily::Name(FONT_FAMILY), size).into_font().color(&TEXT.color())
}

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
    /// A dot at every point (for sparse series such as evaluation scores).
    pub dots: bool,
    /// Whether the series gets a legend entry.
    pub in_legend: bool,
    /// A shaded band around the line: (x, low, high) per point, e.g. mean ± std over seeds.
    pub band: Vec<(f64, f64, f64)>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, color: Rgb) -> Self {
        Self { name: name.into(), points, color, width: 2, alpha: 1.0, dots: false, in_legend: true, band: vec![] }
    }
    pub fn with_dots(mut self) -> Self {
        self.dots = true;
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

/// A line chart to draw.
#[derive(Clone, Debug)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// log10 y axis (non-positive values are left out).
    pub log_y: bool,
    /// Fixed y range instead of the data's (in data units).
    pub y_range: Option<(f64, f64)>,
    pub width: u32,
    pub height: u32,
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

    /// Whether a point can be drawn (finite, and positive on a log axis).
    fn drawable(&self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_y || y > 0.0)
    }

    /// The x and y ranges: the data's (bands included), padded, or the fixed y range.
    pub fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied().chain(s.band.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])));
        let pts: Vec<(f64, f64)> = pts.filter(|&p| self.drawable(p)).collect();
        let span = |lo: f64, hi: f64| if lo.is_finite() && hi > lo { (lo, hi) } else { (lo - 0.5, lo + 0.5) };
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (x, y) in &pts {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
        if pts.is_empty() {
            (x0, x1, y0, y1) = (0.0, 1.0, if self.log_y { 0.1 } else { 0.0 }, 1.0);
        }
        let x = span(x0, x1);
        let y = match self.y_range {
            Some(r) => r,
            None if self.log_y => {
                let (lo, hi) = span(y0, y1);
                let (lo, hi) = if lo <= 0.0 { (hi / 10.0, hi) } else { (lo, hi) };
                (lo / 1.2, hi * 1.2)
            }
            None => {
                let (lo, hi) = span(y0, y1);
                let pad = 0.05 * (hi - lo);
                (lo - pad, hi + pad)
            }
        };
        (x, y)
    }

    /// Draws the chart into `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ((x0, x1), (y0, y1)) = self.ranges();
        fn builder<'a, 'b, DB: DrawingBackend>(
            area: &'a DrawingArea<DB, Shift>,
            title: &str,
        ) -> ChartBuilder<'a, 'b, DB> {
            let mut b = ChartBuilder::on(area);
            b.caption(title, font(20)).margin(14).x_label_area_size(44).y_label_area_size(64);
            b
        }
        if self.log_y {
            let mut chart = builder(area, &self.title)
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(|e| format!("drawing '{}': {e}", self.title))?;
            self.draw_in(&mut chart)
        } else {
            let mut chart = builder(area, &self.title)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| format!("drawing '{}': {e}", self.title))?;
            self.draw_in(&mut chart)
        }
    }

    fn draw_in<'a, DB: DrawingBackend + 'a, Y>(
        &self,
        chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    ) -> Result<(), String>
    where
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("drawing '{}': {e}", self.title);
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(font(14))
            .axis_desc_style(font(15))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(err)?;
        let mut legend = false;
        for s in &self.series {
            let color = s.color.color().mix(s.alpha as f64);
            let band: Vec<(f64, f64, f64)> = s
                .band
                .iter()
                .copied()
                .filter(|&(x, lo, hi)| self.drawable((x, lo)) && self.drawable((x, hi)))
                .collect();
            if band.len() >= 2 {
                let outline: Vec<(f64, f64)> = band
                    .iter()
                    .map(|&(x, _, hi)| (x, hi))
                    .chain(band.iter().rev().map(|&(x, lo, _)| (x, lo)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, s.color.color().mix(0.18).filled())))
                    .map_err(err)?;
            }
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|&p| self.drawable(p)).collect();
            let line =
                chart.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(s.width))).map_err(err)?;
            if s.in_legend {
                let (c, w) = (color, s.width.max(2));
                line.label(&s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(w)));
                legend = true;
            }
            if s.dots {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(err)?;
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font(font(13))
                .draw()
                .map_err(err)?;
        }
        Ok(())
    }
}

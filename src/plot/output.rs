//! Writing figures: PNG (plotters' bitmap backend into an RGB buffer, encoded with the `png`
//! crate; text in DejaVu Sans, the TrueType font `make vendor` takes from the matplotlib wheel
//! and the binary embeds) or SVG (plotters' SVG backend; text as `<text>` elements the viewer
//! sets in its sans-serif font). Files are written through a temporary file and a rename.

use super::chart::{BACKGROUND, LineChart};
use super::maze::{MazeGrid, Trajectory, draw_maze};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// DejaVu Sans (the Bitstream Vera licence: plugins/vendor/fonts/LICENSE_DEJAVU).
static FONT: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/plugins/vendor/fonts/DejaVuSans.ttf"));

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded file is a valid TrueType font; a failure here would mean a corrupt build.
        let _ = plotters::style::register_font(super::chart::FONT_FAMILY, FontStyle::Normal, FONT);
    });
}

/// The file format of `augur plot`'s figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Format {
    #[default]
    Png,
    Svg,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// A figure `augur plot` writes.
pub enum Figure<'a> {
    Chart(&'a LineChart),
    /// The paper's Fig. 6: the maze with every path (left), distance to the goal (right).
    Trajectories {
        grid: &'a MazeGrid,
        trajectories: &'a [Trajectory],
        goal_radius: Option<f64>,
        title: String,
        distance: &'a LineChart,
    },
}

impl Figure<'_> {
    pub fn size(&self) -> (u32, u32) {
        match self {
            Figure::Chart(c) => (c.width, c.height),
            Figure::Trajectories { .. } => (1400, 660),
        }
    }

    fn render<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&BACKGROUND.color()).map_err(|e| format!("drawing: {e}"))?;
        match self {
            Figure::Chart(c) => c.draw(root),
            Figure::Trajectories { grid, trajectories, goal_radius, title, distance } => {
                let (w, _) = self.size();
                let (left, right) = root.split_horizontally(w / 2);
                draw_maze(&left, grid, trajectories, *goal_radius, title)?;
                distance.draw(&right)
            }
        }?;
        root.present().map_err(|e| format!("drawing: {e}"))
    }
}

/// Renders `fig` as PNG or SVG bytes.
pub fn render(fig: &Figure, format: Format) -> Result<Vec<u8>, String> {
    register_font();
    let (w, h) = fig.size();
    match format {
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
                fig.render(&root)?;
            }
            Ok(text.into_bytes())
        }
        Format::Png => {
            let mut rgb = vec![0u8; (w * h * 3) as usize];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                fig.render(&root)?;
            }
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header().map_err(|e| format!("encoding the PNG: {e}"))?;
            writer.write_image_data(&rgb).map_err(|e| format!("encoding the PNG: {e}"))?;
            writer.finish().map_err(|e| format!("encoding the PNG: {e}"))?;
            Ok(out)
        }
    }
}

/// Writes `fig` to `path` (through `path.partial` and a rename, so a failure leaves no half file).
pub fn write(path: &Path, fig: &Figure, format: Format) -> Result<(), String> {
    let bytes = render(fig, format)?;
    let tmp = PathBuf::from(format!("{}.partial", path.display()));
    std::fs::write(&tmp, &bytes).map_err(|e| format!("cannot write: {e}"))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write: {e}")
    })
}

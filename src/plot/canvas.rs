//! An RGB raster with a clip rectangle: rectangles, lines and polylines (with width and alpha),
//! filled circles, markers, 5×7 bitmap text, and PNG encoding.
//!
//! Pixel (0, 0) is the top-left corner; x grows right and y down. Drawing never panics on
//! out-of-range or non-finite coordinates: whatever falls outside the clip rectangle (by default
//! the whole canvas) is dropped.

use super::font::{GLYPH_H, GLYPH_W, glyph};
use std::io;
use std::path::Path;

/// An 8-bit RGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub const WHITE: Rgb = Rgb(255, 255, 255);
    pub const BLACK: Rgb = Rgb(0, 0, 0);

    /// `self` over `under` with opacity `alpha` in [0, 1].
    pub fn over(self, under: Rgb, alpha: f32) -> Rgb {
        let a = alpha.clamp(0.0, 1.0);
        let mix = |f: u8, b: u8| (f as f32 * a + b as f32 * (1.0 - a)).round() as u8;
        Rgb(mix(self.0, under.0), mix(self.1, under.1), mix(self.2, under.2))
    }
}

/// An axis-aligned pixel rectangle, `x0..x1` × `y0..y1` (half-open).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x0: i32, y0: i32, x1: i32, y1: i32) -> Self {
        Self { x0, y0, x1, y1 }
    }
    pub fn width(&self) -> i32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> i32 {
        self.y1 - self.y0
    }
    pub fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
    pub fn intersect(&self, o: &Rect) -> Rect {
        Rect::new(self.x0.max(o.x0), self.y0.max(o.y0), self.x1.min(o.x1), self.y1.min(o.y1))
    }
    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }
}

/// An RGB image being drawn.
#[derive(Clone, Debug)]
pub struct Canvas {
    width: u32,
    height: u32,
    pixels: Vec<Rgb>,
    clip: Rect,
}

impl Canvas {
    /// A `width × height` canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        Self {
            width,
            height,
            pixels: vec![background; width as usize * height as usize],
            clip: Rect::new(0, 0, width as i32, height as i32),
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    pub fn bounds(&self) -> Rect {
        Rect::new(0, 0, self.width as i32, self.height as i32)
    }

    /// Restricts drawing to `r` (intersected with the canvas).
    pub fn set_clip(&mut self, r: Rect) {
        self.clip = r.intersect(&self.bounds());
    }
    /// Drawing may touch the whole canvas again.
    pub fn reset_clip(&mut self) {
        self.clip = self.bounds();
    }

    /// The pixel at (x, y), or `None` outside the canvas.
    pub fn get(&self, x: i32, y: i32) -> Option<Rgb> {
        self.bounds().contains(x, y).then(|| self.pixels[y as usize * self.width as usize + x as usize])
    }

    /// Row-major pixels.
    pub fn pixels(&self) -> &[Rgb] {
        &self.pixels
    }

    /// Sets one pixel (if inside the clip rectangle).
    pub fn put(&mut self, x: i32, y: i32, c: Rgb) {
        if self.clip.contains(x, y) {
            self.pixels[y as usize * self.width as usize + x as usize] = c;
        }
    }

    /// Blends one pixel with opacity `alpha`.
    pub fn blend(&mut self, x: i32, y: i32, c: Rgb, alpha: f32) {
        if self.clip.contains(x, y) {
            let i = y as usize * self.width as usize + x as usize;
            self.pixels[i] = if alpha >= 1.0 { c } else { c.over(self.pixels[i], alpha) };
        }
    }

    pub fn fill_rect(&mut self, r: Rect, c: Rgb) {
        let r = r.intersect(&self.clip);
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.pixels[y as usize * self.width as usize + x as usize] = c;
            }
        }
    }

    /// A one-pixel outline just inside `r`.
    pub fn stroke_rect(&mut self, r: Rect, c: Rgb) {
        for x in r.x0..r.x1 {
            self.put(x, r.y0, c);
            self.put(x, r.y1 - 1, c);
        }
        for y in r.y0..r.y1 {
            self.put(r.x0, y, c);
            self.put(r.x1 - 1, y, c);
        }
    }

    /// A straight segment `width` pixels wide.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), c: Rgb, width: u32) {
        self.polyline(&[a, b], c, width, 1.0);
    }

    /// Connected segments through `points`, `width` pixels wide, with opacity `alpha`; each pixel
    /// is blended once however many segments cover it. Non-finite points break the line.
    pub fn polyline(&mut self, points: &[(f64, f64)], c: Rgb, width: u32, alpha: f32) {
        let finite: Vec<Option<(f64, f64)>> =
            points.iter().map(|&(x, y)| (x.is_finite() && y.is_finite()).then_some((x, y))).collect();
        let (mut bx0, mut by0, mut bx1, mut by1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for &(x, y) in finite.iter().flatten() {
            bx0 = bx0.min(x);
            by0 = by0.min(y);
            bx1 = bx1.max(x);
            by1 = by1.max(y);
        }
        if bx0 > bx1 {
            return;
        }
        let w = width.max(1) as i32;
        let (lo, hi) = (-(w - 1) / 2, w / 2);
        // Coverage mask over the polyline's bounding box (clipped), so alpha is applied once.
        let area = Rect::new(
            clamp_i32(bx0.floor()) + lo,
            clamp_i32(by0.floor()) + lo,
            clamp_i32(bx1.floor()) + hi + 1,
            clamp_i32(by1.floor()) + hi + 1,
        )
        .intersect(&self.clip);
        if area.is_empty() {
            return;
        }
        let mw = area.width() as usize;
        let mut mask = vec![false; mw * area.height() as usize];
        let mut stamp = |x: i32, y: i32| {
            for dy in lo..=hi {
                for dx in lo..=hi {
                    let (px, py) = (x + dx, y + dy);
                    if area.contains(px, py) {
                        mask[(py - area.y0) as usize * mw + (px - area.x0) as usize] = true;
                    }
                }
            }
        };
        let clip_f = (
            area.x0 as f64 - w as f64,
            area.y0 as f64 - w as f64,
            area.x1 as f64 + w as f64,
            area.y1 as f64 + w as f64,
        );
        let mut prev: Option<(f64, f64)> = None;
        for p in &finite {
            match (prev, *p) {
                (Some(a), Some(b)) => {
                    if let Some((a, b)) = clip_segment(a, b, clip_f) {
                        bresenham(a, b, &mut stamp);
                    }
                }
                (None, Some(b)) if b.0 >= clip_f.0 && b.0 <= clip_f.2 && b.1 >= clip_f.1 && b.1 <= clip_f.3 => {
                    stamp(b.0.floor() as i32, b.1.floor() as i32);
                }
                _ => {}
            }
            prev = *p;
        }
        for (i, &m) in mask.iter().enumerate() {
            if m {
                let (x, y) = (area.x0 + (i % mw) as i32, area.y0 + (i / mw) as i32);
                self.blend(x, y, c, alpha);
            }
        }
    }

    /// A filled disc of radius `r` pixels centred at (cx, cy).
    pub fn fill_circle(&mut self, cx: f64, cy: f64, r: f64, c: Rgb, alpha: f32) {
        if !(cx.is_finite() && cy.is_finite() && r.is_finite()) {
            return;
        }
        let (x0, x1) = (clamp_i32((cx - r).floor()), clamp_i32((cx + r).ceil()));
        let (y0, y1) = (clamp_i32((cy - r).floor()), clamp_i32((cy + r).ceil()));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.blend(x, y, c, alpha);
                }
            }
        }
    }

    /// A circle outline of radius `r` and the given pen width.
    pub fn stroke_circle(&mut self, cx: f64, cy: f64, r: f64, c: Rgb, width: f64) {
        if !(cx.is_finite() && cy.is_finite() && r.is_finite()) {
            return;
        }
        let ro = r + width / 2.0;
        let ri = (r - width / 2.0).max(0.0);
        let (x0, x1) = (clamp_i32((cx - ro).floor()), clamp_i32((cx + ro).ceil()));
        let (y0, y1) = (clamp_i32((cy - ro).floor()), clamp_i32((cy + ro).ceil()));
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                let d2 = dx * dx + dy * dy;
                if d2 <= ro * ro && d2 >= ri * ri {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// A marker of the given size (pixels across) centred at (cx, cy).
    pub fn marker(&mut self, m: Marker, cx: f64, cy: f64, size: f64, c: Rgb) {
        let h = size / 2.0;
        match m {
            Marker::Dot => self.fill_circle(cx, cy, h, c, 1.0),
            Marker::Square => {
                let r = Rect::new(
                    clamp_i32((cx - h).round()),
                    clamp_i32((cy - h).round()),
                    clamp_i32((cx + h).round()),
                    clamp_i32((cy + h).round()),
                );
                self.fill_rect(r, c)
            }
            Marker::Cross => {
                let w = (size / 4.0).max(2.0) as u32;
                self.line((cx - h, cy - h), (cx + h, cy + h), c, w);
                self.line((cx - h, cy + h), (cx + h, cy - h), c, w);
            }
            Marker::Star => {
                let w = (size / 5.0).max(2.0) as u32;
                for k in 0..5 {
                    let a = std::f64::consts::PI * (2.0 * k as f64 / 5.0 - 0.5);
                    self.line((cx, cy), (cx + h * a.cos(), cy + h * a.sin()), c, w);
                }
                self.fill_circle(cx, cy, h * 0.35, c, 1.0);
            }
        }
    }

    /// Draws `text` with its top-left corner at (x, y); each font pixel is `scale × scale`.
    pub fn text(&mut self, x: i32, y: i32, text: &str, c: Rgb, scale: u32) {
        let s = scale.max(1) as i32;
        for (k, ch) in text.chars().enumerate() {
            let gx = x + k as i32 * (GLYPH_W as i32 + 1) * s;
            for (row, bits) in glyph(ch).iter().enumerate() {
                for col in 0..GLYPH_W as i32 {
                    if bits >> (GLYPH_W as i32 - 1 - col) & 1 == 1 {
                        self.fill_rect(
                            Rect::new(gx + col * s, y + row as i32 * s, gx + (col + 1) * s, y + (row as i32 + 1) * s),
                            c,
                        );
                    }
                }
            }
        }
    }

    /// Draws `text` rotated 90° counter-clockwise (reading bottom to top), its bounding box's
    /// top-left corner at (x, y).
    pub fn text_vertical(&mut self, x: i32, y: i32, text: &str, c: Rgb, scale: u32) {
        let s = scale.max(1) as i32;
        let len = text_width(text, scale) as i32;
        for (k, ch) in text.chars().enumerate() {
            // Along the text: font x → screen −y; font y → screen +x.
            let along = k as i32 * (GLYPH_W as i32 + 1) * s;
            for (row, bits) in glyph(ch).iter().enumerate() {
                for col in 0..GLYPH_W as i32 {
                    if bits >> (GLYPH_W as i32 - 1 - col) & 1 == 1 {
                        let sx = x + row as i32 * s;
                        let sy = y + len - (along + (col + 1) * s);
                        self.fill_rect(Rect::new(sx, sy, sx + s, sy + s), c);
                    }
                }
            }
        }
    }

    /// Copies `src` with its top-left corner at (x, y) (clipped).
    pub fn blit(&mut self, src: &Canvas, x: i32, y: i32) {
        for sy in 0..src.height as i32 {
            for sx in 0..src.width as i32 {
                self.put(x + sx, y + sy, src.pixels[sy as usize * src.width as usize + sx as usize]);
            }
        }
    }

    /// The image as PNG bytes (8-bit RGB).
    pub fn encode_png(&self) -> io::Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(io::Error::other)?;
            let data: Vec<u8> = self.pixels.iter().flat_map(|p| [p.0, p.1, p.2]).collect();
            w.write_image_data(&data).map_err(io::Error::other)?;
            w.finish().map_err(io::Error::other)?;
        }
        Ok(out)
    }

    /// Writes the image as a PNG file.
    pub fn save_png(&self, path: &Path) -> io::Result<()> {
        let bytes = self.encode_png()?;
        std::fs::write(path, bytes).map_err(|e| io::Error::new(e.kind(), format!("writing {}: {e}", path.display())))
    }
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    if n == 0 { 0 } else { (n * (GLYPH_W + 1) - 1) * scale.max(1) }
}

/// Height in pixels of one line of text at `scale`.
pub fn text_height(scale: u32) -> u32 {
    GLYPH_H * scale.max(1)
}

/// Point markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Dot,
    Square,
    Cross,
    Star,
}

fn clamp_i32(v: f64) -> i32 {
    if v.is_nan() { 0 } else { v.clamp(-1e9, 1e9) as i32 }
}

/// Liang–Barsky clipping of segment a→b to the box (x0, y0, x1, y1).
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, y0, x1, y1): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

fn bresenham(a: (f64, f64), b: (f64, f64), plot: &mut impl FnMut(i32, i32)) {
    let (mut x, mut y) = (a.0.floor() as i32, a.1.floor() as i32);
    let (x1, y1) = (b.0.floor() as i32, b.1.floor() as i32);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        plot(x, y);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyline_stays_in_clip_and_blends_once() {
        let mut c = Canvas::new(50, 50, Rgb::WHITE);
        c.set_clip(Rect::new(10, 10, 40, 40));
        c.polyline(&[(0.0, 25.0), (25.0, 25.0), (0.0, 25.0), (100.0, 25.0)], Rgb::BLACK, 3, 0.5);
        for y in 0..50 {
            for x in 0..50 {
                let p = c.get(x, y).unwrap();
                let inside = (10..40).contains(&x) && (24..27).contains(&y);
                assert_eq!(p != Rgb::WHITE, inside, "pixel ({x}, {y}) = {p:?}");
                if inside {
                    assert_eq!(p, Rgb(128, 128, 128), "blended once at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn text_draws_glyph_pixels() {
        let mut c = Canvas::new(20, 10, Rgb::WHITE);
        c.text(1, 1, "I", Rgb::BLACK, 1);
        // 'I' is ".###." on its first row.
        assert_eq!(c.get(1, 1), Some(Rgb::WHITE));
        assert_eq!(c.get(2, 1), Some(Rgb::BLACK));
        assert_eq!(c.get(4, 1), Some(Rgb::BLACK));
        assert_eq!(c.get(5, 1), Some(Rgb::WHITE));
        assert_eq!(text_width("ab", 2), 22);
    }
}

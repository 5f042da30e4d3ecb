//! A thin drawing layer over a tiny-skia pixmap: colours, strokes, fills and text, in
//! pixel coordinates with the origin at the top-left corner.

use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Rect, Stroke, StrokeDash,
    Transform,
};

use crate::text::{Face, glyph, text_width};

/// An 8-bit RGBA colour (straight alpha).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub u8);

impl Rgba {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Rgba(r, g, b, 255)
    }

    /// The same colour with alpha `a`.
    pub const fn alpha(self, a: u8) -> Self {
        Rgba(self.0, self.1, self.2, a)
    }

    fn paint(self) -> Paint<'static> {
        let mut paint = Paint::default();
        paint.set_color(Color::from_rgba8(self.0, self.1, self.2, self.3));
        paint.anti_alias = true;
        paint
    }
}

/// Horizontal alignment of a text run relative to its anchor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    /// The anchor is the left end.
    Left,
    /// The anchor is the centre.
    Center,
    /// The anchor is the right end.
    Right,
}

/// Line style of a stroke.
#[derive(Clone, Copy, Debug)]
pub struct Line {
    /// Colour.
    pub color: Rgba,
    /// Width, pixels.
    pub width: f32,
    /// Dash and gap lengths, pixels (`None`: solid).
    pub dash: Option<(f32, f32)>,
}

impl Line {
    /// A solid line.
    pub const fn solid(color: Rgba, width: f32) -> Self {
        Line {
            color,
            width,
            dash: None,
        }
    }

    /// A dashed line.
    pub const fn dashed(color: Rgba, width: f32, on: f32, off: f32) -> Self {
        Line {
            color,
            width,
            dash: Some((on, off)),
        }
    }

    fn stroke(&self) -> Stroke {
        Stroke {
            width: self.width,
            line_cap: LineCap::Round,
            line_join: LineJoin::Round,
            dash: self
                .dash
                .and_then(|(on, off)| StrokeDash::new(vec![on, off], 0.0)),
            ..Stroke::default()
        }
    }
}

/// A pixmap being drawn on.
pub struct Canvas {
    /// The pixels (premultiplied RGBA).
    pub pixmap: Pixmap,
}

impl Canvas {
    /// Wrap a pixmap.
    pub fn new(pixmap: Pixmap) -> Self {
        Canvas { pixmap }
    }

    /// Fill the rectangle `(x, y, w, h)`.
    pub fn fill_rect(&mut self, x: f32, y: f32, w: f32, h: f32, color: Rgba) {
        if let Some(rect) = Rect::from_xywh(x, y, w, h) {
            self.pixmap
                .fill_rect(rect, &color.paint(), Transform::identity(), None);
        }
    }

    /// Stroke the outline of the rectangle `(x, y, w, h)`.
    pub fn stroke_rect(&mut self, x: f32, y: f32, w: f32, h: f32, line: Line) {
        if let Some(rect) = Rect::from_xywh(x, y, w, h) {
            let path = PathBuilder::from_rect(rect);
            self.pixmap.stroke_path(
                &path,
                &line.color.paint(),
                &line.stroke(),
                Transform::identity(),
                None,
            );
        }
    }

    /// Stroke a polyline through `points`.
    pub fn polyline(&mut self, points: &[(f32, f32)], line: Line) {
        if points.len() < 2 {
            return;
        }
        let mut pb = PathBuilder::new();
        pb.move_to(points[0].0, points[0].1);
        for p in &points[1..] {
            pb.line_to(p.0, p.1);
        }
        if let Some(path) = pb.finish() {
            self.pixmap.stroke_path(
                &path,
                &line.color.paint(),
                &line.stroke(),
                Transform::identity(),
                None,
            );
        }
    }

    /// Stroke the segment from `a` to `b`.
    pub fn line(&mut self, a: (f32, f32), b: (f32, f32), line: Line) {
        self.polyline(&[a, b], line);
    }

    /// Fill the closed polygon `points`.
    pub fn fill_polygon(&mut self, points: &[(f32, f32)], color: Rgba) {
        if let Some(path) = polygon(points) {
            self.pixmap.fill_path(
                &path,
                &color.paint(),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Stroke the closed polygon `points`.
    pub fn stroke_polygon(&mut self, points: &[(f32, f32)], line: Line) {
        if let Some(path) = polygon(points) {
            self.pixmap.stroke_path(
                &path,
                &line.color.paint(),
                &line.stroke(),
                Transform::identity(),
                None,
            );
        }
    }

    /// Fill a disc.
    pub fn fill_circle(&mut self, cx: f32, cy: f32, r: f32, color: Rgba) {
        if let Some(path) = PathBuilder::from_circle(cx, cy, r.max(0.1)) {
            self.pixmap.fill_path(
                &path,
                &color.paint(),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Stroke a circle.
    pub fn stroke_circle(&mut self, cx: f32, cy: f32, r: f32, line: Line) {
        if let Some(path) = PathBuilder::from_circle(cx, cy, r.max(0.1)) {
            self.pixmap.stroke_path(
                &path,
                &line.color.paint(),
                &line.stroke(),
                Transform::identity(),
                None,
            );
        }
    }

    /// Draw `text` with its baseline at `y`, anchored at `x` by `align`; returns its width.
    #[allow(clippy::too_many_arguments)]
    pub fn text(
        &mut self,
        x: f32,
        y: f32,
        text: &str,
        face: Face,
        size: f32,
        color: Rgba,
        align: Align,
    ) -> f32 {
        let width = text_width(face, text, size);
        let mut pen = match align {
            Align::Left => x,
            Align::Center => x - width / 2.0,
            Align::Right => x - width,
        };
        let (w, h) = (self.pixmap.width() as i32, self.pixmap.height() as i32);
        let data = self.pixmap.data_mut();
        for c in text.chars() {
            let g = glyph(face, c, size);
            let m = g.metrics;
            let left = (pen + m.xmin as f32).round() as i32;
            let top = (y - m.height as f32 - m.ymin as f32).round() as i32;
            for row in 0..m.height as i32 {
                let py = top + row;
                if py < 0 || py >= h {
                    continue;
                }
                for col in 0..m.width as i32 {
                    let px = left + col;
                    if px < 0 || px >= w {
                        continue;
                    }
                    let cov = g.coverage[(row * m.width as i32 + col) as usize] as u32;
                    let a = cov * color.3 as u32 / 255;
                    if a == 0 {
                        continue;
                    }
                    let i = ((py * w + px) * 4) as usize;
                    blend(&mut data[i..i + 4], color, a);
                }
            }
            pen += m.advance_width;
        }
        width
    }

    /// Draw `text` with a dark halo, for labels over the map.
    #[allow(clippy::too_many_arguments)]
    pub fn text_halo(
        &mut self,
        x: f32,
        y: f32,
        text: &str,
        face: Face,
        size: f32,
        color: Rgba,
        halo: Rgba,
        align: Align,
    ) -> f32 {
        for (dx, dy) in [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)] {
            self.text(x + dx, y + dy, text, face, size, halo, align);
        }
        self.text(x, y, text, face, size, color, align)
    }

    /// The frame's pixels as RGB bytes (the canvas is opaque, so premultiplied = straight).
    pub fn to_rgb(&self) -> Vec<u8> {
        let data = self.pixmap.data();
        let mut rgb = Vec::with_capacity(data.len() / 4 * 3);
        for px in data.chunks_exact(4) {
            rgb.extend_from_slice(&px[..3]);
        }
        rgb
    }
}

/// Blend `color` with coverage-scaled alpha `a` (0–255) over a premultiplied pixel.
fn blend(dst: &mut [u8], color: Rgba, a: u32) {
    let inv = 255 - a;
    let mix = |s: u8, d: u8| ((s as u32 * a + d as u32 * inv + 127) / 255) as u8;
    dst[0] = mix(color.0, dst[0]);
    dst[1] = mix(color.1, dst[1]);
    dst[2] = mix(color.2, dst[2]);
    dst[3] = ((255 * a + dst[3] as u32 * inv + 127) / 255) as u8;
}

fn polygon(points: &[(f32, f32)]) -> Option<tiny_skia::Path> {
    let (first, rest) = points.split_first()?;
    let mut pb = PathBuilder::new();
    pb.move_to(first.0, first.1);
    for p in rest {
        pb.line_to(p.0, p.1);
    }
    pb.close();
    pb.finish()
}

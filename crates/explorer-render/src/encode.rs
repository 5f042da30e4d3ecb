//! Writing frames: PNG stills and animated GIFs.
//!
//! GIFs use one global 255-colour palette learnt by NeuQuant from the first frame plus
//! the renderer's key colours ([`crate::style::key_colours`], weighted so that markers and
//! the altitude ramp keep their exact hues), no dithering (dither noise changes between
//! frames and defeats the next step), and frame differencing: after the first frame
//! only the bounding box of the pixels that changed is stored, with unchanged pixels
//! set to the transparent index 255 so that LZW compresses them to almost nothing.

use std::io::Write;

use color_quant::NeuQuant;
use gif::{DisposalMethod, Encoder, Repeat};

use crate::{Frame, RenderError, style};

/// Write `frame` as an 8-bit RGB PNG.
pub fn write_png<W: Write>(out: W, frame: &Frame) -> Result<(), RenderError> {
    let mut encoder = png::Encoder::new(out, frame.width, frame.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Balanced);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&frame.rgb)?;
    writer.finish()?;
    Ok(())
}

/// The transparent palette index (never a colour).
const TRANSPARENT: u8 = 255;
/// Bits kept per channel in the colour → index cache.
const CACHE_BITS: u32 = 6;

/// An animated GIF being written, one frame at a time.
pub struct GifWriter<W: Write> {
    out: Option<W>,
    encoder: Option<Encoder<W>>,
    width: u32,
    height: u32,
    delay_cs: u16,
    palette: Option<Palette>,
    previous: Vec<u8>,
    frames: usize,
}

struct Palette {
    quant: NeuQuant,
    /// `(r, g, b) >> (8 − CACHE_BITS)` → palette index, `TRANSPARENT` if not yet known.
    cache: Vec<u8>,
}

impl Palette {
    fn learn(first: &Frame) -> Palette {
        let mut rgba = Vec::with_capacity(first.rgb.len() / 3 * 4 + 64 * 4 * 2000);
        for px in first.rgb.chunks_exact(3) {
            rgba.extend_from_slice(&[px[0], px[1], px[2], 255]);
        }
        for c in style::key_colours() {
            for _ in 0..2000 {
                rgba.extend_from_slice(&[c.0, c.1, c.2, 255]);
            }
        }
        Palette {
            quant: NeuQuant::new(10, 255, &rgba),
            cache: vec![TRANSPARENT; 1 << (3 * CACHE_BITS)],
        }
    }

    fn index(&mut self, r: u8, g: u8, b: u8) -> u8 {
        let shift = 8 - CACHE_BITS;
        let key = ((r as usize >> shift) << (2 * CACHE_BITS))
            | ((g as usize >> shift) << CACHE_BITS)
            | (b as usize >> shift);
        let cached = self.cache[key];
        if cached != TRANSPARENT {
            return cached;
        }
        let i = self.quant.index_of(&[r, g, b, 255]) as u8;
        self.cache[key] = i;
        i
    }

    fn rgb_table(&self) -> Vec<u8> {
        let mut table = self.quant.color_map_rgb();
        table.resize(256 * 3, 0);
        table
    }
}

impl<W: Write> GifWriter<W> {
    /// A looping GIF of `width × height` frames shown at `fps` frames per second (GIF
    /// delays are in hundredths of a second, so the rate is rounded to one of those).
    pub fn new(out: W, width: u32, height: u32, fps: f64) -> GifWriter<W> {
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            10.0
        };
        GifWriter {
            out: Some(out),
            encoder: None,
            width,
            height,
            delay_cs: (100.0 / fps).round().clamp(2.0, 65535.0) as u16,
            palette: None,
            previous: Vec::new(),
            frames: 0,
        }
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Append a frame (shown for the writer's delay).
    pub fn push(&mut self, frame: &Frame) -> Result<(), RenderError> {
        self.push_with_delay(frame, self.delay_cs)
    }

    /// Append a frame shown for `delay_cs` hundredths of a second.
    pub fn push_with_delay(&mut self, frame: &Frame, delay_cs: u16) -> Result<(), RenderError> {
        if frame.width != self.width || frame.height != self.height {
            return Err(RenderError::FrameSize {
                got_w: frame.width,
                got_h: frame.height,
                want_w: self.width,
                want_h: self.height,
            });
        }
        let palette = self.palette.get_or_insert_with(|| Palette::learn(frame));
        let indices: Vec<u8> = frame
            .rgb
            .chunks_exact(3)
            .map(|p| palette.index(p[0], p[1], p[2]))
            .collect();
        if self.encoder.is_none() {
            let out = self.out.take().expect("the output is taken once");
            let mut encoder = Encoder::new(
                out,
                self.width as u16,
                self.height as u16,
                &palette.rgb_table(),
            )?;
            encoder.set_repeat(Repeat::Infinite)?;
            self.encoder = Some(encoder);
        }
        let encoder = self.encoder.as_mut().expect("created above");
        let (w, h) = (self.width as usize, self.height as usize);
        {
            let mut gif_frame = if self.previous.is_empty() {
                gif::Frame {
                    width: w as u16,
                    height: h as u16,
                    buffer: std::borrow::Cow::Borrowed(&indices),
                    ..gif::Frame::default()
                }
            } else {
                changed_pixels(&indices, &self.previous, w, h)
            };
            gif_frame.delay = delay_cs;
            gif_frame.dispose = DisposalMethod::Keep;
            encoder.write_frame(&gif_frame)?;
        }
        self.previous = indices;
        self.frames += 1;
        Ok(())
    }

    /// Finish the file and hand back the output.
    pub fn finish(mut self) -> Result<W, RenderError> {
        match self.encoder.take() {
            Some(encoder) => Ok(encoder.into_inner()?),
            None => Err(RenderError::Io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "a GIF needs at least one frame",
            ))),
        }
    }
}

/// The frame that turns the `w × h` image `previous` (palette indices) into `indices`: the
/// bounding box of the changed pixels, with the unchanged ones inside it transparent.
fn changed_pixels(indices: &[u8], previous: &[u8], w: usize, h: usize) -> gif::Frame<'static> {
    let (x0, y0, x1, y1) = changed_box(indices, previous, w, h);
    let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
    let mut buffer = Vec::with_capacity(bw * bh);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let i = y * w + x;
            buffer.push(if indices[i] == previous[i] {
                TRANSPARENT
            } else {
                indices[i]
            });
        }
    }
    gif::Frame {
        left: x0 as u16,
        top: y0 as u16,
        width: bw as u16,
        height: bh as u16,
        transparent: Some(TRANSPARENT),
        buffer: std::borrow::Cow::Owned(buffer),
        ..gif::Frame::default()
    }
}

/// The bounding box `(x0, y0, x1, y1)` (inclusive) of the pixels in which the `w × h`
/// images `indices` and `previous` differ; the top-left pixel alone where none does.
fn changed_box(
    indices: &[u8],
    previous: &[u8],
    w: usize,
    h: usize,
) -> (usize, usize, usize, usize) {
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        let row = &indices[y * w..(y + 1) * w];
        let prev = &previous[y * w..(y + 1) * w];
        if row == prev {
            continue;
        }
        let first = row.iter().zip(prev).position(|(a, b)| a != b).unwrap_or(0);
        let last = w
            - 1
            - row
                .iter()
                .rev()
                .zip(prev.iter().rev())
                .position(|(a, b)| a != b)
                .unwrap_or(0);
        x0 = x0.min(first);
        x1 = x1.max(last);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, y0, x1, y1) = (0, 0, 0, 0);
    }
    (x0, y0, x1, y1)
}

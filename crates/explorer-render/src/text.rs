//! Text: the embedded DejaVu fonts (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`)
//! rasterised with fontdue, and a glyph cache so that each (face, character, size) is
//! rasterised once per process.

use fontdue::{Font, FontSettings, Metrics};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// A typeface shipped with the crate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Face {
    /// DejaVu Sans.
    Sans,
    /// DejaVu Sans Bold.
    Bold,
    /// DejaVu Sans Mono (numbers in columns).
    Mono,
}

static SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static BOLD: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-Bold.ttf");
static MONO: &[u8] = include_bytes!("../assets/fonts/DejaVuSansMono.ttf");

fn fonts() -> &'static [Font; 3] {
    static FONTS: OnceLock<[Font; 3]> = OnceLock::new();
    FONTS.get_or_init(|| {
        let load = |bytes: &'static [u8]| {
            Font::from_bytes(bytes, FontSettings::default())
                .expect("the embedded DejaVu fonts are valid TrueType files")
        };
        [load(SANS), load(BOLD), load(MONO)]
    })
}

impl Face {
    fn font(self) -> &'static Font {
        let f = fonts();
        match self {
            Face::Sans => &f[0],
            Face::Bold => &f[1],
            Face::Mono => &f[2],
        }
    }
}

/// A rasterised glyph: coverage bitmap (row-major, top row first) and its metrics.
#[derive(Clone, Debug)]
pub struct Glyph {
    /// Placement and advance, pixels.
    pub metrics: Metrics,
    /// Coverage 0–255, `metrics.width × metrics.height`.
    pub coverage: Vec<u8>,
}

type Key = (Face, char, u32);

fn cache() -> &'static Mutex<HashMap<Key, &'static Glyph>> {
    static CACHE: OnceLock<Mutex<HashMap<Key, &'static Glyph>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// The glyph of `c` in `face` at `size` pixels (cached; the cache only grows with the
/// few sizes and characters the renderer uses, so its entries live for the process).
pub fn glyph(face: Face, c: char, size: f32) -> &'static Glyph {
    let key = (face, c, size.to_bits());
    let mut map = cache().lock().unwrap_or_else(|e| e.into_inner());
    map.entry(key).or_insert_with(|| {
        let (metrics, coverage) = face.font().rasterize(c, size);
        Box::leak(Box::new(Glyph { metrics, coverage }))
    })
}

/// Width in pixels of `text` set in `face` at `size`.
pub fn text_width(face: Face, text: &str, size: f32) -> f32 {
    text.chars()
        .map(|c| glyph(face, c, size).metrics.advance_width)
        .sum()
}

/// The embedded DejaVu Sans TrueType file (for other drawing libraries, e.g. the experiment
/// figures).
pub fn sans_font_bytes() -> &'static [u8] {
    SANS
}

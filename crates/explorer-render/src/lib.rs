//! # Explorer — seeing the game
//!
//! Draws one game state into a 1050 × 600 RGB [`Frame`] laid out like the paper's
//! Figure 1a: on the left the 600 × 600 map panel (top-down, 1 pixel = 25 m, see
//! [`map`]), on the right the 450 × 600 status panel ([`panel`]). Frames are plain
//! row-major RGB bytes, so the same [`Renderer`] serves the `explorer render` GIFs, the
//! live window of `explorer watch` and Gymnasium's `render_mode="rgb_array"`.
//!
//! Besides drawing, the crate writes frames as PNG and animated GIF ([`encode`]) and
//! episodes as TacView ACMI 2.2 text replays ([`acmi`]).
//!
//! This crate opens no window and depends on no windowing or GPU library; text is set
//! in the embedded DejaVu fonts (Bitstream Vera licence, shipped in
//! `assets/fonts/LICENSE-DejaVu.txt`).
//!
//! ## Example
//! ```
//! use explorer_game::{Env, GameConfig, Level, ResetOptions, RewardKind};
//! use explorer_render::Renderer;
//!
//! let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).unwrap();
//! env.reset(ResetOptions::seeded(7)).unwrap();
//! let mut renderer = Renderer::new();
//! renderer.observe(&env);
//! env.step([0.25, 0.0]).unwrap();
//! let frame = renderer.render(&env);
//! assert_eq!((frame.width, frame.height), (1050, 600));
//! assert_eq!(frame.rgb.len(), 1050 * 600 * 3);
//! ```

#![deny(missing_docs)]

pub mod acmi;
pub mod canvas;
pub mod encode;
pub mod map;
pub mod panel;
pub mod style;
pub mod terrain;
pub mod text;

use explorer_game::{Env, MapPoint};

pub use acmi::{AcmiRecorder, AcmiReplay, GeoReference};
pub use encode::{GifWriter, write_png};
pub use map::{KM_PER_PX, MAP_SIZE, PX_PER_KM, map_to_pixel};

/// Width of a frame, pixels (600 map + 450 status).
pub const FRAME_WIDTH: u32 = map::MAP_SIZE + panel::PANEL_WIDTH;
/// Height of a frame, pixels.
pub const FRAME_HEIGHT: u32 = map::MAP_SIZE;

/// Errors of the encoders and the ACMI parser.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// Reading or writing failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// The GIF encoder failed.
    #[error("GIF encoding: {0}")]
    Gif(#[from] gif::EncodingError),
    /// The PNG encoder failed.
    #[error("PNG encoding: {0}")]
    Png(#[from] png::EncodingError),
    /// A frame of a different size than the writer's.
    #[error("frame is {got_w}×{got_h} pixels, the writer expects {want_w}×{want_h}")]
    FrameSize {
        /// The frame's width.
        got_w: u32,
        /// The frame's height.
        got_h: u32,
        /// The writer's width.
        want_w: u32,
        /// The writer's height.
        want_h: u32,
    },
    /// An ACMI file that does not parse.
    #[error("ACMI line {line}: {message}")]
    Acmi {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// An RGB image: row-major, 3 bytes per pixel, top row first.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
}

impl Frame {
    /// The RGB value of pixel `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * self.width + x) * 3) as usize;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// One point of the UCAV's trail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrailPoint {
    /// The step at which it was recorded.
    pub step: u32,
    /// The UCAV's map coordinates then.
    pub point: MapPoint,
}

/// Draws frames of an environment and remembers the UCAV's trail between them.
///
/// Call [`Renderer::observe`] after every reset and step (or [`Renderer::render`], which
/// observes too) so that the trail is complete even when only every k-th step is drawn.
/// A new episode (the step count going back) clears the trail by itself;
/// [`Renderer::reset`] clears it explicitly.
#[derive(Clone, Debug, Default)]
pub struct Renderer {
    trail: Vec<TrailPoint>,
}

impl Renderer {
    /// A renderer with an empty trail.
    pub fn new() -> Renderer {
        Renderer { trail: Vec::new() }
    }

    /// Forget the trail.
    pub fn reset(&mut self) {
        self.trail.clear();
    }

    /// The trail recorded so far, oldest first.
    pub fn trail(&self) -> &[TrailPoint] {
        &self.trail
    }

    /// Record the UCAV's current position in the trail (once per step).
    pub fn observe(&mut self, env: &Env) {
        let s = env.state();
        if let Some(last) = self.trail.last() {
            if s.step < last.step || (s.step == 0 && last.step == 0 && s.ucav_map != last.point) {
                self.trail.clear();
            } else if s.step == last.step {
                return;
            }
        }
        self.trail.push(TrailPoint {
            step: s.step,
            point: s.ucav_map,
        });
    }

    /// Record the current position and draw the frame.
    pub fn render(&mut self, env: &Env) -> Frame {
        self.render_with_notes(env, &[])
    }

    /// [`Renderer::render`] with extra lines of text at the bottom of the status panel
    /// (a live window's controls, a human player's commanded action).
    pub fn render_with_notes(&mut self, env: &Env, notes: &[String]) -> Frame {
        self.observe(env);
        let map = map::draw(env, &map::MapScene { trail: &self.trail });
        let panel = panel::draw(
            env,
            &panel::PanelScene {
                trail: &self.trail,
                notes,
            },
        );
        compose(&map.pixmap, &panel.pixmap)
    }
}

/// Put the map panel and the status panel side by side into one RGB frame.
fn compose(map: &tiny_skia::Pixmap, panel: &tiny_skia::Pixmap) -> Frame {
    let (w, h) = (FRAME_WIDTH, FRAME_HEIGHT);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    let (mw, pw) = (map.width() as usize, panel.width() as usize);
    let (md, pd) = (map.data(), panel.data());
    for y in 0..h as usize {
        for px in md[y * mw * 4..(y + 1) * mw * 4].chunks_exact(4) {
            rgb.extend_from_slice(&px[..3]);
        }
        for px in pd[y * pw * 4..(y + 1) * pw * 4].chunks_exact(4) {
            rgb.extend_from_slice(&px[..3]);
        }
    }
    Frame {
        width: w,
        height: h,
        rgb,
    }
}

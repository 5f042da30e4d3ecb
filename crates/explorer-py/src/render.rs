//! `render_mode="rgb_array"`: frames of the paper's Figure 1a layout (map and status
//! panels) drawn by the `explorer-render` crate, returned as uint8 arrays
//! `(600, 1050, 3)`.

use explorer_game::Env;
use explorer_render::{FRAME_HEIGHT, FRAME_WIDTH, Renderer};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

/// The name of the renderer compiled in (`None` would make Python refuse `rgb_array`).
pub const RENDERER: Option<&str> = Some("explorer-render");

/// The frame shape `(height, width, channels)` of `render()`.
pub const FRAME_SHAPE: (usize, usize, usize) = (FRAME_HEIGHT as usize, FRAME_WIDTH as usize, 3);

/// The renderer of one environment, fed every reset and step so that the UCAV's trail
/// is complete whichever frames are drawn.
#[derive(Clone)]
pub struct Frames {
    renderer: Renderer,
}

impl Frames {
    /// A renderer with an empty trail.
    pub fn new() -> PyResult<Self> {
        Ok(Self {
            renderer: Renderer::new(),
        })
    }

    /// A new episode started.
    pub fn reset(&mut self, env: &Env) {
        self.renderer.reset();
        self.renderer.observe(env);
    }

    /// A step was played.
    pub fn observe(&mut self, env: &Env) {
        self.renderer.observe(env);
    }

    /// The frame of the current state as a uint8 array `FRAME_SHAPE` (drawn with the GIL
    /// released).
    pub fn render<'py>(&mut self, py: Python<'py>, env: &Env) -> PyResult<Bound<'py, PyAny>> {
        let renderer = &mut self.renderer;
        let frame = py.detach(|| renderer.render(env));
        let shape = [frame.height as usize, frame.width as usize, 3];
        Ok(PyArray1::from_vec(py, frame.rgb).reshape(shape)?.into_any())
    }
}

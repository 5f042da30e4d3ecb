//! Colours, sizes and the altitude colour ramp shared by the panels (and the GIF
//! palette, which reserves room for them).

use crate::canvas::Rgba;
use explorer_game::geometry::{H_MAX, H_MIN};

/// Status panel background.
pub const PANEL_BG: Rgba = Rgba::rgb(20, 24, 32);
/// Status panel section boxes.
pub const PANEL_BOX: Rgba = Rgba::rgb(30, 36, 48);
/// Primary text.
pub const TEXT: Rgba = Rgba::rgb(226, 232, 240);
/// Secondary text (labels, units).
pub const TEXT_DIM: Rgba = Rgba::rgb(140, 152, 170);
/// Attacker (UCAV) accent.
pub const ATTACKER: Rgba = Rgba::rgb(96, 190, 255);
/// Defender (station) accent.
pub const DEFENDER: Rgba = Rgba::rgb(255, 86, 86);
/// PDPS estimate marker.
pub const ESTIMATE: Rgba = Rgba::rgb(255, 214, 64);
/// Line of sight while the station is visible.
pub const LOS_HIT: Rgba = Rgba::rgb(120, 255, 150);
/// Radar range circle of the UCAV.
pub const RADAR: Rgba = Rgba::rgb(150, 235, 255);
/// Win highlight.
pub const WIN: Rgba = Rgba::rgb(120, 255, 150);
/// Dark outline and text halo.
pub const OUTLINE: Rgba = Rgba::rgb(8, 10, 14);

/// Stops of the altitude ramp, low to high: violet, magenta, orange, yellow, pale.
const RAMP: [[f32; 3]; 5] = [
    [150.0, 90.0, 255.0],
    [235.0, 70.0, 190.0],
    [255.0, 130.0, 50.0],
    [255.0, 220.0, 60.0],
    [245.0, 255.0, 220.0],
];

/// The colour of altitude `h` km on the ramp from `H_MIN` (0.5 km) to `H_MAX` (8 km).
pub fn altitude_colour(h: f64) -> Rgba {
    let t = ((h - H_MIN) / (H_MAX - H_MIN)).clamp(0.0, 1.0) as f32;
    ramp(t)
}

/// The ramp at `t ∈ [0, 1]`.
pub fn ramp(t: f32) -> Rgba {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (RAMP.len() - 1) as f32;
    let i = (x.floor() as usize).min(RAMP.len() - 2);
    let f = x - i as f32;
    let (a, b) = (RAMP[i], RAMP[i + 1]);
    let c = |k: usize| (a[k] + (b[k] - a[k]) * f).round() as u8;
    Rgba::rgb(c(0), c(1), c(2))
}

/// Colours every frame may use, for building a GIF palette that keeps them exact.
pub fn key_colours() -> Vec<Rgba> {
    let mut v = vec![
        PANEL_BG, PANEL_BOX, TEXT, TEXT_DIM, ATTACKER, DEFENDER, ESTIMATE, LOS_HIT, RADAR, WIN,
        OUTLINE,
    ];
    v.extend((0..=16).map(|i| ramp(i as f32 / 16.0)));
    v
}

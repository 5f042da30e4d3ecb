//! The map's background: a generated coastline (sea, beaches, lowland, hills) from
//! fractal value noise, drawn as a topographic map: flat hypsometric tints in elevation
//! bands with contour lines and a light coastline. It is decoration only — the game has
//! no terrain — so it is muted, fixed (the same picture for every episode) and computed
//! once per process. Flat tints also keep GIFs small: LZW compresses runs of one colour,
//! and shaded texture would not.

use tiny_skia::{ColorU8, Pixmap};

/// Integer hash → [0, 1).
fn hash(x: i32, y: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343) ^ (y as u32).wrapping_mul(0xd816_3841);
    h ^= h >> 13;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 16;
    (h & 0x00ff_ffff) as f32 / 16_777_216.0
}

fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise at `(x, y)`, in [0, 1).
fn value_noise(x: f32, y: f32) -> f32 {
    let (x0, y0) = (x.floor(), y.floor());
    let (tx, ty) = (smooth(x - x0), smooth(y - y0));
    let (i, j) = (x0 as i32, y0 as i32);
    let a = hash(i, j);
    let b = hash(i + 1, j);
    let c = hash(i, j + 1);
    let d = hash(i + 1, j + 1);
    let top = a + (b - a) * tx;
    let bottom = c + (d - c) * tx;
    top + (bottom - top) * ty
}

/// Fractal noise: five octaves of value noise, in [0, 1).
fn fbm(x: f32, y: f32) -> f32 {
    let (mut sum, mut amp, mut freq, mut norm) = (0.0, 0.5, 1.0, 0.0);
    for _ in 0..5 {
        sum += amp * value_noise(x * freq, y * freq);
        norm += amp;
        amp *= 0.5;
        freq *= 2.03;
    }
    sum / norm
}

/// Elevation in [0, 1] at map point `(x, y)` km: land to the north-west, sea to the
/// south-east, a ragged coast between.
fn elevation(x: f32, y: f32) -> f32 {
    let n = fbm(x / 4.0 + 11.3, y / 4.0 + 7.7);
    let tilt = (-x * 0.035 + y * 0.03) + 0.02;
    (n + tilt).clamp(0.0, 1.0)
}

const SEA_LEVEL: f32 = 0.48;
/// Number of elevation bands over [0, 1].
const BANDS: f32 = 25.0;

fn lerp(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn colour(e: f32, shade: f32) -> [f32; 3] {
    const DEEP: [f32; 3] = [14.0, 34.0, 62.0];
    const SHALLOW: [f32; 3] = [30.0, 72.0, 104.0];
    const SAND: [f32; 3] = [112.0, 106.0, 78.0];
    const LOW: [f32; 3] = [52.0, 86.0, 52.0];
    const HILL: [f32; 3] = [84.0, 92.0, 60.0];
    const HIGH: [f32; 3] = [104.0, 92.0, 78.0];
    if e < SEA_LEVEL {
        return lerp(DEEP, SHALLOW, (e - 0.25) / (SEA_LEVEL - 0.25));
    }
    let land = (e - SEA_LEVEL) / (1.0 - SEA_LEVEL);
    let base = if land < 0.03 {
        lerp(SAND, LOW, land / 0.03)
    } else if land < 0.3 {
        lerp(LOW, HILL, (land - 0.03) / 0.27)
    } else {
        lerp(HILL, HIGH, (land - 0.3) / 0.4)
    };
    [base[0] * shade, base[1] * shade, base[2] * shade]
}

/// The background picture, `width × height` pixels at `km_per_px` km per pixel, centred
/// on the map origin.
pub fn background(width: u32, height: u32, km_per_px: f32) -> Pixmap {
    let mut pixmap = Pixmap::new(width, height).expect("non-zero size");
    let half_w = width as f32 / 2.0;
    let half_h = height as f32 / 2.0;
    // Elevation on the pixel grid with a one-pixel border, then shading from neighbours.
    let (gw, gh) = (width as usize + 2, height as usize + 2);
    let mut grid = vec![0.0f32; gw * gh];
    for gy in 0..gh {
        for gx in 0..gw {
            let x = (gx as f32 - 0.5 - half_w) * km_per_px;
            let y = (half_h - gy as f32 + 0.5) * km_per_px;
            grid[gy * gw + gx] = elevation(x, y);
        }
    }
    // Hypsometric tints: flat colour bands with darker contour lines where the band
    // changes. Flat areas keep GIFs small (LZW compresses runs) and read as a map.
    let band_of = |e: f32| (e * BANDS).floor() as i32;
    let pixels = pixmap.pixels_mut();
    for py in 0..height as usize {
        for px in 0..width as usize {
            let at = |dx: isize, dy: isize| {
                grid[((py + 1) as isize + dy) as usize * gw + ((px + 1) as isize + dx) as usize]
            };
            let e = at(0, 0);
            let band = band_of(e);
            let contour = band_of(at(1, 0)) > band || band_of(at(0, 1)) > band;
            let flat = (band as f32 + 0.5) / BANDS;
            let coast = e >= SEA_LEVEL
                && (at(1, 0) < SEA_LEVEL
                    || at(0, 1) < SEA_LEVEL
                    || at(-1, 0) < SEA_LEVEL
                    || at(0, -1) < SEA_LEVEL);
            let c = colour(
                flat.max(if e >= SEA_LEVEL { SEA_LEVEL } else { 0.0 }),
                if contour { 0.86 } else { 1.0 },
            );
            let c = if coast { [150.0, 150.0, 120.0] } else { c };
            pixels[py * width as usize + px] = ColorU8::from_rgba(
                c[0].clamp(0.0, 255.0) as u8,
                c[1].clamp(0.0, 255.0) as u8,
                c[2].clamp(0.0, 255.0) as u8,
                255,
            )
            .premultiply();
        }
    }
    pixmap
}

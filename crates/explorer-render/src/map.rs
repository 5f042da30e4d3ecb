//! The left 600 × 600 panel of Figure 1a: the mission area seen from above (the game
//! space projected against the Z axis), 1 pixel = 25 m, x to the right (east) and y up
//! (north).
//!
//! Layers, bottom to top: the generated background and the graticule (computed once per
//! process), the station's and the UCAV's radar ranges, the UCAV's trail coloured by
//! altitude, the PDPS estimate with a circle of radius `Q · dist` (its error scale, §8),
//! the line of sight while a track exists, the station, the UCAV icon along its heading
//! and the end-of-episode banner.

use std::f32::consts::PI;
use std::sync::OnceLock;

use explorer_game::geometry::BOX_HALF_WIDTH;
use explorer_game::{Env, MapPoint, Outcome};
use tiny_skia::{Pixmap, PixmapPaint, Transform};

use crate::canvas::{Align, Canvas, Line, Rgba};
use crate::style::{self, altitude_colour};
use crate::terrain;
use crate::text::Face;

/// Side of the map panel, pixels.
pub const MAP_SIZE: u32 = 600;
/// Map scale: kilometres per pixel (25 m, Figure 1 caption).
pub const KM_PER_PX: f64 = 0.025;
/// Map scale: pixels per kilometre.
pub const PX_PER_KM: f64 = 1.0 / KM_PER_PX;

/// The pixel (column, row; fractional, origin top-left) of map point `(x, y)` km.
pub fn map_to_pixel(x: f64, y: f64) -> (f32, f32) {
    (
        ((x + BOX_HALF_WIDTH) * PX_PER_KM) as f32,
        ((BOX_HALF_WIDTH - y) * PX_PER_KM) as f32,
    )
}

fn px(p: MapPoint) -> (f32, f32) {
    map_to_pixel(p.x, p.y)
}

/// Background, graticule and axis labels: the static layer, computed once.
fn base_layer() -> &'static Pixmap {
    static BASE: OnceLock<Pixmap> = OnceLock::new();
    BASE.get_or_init(|| {
        let mut c = Canvas::new(terrain::background(MAP_SIZE, MAP_SIZE, KM_PER_PX as f32));
        let minor = Line::solid(Rgba(255, 255, 255, 34), 1.0);
        let major = Line::solid(Rgba(255, 255, 255, 70), 1.0);
        for k in -7..=7 {
            let line = if k % 5 == 0 { major } else { minor };
            let (x, _) = map_to_pixel(k as f64, 0.0);
            let x = x.round() + 0.5;
            c.line((x, 0.0), (x, MAP_SIZE as f32), line);
            let (_, y) = map_to_pixel(0.0, k as f64);
            let y = y.round() + 0.5;
            c.line((0.0, y), (MAP_SIZE as f32, y), line);
        }
        let label = Rgba(235, 240, 245, 200);
        for k in (-6..=6).step_by(2) {
            let (x, _) = map_to_pixel(k as f64, 0.0);
            let (_, y) = map_to_pixel(0.0, k as f64);
            let s = format!("{k}");
            c.text_halo(
                x,
                MAP_SIZE as f32 - 6.0,
                &s,
                Face::Sans,
                11.0,
                label,
                style::OUTLINE.alpha(160),
                Align::Center,
            );
            c.text_halo(
                5.0,
                y + 4.0,
                &s,
                Face::Sans,
                11.0,
                label,
                style::OUTLINE.alpha(160),
                Align::Left,
            );
        }
        c.text_halo(
            24.0,
            16.0,
            "x, y in km · 1 px = 25 m",
            Face::Sans,
            11.0,
            label,
            style::OUTLINE.alpha(160),
            Align::Left,
        );
        // North arrow.
        let (nx, ny) = (MAP_SIZE as f32 - 22.0, 30.0);
        c.fill_polygon(
            &[
                (nx, ny - 14.0),
                (nx + 6.0, ny + 2.0),
                (nx, ny - 2.0),
                (nx - 6.0, ny + 2.0),
            ],
            label,
        );
        c.text_halo(
            nx,
            ny + 16.0,
            "N",
            Face::Bold,
            11.0,
            label,
            style::OUTLINE.alpha(160),
            Align::Center,
        );
        c.pixmap
    })
}

/// What the map panel draws besides the game state: the trail of UCAV map points.
pub struct MapScene<'a> {
    /// The UCAV's positions since the episode began, oldest first.
    pub trail: &'a [crate::TrailPoint],
}

/// Draw the map panel of `env`'s current state.
pub fn draw(env: &Env, scene: &MapScene<'_>) -> Canvas {
    let mut pixmap = Pixmap::new(MAP_SIZE, MAP_SIZE).expect("non-zero size");
    pixmap.draw_pixmap(
        0,
        0,
        base_layer().as_ref(),
        &PixmapPaint::default(),
        Transform::identity(),
        None,
    );
    let mut c = Canvas::new(pixmap);
    let s = env.state();
    let info = env.info();
    let ucav = px(s.ucav_map);
    let station = px(s.station_map);

    draw_radar_ranges(&mut c, env, ucav, station);
    draw_trail(&mut c, scene.trail);
    draw_estimate(&mut c, env);

    // Line of sight while the station is tracked (bright on a hit, dashed while coasting).
    if s.track.is_some() {
        let line = if info.visible {
            Line::solid(style::LOS_HIT.alpha(220), 1.5)
        } else {
            Line::dashed(style::ESTIMATE.alpha(200), 1.5, 5.0, 4.0)
        };
        c.line(ucav, station, line);
    }

    draw_station(&mut c, station, s.outcome == Some(Outcome::Win));
    draw_ucav(
        &mut c,
        ucav,
        s.ucav.axis.y.atan2(s.ucav.axis.x) as f32,
        s.ucav_map.h,
        station,
    );

    if let Some(outcome) = s.outcome {
        draw_banner(&mut c, outcome);
    }
    c.stroke_rect(
        0.5,
        0.5,
        MAP_SIZE as f32 - 1.0,
        MAP_SIZE as f32 - 1.0,
        Line::solid(Rgba(0, 0, 0, 255), 1.0),
    );
    c
}

/// The two radars' ranges as dashed rings: the station's around `station` and the UCAV's
/// around `ucav` (pixels).
fn draw_radar_ranges(c: &mut Canvas, env: &Env, ucav: (f32, f32), station: (f32, f32)) {
    let settings = env.settings();
    // The station's radar against the UCAV (its range shrinks with the UCAV's RCS, §7).
    let station_range = settings.config.params.rho_max * env.info().ucav_rcs.max(0.0).powf(0.25);
    c.stroke_circle(
        station.0,
        station.1,
        (station_range * PX_PER_KM) as f32,
        Line::dashed(style::DEFENDER.alpha(190), 1.3, 4.0, 4.0),
    );

    // The UCAV's radar range (3 km = 120 px). A ring only: a tinted disc would change
    // every pixel it sweeps over and double the size of GIFs.
    let radar_px = (settings.ucav_radar_range * PX_PER_KM) as f32;
    c.stroke_circle(
        ucav.0,
        ucav.1,
        radar_px,
        Line::dashed(style::RADAR.alpha(230), 1.8, 8.0, 5.0),
    );
}

/// The PDPS estimate: with a track, a cross in a circle of radius `Q · dist`, the scale of
/// its error (§8); without one, the prior as a faint labelled cross.
fn draw_estimate(c: &mut Canvas, env: &Env) {
    let s = env.state();
    let est = px(s.estimate_map);
    match s.track {
        Some(track) => {
            let r = ((track.q * env.info().dist) * PX_PER_KM) as f32;
            c.fill_circle(est.0, est.1, r, style::ESTIMATE.alpha(30));
            c.stroke_circle(
                est.0,
                est.1,
                r,
                Line::solid(style::ESTIMATE.alpha(170), 1.2),
            );
            cross(c, est, 6.0, Line::solid(style::ESTIMATE, 2.0));
        }
        None => {
            // The prior (no track): a faint open marker.
            cross(c, est, 5.0, Line::solid(Rgba(255, 255, 255, 110), 1.5));
            c.text_halo(
                est.0 + 8.0,
                est.1 - 6.0,
                "prior",
                Face::Sans,
                10.0,
                Rgba(255, 255, 255, 150),
                style::OUTLINE.alpha(120),
                Align::Left,
            );
        }
    }
}

/// The end-of-episode banner at the top of the map, naming the `outcome`.
fn draw_banner(c: &mut Canvas, outcome: Outcome) {
    let (text, colour) = match outcome {
        Outcome::Win => ("WIN — station rammed", style::WIN),
        Outcome::Track => ("TIME UP — station tracked", style::ESTIMATE),
        Outcome::Miss => ("TIME UP — station missed", style::DEFENDER),
    };
    c.fill_rect(150.0, 14.0, 300.0, 30.0, style::OUTLINE.alpha(190));
    c.stroke_rect(150.5, 14.5, 299.0, 29.0, Line::solid(colour, 1.0));
    c.text(300.0, 35.0, text, Face::Bold, 15.0, colour, Align::Center);
}

fn cross(c: &mut Canvas, at: (f32, f32), r: f32, line: Line) {
    c.line((at.0 - r, at.1), (at.0 + r, at.1), line);
    c.line((at.0, at.1 - r), (at.0, at.1 + r), line);
}

/// The trail as runs of segments in 24 altitude bands, one path per run.
fn draw_trail(c: &mut Canvas, trail: &[crate::TrailPoint]) {
    if trail.len() < 2 {
        return;
    }
    let band = |h: f64| {
        ((h - explorer_game::geometry::H_MIN) / 7.5 * 24.0)
            .floor()
            .clamp(0.0, 23.0) as i32
    };
    // Shadow first so the trail reads over any background.
    let shadow: Vec<(f32, f32)> = trail.iter().map(|t| px(t.point)).collect();
    c.polyline(&shadow, Line::solid(style::OUTLINE.alpha(120), 4.0));
    let mut start = 0;
    while start + 1 < trail.len() {
        let b = band(trail[start + 1].point.h);
        let mut end = start + 1;
        while end + 1 < trail.len() && band(trail[end + 1].point.h) == b {
            end += 1;
        }
        let points: Vec<(f32, f32)> = trail[start..=end].iter().map(|t| px(t.point)).collect();
        let colour =
            altitude_colour(explorer_game::geometry::H_MIN + (b as f64 + 0.5) / 24.0 * 7.5);
        c.polyline(&points, Line::solid(colour.alpha(230), 2.0));
        start = end;
    }
}

fn draw_station(c: &mut Canvas, at: (f32, f32), destroyed: bool) {
    if destroyed {
        let mut star = Vec::with_capacity(24);
        for k in 0..24 {
            let a = k as f32 * PI / 12.0;
            let r = if k % 2 == 0 { 22.0 } else { 9.0 };
            star.push((at.0 + r * a.cos(), at.1 + r * a.sin()));
        }
        c.fill_polygon(&star, Rgba(255, 180, 60, 230));
        c.stroke_polygon(&star, Line::solid(Rgba(255, 240, 200, 255), 1.0));
    }
    // A radar station: a red disc with a white ring and a dish arc.
    c.fill_circle(at.0, at.1, 8.0, style::OUTLINE);
    c.fill_circle(at.0, at.1, 6.5, style::DEFENDER);
    c.stroke_circle(at.0, at.1, 6.5, Line::solid(Rgba(255, 255, 255, 230), 1.2));
    c.fill_circle(at.0, at.1, 2.0, Rgba(255, 255, 255, 255));
    c.polyline(
        &[
            (at.0 - 4.0, at.1 - 3.0),
            (at.0, at.1 + 1.0),
            (at.0 + 4.0, at.1 - 3.0),
        ],
        Line::solid(Rgba(255, 255, 255, 230), 1.2),
    );
}

/// The UCAV icon: an aircraft outline pointing along heading `psi` (radians from +x,
/// counter-clockwise), filled with its altitude colour, with an altitude label on the
/// side away from the station.
fn draw_ucav(c: &mut Canvas, at: (f32, f32), psi: f32, h: f64, station: (f32, f32)) {
    const SHAPE: [(f32, f32); 9] = [
        (11.0, 0.0),
        (2.0, 1.8),
        (-3.0, 9.0),
        (-6.0, 9.0),
        (-4.0, 2.0),
        (-8.0, 1.5),
        (-11.0, 5.0),
        (-12.5, 5.0),
        (-11.0, 0.0),
    ];
    let (cs, sn) = (psi.cos(), psi.sin());
    let map = |(lx, ly): (f32, f32)| (at.0 + lx * cs + ly * sn, at.1 - lx * sn + ly * cs);
    let mut outline: Vec<(f32, f32)> = SHAPE.iter().copied().map(map).collect();
    outline.extend(SHAPE.iter().rev().skip(1).map(|&(x, y)| map((x, -y))));
    c.stroke_polygon(&outline, Line::solid(style::OUTLINE, 3.0));
    c.fill_polygon(&outline, altitude_colour(h));
    c.stroke_polygon(&outline, Line::solid(Rgba(255, 255, 255, 220), 0.8));
    let label = format!("{h:.2} km");
    let (dx, align) = if station.0 >= at.0 {
        (-14.0, Align::Right)
    } else {
        (14.0, Align::Left)
    };
    let dy = if station.1 >= at.1 { -14.0 } else { 22.0 };
    c.text_halo(
        at.0 + dx,
        at.1 + dy,
        &label,
        Face::Bold,
        11.0,
        altitude_colour(h),
        style::OUTLINE,
        align,
    );
}

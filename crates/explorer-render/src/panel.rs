//! The right 450 × 600 panel of Figure 1a: the game's status. Operating step, sample
//! time and winner; for the attacker (UCAV) and the defender (radar station) their
//! position `(x, y, z, h)`, velocity, speed, distance travelled, radar mode and target
//! information; the behaviour angle (BHA, §3.3) and facing angle; and an altitude
//! profile of the episode so far.

use explorer_game::geometry::{H_MAX, H_MIN};
use explorer_game::{Env, Outcome};
use glam::DVec3;
use tiny_skia::Pixmap;

use crate::canvas::{Align, Canvas, Line, Rgba};
use crate::style::{self, altitude_colour};
use crate::text::Face;

/// Width of the status panel, pixels.
pub const PANEL_WIDTH: u32 = 450;
/// Height of the status panel, pixels.
pub const PANEL_HEIGHT: u32 = 600;

const LEFT: f32 = 14.0;
const VALUE: f32 = 128.0;
const ROW: f32 = 16.0;
const LABEL_SIZE: f32 = 12.0;
const VALUE_SIZE: f32 = 12.0;

/// What the status panel shows besides the game state.
pub struct PanelScene<'a> {
    /// UCAV map points since the episode began (for the altitude profile).
    pub trail: &'a [crate::TrailPoint],
    /// Extra lines at the bottom (a live window's controls and speed).
    pub notes: &'a [String],
}

struct Writer<'a> {
    c: &'a mut Canvas,
    y: f32,
}

impl Writer<'_> {
    fn row(&mut self, label: &str, value: &str, colour: Rgba) {
        self.c.text(
            LEFT + 8.0,
            self.y,
            label,
            Face::Sans,
            LABEL_SIZE,
            style::TEXT_DIM,
            Align::Left,
        );
        self.c.text(
            VALUE,
            self.y,
            value,
            Face::Mono,
            VALUE_SIZE,
            colour,
            Align::Left,
        );
        self.y += ROW;
    }

    fn heading(&mut self, title: &str, subtitle: &str, colour: Rgba, rows: usize) {
        let h = rows as f32 * ROW + 30.0;
        let w = PANEL_WIDTH as f32 - 2.0 * LEFT + 8.0;
        self.c
            .fill_rect(LEFT - 4.0, self.y - 4.0, w, h, style::PANEL_BOX);
        self.c.fill_rect(LEFT - 4.0, self.y - 4.0, 3.0, h, colour);
        self.c.text(
            LEFT + 8.0,
            self.y + 13.0,
            title,
            Face::Bold,
            14.0,
            colour,
            Align::Left,
        );
        self.c.text(
            PANEL_WIDTH as f32 - LEFT,
            self.y + 13.0,
            subtitle,
            Face::Sans,
            11.0,
            style::TEXT_DIM,
            Align::Right,
        );
        self.y += 32.0;
    }
}

fn vec3(v: DVec3, digits: usize) -> String {
    format!(
        "{:+.*} {:+.*} {:+.*}",
        digits, v.x, digits, v.y, digits, v.z
    )
}

/// Draw the status panel of `env`'s current state.
pub fn draw(env: &Env, scene: &PanelScene<'_>) -> Canvas {
    let mut pixmap = Pixmap::new(PANEL_WIDTH, PANEL_HEIGHT).expect("non-zero size");
    pixmap.fill(tiny_skia::Color::from_rgba8(
        style::PANEL_BG.0,
        style::PANEL_BG.1,
        style::PANEL_BG.2,
        255,
    ));
    let mut c = Canvas::new(pixmap);
    let info = env.info();

    draw_title(&mut c, env);
    let mut w = Writer { c: &mut c, y: 56.0 };
    w.game_rows(env);
    w.y += 4.0;
    w.attacker(env);
    w.y += 4.0;
    w.defender(env);
    w.y += 4.0;

    // Angles.
    let y = w.y;
    angle_bar(&mut c, LEFT, y, "BHA ϑ/π", info.bha);
    angle_bar(&mut c, LEFT + 214.0, y, "facing /π", info.facing);

    // Altitude profile.
    profile(&mut c, env, scene.trail, y + 30.0, scene.notes.len());

    draw_notes(&mut c, scene.notes);
    c
}

/// The title line: the game's name, then its level, operating cycle τ and reward function.
fn draw_title(c: &mut Canvas, env: &Env) {
    let settings = env.settings();
    let config = &settings.config;
    c.text(
        LEFT,
        26.0,
        "EXPLORER",
        Face::Bold,
        19.0,
        style::TEXT,
        Align::Left,
    );
    c.text(
        PANEL_WIDTH as f32 - LEFT,
        26.0,
        &format!(
            "level {} · τ = {} s · reward {}",
            config.level,
            settings.tau,
            config.reward.name()
        ),
        Face::Sans,
        11.5,
        style::TEXT_DIM,
        Align::Right,
    );
    c.line(
        (LEFT, 36.5),
        (PANEL_WIDTH as f32 - LEFT, 36.5),
        Line::solid(Rgba(255, 255, 255, 40), 1.0),
    );
}

/// The extra lines at the bottom of the panel (a live window's controls and speed), the
/// last one on the panel's bottom line.
fn draw_notes(c: &mut Canvas, notes: &[String]) {
    let mut ny = PANEL_HEIGHT as f32 - 8.0 - (notes.len().saturating_sub(1)) as f32 * 14.0;
    for note in notes {
        c.text(
            LEFT,
            ny,
            note,
            Face::Sans,
            11.0,
            style::TEXT_DIM,
            Align::Left,
        );
        ny += 14.0;
    }
}

impl Writer<'_> {
    /// The game's rows: the operating step, the sample time and the winner.
    fn game_rows(&mut self, env: &Env) {
        let s = env.state();
        let settings = env.settings();
        self.row(
            "Operating step",
            &format!("{} / {}", s.step, settings.max_steps),
            style::TEXT,
        );
        self.row(
            "Sample time",
            &format!("{:.1} s", f64::from(s.step) * settings.tau),
            style::TEXT,
        );
        let (winner, colour) = match s.outcome {
            None => ("— (running)", style::TEXT_DIM),
            Some(Outcome::Win) => ("Attacker (UCAV rammed the station)", style::WIN),
            Some(Outcome::Track) => ("none (time up, station in range)", style::ESTIMATE),
            Some(Outcome::Miss) => ("Defender (time up, station lost)", style::DEFENDER),
        };
        self.row("Winner", winner, colour);
    }

    /// The attacker's box: the UCAV's radar mode (search, or a track with a hit or
    /// coasting), its motion and its radar's view of the station.
    fn attacker(&mut self, env: &Env) {
        let s = env.state();
        let info = env.info();
        let mode = match (s.track, info.visible) {
            (None, _) => "search",
            (Some(_), true) => "track (hit)",
            (Some(_), false) => "track (coasting)",
        };
        self.heading("Attacker · UCAV", mode, style::ATTACKER, 9);
        self.ucav_motion(env);
        self.ucav_radar(env);
    }

    /// The UCAV's position, height, velocity, speed and distance flown.
    fn ucav_motion(&mut self, env: &Env) {
        let s = env.state();
        let u = &s.ucav;
        let speed = u.velocity.length();
        self.row(
            "Position x y z",
            &vec3(u.position, 3).replace("+6", " 6"),
            style::TEXT,
        );
        self.row(
            "Height h",
            &format!("{:.3} km", s.ucav_map.h),
            altitude_colour(s.ucav_map.h),
        );
        self.row(
            "Velocity",
            &format!("{} km/s", vec3(u.velocity, 3)),
            style::TEXT,
        );
        self.row(
            "Speed",
            &format!("{:.3} km/s  ({:.0} m/s)", speed, speed * 1000.0),
            style::TEXT,
        );
        self.row(
            "Distance flown",
            &format!("{:.2} km", s.distance_travelled),
            style::TEXT,
        );
    }

    /// The UCAV's radar: whether it sees the station, the distance to it, the PDPS track
    /// (hits `N`, misses `m`, quality `Q`) and the estimate of the station.
    fn ucav_radar(&mut self, env: &Env) {
        let info = env.info();
        self.row(
            "Radar",
            &format!(
                "{} · range {:.1} km",
                if info.visible {
                    "station visible"
                } else {
                    "no contact"
                },
                env.settings().ucav_radar_range
            ),
            if info.visible {
                style::LOS_HIT
            } else {
                style::TEXT
            },
        );
        self.row(
            "Target dist",
            &format!(
                "{:.3} km{}",
                info.dist,
                if info.in_range { "  in range" } else { "" }
            ),
            if info.in_range {
                style::LOS_HIT
            } else {
                style::TEXT
            },
        );
        self.row(
            "Track N / m / Q",
            &if info.track {
                format!(
                    "{} hits · {} misses · Q {:.3}",
                    info.hits, info.misses, info.q
                )
            } else {
                "no track".to_owned()
            },
            if info.track {
                style::ESTIMATE
            } else {
                style::TEXT_DIM
            },
        );
        let est = env.state().estimate_map;
        self.row(
            "Estimate x y h",
            &format!("{:+.2} {:+.2} {:.2} km", est.x, est.y, est.h),
            style::TEXT,
        );
    }

    /// The defender's box: the radar station's position and height (it is static), and its
    /// radar's view of the UCAV with the UCAV's RCS.
    fn defender(&mut self, env: &Env) {
        let s = env.state();
        let info = env.info();
        self.heading(
            "Defender · radar station",
            if info.detected {
                "UCAV detected"
            } else {
                "search"
            },
            style::DEFENDER,
            5,
        );
        self.row(
            "Position x y z",
            &vec3(s.station, 3).replace("+6", " 6"),
            style::TEXT,
        );
        self.row(
            "Height h",
            &format!("{:.3} km", s.station_map.h),
            altitude_colour(s.station_map.h),
        );
        self.row("Velocity · speed", "0 · 0 km/s (static)", style::TEXT);
        self.row(
            "Radar",
            &format!(
                "{} · UCAV RCS {:.3}",
                if info.detected {
                    "UCAV detected"
                } else {
                    "no contact"
                },
                info.ucav_rcs
            ),
            if info.detected {
                style::DEFENDER
            } else {
                style::TEXT
            },
        );
        self.row("Target dist", &format!("{:.3} km", info.dist), style::TEXT);
    }
}

/// A labelled bar for an angle in [0, 1] (0 = pointing at the station).
fn angle_bar(c: &mut Canvas, x: f32, y: f32, label: &str, value: f64) {
    let v = if value.is_finite() {
        value.clamp(0.0, 1.0)
    } else {
        0.0
    } as f32;
    c.text(
        x,
        y + 10.0,
        label,
        Face::Sans,
        LABEL_SIZE,
        style::TEXT_DIM,
        Align::Left,
    );
    c.text(
        x + 196.0,
        y + 10.0,
        &format!("{v:.3}"),
        Face::Mono,
        VALUE_SIZE,
        style::TEXT,
        Align::Right,
    );
    let (bx, bw) = (x + 66.0, 84.0);
    c.fill_rect(bx, y + 2.0, bw, 8.0, style::PANEL_BOX);
    let colour = style::ramp(1.0 - v).alpha(255);
    c.fill_rect(bx, y + 2.0, (bw * v).max(1.0), 8.0, colour);
    c.stroke_rect(
        bx + 0.5,
        y + 2.5,
        bw - 1.0,
        7.0,
        Line::solid(Rgba(255, 255, 255, 50), 1.0),
    );
}

/// Altitude over time: the UCAV's trace coloured by height, the station's height dashed.
fn profile(c: &mut Canvas, env: &Env, trail: &[crate::TrailPoint], top: f32, notes: usize) {
    let settings = env.settings();
    let (x0, w) = (LEFT + 30.0, PANEL_WIDTH as f32 - 2.0 * LEFT - 40.0);
    let bottom_margin = 22.0 + 14.0 * notes.max(1) as f32;
    let h = (PANEL_HEIGHT as f32 - bottom_margin - top - 14.0).max(30.0);
    let y0 = top + 14.0;
    let axes = ProfileAxes {
        x0,
        y0,
        w,
        h,
        t_max: f64::from(settings.max_steps.max(1)),
    };
    c.text(
        LEFT,
        top + 6.0,
        "Altitude profile",
        Face::Bold,
        12.0,
        style::TEXT,
        Align::Left,
    );
    c.text(
        PANEL_WIDTH as f32 - LEFT,
        top + 6.0,
        "km over steps",
        Face::Sans,
        10.5,
        style::TEXT_DIM,
        Align::Right,
    );
    axes.draw_background(c);
    let sy = axes.to_y(env.state().station_map.h);
    c.line(
        (x0, sy),
        (x0 + w, sy),
        Line::dashed(style::DEFENDER.alpha(200), 1.2, 4.0, 3.0),
    );
    axes.draw_trace(c, trail);
    c.text(
        x0,
        y0 + h + 13.0,
        "0",
        Face::Sans,
        10.0,
        style::TEXT_DIM,
        Align::Left,
    );
    c.text(
        x0 + w,
        y0 + h + 13.0,
        &format!("{}", settings.max_steps),
        Face::Sans,
        10.0,
        style::TEXT_DIM,
        Align::Right,
    );
}

/// The plot of the altitude profile: the box `w × h` at `(x0, y0)`, steps 0 … `t_max`
/// across and altitudes `H_MIN` … `H_MAX` up.
struct ProfileAxes {
    x0: f32,
    y0: f32,
    w: f32,
    h: f32,
    t_max: f64,
}

impl ProfileAxes {
    /// The column of step `step` (the right edge from `t_max` on).
    fn to_x(&self, step: u32) -> f32 {
        self.x0 + (f64::from(step) / self.t_max).min(1.0) as f32 * self.w
    }

    /// The row of altitude `alt` km (clamped to the plot).
    fn to_y(&self, alt: f64) -> f32 {
        self.y0 + self.h - ((alt - H_MIN) / (H_MAX - H_MIN)).clamp(0.0, 1.0) as f32 * self.h
    }

    /// The plot's box with the altitude grid lines and their labels, and the altitude
    /// colour ramp beside it as the y axis.
    fn draw_background(&self, c: &mut Canvas) {
        let (x0, y0, w, h) = (self.x0, self.y0, self.w, self.h);
        c.fill_rect(x0, y0, w, h, style::PANEL_BOX);
        for alt in [0.5, 2.0, 4.0, 6.0, 8.0] {
            let y = self.to_y(alt).round() + 0.5;
            c.line(
                (x0, y),
                (x0 + w, y),
                Line::solid(Rgba(255, 255, 255, 22), 1.0),
            );
            c.text(
                x0 - 4.0,
                y + 4.0,
                &format!("{alt}"),
                Face::Sans,
                10.0,
                style::TEXT_DIM,
                Align::Right,
            );
        }
        // The altitude colour ramp as the y axis.
        for i in 0..h as i32 {
            let t = 1.0 - i as f32 / h;
            c.fill_rect(x0 + w + 3.0, y0 + i as f32, 5.0, 1.0, style::ramp(t));
        }
    }

    /// The UCAV's altitude over the `trail`, each segment coloured by its end's height,
    /// and a dot at its last point.
    fn draw_trace(&self, c: &mut Canvas, trail: &[crate::TrailPoint]) {
        if trail.len() >= 2 {
            // Consecutive points at ≤ 1 px apart are merged to keep long episodes cheap.
            let mut last_x = f32::NEG_INFINITY;
            let mut prev: Option<(f32, f32)> = None;
            for (k, t) in trail.iter().enumerate() {
                let p = t.point;
                let (x, y) = (self.to_x(t.step), self.to_y(p.h));
                if let Some(a) = prev {
                    if x - last_x < 1.0 && k + 1 < trail.len() {
                        continue;
                    }
                    c.line(a, (x, y), Line::solid(altitude_colour(p.h), 1.6));
                }
                prev = Some((x, y));
                last_x = x;
            }
        }
        if let Some(t) = trail.last() {
            let h = t.point.h;
            c.fill_circle(self.to_x(t.step), self.to_y(h), 3.0, altitude_colour(h));
        }
    }
}

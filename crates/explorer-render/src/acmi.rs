//! TacView ACMI 2.2 text replays: the standard 3D replay format of the air-combat RL
//! community, written from an episode and parsed back (for the round-trip test and for
//! tools that read replays).
//!
//! ## Coordinates
//! ACMI places objects by longitude, latitude (degrees, relative to the file's
//! `ReferenceLongitude` / `ReferenceLatitude`) and altitude (metres). The game's map
//! coordinates `(x, y, h)` (km; x east, y north, h above the Earth's surface, Eq. 1) are
//! mapped onto a sphere of radius `R_e = 6371 km` around a reference point
//! `(λ₀, φ₀)` ([`GeoReference`], default 0° E, 0° N) by the local equirectangular map
//!
//! - `Δφ = y / R_e` (radians of latitude),
//! - `Δλ = x / (R_e cos φ₀)` (radians of longitude),
//! - altitude `= 1000 · h` metres,
//!
//! which is the game's own geometry read as a sphere: the mission area sits around the
//! point `(0, 0, R_e)` of the geocentric frame, and over the 15 km box the map differs
//! from the great-circle distances by under a millimetre. The inverse map recovers
//! `(x, y, h)`; values are written with 10 decimals of a degree (≈ 0.01 mm) and
//! millimetres of altitude.
//!
//! ## Objects
//! `1` is the UCAV (`Air+FixedWing`, blue, with roll, pitch and yaw: yaw is the compass
//! heading of the velocity, pitch its flight-path angle, roll the bank of a coordinated
//! turn that would produce the planned lateral acceleration), `2` the radar station
//! (`Ground+Static+Building`, red, written once since it does not move). A win is a
//! `Destroyed` event for the station followed by its removal.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;

use explorer_game::geometry::EARTH_RADIUS;
use explorer_game::{Env, MapPoint, Outcome};

use crate::RenderError;

/// The geographic point the map's origin is placed at, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeoReference {
    /// Reference longitude `λ₀`, degrees east.
    pub longitude: f64,
    /// Reference latitude `φ₀`, degrees north (|φ₀| < 89°).
    pub latitude: f64,
}

impl Default for GeoReference {
    /// 0° E, 0° N.
    fn default() -> Self {
        GeoReference {
            longitude: 0.0,
            latitude: 0.0,
        }
    }
}

impl GeoReference {
    /// `(Δλ, Δφ, altitude)` of map point `p`: degrees relative to the reference, metres.
    pub fn to_geo(&self, p: MapPoint) -> (f64, f64, f64) {
        let cos_lat = self.latitude.to_radians().cos();
        (
            (p.x / (EARTH_RADIUS * cos_lat)).to_degrees(),
            (p.y / EARTH_RADIUS).to_degrees(),
            p.h * 1000.0,
        )
    }

    /// The map point of `(Δλ, Δφ, altitude)` (the inverse of [`GeoReference::to_geo`]).
    pub fn to_map(&self, dlon: f64, dlat: f64, alt_m: f64) -> MapPoint {
        let cos_lat = self.latitude.to_radians().cos();
        MapPoint::new(
            dlon.to_radians() * EARTH_RADIUS * cos_lat,
            dlat.to_radians() * EARTH_RADIUS,
            alt_m / 1000.0,
        )
    }
}

/// One recorded step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcmiSample {
    /// Time since the episode began, s (`step · τ`).
    pub time: f64,
    /// The UCAV's map coordinates.
    pub ucav: MapPoint,
    /// Roll, pitch, yaw of the UCAV, degrees.
    pub attitude: [f64; 3],
    /// The station's map coordinates.
    pub station: MapPoint,
    /// The episode's outcome, on its final step.
    pub outcome: Option<Outcome>,
}

/// Collects an episode step by step and writes it as ACMI.
#[derive(Clone, Debug, Default)]
pub struct AcmiRecorder {
    /// Where the map's origin is placed.
    pub reference: GeoReference,
    /// The replay's title.
    pub title: String,
    samples: Vec<(u32, AcmiSample)>,
}

impl AcmiRecorder {
    /// An empty recorder.
    pub fn new(reference: GeoReference, title: impl Into<String>) -> Self {
        AcmiRecorder {
            reference,
            title: title.into(),
            samples: Vec::new(),
        }
    }

    /// The samples recorded so far.
    pub fn samples(&self) -> impl Iterator<Item = &AcmiSample> {
        self.samples.iter().map(|(_, s)| s)
    }

    /// Record `env`'s current state (once per step; a new episode starts a new record).
    pub fn record(&mut self, env: &Env) {
        let s = env.state();
        if let Some(&(last, _)) = self.samples.last() {
            if s.step < last {
                self.samples.clear();
            } else if s.step == last {
                return;
            }
        }
        let v = s.ucav.velocity;
        let dir = if v.length() > 0.0 {
            v.normalize()
        } else {
            s.ucav.axis
        };
        let up = s.ucav.position.normalize();
        let yaw = dir.x.atan2(dir.y).to_degrees().rem_euclid(360.0);
        let pitch = dir.dot(up).clamp(-1.0, 1.0).asin().to_degrees();
        // Bank of a coordinated turn: lateral over vertical specific force.
        let psi = dir.y.atan2(dir.x);
        let right = glam::DVec3::new(psi.sin(), -psi.cos(), 0.0);
        let a_lat = s.planned.dot(right);
        let a_up = s.planned.dot(up) + env.settings().config.params.g;
        let roll = a_lat.atan2(a_up.max(1e-9)).to_degrees().clamp(-85.0, 85.0);
        self.samples.push((
            s.step,
            AcmiSample {
                time: f64::from(s.step) * env.settings().tau,
                ucav: s.ucav_map,
                attitude: [roll, pitch, yaw],
                station: s.station_map,
                outcome: s.outcome,
            },
        ));
    }

    /// The replay as ACMI 2.2 text.
    pub fn to_acmi(&self) -> String {
        let mut out = String::new();
        let r = &self.reference;
        let _ = writeln!(out, "FileType=text/acmi/tacview");
        let _ = writeln!(out, "FileVersion=2.2");
        let _ = writeln!(out, "0,ReferenceTime=2019-01-01T00:00:00Z");
        let _ = writeln!(out, "0,ReferenceLongitude={}", r.longitude);
        let _ = writeln!(out, "0,ReferenceLatitude={}", r.latitude);
        let _ = writeln!(out, "0,DataSource=explorer {}", env!("CARGO_PKG_VERSION"));
        let _ = writeln!(out, "0,Title={}", escape(&self.title));
        let _ = writeln!(
            out,
            "0,Comments={}",
            escape(
                "map (x, y, h) km -> lon/lat offsets x/(Re cos lat0), y/Re rad, altitude 1000 h m, Re = 6371 km"
            )
        );
        for (i, (_, s)) in self.samples.iter().enumerate() {
            let _ = writeln!(out, "#{:.3}", s.time);
            let (lon, lat, alt) = r.to_geo(s.ucav);
            let [roll, pitch, yaw] = s.attitude;
            let _ = write!(
                out,
                "1,T={lon:.10}|{lat:.10}|{alt:.3}|{roll:.2}|{pitch:.2}|{yaw:.2}"
            );
            if i == 0 {
                let _ = write!(
                    out,
                    ",Type=Air+FixedWing,Name=UCAV,Pilot=Explorer,Coalition=Attacker,Color=Blue"
                );
            }
            out.push('\n');
            if i == 0 {
                let (lon, lat, alt) = r.to_geo(s.station);
                let _ = writeln!(
                    out,
                    "2,T={lon:.10}|{lat:.10}|{alt:.3},Type=Ground+Static+Building,Name=Radar station,Coalition=Defender,Color=Red"
                );
            }
            if let Some(outcome) = s.outcome {
                let _ = writeln!(out, "0,Event=Message|1|episode outcome: {outcome}");
                if outcome == Outcome::Win {
                    let _ = writeln!(out, "0,Event=Destroyed|2|");
                    let _ = writeln!(out, "-2");
                }
            }
        }
        out
    }

    /// Write the replay as ACMI 2.2 text.
    pub fn write<W: Write>(&self, mut out: W) -> Result<(), RenderError> {
        out.write_all(self.to_acmi().as_bytes())?;
        Ok(())
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace(',', "\\,")
        .replace('\n', "\\\n")
}

/// An object of a parsed replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AcmiObject {
    /// Its properties as last set (`Name`, `Type`, …), `T` excluded.
    pub properties: BTreeMap<String, String>,
    /// `(time s, map point)` for each `T` update.
    pub track: Vec<(f64, MapPoint)>,
    /// When it was removed from the battlefield, if it was.
    pub removed: Option<f64>,
}

/// A parsed ACMI replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AcmiReplay {
    /// The reference point (from the global object `0`).
    pub reference: GeoReference,
    /// Global properties (`Title`, `ReferenceTime`, …).
    pub global: BTreeMap<String, String>,
    /// `(time s, event text)` for each `Event` line.
    pub events: Vec<(f64, String)>,
    /// Objects by id.
    pub objects: BTreeMap<u64, AcmiObject>,
}

/// Split an ACMI line at unescaped commas, unescaping `\,` and `\\`.
fn split_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => {
                if let Some(n) = chars.next() {
                    fields.last_mut().expect("non-empty").push(n);
                }
            }
            ',' => fields.push(String::new()),
            c => fields.last_mut().expect("non-empty").push(c),
        }
    }
    fields
}

impl AcmiReplay {
    /// Parse ACMI 2.x text (the subset this crate writes plus what TacView's own
    /// exporters commonly use: partial `T` updates, escaped commas, continued lines).
    pub fn parse(text: &str) -> Result<AcmiReplay, RenderError> {
        let mut replay = AcmiReplay::default();
        let mut time = 0.0;
        let mut last_t: BTreeMap<u64, [f64; 3]> = BTreeMap::new();
        let mut saw_type = false;
        for (n, line) in logical_lines(text) {
            let line = line.trim_end_matches('\r');
            if line.is_empty() || line.starts_with("//") {
                continue;
            }
            if let Some(v) = line.strip_prefix("FileType=") {
                if !v.starts_with("text/acmi/tacview") {
                    return Err(acmi_error(n, format!("unknown FileType {v:?}")));
                }
                saw_type = true;
                continue;
            }
            if let Some(v) = line.strip_prefix("FileVersion=") {
                if !v.starts_with('2') {
                    return Err(acmi_error(
                        n,
                        format!("unsupported FileVersion {v:?} (2.x expected)"),
                    ));
                }
                continue;
            }
            if !saw_type {
                return Err(acmi_error(
                    n,
                    "the file must start with FileType=text/acmi/tacview".into(),
                ));
            }
            if let Some(t) = line.strip_prefix('#') {
                time = t
                    .trim()
                    .parse()
                    .map_err(|_| acmi_error(n, format!("bad time frame {t:?}")))?;
                continue;
            }
            if let Some(id) = line.strip_prefix('-') {
                let id = u64::from_str_radix(id.trim(), 16)
                    .map_err(|_| acmi_error(n, format!("bad object id {id:?}")))?;
                replay.objects.entry(id).or_default().removed = Some(time);
                continue;
            }
            replay.object_line(line, n, time, &mut last_t)?;
        }
        if !saw_type {
            return Err(acmi_error(1, "empty file (no FileType header)".into()));
        }
        Ok(replay)
    }

    /// Applies the object line `line` (number `n`) at `time` s: an id and its properties,
    /// the global object `0`'s into [`AcmiReplay::global`], a `T` update onto the object's
    /// track (from its last position `last_t`, which it updates), any other into the
    /// object's properties.
    fn object_line(
        &mut self,
        line: &str,
        n: usize,
        time: f64,
        last_t: &mut BTreeMap<u64, [f64; 3]>,
    ) -> Result<(), RenderError> {
        let fields = split_fields(line);
        let id = u64::from_str_radix(fields[0].trim(), 16)
            .map_err(|_| acmi_error(n, format!("bad object id {:?}", fields[0])))?;
        for field in &fields[1..] {
            let Some((key, value)) = field.split_once('=') else {
                return Err(acmi_error(n, format!("property without '=': {field:?}")));
            };
            if id == 0 {
                self.global_property(key, value, n, time)?;
            } else if key == "T" {
                let prev = last_t.get(&id).copied().unwrap_or([0.0; 3]);
                let t = position_update(prev, value, n)?;
                last_t.insert(id, t);
                let p = self.reference.to_map(t[0], t[1], t[2]);
                self.objects.entry(id).or_default().track.push((time, p));
            } else {
                self.objects
                    .entry(id)
                    .or_default()
                    .properties
                    .insert(key.to_owned(), value.to_owned());
            }
        }
        Ok(())
    }

    /// Sets the global property `key` to `value` (line `n`, at `time` s): the reference
    /// point's longitude and latitude are also read as numbers, and an `Event` is also
    /// added to [`AcmiReplay::events`].
    fn global_property(
        &mut self,
        key: &str,
        value: &str,
        n: usize,
        time: f64,
    ) -> Result<(), RenderError> {
        match key {
            "ReferenceLongitude" | "ReferenceLatitude" => {
                let v: f64 = value
                    .parse()
                    .map_err(|_| acmi_error(n, format!("bad {key} {value:?}")))?;
                if key == "ReferenceLongitude" {
                    self.reference.longitude = v;
                } else {
                    self.reference.latitude = v;
                }
            }
            "Event" => self.events.push((time, value.to_owned())),
            _ => {}
        }
        self.global.insert(key.to_owned(), value.to_owned());
        Ok(())
    }
}

/// The error of line `line` of an ACMI file.
fn acmi_error(line: usize, message: String) -> RenderError {
    RenderError::Acmi { line, message }
}

/// The logical lines of `text` with their first physical line's number: continued lines
/// (a backslash before the newline) are joined, keeping the newline; a byte-order mark is
/// dropped.
fn logical_lines(text: &str) -> Vec<(usize, String)> {
    // Join continued lines (a backslash before the newline).
    let mut logical: Vec<(usize, String)> = Vec::new();
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in text.lines().enumerate() {
        let raw = raw.trim_start_matches('\u{feff}');
        let (n, mut acc) = pending.take().unwrap_or((i + 1, String::new()));
        if let Some(stripped) = raw.strip_suffix('\\')
            && !stripped.ends_with('\\')
        {
            acc.push_str(stripped);
            acc.push('\n');
            pending = Some((n, acc));
            continue;
        }
        acc.push_str(raw);
        logical.push((n, acc));
    }
    if let Some(p) = pending {
        logical.push(p);
    }
    logical
}

/// The position `(longitude, latitude, altitude)` after the `T` update `value` of line `n`:
/// 3, 5, 6 or 9 `|`-separated fields, the first three the position, where an empty one
/// keeps the coordinate of `prev`.
fn position_update(prev: [f64; 3], value: &str, n: usize) -> Result<[f64; 3], RenderError> {
    let parts: Vec<&str> = value.split('|').collect();
    if !matches!(parts.len(), 3 | 5 | 6 | 9) {
        return Err(acmi_error(
            n,
            format!("T has {} fields (3, 5, 6 or 9 expected)", parts.len()),
        ));
    }
    let mut t = prev;
    for k in 0..3 {
        if !parts[k].is_empty() {
            t[k] = parts[k]
                .parse()
                .map_err(|_| acmi_error(n, format!("bad coordinate {:?}", parts[k])))?;
        }
    }
    Ok(t)
}

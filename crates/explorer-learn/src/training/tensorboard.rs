//! TensorBoard event files of a run folder (`tb/events.out.tfevents.0.explorer`), so that
//! `tensorboard --logdir runs` shows our runs beside Stable-Baselines3's.
//!
//! The file is TFRecord frames (`u64` length, masked CRC-32C of the length, the serialized
//! `Event` protobuf, masked CRC-32C of the data); the first event holds `file_version:
//! "brain.Event:2"`, each further one a scalar summary. The two protobuf messages used
//! (`Event { wall_time = 1, step = 2, file_version = 3, summary = 5 }`, `Summary { value = 1 }`,
//! `Value { tag = 1, simple_value = 2 }`) are encoded by hand: a protobuf crate and its code
//! generator would be most of the dependency for four fields.
//!
//! [`write_run_events`] rebuilds the file from the run's `metrics.csv` and `validation.csv`
//! and replaces it atomically, so it is valid after a kill and a resumed run continues the
//! same curves, without duplicate or missing steps. The x-axis is environment steps
//! (SB3's `num_timesteps`); SB3's tag names where the quantity is the same.

use crate::LearnError;
use crate::training::run_folder::{METRICS_FILE, write_atomic};
use std::path::{Path, PathBuf};

/// The folder of a run's event file.
pub const TB_DIR: &str = "tb";
/// The event file's name inside [`TB_DIR`] (TensorBoard reads any `events.out.tfevents.*`).
pub const EVENTS_FILE: &str = "events.out.tfevents.0.explorer";
/// Episodes per logged point (and the window of the `rollout/*` means: SB3 averages its
/// last 100 episodes).
const EVERY: usize = 10;
const WINDOW: usize = 100;

/// What the curves read of one `metrics.csv` row.
struct Row {
    steps: f64,
    ret: f64,
    win: f64,
    total_steps: u64,
    critic_loss: f64,
    actor_loss: f64,
    wall_s: f64,
    /// Whether the learner had made an update by the row's end (its `train/*` values are
    /// only written from then on).
    updated: bool,
    /// The columns of [`DIAGNOSTICS`] the file has (`None` in a file written before them).
    diagnostics: [Option<f64>; DIAGNOSTICS.len()],
}

/// The learner's diagnostic columns of `metrics.csv`, their tags, and the sign of the value
/// logged: SB3's names where the quantity is the same (`train/entropy_loss` is its negated
/// entropy), ours for the rest. A tag is written only for a run where the column is not all
/// zero (PPO (CLIP) has no β, DDPG no entropy).
const DIAGNOSTICS: [(&str, &str, f64); 5] = [
    ("entropy", "train/entropy_loss", -1.0),
    ("approx_kl", "train/approx_kl", 1.0),
    ("clip_fraction", "train/clip_fraction", 1.0),
    ("alpha", "train/alpha", 1.0),
    ("q_mean", "train/q_mean", 1.0),
];

/// The rows of a `metrics.csv` text, by its header's column names; a row that does not parse
/// (the last one, cut by a kill) ends the list.
fn parse_rows(text: &str) -> Vec<Row> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name);
    let cols = [
        "steps",
        "return",
        "outcome",
        "total_steps",
        "critic_loss",
        "actor_loss",
        "wall_s",
        "updates",
    ]
    .map(col);
    let Some([steps, ret, outcome, total, critic, actor, wall, updates]) = cols
        .iter()
        .copied()
        .collect::<Option<Vec<usize>>>()
        .map(|v| {
            let mut a = [0; 8];
            a.copy_from_slice(&v);
            a
        })
    else {
        return Vec::new();
    };
    let optional = DIAGNOSTICS.map(|(name, _, _)| col(name));
    let mut rows = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| f.get(k).and_then(|v| v.parse::<f64>().ok());
        let (Some(s), Some(r), Some(t), Some(c), Some(a), Some(w), Some(o), Some(u)) = (
            num(steps),
            num(ret),
            f.get(total).and_then(|v| v.parse::<u64>().ok()),
            num(critic),
            num(actor),
            num(wall),
            f.get(outcome),
            num(updates),
        ) else {
            break;
        };
        rows.push(Row {
            steps: s,
            ret: r,
            win: f64::from(u8::from(*o == "win")),
            total_steps: t,
            critic_loss: c,
            actor_loss: a,
            wall_s: w,
            updated: u > 0.0,
            diagnostics: optional.map(|k| k.and_then(num)),
        });
    }
    rows
}

/// One scalar at an environment step.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    /// The tag, e.g. `rollout/ep_rew_mean`.
    pub tag: String,
    /// Environment steps.
    pub step: u64,
    /// Seconds since the epoch (the run's own wall clock is used; see [`write_run_events`]).
    pub wall_time: f64,
    /// The value.
    pub value: f32,
}

/// TFRecord's masked CRC-32C.
fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// A protobuf varint.
fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field (`wire type 2`).
fn bytes_field(field: u32, bytes: &[u8], out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | 2), out);
    varint(bytes.len() as u64, out);
    out.extend_from_slice(bytes);
}

/// An `Event` with `wall_time`, `step` and either `file_version` or one scalar `summary`.
fn event(wall_time: f64, step: u64, body: Result<&str, (&str, f32)>) -> Vec<u8> {
    let mut e = Vec::new();
    e.push(1 << 3 | 1); // wall_time: double
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(2 << 3); // step: int64
    varint(step, &mut e);
    match body {
        Ok(version) => bytes_field(3, version.as_bytes(), &mut e),
        Err((tag, value)) => {
            let mut v = Vec::new();
            bytes_field(1, tag.as_bytes(), &mut v);
            v.push(2 << 3 | 5); // simple_value: float
            v.extend_from_slice(&value.to_le_bytes());
            let mut summary = Vec::new();
            bytes_field(1, &v, &mut summary);
            bytes_field(5, &summary, &mut e);
        }
    }
    e
}

/// Appends one TFRecord frame holding `data`.
fn record(data: &[u8], out: &mut Vec<u8>) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

/// The bytes of an event file holding `scalars` (after the version record).
pub fn encode(scalars: &[Scalar], start_time: f64) -> Vec<u8> {
    let mut out = Vec::new();
    record(&event(start_time, 0, Ok("brain.Event:2")), &mut out);
    for s in scalars {
        record(
            &event(s.wall_time, s.step, Err((&s.tag, s.value))),
            &mut out,
        );
    }
    out
}

/// One protobuf field: its number, its wire type and its value's bytes ([`fields`]).
type Field<'a> = (u64, u8, &'a [u8]);

/// A protobuf message's fields: `(field number, wire type, value)`, where the value is the
/// payload of a length-delimited field (wire type 2) or the little-endian bytes of a fixed
/// one (wire types 1 and 5) or a varint's bytes (wire type 0, decoded by [`read_varint`]).
fn fields(mut bytes: &[u8]) -> Result<Vec<Field<'_>>, String> {
    let mut out = Vec::new();
    while !bytes.is_empty() {
        let key = read_varint(&mut bytes)?;
        let (field, wire) = (key >> 3, (key & 7) as u8);
        let value = match wire {
            0 => {
                let start = bytes;
                read_varint(&mut bytes)?;
                &start[..start.len() - bytes.len()]
            }
            1 => take(&mut bytes, 8, field)?,
            2 => {
                let n = read_varint(&mut bytes)? as usize;
                take(&mut bytes, n, field)?
            }
            5 => take(&mut bytes, 4, field)?,
            other => return Err(format!("field {field} has the unknown wire type {other}")),
        };
        out.push((field, wire, value));
    }
    Ok(out)
}

/// Takes `n` bytes off the front of `bytes` (the value of field `field`).
fn take<'a>(bytes: &mut &'a [u8], n: usize, field: u64) -> Result<&'a [u8], String> {
    if bytes.len() < n {
        return Err(format!("field {field} runs past its message"));
    }
    let (head, tail) = bytes.split_at(n);
    *bytes = tail;
    Ok(head)
}

/// Reads one protobuf varint off the front of `bytes`.
fn read_varint(bytes: &mut &[u8]) -> Result<u64, String> {
    let mut v = 0u64;
    for (i, &b) in bytes.iter().enumerate().take(10) {
        v |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            *bytes = &bytes[i + 1..];
            return Ok(v);
        }
    }
    Err("a varint runs past its message".into())
}

/// The scalar summaries (`simple_value`) of one event file's bytes, written by us, by
/// Stable-Baselines3 (PyTorch's `SummaryWriter`) or by TensorFlow. A frame cut short at the
/// end (a writer killed mid-record) ends the list, as it does for TensorBoard; a frame whose
/// CRC does not match is an error naming its offset. Tensor-valued summaries (images,
/// histograms, TF2's tensor scalars) are skipped.
pub fn decode(bytes: &[u8]) -> Result<Vec<Scalar>, String> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 12 <= bytes.len() {
        let len_bytes = &bytes[at..at + 8];
        let crc = |b: &[u8]| u32::from_le_bytes(b.try_into().expect("4 bytes"));
        if crc(&bytes[at + 8..at + 12]) != masked_crc(len_bytes) {
            return Err(format!("the record at byte {at} has a bad length CRC"));
        }
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes")) as usize;
        let Some(end) = (at + 12).checked_add(len).filter(|e| e + 4 <= bytes.len()) else {
            break;
        };
        let data = &bytes[at + 12..end];
        if crc(&bytes[end..end + 4]) != masked_crc(data) {
            return Err(format!("the record at byte {at} has a bad data CRC"));
        }
        let (mut wall_time, mut step, mut summary) = (0.0, 0, None);
        for (field, wire, value) in fields(data)? {
            match (field, wire) {
                (1, 1) => wall_time = f64::from_le_bytes(value.try_into().expect("8 bytes")),
                (2, 0) => step = read_varint(&mut &value[..])?,
                (5, 2) => summary = Some(value),
                _ => {}
            }
        }
        for (field, _, value) in fields(summary.unwrap_or_default())? {
            if field != 1 {
                continue;
            }
            let (mut tag, mut simple) = (None, None);
            for (f, wire, v) in fields(value)? {
                match (f, wire) {
                    (1, 2) => tag = Some(String::from_utf8_lossy(v).into_owned()),
                    (2, 5) => simple = Some(f32::from_le_bytes(v.try_into().expect("4 bytes"))),
                    _ => {}
                }
            }
            if let (Some(tag), Some(value)) = (tag, simple) {
                out.push(Scalar {
                    tag,
                    step,
                    wall_time,
                    value,
                });
            }
        }
        at = end + 4;
    }
    Ok(out)
}

/// The scalars of every event file (`events.out.tfevents.*`) in `dir` and in its direct
/// subfolders (SB3 writes `DIR/PPO_1/events…`), in the order of their paths. `None` when
/// there is no event file.
pub fn read_event_dir(dir: &Path) -> Result<Option<Vec<Scalar>>, LearnError> {
    /// The event files directly in `d`, and (with `below`) those one folder down.
    fn event_files(d: &Path, below: bool, files: &mut Vec<PathBuf>) -> Result<(), LearnError> {
        for e in std::fs::read_dir(d).map_err(|e| LearnError::io(d, e))? {
            let path = e.map_err(|e| LearnError::io(d, e))?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if path.is_dir() {
                if below {
                    event_files(&path, false, files)?;
                }
            } else if name.starts_with("events.out.tfevents.") {
                files.push(path);
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    event_files(dir, true, &mut files)?;
    if files.is_empty() {
        return Ok(None);
    }
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let bytes = std::fs::read(&f).map_err(|e| LearnError::io(&f, e))?;
        let scalars = decode(&bytes).map_err(|what| {
            LearnError::io(
                &f,
                std::io::Error::new(std::io::ErrorKind::InvalidData, what),
            )
        })?;
        out.extend(scalars);
    }
    Ok(Some(out))
}

/// The scalars of a run folder: every `EVERY` episodes the means of the last `WINDOW`
/// episodes (`rollout/ep_rew_mean`, `rollout/ep_len_mean`, `rollout/win_rate`), the
/// learner's losses and diagnostics of the episode (`train/critic_loss`,
/// `train/actor_loss`, and those of `DIAGNOSTICS` the learner has), the rate
/// (`time/fps`), and every validation's win rate (`eval/win_rate`, `eval/mean_steps`).
pub fn run_scalars(run_dir: &Path, start_time: f64) -> Result<Vec<Scalar>, LearnError> {
    let path = run_dir.join(METRICS_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    let rows = parse_rows(&text);
    let mut out = Vec::new();
    let push = |out: &mut Vec<Scalar>, tag: &str, step: u64, wall_s: f64, value: f64| {
        if value.is_finite() {
            out.push(Scalar {
                tag: tag.to_string(),
                step,
                wall_time: start_time + wall_s,
                value: value as f32,
            });
        }
    };
    let logged: Vec<bool> = (0..DIAGNOSTICS.len())
        .map(|k| {
            rows.iter()
                .any(|r| r.diagnostics[k].is_some_and(|v| v != 0.0))
        })
        .collect();
    for (i, row) in rows.iter().enumerate() {
        if (i + 1) % EVERY != 0 && i + 1 != rows.len() {
            continue;
        }
        let window = &rows[(i + 1).saturating_sub(WINDOW)..=i];
        let mean = |f: fn(&Row) -> f64| window.iter().map(f).sum::<f64>() / window.len() as f64;
        let (step, wall) = (row.total_steps, row.wall_s);
        push(&mut out, "rollout/ep_rew_mean", step, wall, mean(|r| r.ret));
        push(
            &mut out,
            "rollout/ep_len_mean",
            step,
            wall,
            mean(|r| r.steps),
        );
        push(&mut out, "rollout/win_rate", step, wall, mean(|r| r.win));
        if row.updated {
            push(&mut out, "train/critic_loss", step, wall, row.critic_loss);
            push(&mut out, "train/actor_loss", step, wall, row.actor_loss);
            for (k, &(_, tag, sign)) in DIAGNOSTICS.iter().enumerate() {
                if let (true, Some(v)) = (logged[k], row.diagnostics[k]) {
                    push(&mut out, tag, step, wall, sign * v);
                }
            }
        }
        if wall > 0.0 {
            push(&mut out, "time/fps", step, wall, step as f64 / wall);
        }
    }
    // Validation rows: `episode,games,wr,tr,mean_steps,…`, at the step of their episode.
    if let Ok(text) =
        std::fs::read_to_string(run_dir.join(crate::training::session::VALIDATION_FILE))
    {
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
            let (Some(episode), Some(wr), Some(steps)) = (num(0), num(2), num(4)) else {
                continue;
            };
            let Some(row) = rows.get((episode as usize).wrapping_sub(1)) else {
                continue;
            };
            push(&mut out, "eval/win_rate", row.total_steps, row.wall_s, wr);
            push(
                &mut out,
                "eval/mean_steps",
                row.total_steps,
                row.wall_s,
                steps,
            );
        }
    }
    Ok(out)
}

/// The wall time (seconds since the epoch) of the step 0 of the run in `run_dir`: now, less
/// the time its `metrics.csv` says it has already trained (0 for a fresh run), so that a
/// resumed run's events continue its first session's clock.
pub fn run_start_time(run_dir: &Path) -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
        - crate::training::run_folder::last_wall_s(&run_dir.join(METRICS_FILE))
}

/// Rebuilds the run folder's event file ([`TB_DIR`]/[`EVENTS_FILE`]) from its files,
/// atomically. `start_time` (seconds since the epoch) is the wall time of step 0.
pub fn write_run_events(run_dir: &Path, start_time: f64) -> Result<(), LearnError> {
    let scalars = run_scalars(run_dir, start_time)?;
    let dir = run_dir.join(TB_DIR);
    std::fs::create_dir_all(&dir).map_err(|e| LearnError::io(&dir, e))?;
    write_atomic(&dir.join(EVENTS_FILE), &encode(&scalars, start_time))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What `encode` writes `decode` reads back, a cut last frame ends the list, and a
    /// flipped byte is refused.
    #[test]
    fn decode_reads_back_encode() {
        let scalars: Vec<Scalar> = (0..5)
            .map(|i| Scalar {
                tag: format!("rollout/t{i}"),
                step: 1 << (7 * i),
                wall_time: 10.0 + f64::from(i),
                value: -1.5 * i as f32,
            })
            .collect();
        let bytes = encode(&scalars, 1.0);
        assert_eq!(decode(&bytes).unwrap(), scalars);
        assert_eq!(decode(&bytes[..bytes.len() - 3]).unwrap(), scalars[..4]);
        let mut bad = bytes.clone();
        let n = bad.len();
        bad[n - 6] ^= 1;
        assert!(decode(&bad).unwrap_err().contains("bad data CRC"));
    }

    #[test]
    fn records_are_framed_with_masked_crcs() {
        // TFRecord's masked CRC of the empty string and a known value of CRC-32C.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        let bytes = encode(
            &[Scalar {
                tag: "a/b".into(),
                step: 300,
                wall_time: 2.0,
                value: 0.5,
            }],
            1.0,
        );
        // Two frames, each: length, its CRC, the data, its CRC.
        let mut at = 0;
        let mut frames = 0;
        while at < bytes.len() {
            let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
            let len_crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
            assert_eq!(len_crc, masked_crc(&bytes[at..at + 8]));
            let data = &bytes[at + 12..at + 12 + len];
            let crc = u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap());
            assert_eq!(crc, masked_crc(data));
            at += 16 + len;
            frames += 1;
        }
        assert_eq!(frames, 2);
        // The scalar's tag and value are in the second event.
        assert!(bytes.windows(3).any(|w| w == b"a/b"));
        assert!(bytes.windows(4).any(|w| w == 0.5f32.to_le_bytes()));
    }
}

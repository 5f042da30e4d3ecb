//! Recorded runs (issue 14): the fingerprint of a run folder — every column of `metrics.csv`
//! and `validation.csv` but the wall times, and a hash of every tensor of the final
//! checkpoint and of the kept policy — compared with one written before the learners' loops
//! were redesigned. A redesign that keeps behaviour keeps every line.
//!
//! `EXPLORER_BLESS=1 cargo test --release --test NAME` rewrites the records (only for a
//! change of behaviour that is meant, said in the commit). Every product runs in one
//! summation order whatever kernel the CPU selects (`explorer_nn::matmul`), so one
//! record, `tests/golden/{name}.txt`, holds on every machine, and a missing record fails.

#![allow(dead_code)]

use explorer_learn::training::checkpoint::{self, TensorMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The folder of the recorded fingerprints.
pub fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// FNV-1a over the bits of `data`.
fn hash(data: &[f32]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in data {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// The learner's diagnostic columns of `metrics.csv` added after the records were made
/// (issue 25): read off the same updates that the recorded columns and tensors pin down,
/// so the records leave them out.
const DIAGNOSTICS: [&str; 4] = ["entropy", "approx_kl", "clip_fraction", "q_mean"];

/// A CSV without the columns named in `drop`.
fn csv_without(text: &str, drop: &[&str]) -> String {
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return String::new();
    };
    let keep: Vec<bool> = header.split(',').map(|c| !drop.contains(&c)).collect();
    let pick = |l: &str| {
        l.split(',')
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(f, _)| f)
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut out = pick(header) + "\n";
    for l in lines {
        out.push_str(&pick(l));
        out.push('\n');
    }
    out
}

/// Appends the fingerprint of the file or checkpoint folder `rel` under `root`.
fn add(out: &mut String, root: &Path, rel: &str) {
    let p = root.join(rel);
    if rel.ends_with(".csv") {
        let Ok(text) = std::fs::read_to_string(&p) else {
            return;
        };
        let _ = writeln!(out, "== {rel}");
        out.push_str(&csv_without(
            &text,
            &[
                "wall_s",
                "eval_s",
                DIAGNOSTICS[0],
                DIAGNOSTICS[1],
                DIAGNOSTICS[2],
                DIAGNOSTICS[3],
            ],
        ));
    } else if let Some(found) = checkpoint::find_checkpoint(&p) {
        let _ = writeln!(out, "== {rel}");
        let t = TensorMap::load(&found.join(checkpoint::TENSORS_FILE)).expect("tensors load");
        for (name, (shape, data)) in &t.tensors {
            let _ = writeln!(out, "{name} {shape:?} {:016x}", hash(data));
        }
    }
}

/// The fingerprint of a run folder of `explorer train` (or an experiment cell's `run/`).
pub fn run_fingerprint(run: &Path) -> String {
    let mut out = String::new();
    for rel in ["metrics.csv", "validation.csv", "checkpoint", "policy"] {
        add(&mut out, run, rel);
    }
    out
}

/// The fingerprint of an experiment folder: every cell's `episodes.csv` and learner run.
pub fn experiment_fingerprint(dir: &Path) -> String {
    let mut cells: Vec<PathBuf> = std::fs::read_dir(dir.join("cells"))
        .expect("cells/")
        .map(|e| e.expect("entry").path())
        .collect();
    cells.sort();
    let mut out = String::new();
    for cell in cells {
        let name = cell.file_name().unwrap().to_string_lossy().to_string();
        let _ = writeln!(out, "#### {name}");
        add(&mut out, &cell, "episodes.csv");
        let run = run_fingerprint(&cell.join("run"));
        out.push_str(&run);
    }
    out
}

/// Compares `got` with the record `tests/golden/{name}.txt` (or records it with
/// `EXPLORER_BLESS=1`), naming the first line that differs.
pub fn check(name: &str, got: &str) {
    let path = golden_dir().join(format!("{name}.txt"));
    if std::env::var_os("EXPLORER_BLESS").is_some() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&path, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "no record {} ({e}); make it with EXPLORER_BLESS=1",
            path.display()
        )
    });
    if got != want {
        let (i, (g, w)) = got
            .lines()
            .zip(want.lines())
            .enumerate()
            .find(|(_, (g, w))| g != w)
            .unwrap_or((
                got.lines().count().min(want.lines().count()),
                ("<end>", "<end>"),
            ));
        panic!(
            "{} differs from this run at line {}:\n  recorded: {w}\n  now:      {g}",
            path.display(),
            i + 1
        );
    }
}

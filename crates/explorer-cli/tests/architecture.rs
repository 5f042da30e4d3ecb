//! ARCHITECTURE.md against the code: its crate diagram and dependency table must be what the
//! crates' `Cargo.toml` files say, and every dependency must point to a row below its crate
//! (issue 26: "ARCHITECTURE.md's diagram checked against the code").

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The `explorer-*` crates a `Cargo.toml` section (`[dependencies]` or `[dev-dependencies]`)
/// names, without the prefix (`game`, `nn`, …).
fn our_deps(manifest: &str, section: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut inside = false;
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            inside = line == section;
        } else if inside && let Some(rest) = line.strip_prefix("explorer-") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric())
                .collect();
            out.insert(name);
        }
    }
    out
}

/// The crates of the workspace (folders under `crates/` with a `Cargo.toml`), short names.
fn crates() -> BTreeSet<String> {
    std::fs::read_dir(root().join("crates"))
        .unwrap()
        .filter_map(|e| {
            let path = e.unwrap().path();
            let name = path
                .file_name()?
                .to_str()?
                .strip_prefix("explorer-")?
                .to_string();
            path.join("Cargo.toml").is_file().then_some(name)
        })
        .collect()
}

/// ARCHITECTURE.md's table: crate → (dependencies, test-only dependencies), read from rows
/// like ``| `explorer-cli` | protocol, grid (and nn, for its tests) |``.
fn table(doc: &str) -> BTreeMap<String, (BTreeSet<String>, BTreeSet<String>)> {
    let mut out = BTreeMap::new();
    for line in doc.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let Some(name) = cells
            .get(1)
            .and_then(|c| c.strip_prefix("`explorer-"))
            .and_then(|c| c.split('`').next())
        else {
            continue;
        };
        let deps = cells.get(2).copied().unwrap_or("");
        let (normal, tests) = match deps.split_once("(and ") {
            Some((n, t)) => (n, t.split(',').next().unwrap_or("")),
            None => (deps, ""),
        };
        let words = |s: &str| -> BTreeSet<String> {
            s.split(',')
                .map(|w| w.trim().to_string())
                .filter(|w| !w.is_empty() && w != "—")
                .collect()
        };
        out.insert(name.to_string(), (words(normal), words(tests)));
    }
    out
}

/// ARCHITECTURE.md's diagram: crate → its row, counted from the bottom (foundations = 0).
fn rows(doc: &str) -> BTreeMap<String, usize> {
    let start = doc.find("```\n front ends").expect("the crate diagram");
    let block = &doc[start + 4..];
    let block = &block[..block.find("```").unwrap()];
    let lines: Vec<&str> = block.lines().collect();
    let mut out = BTreeMap::new();
    for (i, line) in lines.iter().enumerate() {
        for word in line.split_whitespace() {
            if let Some(name) = word.strip_prefix("explorer-") {
                out.insert(name.to_string(), lines.len() - 1 - i);
            }
        }
    }
    out
}

#[test]
fn architecture_md_matches_the_crates_manifests() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let table = table(&doc);
    let rows = rows(&doc);
    let crates = crates();
    assert_eq!(
        table.keys().cloned().collect::<BTreeSet<_>>(),
        crates,
        "the dependency table names every crate"
    );
    assert_eq!(
        rows.keys().cloned().collect::<BTreeSet<_>>(),
        crates,
        "the diagram names every crate"
    );
    for name in &crates {
        let manifest =
            std::fs::read_to_string(root().join(format!("crates/explorer-{name}/Cargo.toml")))
                .unwrap();
        let deps = our_deps(&manifest, "[dependencies]");
        let tests: BTreeSet<String> = our_deps(&manifest, "[dev-dependencies]")
            .difference(&deps)
            .cloned()
            .collect();
        let (doc_deps, doc_tests) = &table[name];
        assert_eq!(
            &deps, doc_deps,
            "explorer-{name}'s dependencies in the table"
        );
        assert_eq!(
            &tests, doc_tests,
            "explorer-{name}'s test-only dependencies"
        );
        for d in &deps {
            assert!(
                rows[d] < rows[name],
                "explorer-{name} depends on explorer-{d}, which is not in a row below it"
            );
        }
    }
}

/// The longest a function outside tests may be (issue 26: "no function over 80 lines").
const MOST_LINES: usize = 80;

/// `(file:line, name, lines)` of every non-test function of `text` longer than
/// [`MOST_LINES`], counted from its `fn` line to the closing brace at the same indent. The
/// file's `#[cfg(test)]` module (at its end, as in every file here) is not read.
fn long_functions(file: &str, text: &str) -> Vec<(String, String, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let end = lines
        .iter()
        .position(|l| l.starts_with("#[cfg(test)]"))
        .unwrap_or(lines.len());
    let mut out = Vec::new();
    for i in 0..end {
        let line = lines[i];
        let body = line.trim_start();
        let indent = line.len() - body.len();
        let words: Vec<&str> = body.split_whitespace().collect();
        let Some(at) = words.iter().position(|w| *w == "fn") else {
            continue;
        };
        let qualifiers = [
            "pub",
            "pub(crate)",
            "pub(super)",
            "const",
            "unsafe",
            "async",
        ];
        if !words[..at].iter().all(|w| qualifiers.contains(w)) {
            continue;
        }
        let name: String = words
            .get(at + 1)
            .map(|w| {
                w.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect()
            })
            .unwrap_or_default();
        let Some(open) = (i..end).find(|&j| {
            let t = lines[j].trim_end();
            t.ends_with('{') || t.ends_with(';')
        }) else {
            continue;
        };
        if lines[open].trim_end().ends_with(';') {
            continue;
        }
        let close = (open + 1..end).find(|&k| {
            let l = lines[k];
            l.len() - l.trim_start().len() == indent && l.trim_start().starts_with('}')
        });
        let n = close.unwrap_or(end) - i + 1;
        if n > MOST_LINES {
            out.push((format!("{file}:{}", i + 1), name, n));
        }
    }
    out
}

/// Every `.rs` file under `dir`, recursively, but test and bench folders.
fn sources(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            if !["tests", "benches", "target"].contains(&name.as_str()) {
                sources(&path, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_function_outside_tests_is_longer_than_80_lines() {
    let mut files = Vec::new();
    sources(&root().join("crates"), &mut files);
    files.sort();
    let long: Vec<String> = files
        .iter()
        .flat_map(|f| {
            let text = std::fs::read_to_string(f).unwrap();
            let shown = f.strip_prefix(root()).unwrap_or(f).display().to_string();
            long_functions(&shown, &text)
        })
        .map(|(at, name, n)| format!("{at} {name} ({n} lines)"))
        .collect();
    assert!(
        long.is_empty(),
        "split these into named steps:\n{}",
        long.join("\n")
    );
    // The checker finds a long function where there is one.
    let body = "    x += 1;\n".repeat(MOST_LINES);
    let found = long_functions("t.rs", &format!("fn long() {{\n{body}}}\n"));
    assert_eq!(found.len(), 1, "{found:?}");
}

//! A learner's settings as a user meets them (`explorer settings`, a wrong `--set`): each
//! name, its type and range, a one-line doc and its value in a preset. All of it is read
//! from the settings struct itself, through its JSON Schema ([`LearnerEntry::schema`]): the
//! doc comments, the field types and the ranges declared beside the fields, which a test
//! holds to what the settings' checks refuse.
//!
//! [`LearnerEntry::schema`]: crate::registry::LearnerEntry::schema

use crate::preset::{AlgoConfig, Preset};
use crate::registry::Algo;
use serde_json::Value;

/// One setting of a learner.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    /// Its name in `--set NAME=VALUE` and in `config.json`'s `learn` object.
    pub name: String,
    /// Its type, with its range where one is declared (`number in (0, 1]`).
    pub kind: String,
    /// The first sentence of its doc comment.
    pub doc: String,
    /// Its value in the preset asked for.
    pub value: Value,
    /// Its declared range.
    pub bounds: Bounds,
}

/// A declared bound: the value, and whether the value itself lies outside.
pub type Bound = (f64, bool);

/// A setting's declared range (`None`: unbounded on that side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// The lower bound.
    pub lower: Option<Bound>,
    /// The upper bound.
    pub upper: Option<Bound>,
}

/// Every setting of `algo`, by name, with its value in `preset`.
pub fn settings(algo: Algo, preset: Preset) -> Vec<Setting> {
    let schema = serde_json::to_value((crate::registry::entry(algo).schema)())
        .expect("a JSON Schema is JSON");
    let values = serde_json::to_value(AlgoConfig::preset(algo, preset)).expect("settings are JSON");
    let empty = serde_json::Map::new();
    let props = schema["properties"].as_object().unwrap_or(&empty);
    let mut out: Vec<Setting> = props
        .iter()
        .map(|(name, p)| Setting {
            name: name.clone(),
            kind: kind(p, &schema),
            doc: first_sentence(p["description"].as_str().unwrap_or("")),
            value: values[name].clone(),
            bounds: bounds(p),
        })
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// The settings as a table for the terminal: name, type, value, doc.
pub fn table(algo: Algo, preset: Preset) -> String {
    let rows: Vec<[String; 4]> = settings(algo, preset)
        .into_iter()
        .map(|s| [s.name, s.kind, s.value.to_string(), s.doc])
        .collect();
    let head = ["setting", "type", "value", "what it does"].map(String::from);
    let width = |c: usize| {
        rows.iter()
            .chain([&head])
            .map(|r| r[c].chars().count())
            .max()
            .unwrap_or(0)
    };
    let (w0, w1, w2) = (width(0), width(1), width(2));
    let line = |r: &[String; 4]| {
        format!(
            "{:w0$}  {:w1$}  {:w2$}  {}\n",
            r[0],
            r[1],
            r[2],
            r[3],
            w0 = w0,
            w1 = w1,
            w2 = w2
        )
    };
    std::iter::once(&head).chain(&rows).map(line).collect()
}

/// A property's type in words, its range appended.
fn kind(p: &Value, root: &Value) -> String {
    let base = base_kind(p, root);
    match bounds(p) {
        Bounds {
            lower: None,
            upper: None,
        } => base,
        b => format!("{base} {}", range_text(b.lower, b.upper)),
    }
}

/// The type of `p` without its range.
fn base_kind(p: &Value, root: &Value) -> String {
    if let Some(r) = p["$ref"].as_str() {
        let name = r.rsplit('/').next().unwrap_or(r);
        return base_kind(&root["$defs"][name], root);
    }
    if let Some(alts) = p["anyOf"].as_array().or_else(|| p["oneOf"].as_array()) {
        let nullable = alts.iter().any(|a| a["type"] == "null");
        let kinds: Vec<String> = alts
            .iter()
            .filter(|a| a["type"] != "null")
            .map(|a| base_kind(a, root))
            .collect();
        let joined = kinds.join(" | ");
        return if nullable {
            format!("{joined} or null")
        } else {
            joined
        };
    }
    if let Some(c) = p.get("const") {
        return c.to_string();
    }
    if let Some(values) = p["enum"].as_array() {
        return values
            .iter()
            .map(Value::to_string)
            .collect::<Vec<_>>()
            .join(" | ");
    }
    if let Some(kind) = p["properties"]["kind"].get("const") {
        return format!("{{\"kind\": {kind}, …}}");
    }
    let types: Vec<&str> = match &p["type"] {
        Value::String(t) => vec![t.as_str()],
        Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
        _ => Vec::new(),
    };
    let nullable = types.contains(&"null");
    let named: Vec<String> = types
        .iter()
        .filter(|t| **t != "null")
        .map(|t| match *t {
            "array" => format!("list of {}", base_kind(&p["items"], root)),
            "boolean" => "bool".to_string(),
            other => other.to_string(),
        })
        .collect();
    let joined = named.join(" | ");
    if nullable {
        format!("{joined} or null")
    } else {
        joined
    }
}

/// The declared bounds of a property; the `minimum: 0` of every unsigned integer is left
/// out (the type says it).
fn bounds(p: &Value) -> Bounds {
    let unsigned = p["format"].as_str().is_some_and(|f| f.starts_with('u'));
    let lo = match (p["exclusiveMinimum"].as_f64(), p["minimum"].as_f64()) {
        (Some(x), _) => Some((x, true)),
        (None, Some(x)) if !(unsigned && x == 0.0) => Some((x, false)),
        _ => None,
    };
    let hi = match (p["exclusiveMaximum"].as_f64(), p["maximum"].as_f64()) {
        (Some(x), _) => Some((x, true)),
        (None, Some(x)) => Some((x, false)),
        _ => None,
    };
    Bounds {
        lower: lo,
        upper: hi,
    }
}

/// `in [a, b]`, `in (a, b)`, `≥ a`, `> a`, `≤ b`, `< b`.
fn range_text(lo: Option<Bound>, hi: Option<Bound>) -> String {
    match (lo, hi) {
        (Some((a, ea)), Some((b, eb))) => format!(
            "in {}{a}, {b}{}",
            if ea { '(' } else { '[' },
            if eb { ')' } else { ']' }
        ),
        (Some((a, true)), None) => format!("> {a}"),
        (Some((a, false)), None) => format!("≥ {a}"),
        (None, Some((b, true))) => format!("< {b}"),
        (None, Some((b, false))) => format!("≤ {b}"),
        (None, None) => String::new(),
    }
}

/// The first sentence of a doc comment, its lines joined.
fn first_sentence(doc: &str) -> String {
    // Rustdoc's links read as plain code here: "[`ReturnNorm`]" as "`ReturnNorm`".
    let text = doc
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace("[`", "`")
        .replace("`]", "`");
    let mut end = text.len();
    for (i, _) in text.match_indices(". ") {
        let before = &text[..i];
        if !(before.ends_with("e.g") || before.ends_with("i.e") || before.ends_with("Eq")) {
            end = i + 1;
            break;
        }
    }
    text[..end].to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every setting a learner serialises has a schema entry with a doc, and no more.
    #[test]
    fn every_setting_is_documented() {
        for algo in Algo::ALL {
            let values = serde_json::to_value(AlgoConfig::preset(algo, Preset::Fast)).unwrap();
            let mut names: Vec<&String> = values
                .as_object()
                .unwrap()
                .keys()
                .filter(|k| *k != "algo")
                .collect();
            names.sort();
            let s = settings(algo, Preset::Fast);
            assert_eq!(
                s.iter().map(|s| &s.name).collect::<Vec<_>>(),
                names,
                "{algo:?}"
            );
            for x in &s {
                assert!(!x.doc.is_empty(), "{algo:?}.{} has no doc", x.name);
                assert!(!x.kind.is_empty(), "{algo:?}.{} has no type", x.name);
            }
        }
    }

    /// A declared range is what the checks enforce: a value just outside either bound is
    /// refused, in every preset.
    #[test]
    fn declared_ranges_are_enforced() {
        let mut checked = 0;
        for algo in Algo::ALL {
            for preset in [Preset::Paper, Preset::Fast, Preset::Standard] {
                let config = AlgoConfig::preset(algo, preset);
                for s in settings(algo, preset) {
                    let integer = s.kind.contains("integer");
                    let outside = |x: f64, exclusive: bool, down: bool| -> f64 {
                        let step = if integer {
                            1.0
                        } else {
                            1e-6 * x.abs().max(1.0)
                        };
                        match (exclusive, down) {
                            (true, _) => x,
                            (false, true) => x - step,
                            (false, false) => x + step,
                        }
                    };
                    let Bounds {
                        lower: lo,
                        upper: hi,
                    } = s.bounds;
                    let tries = lo
                        .map(|(x, e)| outside(x, e, true))
                        .into_iter()
                        .chain(hi.map(|(x, e)| outside(x, e, false)));
                    for v in tries {
                        let value = if integer {
                            format!("{}", v as i64)
                        } else {
                            format!("{v:e}")
                        };
                        let set = format!("{}={value}", s.name);
                        assert!(
                            config.with_settings(std::slice::from_ref(&set)).is_err(),
                            "{algo:?} {preset:?}: `--set {set}` lies outside `{}` but is accepted",
                            s.kind
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 50, "only {checked} bounds checked");
    }

    #[test]
    fn types_and_ranges_read_as_words() {
        let s = settings(Algo::PpoClip, Preset::Paper);
        let get = |n: &str| s.iter().find(|x| x.name == n).unwrap().clone();
        assert_eq!(get("gamma").kind, "number in (0, 1]");
        assert_eq!(get("hidden").kind, "list of integer");
        assert_eq!(get("activation").kind, "\"relu\" | \"tanh\"");
        assert_eq!(get("max_grad_norm").kind, "number or null > 0");
        assert!(get("gamma").doc.starts_with("Discount factor γ"));
        assert_eq!(get("gamma").value, serde_json::json!(0.9));
        let table = table(Algo::PpoClip, Preset::Paper);
        assert!(table.lines().count() == s.len() + 1, "{table}");
    }
}

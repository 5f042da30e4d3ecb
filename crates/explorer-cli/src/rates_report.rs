//! The WR / TR / MAR / BHA report shared by `explorer baseline` and `explorer eval`.

use explorer_game::Rates;
use serde_json::{Map, Value, json};

/// A 95 % Wilson score interval for a proportion.
pub fn wilson_interval(successes: f64, n: f64) -> (f64, f64) {
    if n == 0.0 {
        return (0.0, 0.0);
    }
    let z = 1.96f64;
    let p = successes / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * ((p * (1.0 - p) + z * z / (4.0 * n)) / n).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The rate keys of the `--json` output (rates as fractions).
pub fn rates_json(r: &Rates) -> Map<String, Value> {
    let mut out = Map::new();
    for (key, value) in [
        ("wr", json!(r.wr)),
        ("tr", json!(r.tr)),
        ("miss", json!(r.miss)),
        ("mean_steps", json!(r.mean_steps)),
        ("bha", json!(r.bha)),
        ("mar", json!(r.mar)),
        ("facing", json!(r.facing)),
        ("mean_return", json!(r.mean_return)),
        ("episodes", json!(r.episodes)),
    ] {
        out.insert(key.to_string(), value);
    }
    out
}

/// Print the rates as the human-readable table (percentages with 95 % intervals).
pub fn print_rates(r: &Rates) {
    let n = r.episodes as f64;
    let (wl, wh) = wilson_interval(r.wr * n, n);
    let (tl, th) = wilson_interval(r.tr * n, n);
    println!(
        "  WR          {:6.2} %   (95 % CI {:.2}–{:.2} %)",
        100.0 * r.wr,
        100.0 * wl,
        100.0 * wh
    );
    println!(
        "  TR          {:6.2} %   (95 % CI {:.2}–{:.2} %)",
        100.0 * r.tr,
        100.0 * tl,
        100.0 * th
    );
    println!("  miss        {:6.2} %", 100.0 * r.miss);
    println!("  mean steps  {:8.1}", r.mean_steps);
    println!("  BHA         {:8.4}   (mean behaviour angle / π)", r.bha);
    println!("  MAR         {:8.4}   (Eq. 23, ζ = T/40)", r.mar);
}

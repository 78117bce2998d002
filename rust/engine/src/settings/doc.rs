//! The parameter table in words: the README's Markdown table and the CLI's `--set` help, both
//! generated from [`PARAMETERS`] so that neither can drift from the engine.

use super::schema::{Kind, Parameter, Value};
use super::{BakeSettings, PRESETS, PARAMETERS};

/// A value as the tables show it: digits grouped (`200 000`), `auto`, `none` for a zero byte
/// limit.
pub fn show(p: &Parameter, v: Value) -> String {
    match (p.meta.kind, v) {
        (Kind::Bytes, Value::Int(0)) => "none".into(),
        (Kind::Bytes, Value::Int(n)) => super::bytes::format_bytes(n),
        (_, Value::Int(n)) => group_digits(n),
        (_, Value::Number(x)) => format!("{}", x as f32),
        (_, Value::Bool(b)) => b.to_string(),
        (_, Value::Auto) => "auto".into(),
        (_, Value::Choice(c)) => c.into(),
    }
}

fn group_digits(n: u64) -> String {
    let s = n.to_string();
    if s.len() < 5 {
        return s;
    }
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(ch);
    }
    out
}

/// The README's table: every key with its values, unit and meaning, and its value in each
/// preset.
pub fn markdown_table() -> String {
    let presets: Vec<BakeSettings> = PRESETS.iter().map(|p| BakeSettings::preset(p).unwrap()).collect();
    let mut out = format!("| key | values | meaning | {} |\n|---|---|---|{}\n", PRESETS.join(" | "), "---:|".repeat(PRESETS.len()));
    for p in PARAMETERS {
        let unit = match p.meta.kind {
            Kind::Count { .. } | Kind::Number { .. } if !p.meta.unit.is_empty() => format!(" ({})", p.meta.unit),
            _ => String::new(),
        };
        let values: Vec<String> = presets.iter().map(|s| show(p, s.get(p.key).unwrap())).collect();
        out += &format!("| `{}` | {}{unit} | {} | {} |\n", p.key, p.meta.kind.describe(), p.summary(), values.join(" | "));
    }
    out
}

/// The table as data (the binding's `parameters()`, `photonbake parameters --format json`):
/// per parameter its key, kind, bounds, UI label, group and slider bound, unit, doc, choices,
/// and its value in each preset (typed: integers, numbers, `null` for auto, booleans, names).
pub fn json_table() -> serde_json::Value {
    let presets: Vec<BakeSettings> = PRESETS.iter().map(|p| BakeSettings::preset(p).unwrap()).collect();
    let rows: Vec<serde_json::Value> = PARAMETERS
        .iter()
        .map(|p| {
            let (min, max) = p.meta.kind.bounds();
            let choices = match p.meta.kind {
                Kind::Choice(c) => serde_json::to_value(c).unwrap_or_default(),
                _ => serde_json::Value::Null,
            };
            let values: serde_json::Map<String, serde_json::Value> =
                PRESETS.iter().zip(&presets).map(|(n, s)| (n.to_string(), serde_json::to_value(s.get(p.key).unwrap()).unwrap_or_default())).collect();
            serde_json::json!({
                "key": p.key,
                "kind": p.meta.kind.name(),
                "valid": p.meta.kind.describe(),
                "min": min,
                "max": max,
                "min_open": matches!(p.meta.kind, Kind::Number { min_open: true, .. }),
                "soft_max": p.meta.soft_max,
                "label": p.meta.label,
                "group": p.meta.group.label(),
                "same_in_every_preset": p.meta.group.same_in_every_preset(),
                "unit": p.meta.unit,
                "doc": p.summary(),
                "choices": choices,
                "presets": values,
            })
        })
        .collect();
    serde_json::Value::Array(rows)
}

/// The CLI's `--set` help: one line per key.
pub fn help_text() -> String {
    let width = PARAMETERS.iter().map(|p| p.key.len()).max().unwrap_or(0);
    let mut out = String::from("Parameters for --set KEY=VALUE (applied after the preset, in order, checked together):\n");
    for p in PARAMETERS {
        out += &format!("  {:width$}  {}: {}\n", p.key, p.meta.kind.describe(), p.summary());
    }
    out += &format!("  {:width$}  {}: resets every key to that preset\n", "preset", PRESETS.join(", "));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_a_row_per_parameter_with_every_preset() {
        let t = markdown_table();
        assert_eq!(t.lines().count(), PARAMETERS.len() + 2);
        assert!(t.contains("| `photons` | integer >= 0 | Photons that land where the global map is read:"), "{t}");
        assert!(t.contains("steered away from paths that land none there. | 300 000 | 4 000 000 | 2 000 000 | 2 000 000 |"), "{t}");
        assert!(t.contains("| `max_dist` | metres > 0, or auto |"), "{t}");
        assert!(t.contains("| `memory_limit` |") && t.contains("| none | none |"), "{t}");
        assert!(help_text().contains("max_depth") && help_text().contains("integer in 1..=256"));
    }
}

//! What a parameter is, independent of which one: its kind (and so its range, how text parses
//! into it and how a value is checked), its label, group and unit, and when a bake uses it.
//! The table of every parameter is declared once, in [`super`], from these pieces.

use super::bytes::parse_bytes;
use super::BakeSettings;
use serde::Serialize;

/// A parameter's value as it crosses the API: typed, never a string to re-parse.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Value {
    /// Counts, seeds and byte sizes.
    Int(u64),
    /// Ratios, tolerances, densities and distances.
    Number(f64),
    /// "Choose from the scene" (a radius of `None`); serialises as `null`.
    Auto,
    Bool(bool),
    /// One of a [`Kind::Choice`]'s keys.
    Choice(&'static str),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Int(n) => write!(f, "{n}"),
            Value::Number(x) => write!(f, "{x}"),
            Value::Auto => write!(f, "auto"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Choice(c) => write!(f, "{c}"),
        }
    }
}

/// One value of a [`Kind::Choice`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Choice {
    pub key: &'static str,
    /// What the UI shows.
    pub label: &'static str,
    pub doc: &'static str,
}

/// The type and range of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// An integer in `min..=max`.
    Count { min: u64, max: u64 },
    /// A finite number in `[min, max]`, or `(min, max]` when `min_open`.
    Number { min: f64, max: f64, min_open: bool },
    /// A length in metres > 0, or `auto` (chosen from the scene).
    MetresOrAuto,
    Bool,
    /// One of a fixed set of names.
    Choice(&'static [Choice]),
    /// A size in bytes, written with an optional K/M/G/T suffix (1K = 1024); 0 means none.
    Bytes,
}

impl Kind {
    /// The kind's name as the binding and the add-on see it.
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Count { .. } => "count",
            Kind::Number { .. } => "number",
            Kind::MetresOrAuto => "metres_or_auto",
            Kind::Bool => "bool",
            Kind::Choice(_) => "choice",
            Kind::Bytes => "bytes",
        }
    }

    /// What is valid, in words ("integer in 1..=256", "metres > 0, or auto").
    pub fn describe(&self) -> String {
        match *self {
            Kind::Count { min, max } if max == u64::MAX || max == MAX_COUNT => format!("integer >= {min}"),
            Kind::Count { min, max } => format!("integer in {min}..={max}"),
            Kind::Number { min, max, min_open } if max.is_infinite() => format!("number {} {min}", if min_open { ">" } else { ">=" }),
            Kind::Number { min, max, min_open } => format!("number in {}{min}, {max}]", if min_open { "(" } else { "[" }),
            Kind::MetresOrAuto => "metres > 0, or auto".into(),
            Kind::Bool => "true or false".into(),
            Kind::Choice(c) => c.iter().map(|c| c.key).collect::<Vec<_>>().join(" or "),
            Kind::Bytes => "bytes with an optional K/M/G/T suffix (1K = 1024), or 0/none for no limit".into(),
        }
    }

    /// Parses text (the CLI's `--set key=value`) into a value of this kind; the error names
    /// `key` and what was expected.
    pub fn parse(&self, key: &str, text: &str) -> Result<Value, String> {
        let t = text.trim();
        let expected = || format!("{key}: expected {}, got '{text}'", self.describe());
        match self {
            Kind::Count { .. } => t.parse().map(Value::Int).map_err(|_| expected()),
            Kind::Number { .. } => t.parse().map(Value::Number).map_err(|_| expected()),
            Kind::MetresOrAuto if t.eq_ignore_ascii_case("auto") => Ok(Value::Auto),
            Kind::MetresOrAuto => t.parse().map(Value::Number).map_err(|_| expected()),
            Kind::Bool => match t.to_ascii_lowercase().as_str() {
                "true" | "1" | "yes" | "on" => Ok(Value::Bool(true)),
                "false" | "0" | "no" | "off" => Ok(Value::Bool(false)),
                _ => Err(expected()),
            },
            Kind::Choice(choices) => choices.iter().find(|c| c.key.eq_ignore_ascii_case(t)).map(|c| Value::Choice(c.key)).ok_or_else(expected),
            Kind::Bytes => parse_bytes(t).map(Value::Int).ok_or_else(expected),
        }
    }

    /// Takes a typed value for this kind: an integer serves where a number is expected, `Auto`
    /// only where the kind allows it, a choice only by one of its keys.
    pub fn accept(&self, key: &str, v: Value) -> Result<Value, String> {
        let wrong = || format!("{key}: expected {}, got {v}", self.describe());
        match (self, v) {
            (Kind::Count { .. } | Kind::Bytes, Value::Int(_)) => Ok(v),
            (Kind::Number { .. } | Kind::MetresOrAuto, Value::Number(_)) => Ok(v),
            (Kind::Number { .. } | Kind::MetresOrAuto, Value::Int(n)) => Ok(Value::Number(n as f64)),
            (Kind::MetresOrAuto, Value::Auto) => Ok(v),
            (Kind::Bool, Value::Bool(_)) => Ok(v),
            (Kind::Choice(choices), Value::Choice(c)) => choices.iter().find(|k| k.key == c).map(|k| Value::Choice(k.key)).ok_or_else(wrong),
            _ => Err(wrong()),
        }
    }

    /// Whether `v` (of this kind) is in range.
    pub fn contains(&self, v: Value) -> bool {
        match (*self, v) {
            (Kind::Count { min, max }, Value::Int(n)) => (min..=max).contains(&n),
            (Kind::Number { min, max, min_open }, Value::Number(x)) => x.is_finite() && (if min_open { x > min } else { x >= min }) && x <= max,
            (Kind::MetresOrAuto, Value::Auto) => true,
            (Kind::MetresOrAuto, Value::Number(x)) => x.is_finite() && x > 0.0,
            (Kind::Bool, Value::Bool(_)) | (Kind::Bytes, Value::Int(_)) => true,
            (Kind::Choice(c), Value::Choice(k)) => c.iter().any(|c| c.key == k),
            _ => false,
        }
    }

    /// The kind's bounds as numbers, for a UI: `(min, max)` where they exist.
    pub fn bounds(&self) -> (Option<f64>, Option<f64>) {
        match *self {
            Kind::Count { min, max } => (Some(min as f64), Some(max as f64)),
            Kind::Number { min, max, .. } => (Some(min), max.is_finite().then_some(max)),
            Kind::MetresOrAuto | Kind::Bytes => (Some(0.0), None),
            Kind::Bool | Kind::Choice(_) => (None, None),
        }
    }
}

/// The largest count a parameter without a natural bound takes (what a 32-bit UI field holds).
pub const MAX_COUNT: u64 = (1 << 31) - 1;

/// Where a parameter sits in a UI, and whether it is about the result or the machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Group {
    /// The maps' sizes and packing: a property of the scene, the same in every preset (a
    /// preset change leaves it alone).
    Lightmaps,
    Photons,
    Caustics,
    Indirect,
    #[serde(rename = "Irradiance Cache")]
    IrradianceCache,
    Texels,
    /// What is done to the baked maps (seams, denoising): the artist's choice, the same in
    /// every preset (a preset change leaves it alone).
    Finishing,
    Output,
    /// Belongs to the machine, not to the quality: every preset has the same value and a
    /// preset change leaves it alone.
    Machine,
}

impl Group {
    /// Whether the group's parameters are the scene's or the machine's rather than the
    /// quality's: every preset has the same value and a preset change leaves them alone.
    pub fn same_in_every_preset(&self) -> bool {
        matches!(self, Group::Lightmaps | Group::Finishing | Group::Machine)
    }

    pub fn label(&self) -> &'static str {
        match self {
            Group::Lightmaps => "Lightmaps",
            Group::Photons => "Photons",
            Group::Caustics => "Caustics",
            Group::Indirect => "Indirect",
            Group::IrradianceCache => "Irradiance Cache",
            Group::Texels => "Texels",
            Group::Finishing => "Finishing",
            Group::Output => "Output",
            Group::Machine => "Machine",
        }
    }
}

/// Everything about a parameter but its key, doc and preset values (which the declaration in
/// [`super`] gives beside its field).
#[derive(Clone, Copy)]
pub struct Meta {
    pub kind: Kind,
    /// Label in a UI ("Photons per Estimate").
    pub label: &'static str,
    pub group: Group,
    /// Unit of the value, empty when it has none.
    pub unit: &'static str,
    /// Upper end of a UI slider (the hard range may be far wider).
    pub soft_max: Option<f64>,
    /// Whether a bake with these settings reads the value at all (an override of a key that is
    /// not read is reported, as pbrt reports unused parameters).
    pub used: fn(&BakeSettings) -> bool,
}

impl Meta {
    /// A parameter of `kind` in `group`, read by every bake, without unit or slider bound.
    pub const fn new(kind: Kind, label: &'static str, group: Group) -> Meta {
        Meta { kind, label, group, unit: "", soft_max: None, used: |_| true }
    }
    pub const fn unit(self, unit: &'static str) -> Meta {
        Meta { unit, ..self }
    }
    pub const fn soft_max(self, v: f64) -> Meta {
        Meta { soft_max: Some(v), ..self }
    }
    pub const fn used_when(self, used: fn(&BakeSettings) -> bool) -> Meta {
        Meta { used, ..self }
    }
}

/// One row of the parameter table.
#[derive(Clone, Copy)]
pub struct Parameter {
    pub key: &'static str,
    /// The field's doc comment: what the parameter means.
    pub doc: &'static str,
    pub meta: Meta,
}

impl Parameter {
    /// The doc comment as one line.
    pub fn summary(&self) -> String {
        self.doc.split_whitespace().collect::<Vec<_>>().join(" ")
    }
}

/// A settings field's type, as a [`Value`] and back. `from_value` fails only for a value out of
/// the field's own range (a count past `u32`), which [`Kind::contains`] then reports.
pub trait Field: Sized {
    fn to_value(&self) -> Value;
    fn from_value(v: Value) -> Option<Self>;
}

macro_rules! count_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            fn to_value(&self) -> Value {
                Value::Int(*self as u64)
            }
            fn from_value(v: Value) -> Option<Self> {
                match v {
                    Value::Int(n) => <$t>::try_from(n).ok(),
                    _ => None,
                }
            }
        }
    )*};
}
count_field!(u32, u64, usize);

impl Field for f32 {
    fn to_value(&self) -> Value {
        Value::Number(*self as f64)
    }
    fn from_value(v: Value) -> Option<Self> {
        match v {
            Value::Number(x) => Some(x as f32),
            _ => None,
        }
    }
}

/// A radius: `None` is auto.
impl Field for Option<f32> {
    fn to_value(&self) -> Value {
        self.map_or(Value::Auto, |x| Value::Number(x as f64))
    }
    fn from_value(v: Value) -> Option<Self> {
        match v {
            Value::Auto => Some(None),
            Value::Number(x) => Some(Some(x as f32)),
            _ => None,
        }
    }
}

impl Field for bool {
    fn to_value(&self) -> Value {
        Value::Bool(*self)
    }
    fn from_value(v: Value) -> Option<Self> {
        match v {
            Value::Bool(b) => Some(b),
            _ => None,
        }
    }
}

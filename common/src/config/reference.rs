//! The scenario reference, generated from the config types' own definitions.
//!
//! Every config struct and enum derives [`schemars::JsonSchema`], so its JSON Schema carries
//! what the code says about each field: the doc comment (with the paper's equation or the
//! source), the serde default, the enum variants and their docs, and three annotations of
//! murmur's own:
//!
//! - `x-range`: the field's [`Range`], the same constant the validation checks;
//! - `x-unit`: the unit, where the name does not end in one (`_s`, `_m`, `_m_s`, …);
//! - `x-values` / `x-keys`: the names a string or a table accepts (presets, vehicle
//!   parameters), from the functions the validation uses.
//!
//! [`fields`] flattens the schema into one [`Field`] per dotted TOML path (a tagged enum's
//! fields carry the `kind` they belong to); [`markdown`] renders `docs/scenario-reference.md`;
//! [`explain`] walks an effective scenario the same way and says where each value came from.
//! A new field needs its doc comment, and an `x-range` annotation if the validation bounds
//! it (a new config type also derives `schemars::JsonSchema`, or its parent does not
//! compile). The tests fail until the rest is in place: `committed_reference_is_current`
//! until the committed file is regenerated (`murmur scenario reference >
//! docs/scenario-reference.md`), `every_field_has_a_description` without the doc comment,
//! `reference_ranges_agree_with_the_validation` if the annotation and the validation
//! disagree at a boundary (or no setup there reaches the field),
//! `fields_without_a_range_are_not_bounded_by_the_validation` if the validation rejects NaN
//! for a float the reference shows unbounded, and `every_optional_field_shows_its_default`
//! where `skip_serializing_if` hid a default from the schema.
//!
//! ```
//! use murmur_common::config::reference::fields;
//!
//! let all = fields();
//! let kappa = all.iter().find(|f| f.path == "controller.kappa_1").unwrap();
//! assert_eq!((kappa.ty.as_str(), kappa.allowed.as_str()), ("float", "> 0"));
//! let guard = all.iter().find(|f| f.path == "medium.mac.guard_s").unwrap();
//! assert_eq!((guard.unit.as_str(), guard.default.as_str()), ("s", "0.05"));
//! assert_eq!(guard.when, ["medium.kind = \"half-duplex-pair\"", "medium.mac.kind = \"tdma\""]);
//! ```

mod explain;

pub use explain::{explain, Explained, Source};

use super::{Range, Scenario};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// The JSON Schema of a scenario file (what a file is parsed as).
pub fn schema() -> Value {
    schemars::schema_for!(Scenario).to_value()
}

/// The `$defs` of a schema (the definitions its `$ref`s name), empty if it has none.
fn definitions(root: &Value) -> Map<String, Value> {
    root.get("$defs")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default()
}

/// One field of a scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Dotted TOML path, e.g. `links.sensor.custom.loss.p`.
    pub path: String,
    /// The `kind` choices this field belongs to, outermost first, e.g.
    /// `links.sensor.custom.loss.kind = "bernoulli"`.
    pub when: Vec<String>,
    /// `float`, `integer`, `bool`, `string`, `table`, `[float; 3]`, ….
    pub ty: String,
    /// The unit (empty: none or not a number).
    pub unit: String,
    /// The default as TOML text, `required`, or `absent` (an optional value left out).
    pub default: String,
    /// The allowed range or values (empty: any value of the type).
    pub allowed: String,
    /// The doc comment: meaning, equation, source.
    pub description: String,
    /// The range the validation enforces (of each element, for an array or a table).
    pub range: Option<Range>,
    /// The names a table of names accepts (`vehicle.overrides`).
    pub keys: Vec<String>,
}

impl Field {
    /// The row of a table itself (its fields have rows of their own).
    fn table(path: &str, when: &[String], default: String, description: String) -> Self {
        Self {
            path: path.into(),
            when: when.to_vec(),
            ty: "table".into(),
            unit: String::new(),
            default,
            allowed: String::new(),
            description,
            range: None,
            keys: Vec::new(),
        }
    }
}

/// Every field of a scenario file, tables included, in path order (`kind` first in each
/// table).
pub fn fields() -> Vec<Field> {
    let root = schema();
    let defs = definitions(&root);
    let mut out = Vec::new();
    let w = Walker { defs: &defs };
    w.table(&root, "", &[], &mut out);
    out
}

struct Walker<'a> {
    defs: &'a Map<String, Value>,
}

/// A schema node with its `$ref` followed and `null` alternatives removed: the field's own
/// keys (description, default, annotations) override the referenced type's.
struct Node {
    schema: Map<String, Value>,
    /// The referenced type's own description (a table's doc).
    type_doc: String,
    nullable: bool,
}

fn text(v: Option<&Value>) -> String {
    v.and_then(Value::as_str).unwrap_or("").to_string()
}

impl Walker<'_> {
    fn resolve(&self, v: &Value) -> Node {
        let mut own = v.as_object().cloned().unwrap_or_default();
        let mut nullable = false;
        let mut type_doc = String::new();
        // Option<T>: anyOf [T, null] or type [T, "null"].
        if let Some(Value::Array(alts)) = own.get("anyOf").cloned() {
            let non_null: Vec<&Value> = alts
                .iter()
                .filter(|a| a.get("type").and_then(Value::as_str) != Some("null"))
                .collect();
            if non_null.len() == 1 && alts.len() == 2 {
                nullable = true;
                own.remove("anyOf");
                if let Some(m) = non_null[0].as_object() {
                    for (k, x) in m {
                        own.entry(k.clone()).or_insert_with(|| x.clone());
                    }
                }
            }
        }
        if let Some(Value::Array(types)) = own.get("type").cloned() {
            let rest: Vec<Value> = types
                .into_iter()
                .filter(|t| t.as_str() != Some("null"))
                .collect();
            nullable = true;
            if rest.len() == 1 {
                own.insert("type".into(), rest[0].clone());
            }
        }
        if let Some(r) = own.remove("$ref") {
            let name = r.as_str().unwrap_or("").trim_start_matches("#/$defs/");
            if let Some(Value::Object(def)) = self.defs.get(name) {
                let def = self.resolve(&Value::Object(def.clone()));
                nullable |= def.nullable;
                // A type's first paragraph (the rest may hold examples, not for a cell).
                let doc = text(def.schema.get("description"));
                type_doc = doc.split("\n\n").next().unwrap_or("").to_string();
                for (k, x) in def.schema {
                    own.entry(k).or_insert(x);
                }
            }
        }
        Node {
            schema: own,
            type_doc,
            nullable,
        }
    }

    /// A table's fields (the root when `path` is empty).
    fn table(&self, v: &Value, path: &str, when: &[String], out: &mut Vec<Field>) {
        let n = self.resolve(v);
        let props = match n.schema.get("properties").and_then(Value::as_object) {
            Some(p) => p.clone(),
            None => return,
        };
        let required: Vec<String> = n
            .schema
            .get("required")
            .and_then(Value::as_array)
            .map(|r| {
                r.iter()
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        for (name, p) in ordered(&props, path) {
            let child = join(path, name);
            self.field(p, &child, when, required.contains(name), out);
        }
    }

    fn field(&self, v: &Value, path: &str, when: &[String], required: bool, out: &mut Vec<Field>) {
        let n = self.resolve(v);
        let s = &n.schema;
        let mut description = text(s.get("description"));
        let default = match (s.get("default"), required) {
            (Some(d), _) => toml_text(d),
            (None, true) => "required".into(),
            (None, false) if n.nullable => "absent".into(),
            (None, false) => String::new(),
        };
        let name = path.rsplit('.').next().unwrap_or(path);
        let unit = match s.get("x-unit").and_then(Value::as_str) {
            Some(u) => u.to_string(),
            None => unit_of_name(name).to_string(),
        };
        let variants = tagged_variants(s);
        let ty_name = s.get("type").and_then(Value::as_str).unwrap_or("");
        let object = ty_name == "object" && s.contains_key("properties");
        if variants.is_some() || object {
            // A table: its row, with its type's doc if the field's own says less.
            if !n.type_doc.is_empty() && n.type_doc != description {
                description = join_text(&description, &n.type_doc);
            }
            out.push(Field::table(
                path,
                when,
                table_default(required, n.nullable),
                std::mem::take(&mut description),
            ));
        }
        if let Some(variants) = variants {
            let kind_path = join(path, "kind");
            let list: Vec<String> = variants.iter().map(|(k, _)| format!("`\"{k}\"`")).collect();
            let docs: Vec<String> = variants
                .iter()
                .map(|(k, var)| variant_doc(k, &text(var.get("description"))))
                .collect();
            // Without a default, `kind` must be given wherever the table is; an optional
            // table whose schema lost its default (serde's `skip_serializing_if`) shows
            // none, and a test asks for `#[schemars(extend("default" = …))]`.
            let kind_default = match default_kind(s.get("default")) {
                Some(k) => format!("\"{k}\""),
                None if required || n.nullable => "required".into(),
                None => String::new(),
            };
            out.push(Field {
                path: kind_path.clone(),
                when: when.to_vec(),
                ty: "string".into(),
                unit: String::new(),
                default: kind_default,
                allowed: list.join(", "),
                description: docs.join("<br>"),
                range: None,
                keys: Vec::new(),
            });
            for (k, var) in &variants {
                let mut w = when.to_vec();
                w.push(format!("{kind_path} = \"{k}\""));
                let mut var = var.clone();
                if let Some(Value::Object(p)) = var.get_mut("properties") {
                    p.remove("kind");
                }
                if let Some(Value::Array(r)) = var.get_mut("required") {
                    r.retain(|x| x.as_str() != Some("kind"));
                }
                self.table(&Value::Object(var), path, &w, out);
            }
            return;
        }
        if object {
            self.table(&Value::Object(s.clone()), path, when, out);
            return;
        }
        let (ty, allowed) = self.leaf_type(s);
        out.push(Field {
            path: path.into(),
            when: when.to_vec(),
            ty,
            unit,
            default,
            allowed,
            description,
            range: range_of(s),
            keys: keys_of(s),
        });
    }

    /// The type text and the allowed values of a leaf.
    fn leaf_type(&self, s: &Map<String, Value>) -> (String, String) {
        let range = range_of(s).map(|r| r.to_string()).unwrap_or_default();
        let ty_name = s.get("type").and_then(Value::as_str).unwrap_or("");
        if let Some(values) = s.get("x-values").and_then(Value::as_array) {
            let v: Vec<String> = values
                .iter()
                .filter_map(Value::as_str)
                .map(|x| format!("`\"{x}\"`"))
                .collect();
            return ("string".into(), v.join(", "));
        }
        if let Some(values) = string_enum(s) {
            let v: Vec<String> = values.iter().map(|(k, d)| variant_doc(k, d)).collect();
            return ("string".into(), v.join("<br>"));
        }
        match ty_name {
            "number" => ("float".into(), range),
            "integer" => {
                let allowed = if range.is_empty() {
                    match s.get("minimum").and_then(Value::as_f64) {
                        Some(m) => format!("≥ {m}"),
                        None => String::new(),
                    }
                } else {
                    range
                };
                ("integer".into(), allowed)
            }
            "boolean" => ("bool".into(), String::new()),
            "string" => ("string".into(), String::new()),
            "array" => {
                let item = s.get("items").map(|i| self.resolve(i).schema);
                let (item_ty, item_allowed) =
                    item.as_ref().map(|i| self.leaf_type(i)).unwrap_or_default();
                let len = s.get("minItems").and_then(Value::as_u64);
                let ty = match len {
                    Some(n) if s.get("maxItems").and_then(Value::as_u64) == Some(n) => {
                        format!("[{item_ty}; {n}]")
                    }
                    _ => format!("[{item_ty}]"),
                };
                let allowed = if !range.is_empty() {
                    format!("each {range}")
                } else if !item_allowed.is_empty() {
                    format!("each {item_allowed}")
                } else {
                    String::new()
                };
                (ty, allowed)
            }
            "object" => {
                let vals = s
                    .get("additionalProperties")
                    .map(|a| self.resolve(a).schema)
                    .map(|a| self.leaf_type(&a).0)
                    .unwrap_or_else(|| "value".into());
                let mut allowed = String::new();
                let keys = keys_of(s);
                if !keys.is_empty() {
                    allowed = format!("keys: {}", keys.join(", "));
                }
                if !range.is_empty() {
                    allowed = format!("{allowed}; each value {range}");
                }
                (format!("table of name = {vals}"), allowed)
            }
            _ => ("value".into(), range),
        }
    }
}

/// A table's default: `required`, `absent` (an option), or `optional` (left out, each of
/// its fields takes its default).
fn table_default(required: bool, nullable: bool) -> String {
    match (required, nullable) {
        (true, _) => "required".into(),
        (false, true) => "absent".into(),
        (false, false) => "optional".into(),
    }
}

/// `"k"`: its doc (which may already start with `"k"`).
fn variant_doc(k: &str, doc: &str) -> String {
    let name = format!("`\"{k}\"`");
    let doc = doc.strip_prefix(&format!("{name}: ")).unwrap_or(doc);
    if doc.is_empty() {
        name
    } else {
        format!("{name}: {doc}")
    }
}

/// The `x-range` annotation.
fn range_of(s: &Map<String, Value>) -> Option<Range> {
    serde_json::from_value(s.get("x-range")?.clone()).ok()
}

/// The `x-keys` annotation.
fn keys_of(s: &Map<String, Value>) -> Vec<String> {
    s.get("x-keys")
        .and_then(Value::as_array)
        .map(|k| {
            k.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// The variants of an internally tagged enum (`kind`): name → variant schema.
fn tagged_variants(s: &Map<String, Value>) -> Option<Vec<(String, Map<String, Value>)>> {
    let alts = s
        .get("oneOf")
        .or_else(|| s.get("anyOf"))
        .and_then(Value::as_array)?;
    let mut out = Vec::new();
    for a in alts {
        let m = a.as_object()?;
        let k = m.get("properties")?.get("kind")?;
        let name = k
            .get("const")
            .and_then(Value::as_str)
            .or_else(|| k.get("enum")?.get(0)?.as_str())?;
        out.push((name.to_string(), m.clone()));
    }
    Some(out)
}

/// The values of a string enum with their docs.
fn string_enum(s: &Map<String, Value>) -> Option<Vec<(String, String)>> {
    if let Some(e) = s.get("enum").and_then(Value::as_array) {
        return Some(
            e.iter()
                .filter_map(Value::as_str)
                .map(|x| (x.to_string(), String::new()))
                .collect(),
        );
    }
    let alts = s.get("oneOf").and_then(Value::as_array)?;
    let mut out = Vec::new();
    for a in alts {
        let c = a
            .get("const")
            .and_then(Value::as_str)
            .or_else(|| a.get("enum")?.get(0)?.as_str())?;
        out.push((c.to_string(), text(a.get("description"))));
    }
    Some(out)
}

fn default_kind(d: Option<&Value>) -> Option<String> {
    d?.get("kind")?.as_str().map(String::from)
}

/// The top level in the order a scenario file has it (anything new goes last).
const TOP_ORDER: [&str; 12] = [
    "name",
    "seed",
    "time",
    "vehicle",
    "reference",
    "initial",
    "controller",
    "trigger",
    "links",
    "medium",
    "sensor",
    "environment",
];

fn top_rank(name: &str) -> usize {
    TOP_ORDER
        .iter()
        .position(|x| *x == name)
        .unwrap_or(TOP_ORDER.len())
}

/// `kind` first, then the rest in name order (the top level in [`TOP_ORDER`]).
fn ordered<'a>(props: &'a Map<String, Value>, path: &str) -> Vec<(&'a String, &'a Value)> {
    let mut v: Vec<(&String, &Value)> = props.iter().collect();
    if path.is_empty() {
        v.sort_by_key(|(k, _)| (top_rank(k), k.as_str()));
    } else {
        v.sort_by_key(|(k, _)| (k.as_str() != "kind", k.as_str()));
    }
    v
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// A field's doc and its type's doc, once each when one holds the other.
fn join_text(a: &str, b: &str) -> String {
    let (ta, tb) = (a.trim_end_matches('.'), b.trim_end_matches('.'));
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.to_string(),
        (_, true) => a.to_string(),
        _ if tb.contains(ta) => b.to_string(),
        _ if ta.contains(tb) => a.to_string(),
        _ => format!("{a} {b}"),
    }
}

/// The unit a field's name ends in (murmur puts units in names: `horizon_s`, `bitrate_bps`).
pub fn unit_of_name(name: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 16] = [
        ("_rad_s", "rad/s"),
        ("_deg_s", "deg/s"),
        ("_rpm_s", "rpm/s"),
        ("_m_s", "m/s"),
        ("_bps", "bit/s"),
        ("_bytes", "bytes"),
        ("_cycles", "TDMA cycles"),
        ("_rad", "rad"),
        ("_deg", "deg"),
        ("_rpm", "rpm"),
        ("_s", "s"),
        ("_m", "m"),
        ("_n", "N"),
        ("_w", "W"),
        ("_j", "J"),
        ("_hz", "Hz"),
    ];
    SUFFIXES
        .iter()
        .find(|(s, _)| name.ends_with(s))
        .map_or("", |(_, u)| u)
}

/// A JSON value as TOML text: `0.005`, `"paper"`, `[1.0, 2.0]`, `{ kind = "none" }`.
pub fn toml_text(v: &Value) -> String {
    match v {
        Value::Null => "absent".into(),
        Value::String(s) => format!("{s:?}"),
        Value::Array(a) => {
            let items: Vec<String> = a.iter().map(toml_text).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Object(m) if m.is_empty() => "{}".into(),
        Value::Object(m) => {
            let items: Vec<String> = m
                .iter()
                .filter(|(_, x)| !x.is_null())
                .map(|(k, x)| format!("{k} = {}", toml_text(x)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        Value::Number(n) => match n.as_f64() {
            Some(f) if n.is_f64() && f.fract() == 0.0 && f.abs() < 1e15 => format!("{f:.1}"),
            _ => n.to_string(),
        },
        Value::Bool(b) => b.to_string(),
    }
}

/// Markdown cell text: one line, no `|`, rustdoc links reduced to their text.
fn cell(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    // [`x`](target) and [`x`] → `x`.
    while let Some(i) = rest.find("[`") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        match after.find("`]") {
            Some(j) => {
                out.push_str(&after[..j + 1]);
                rest = &after[j + 2..];
                if rest.starts_with('(') {
                    if let Some(k) = rest.find(')') {
                        rest = &rest[k + 1..];
                    }
                }
            }
            None => {
                out.push('[');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out.replace("\n\n", "<br>")
        .replace('\n', " ")
        .replace('|', "\\|")
}

const INTRO: &str = "# Scenario reference

Every field a scenario file (`scenarios/*.toml`) may set, one row per dotted TOML path. This
file is generated from the code: the config types derive a JSON Schema, whose doc comments,
serde defaults, enum variants and the validation's own range constants become the columns.
Do not edit it by hand; regenerate it with

```sh
murmur scenario reference > docs/scenario-reference.md
```

(a test, `committed_reference_is_current` in `murmur-common`, fails when it is out of date).
`murmur scenario explain FILE [--set KEY=VALUE …]` prints one file's effective values with
every default filled in and where each came from.

How to read a row:

- **Field** is the dotted path, as written in `--set KEY=VALUE` (`controller.kappa_1`); an
  element of an array is `initial.eta_m[0]`. A table that chooses a variant by `kind`
  (`[reference]`, `[trigger.rule]`, `[medium]`, …) lists its `kind` first, and each field of
  a variant says under which `kind` it applies (*if …*).
- **Type**: `float`, `integer`, `bool`, `string`, `table`, or `[float; 3]` (an array of
  three).
- **Unit**: from the name's suffix (`_s` seconds, `_m` metres, `_m_s` m/s, `_rad`, `_bps`,
  `_n` newtons, …) or, where the name has none, from the field's annotation.
- **Default**: the value taken when the field is left out; `required` must be given (inside
  its table, if the table is present); `absent` means the option is off when left out;
  `optional` (a table) means that, left out, each of its fields takes its default.
- **Allowed**: the range the validation enforces, printed from the same constant
  (`> 0` is finite and positive, `(0, 1]` excludes 0 and includes 1); for strings, the
  accepted values. Ranges that depend on another field (μ_0 > μ_∞, a horizon that is a
  multiple of the sample time, a TDMA slot that must hold one message) are stated in the
  description; `murmur scenario explain` and every run check them.
- **Description**: the doc comment of the field, with the paper's equation number or the
  source of the value.
";

/// `docs/scenario-reference.md`.
pub fn markdown() -> String {
    let mut out = String::from(INTRO);
    let all = fields();
    let mut sections: BTreeMap<usize, (String, Vec<&Field>)> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for f in &all {
        let top = match f.path.split_once('.') {
            Some((t, _)) => t.to_string(),
            None if f.ty == "table" => f.path.clone(),
            None => String::new(),
        };
        let idx = match order.iter().position(|t| *t == top) {
            Some(i) => i,
            None => {
                order.push(top.clone());
                order.len() - 1
            }
        };
        sections
            .entry(idx)
            .or_insert_with(|| (top, Vec::new()))
            .1
            .push(f);
    }
    let mut by_name: Vec<(String, Vec<&Field>)> = sections.into_values().collect();
    // The top-level scalars first, then the tables in the order a scenario file has them.
    by_name.sort_by_key(|(t, _)| (!t.is_empty(), top_rank(t), t.clone()));
    for (top, rows) in by_name {
        let title = if top.is_empty() {
            "Top level".to_string()
        } else {
            format!("`[{top}]`")
        };
        let _ = writeln!(out, "\n## {title}\n");
        if let Some(t) = rows.iter().find(|f| f.path == top) {
            if !t.description.is_empty() {
                let _ = writeln!(out, "{}\n", cell(&t.description));
            }
        }
        out.push_str("| Field | Type | Unit | Default | Allowed | Description |\n");
        out.push_str("|---|---|---|---|---|---|\n");
        for f in rows.iter().filter(|f| f.path != top) {
            let mut field = format!("`{}`", f.path);
            if !f.when.is_empty() {
                let w: Vec<String> = f.when.iter().map(|c| format!("`{c}`")).collect();
                let _ = write!(field, "<br>*if {}*", w.join(" and "));
            }
            let default = match f.default.as_str() {
                "" | "required" | "absent" | "optional" => f.default.clone(),
                d => format!("`{d}`"),
            };
            let _ = writeln!(
                out,
                "| {field} | {} | {} | {} | {} | {} |",
                cell(&f.ty),
                cell(&f.unit),
                cell(&default),
                cell(&f.allowed),
                cell(&f.description)
            );
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests;

//! `murmur scenario explain`: a scenario's effective values and where each came from.
//!
//! The file's TOML table is parsed and validated with the settings exactly as a run does
//! it. Alongside, the same settings are applied to a copy of the table whose every value
//! is replaced by a marker of its origin (`file`, or the setting's index), so that after
//! the settings a path holds the marker of whatever last wrote it. The effective scenario
//! is then walked with the reference's schema ([`super::Walker`]): a value the file or a
//! setting gave has its marker; any other is the default (serde's, which the serialised
//! scenario shows, or the schema's where serialisation leaves a default out).

use super::{definitions, join, ordered, schema, tagged_variants, Walker};
use crate::config::overrides::scenario_from_table;
use crate::config::{ConfigError, Scenario, Setting, SettingError};
use serde_json::{Map, Value};
use std::path::Path;

/// Where an effective value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The scenario file.
    File,
    /// A `--set KEY=VALUE` (the setting as given).
    Set(String),
    /// Left out: the default.
    Default,
    /// An array partly from the file and partly from settings.
    Mixed(Vec<String>),
}

impl Source {
    /// `file`, `--set`, `default`, or `file+--set`.
    pub fn label(&self) -> &'static str {
        match self {
            Source::File => "file",
            Source::Set(_) => "--set",
            Source::Default => "default",
            Source::Mixed(_) => "file+--set",
        }
    }

    /// The settings behind this value.
    pub fn settings(&self) -> Vec<String> {
        match self {
            Source::Set(s) => vec![s.clone()],
            Source::Mixed(v) => v.clone(),
            _ => Vec::new(),
        }
    }
}

/// One effective value of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Explained {
    /// Dotted TOML path.
    pub path: String,
    /// The value (`null`: an option left out).
    pub value: Value,
    /// Where it came from.
    pub source: Source,
}

/// A scenario file with `settings` applied, validated, and every value of it with its
/// source: the file, a setting, or the default.
pub fn explain(
    path: impl AsRef<Path>,
    settings: &[Setting],
) -> Result<(Scenario, Vec<Explained>), ConfigError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let table: toml::Table = toml::from_str(&text)?;
    let scenario = scenario_from_table(table.clone(), settings)?;
    // The same settings applied to a copy of the file whose every value is replaced by a
    // marker of its origin.
    let mut origin = match mark(&toml::Value::Table(table), "file") {
        toml::Value::Table(t) => t,
        _ => toml::Table::new(),
    };
    for (i, s) in settings.iter().enumerate() {
        let marked = Setting::new(&s.key, mark(&s.value, &format!("set:{i}")))
            .map_err(ConfigError::Setting)?;
        marked.apply(&mut origin).map_err(ConfigError::Setting)?;
    }
    let value = serde_json::to_value(&scenario).map_err(|e| {
        ConfigError::Setting(SettingError {
            setting: String::new(),
            message: format!("cannot serialise the scenario: {e}"),
        })
    })?;
    let root = schema();
    let defs = definitions(&root);
    let w = Walker { defs: &defs };
    let mut out = Vec::new();
    let names: Vec<String> = settings.iter().map(|s| s.to_string()).collect();
    let ctx = Origins {
        origin: &origin,
        settings: &names,
    };
    w.values(&root, Some(&value), "", &ctx, &mut out);
    Ok((scenario, out))
}

struct Origins<'a> {
    origin: &'a toml::Table,
    settings: &'a [String],
}

impl Origins<'_> {
    fn source(&self, path: &str) -> Source {
        let mut node: Option<&toml::Value> = None;
        for (i, seg) in path.split('.').enumerate() {
            node = if i == 0 {
                self.origin.get(seg)
            } else {
                node.and_then(|n| n.get(seg))
            };
            if node.is_none() {
                return Source::Default;
            }
        }
        let mut tags = Vec::new();
        if let Some(n) = node {
            collect_tags(n, &mut tags);
        }
        let sets: Vec<String> = tags
            .iter()
            .filter_map(|t| t.strip_prefix("set:")?.parse::<usize>().ok())
            .filter_map(|i| self.settings.get(i).cloned())
            .fold(Vec::new(), |mut v, s| {
                if !v.contains(&s) {
                    v.push(s);
                }
                v
            });
        let from_file = tags.iter().any(|t| t == "file");
        match (from_file, sets.len()) {
            (_, 0) if tags.is_empty() => Source::Default,
            (true, 0) => Source::File,
            (false, 1) => Source::Set(sets[0].clone()),
            (false, _) => Source::Set(sets.join(" ")),
            (true, _) => Source::Mixed(sets),
        }
    }
}

fn collect_tags(v: &toml::Value, out: &mut Vec<String>) {
    match v {
        toml::Value::String(s) => out.push(s.clone()),
        toml::Value::Array(a) => a.iter().for_each(|x| collect_tags(x, out)),
        toml::Value::Table(t) => t.values().for_each(|x| collect_tags(x, out)),
        _ => {}
    }
}

/// `v` with every scalar replaced by the string `tag`.
fn mark(v: &toml::Value, tag: &str) -> toml::Value {
    match v {
        toml::Value::Table(t) => {
            toml::Value::Table(t.iter().map(|(k, x)| (k.clone(), mark(x, tag))).collect())
        }
        toml::Value::Array(a) => toml::Value::Array(a.iter().map(|x| mark(x, tag)).collect()),
        _ => toml::Value::String(tag.to_string()),
    }
}

impl Walker<'_> {
    /// The effective values under `v` (the serialised scenario; a part it leaves out is
    /// the schema's default).
    fn values(
        &self,
        schema: &Value,
        v: Option<&Value>,
        path: &str,
        ctx: &Origins,
        out: &mut Vec<Explained>,
    ) {
        let n = self.resolve(schema);
        let s = &n.schema;
        let fallback = s.get("default").cloned();
        let v = v.filter(|x| !x.is_null()).cloned().or(fallback);
        if let Some(variants) = tagged_variants(s) {
            let Some(Value::Object(obj)) = &v else {
                return self.leaf(path, Value::Null, ctx, out);
            };
            let kind = obj.get("kind").and_then(Value::as_str).unwrap_or("");
            self.leaf(&join(path, "kind"), Value::String(kind.into()), ctx, out);
            if let Some((_, var)) = variants.iter().find(|(k, _)| k == kind) {
                self.props(var, Some(obj), path, ctx, out, true);
            }
            return;
        }
        let ty = s.get("type").and_then(Value::as_str).unwrap_or("");
        if ty == "object" && s.contains_key("properties") {
            match &v {
                Some(Value::Object(obj)) => self.props(s, Some(obj), path, ctx, out, false),
                None if !n.nullable => self.props(s, None, path, ctx, out, false),
                _ => self.leaf(path, Value::Null, ctx, out),
            }
            return;
        }
        if ty == "object" && !path.is_empty() {
            // A table of names (vehicle.overrides): one row per entry, or one for the table.
            match &v {
                Some(Value::Object(obj)) if !obj.is_empty() => {
                    for (k, x) in obj {
                        self.leaf(&join(path, k), x.clone(), ctx, out);
                    }
                }
                _ => self.leaf(path, v.unwrap_or(Value::Null), ctx, out),
            }
            return;
        }
        self.leaf(path, v.unwrap_or(Value::Null), ctx, out);
    }

    fn props(
        &self,
        s: &Map<String, Value>,
        obj: Option<&Map<String, Value>>,
        path: &str,
        ctx: &Origins,
        out: &mut Vec<Explained>,
        skip_kind: bool,
    ) {
        let Some(props) = s.get("properties").and_then(Value::as_object) else {
            return;
        };
        for (name, p) in ordered(props, path) {
            if skip_kind && name == "kind" {
                continue;
            }
            let child = obj.and_then(|o| o.get(name));
            self.values(p, child, &join(path, name), ctx, out);
        }
    }

    fn leaf(&self, path: &str, value: Value, ctx: &Origins, out: &mut Vec<Explained>) {
        out.push(Explained {
            path: path.to_string(),
            source: ctx.source(path),
            value,
        });
    }
}

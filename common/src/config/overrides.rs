//! `--set KEY=VALUE`: one scenario field changed from the command line.
//!
//! `KEY` is a dotted path into the scenario's TOML tree (`controller.kappa_1`,
//! `links.actuator.preset`, `medium.mac.kind`), where a segment may end in an array index
//! (`initial.eta_m[0]`). `VALUE` is a TOML value (`1.5`, `[1, 2, 3]`, `"half-duplex-pair"`,
//! `{ kind = "fixed", delay_s = 0.1 }`); a value that is not valid TOML is taken as a bare
//! string, so `--set links.actuator.preset=whoi-psk5000` works without shell quoting.
//!
//! Settings are applied in order to the scenario's TOML table, creating missing tables on
//! the way (a field the file leaves at its default can be set), and the result is parsed
//! and validated exactly like a file: an unknown key is rejected by the same
//! `deny_unknown_fields` rules, and a value out of range by [`Scenario::validate`],
//! naming the field. The effective scenario, and so the hash the nodes compare, includes
//! every setting.

use super::{ConfigError, Scenario};
use std::fmt;
use std::str::FromStr;

/// One `KEY=VALUE` setting.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The dotted path as given, e.g. `initial.eta_m[0]`.
    pub key: String,
    /// The path, parsed.
    path: Vec<Segment>,
    /// The value.
    pub value: toml::Value,
}

#[derive(Debug, Clone, PartialEq)]
enum Segment {
    Key(String),
    Index(usize),
}

/// Why a setting could not be parsed or applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--set {setting}: {message}")]
pub struct SettingError {
    /// The setting as given (or its key).
    pub setting: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

fn bad(setting: &str, message: impl Into<String>) -> SettingError {
    SettingError {
        setting: setting.to_string(),
        message: message.into(),
    }
}

fn parse_path(key: &str) -> Result<Vec<Segment>, SettingError> {
    if key.is_empty() {
        return Err(bad(
            key,
            "the key is empty (expected e.g. controller.kappa_1)",
        ));
    }
    let mut path = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                key,
                format!("{part:?} is not a key (letters, digits, _ and -, optionally [INDEX])"),
            ));
        }
        path.push(Segment::Key(name.to_string()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| bad(key, format!("unclosed [ in {part:?}")))?;
            let idx: usize = rest[1..close]
                .parse()
                .map_err(|_| bad(key, format!("{:?} is not an array index", &rest[1..close])))?;
            path.push(Segment::Index(idx));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(bad(key, format!("unexpected {rest:?} after an index")));
            }
        }
    }
    Ok(path)
}

/// Parses `VALUE` as a TOML value, or takes it as a bare string if it is not one.
fn parse_value(text: &str) -> toml::Value {
    let text = text.trim();
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| text.into()),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

impl Setting {
    /// A setting of `key` (a dotted path) to `value`.
    pub fn new(key: &str, value: toml::Value) -> Result<Self, SettingError> {
        Ok(Self {
            key: key.to_string(),
            path: parse_path(key)?,
            value,
        })
    }

    /// Applies this setting to a scenario's TOML table, creating missing tables.
    pub fn apply(&self, root: &mut toml::Table) -> Result<(), SettingError> {
        let mut node = RefMut::Table(root);
        let mut walked = String::new();
        let last = self.path.len() - 1;
        for (i, seg) in self.path.iter().enumerate() {
            let leaf = i == last;
            node = match (node, seg) {
                (RefMut::Table(t), Segment::Key(k)) => {
                    if !walked.is_empty() {
                        walked.push('.');
                    }
                    walked.push_str(k);
                    if leaf {
                        t.insert(k.clone(), self.value.clone());
                        return Ok(());
                    }
                    let next_is_index = matches!(self.path[i + 1], Segment::Index(_));
                    let entry = t.entry(k.clone()).or_insert_with(|| {
                        if next_is_index {
                            toml::Value::Array(Vec::new())
                        } else {
                            toml::Value::Table(toml::Table::new())
                        }
                    });
                    RefMut::from_value(entry, &walked, &self.key)?
                }
                (RefMut::Array(a), Segment::Index(idx)) => {
                    walked.push_str(&format!("[{idx}]"));
                    let len = a.len();
                    let slot = a.get_mut(*idx).ok_or_else(|| {
                        bad(
                            &self.key,
                            format!("{walked}: index out of range (the array has {len} elements)"),
                        )
                    })?;
                    if leaf {
                        *slot = self.value.clone();
                        return Ok(());
                    }
                    RefMut::from_value(slot, &walked, &self.key)?
                }
                (RefMut::Table(_), Segment::Index(_)) => {
                    return Err(bad(&self.key, format!("{walked} is a table, not an array")))
                }
                (RefMut::Array(_), Segment::Key(_)) => {
                    return Err(bad(&self.key, format!("{walked} is an array, not a table")))
                }
            };
        }
        Ok(())
    }
}

enum RefMut<'a> {
    Table(&'a mut toml::Table),
    Array(&'a mut Vec<toml::Value>),
}

impl<'a> RefMut<'a> {
    fn from_value(v: &'a mut toml::Value, walked: &str, key: &str) -> Result<Self, SettingError> {
        match v {
            toml::Value::Table(t) => Ok(RefMut::Table(t)),
            toml::Value::Array(a) => Ok(RefMut::Array(a)),
            other => Err(bad(
                key,
                format!(
                    "{walked} is a {}, so it has no fields or elements",
                    other.type_str()
                ),
            )),
        }
    }
}

impl FromStr for Setting {
    type Err = SettingError;

    /// Parses `KEY=VALUE` (see the module docs).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| bad(s, "expected KEY=VALUE, e.g. controller.kappa_1=50"))?;
        Setting::new(key.trim(), parse_value(value))
    }
}

/// Applies `settings` in order to `table` and parses and validates the result as a
/// scenario. An unknown key is reported naming the setting that introduced it.
pub fn scenario_from_table(
    mut table: toml::Table,
    settings: &[Setting],
) -> Result<Scenario, ConfigError> {
    for s in settings {
        s.apply(&mut table).map_err(ConfigError::Setting)?;
    }
    let s: Scenario = toml::Value::Table(table).try_into().map_err(|e| {
        let message = toml_message(&e);
        // Name the setting behind an unknown field, if one is.
        let culprit = settings.iter().rev().find(|s| {
            s.path.iter().any(|seg| match seg {
                Segment::Key(k) => message.contains(&format!("`{k}`")),
                Segment::Index(_) => false,
            })
        });
        match culprit {
            Some(c) if !settings.is_empty() => ConfigError::Setting(bad(&c.to_string(), message)),
            _ if !settings.is_empty() => ConfigError::Setting(bad(
                &settings
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(" "),
                message,
            )),
            _ => ConfigError::Setting(bad("", message)),
        }
    })?;
    s.validate()?;
    Ok(s)
}

fn toml_message(e: &toml::de::Error) -> String {
    e.message().trim().to_string()
}

impl Scenario {
    /// This scenario with `settings` applied (see [`Setting`]), validated.
    pub fn with_settings(&self, settings: &[Setting]) -> Result<Scenario, ConfigError> {
        if settings.is_empty() {
            return Ok(self.clone());
        }
        let table = toml::Table::try_from(self).map_err(|e| {
            ConfigError::Setting(bad("", format!("cannot serialise the scenario: {e}")))
        })?;
        scenario_from_table(table, settings)
    }

    /// Reads a scenario file, applies `settings` to its TOML table before parsing (so a
    /// setting may also complete or repair the file), then parses and validates.
    pub fn from_file_with(
        path: impl AsRef<std::path::Path>,
        settings: &[Setting],
    ) -> Result<Scenario, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        if settings.is_empty() {
            return Scenario::from_toml_str(&text);
        }
        let table: toml::Table = toml::from_str(&text)?;
        scenario_from_table(table, settings)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../scenarios/paper.toml");

    fn paper() -> Scenario {
        Scenario::from_toml_str(PAPER).unwrap()
    }

    fn set(s: &str) -> Setting {
        s.parse().unwrap()
    }

    #[test]
    fn values_parse_as_toml_or_bare_strings() {
        assert_eq!(set("a.b=1.5").value, toml::Value::Float(1.5));
        assert_eq!(set("a=7").value, toml::Value::Integer(7));
        assert_eq!(set("a=\"x y\"").value, toml::Value::String("x y".into()));
        assert_eq!(
            set("a=whoi-psk5000").value,
            toml::Value::String("whoi-psk5000".into())
        );
        assert_eq!(set("a=[1.0, 2.0]").value.as_array().unwrap().len(), 2);
        assert!(set("a={ kind = \"fixed\", delay_s = 0.1 }")
            .value
            .is_table());
    }

    #[test]
    fn bad_keys_are_named() {
        for bad in ["=1", "a..b=1", "a[x]=1", "a[1=2", "no-equals-sign", "a b=1"] {
            let e = bad.parse::<Setting>().unwrap_err();
            assert!(e.to_string().starts_with("--set "), "{e}");
        }
    }

    #[test]
    fn a_setting_changes_one_field() {
        let s = paper()
            .with_settings(&[set("controller.kappa_1=50"), set("initial.eta_m[1]=6.5")])
            .unwrap();
        assert_eq!(s.controller.kappa_1, 50.0);
        assert_eq!(s.initial.eta_m, [45.0, 6.5, 5.0]);
        let mut back = s.clone();
        back.controller.kappa_1 = 100.0;
        back.initial.eta_m[1] = 5.0;
        assert_eq!(back, paper(), "nothing else changed");
    }

    #[test]
    fn missing_tables_are_created() {
        let s = paper()
            .with_settings(&[set(
                "links.actuator.custom.propagation={ kind = \"fixed\", delay_s = 0.02 }",
            )])
            .unwrap();
        let cfg = s.link(crate::config::LinkId::Actuator).unwrap();
        assert_eq!(cfg.propagation.delay_s(), 0.02);
        let s = paper()
            .with_settings(&[set("links.sensor.preset=whoi-fsk80")])
            .unwrap();
        assert_eq!(s.links.sensor.label(), "whoi-fsk80");
    }

    #[test]
    fn unknown_paths_and_bad_values_are_named() {
        let e = paper()
            .with_settings(&[set("controller.kapa_1=50")])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("controller.kapa_1") && e.contains("kapa_1"),
            "{e}"
        );
        let e = paper()
            .with_settings(&[set("controller.kappa_1=-1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("controller.kappa_1"), "{e}");
        let e = paper()
            .with_settings(&[set("time.sample_s.x=1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("time.sample_s is a float"), "{e}");
        let e = paper()
            .with_settings(&[set("initial.eta_m[3]=1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("index out of range"), "{e}");
        let e = paper()
            .with_settings(&[set("controller.kappa_1=\"fast\"")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("kappa_1"), "{e}");
    }

    #[test]
    fn files_take_settings_before_parsing() {
        let dir = std::env::temp_dir().join(format!("murmur-set-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.toml");
        std::fs::write(&p, PAPER).unwrap();
        let s = Scenario::from_file_with(&p, &[set("seed=9")]).unwrap();
        assert_eq!(s.seed, 9);
        assert_eq!(Scenario::from_file_with(&p, &[]).unwrap(), paper());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

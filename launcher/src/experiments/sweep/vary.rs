//! `--vary KEY=LIST` and `--vary KEY=A:B:STEP`: any scenario field as a grid dimension.
//!
//! `KEY` is a `--set` path ([`Setting`]: a dotted path with `[i]` indices, e.g.
//! `controller.kappa_1`, `initial.eta_m[0]`, `vehicle.overrides.x_uu`), so a point is the
//! scenario with `--set KEY=VALUE` applied, validated like the file.
//!
//! The values are
//!
//! - `A:B:STEP`: `A, A + STEP, …` up to and including `B` ([`parse_range`], rounded to the
//!   decimals written). When `A`, `B` and `STEP` are all written as whole numbers the
//!   values are TOML integers (so integer fields such as `controller.rbf.nodes` take
//!   them), otherwise floats;
//! - or a comma-separated list of TOML values, each read as `--set` reads its value (a
//!   number, `"text"` or bare text, `true`, an inline `[array]` or `{ table }`; commas inside
//!   brackets, braces or quotes do not separate items), e.g. `25,50,100` or
//!   `whoi-psk5000,nanomodem`. One value is a one-point list.
//!
//! A value's cell in `runs.csv` and `grid.csv` is [`cell`]: a number as Rust prints it
//! (shortest text that reads back to the same value), a string bare, anything else as
//! inline TOML. Duplicate values and non-finite numbers are refused.

use crate::experiments::ranges::{parse_range, Domain, MAX_POINTS};
use murmur_common::config::Setting;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// One `--vary` dimension: a scenario key and its values, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryDim {
    /// The dotted `--set` path.
    pub key: String,
    /// The values, in grid order.
    pub values: Vec<toml::Value>,
}

/// A `--vary` or `--sample` argument that could not be parsed: the argument and what is
/// wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArgError {
    /// `--vary` or `--sample`.
    pub option: &'static str,
    /// The argument as given.
    pub text: String,
    /// What is wrong.
    pub problem: String,
}

impl fmt::Display for ArgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}: {}", self.option, self.text, self.problem)
    }
}

impl std::error::Error for ArgError {}

/// Split `KEY=SPEC`, checking the key's syntax with [`Setting::new`].
pub(super) fn split_key<'a>(
    option: &'static str,
    text: &'a str,
    example: &str,
) -> Result<(&'a str, &'a str), ArgError> {
    let err = |problem: String| ArgError {
        option,
        text: text.to_string(),
        problem,
    };
    let (key, spec) = text
        .split_once('=')
        .ok_or_else(|| err(format!("expected KEY={example}")))?;
    let key = key.trim();
    Setting::new(key, toml::Value::Integer(0)).map_err(|e| err(e.message))?;
    if spec.trim().is_empty() {
        return Err(err(format!(
            "no values after the =; expected KEY={example}"
        )));
    }
    Ok((key, spec.trim()))
}

/// The CSV cell of a value (see the module docs).
pub fn cell(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.to_string(),
    }
}

/// Split a list at the commas outside brackets, braces and quotes.
fn split_top_level(text: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let (mut depth, mut quote, mut start) = (0i32, None::<char>, 0);
    for (i, c) in text.char_indices() {
        match (quote, c) {
            (Some(q), _) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

/// Whether `text` is written as a whole number (`-3`, `40`), not `4.0` or `1e3`.
fn is_whole(text: &str) -> bool {
    let t = text.trim();
    let digits = t.strip_prefix(['-', '+']).unwrap_or(t);
    !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())
}

impl FromStr for VaryDim {
    type Err = ArgError;

    /// Parses `KEY=A:B:STEP` or `KEY=V1,V2,…` (see the module docs).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        const EXAMPLE: &str = "A:B:STEP or KEY=V1,V2,… (e.g. controller.kappa_1=25,50,100)";
        let (key, spec) = split_key("--vary", text, EXAMPLE)?;
        let err = |problem: String| ArgError {
            option: "--vary",
            text: text.to_string(),
            problem,
        };
        let quoted_or_nested = spec.starts_with(['"', '\'', '[', '{']);
        let values = if spec.contains(':') && !quoted_or_nested {
            let parts: Vec<&str> = spec.split(':').collect();
            let xs = parse_range(
                &format!("--vary {key}"),
                spec,
                Domain::closed(f64::MIN, f64::MAX),
            )
            .map_err(|e| err(e.problem))?;
            if parts.iter().all(|p| is_whole(p)) {
                xs.iter()
                    .map(|x| toml::Value::Integer(x.round() as i64))
                    .collect()
            } else {
                xs.into_iter().map(toml::Value::Float).collect()
            }
        } else {
            let mut values: Vec<toml::Value> = Vec::new();
            for item in split_top_level(spec) {
                let item = item.trim();
                if item.is_empty() {
                    return Err(err("the list has an empty item".into()));
                }
                // The value is read exactly as `--set KEY=VALUE` reads it.
                let value = Setting::from_str(&format!("{key}={item}"))
                    .map_err(|e| err(e.message))?
                    .value;
                if let toml::Value::Float(x) = value {
                    if !x.is_finite() {
                        return Err(err(format!("the value {item} is not finite")));
                    }
                }
                if values.iter().any(|v| cell(v) == cell(&value)) {
                    return Err(err(format!("the value {item} is given twice")));
                }
                values.push(value);
                if values.len() > MAX_POINTS {
                    return Err(err(format!("more than the {MAX_POINTS} values allowed")));
                }
            }
            values
        };
        Ok(VaryDim {
            key: key.to_string(),
            values,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vary(s: &str) -> Result<VaryDim, ArgError> {
        s.parse()
    }

    #[test]
    fn ranges_give_floats_or_integers_as_written() -> Result<(), ArgError> {
        let v = vary("controller.kappa_1=25:100:25")?;
        assert_eq!(v.key, "controller.kappa_1");
        assert_eq!(
            v.values,
            [25, 50, 75, 100].map(toml::Value::Integer).to_vec()
        );
        let v = vary("initial.eta_m[0]=40:41:0.5")?;
        assert_eq!(
            v.values,
            [40.0, 40.5, 41.0].map(toml::Value::Float).to_vec()
        );
        let v = vary("controller.xi_s=0.01:0.03:0.01")?;
        assert_eq!(cell(&v.values[2]), "0.03");
        Ok(())
    }

    #[test]
    fn lists_take_toml_values_and_bare_strings() -> Result<(), ArgError> {
        let v = vary("links.actuator.preset=ideal, whoi-psk5000")?;
        assert_eq!(
            v.values,
            vec![
                toml::Value::String("ideal".into()),
                toml::Value::String("whoi-psk5000".into())
            ]
        );
        let v = vary("initial.eta_m=[45, 5, 5],[40, 5, 5]")?;
        assert_eq!(v.values.len(), 2);
        assert_eq!(cell(&v.values[0]), "[45, 5, 5]");
        let v = vary("controller.kappa_2=0.5")?;
        assert_eq!(v.values, vec![toml::Value::Float(0.5)]);
        assert_eq!(cell(&toml::Value::Float(1e-7)), "1e-7");
        assert_eq!(cell(&toml::Value::Float(50.0)), "50.0");
        Ok(())
    }

    #[test]
    fn bad_specs_are_named() {
        for (text, needle) in [
            ("controller.kappa_1", "expected KEY="),
            ("controller.kappa_1=", "no values"),
            ("=1,2", "the key is empty"),
            ("a..b=1", "is not a key"),
            ("x=1,,2", "empty item"),
            ("x=1,1", "given twice"),
            ("x=nan", "not finite"),
            ("x=1:0:1", "inverted"),
            ("x=0:1:0", "step must be > 0"),
            ("x=0:1", "colon-separated"),
        ] {
            let e = vary(text).expect_err(text).to_string();
            assert!(e.starts_with("--vary "), "{text}: {e}");
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}

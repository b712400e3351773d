//! Trigger rules on the command line: a compact spec parsed into a [`TriggerRule`].
//!
//! | spec | rule |
//! | --- | --- |
//! | `paper` | [`TriggerRule::Paper`], rule (16) with the scenario's κ1, κ2 |
//! | `time`, `time:N` | [`TriggerRule::TimeTriggered`], every N ≥ 1 samples (default 1) |
//! | `fixed:M` | [`TriggerRule::FixedThreshold`], m = M > 0 |
//! | `relative:D:M` | [`TriggerRule::RelativeThreshold`], δ = D ∈ (0, 1), m = M > 0 |
//! | `sod:D` or `sod:DX:DM:DN` | [`TriggerRule::SendOnDelta`], Δ > 0 on every axis (one value for all three, or one per axis) |
//!
//! The scenario file's kind names are accepted as aliases of the short names:
//! `time-triggered`, `fixed-threshold`, `relative-threshold`, `send-on-delta`.
//! [`rule_spec`] turns a rule back into its short spec, and parsing that spec gives the
//! same rule again.

use murmur_common::config::TriggerRule;
use std::fmt;

/// The forms [`parse_rule`] accepts, as shown in its error messages.
pub const RULE_FORMS: &str =
    "paper | time | time:N (N ≥ 1) | fixed:M (M > 0) | relative:D:M (0 < D < 1, M > 0) | \
     sod:D or sod:DX:DM:DN (each > 0)";

/// A rule spec that could not be parsed: the spec as given, what is wrong, and the
/// allowed forms.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RuleSpecError {
    /// The spec as given.
    pub spec: String,
    /// What is wrong with it.
    pub problem: String,
}

impl fmt::Display for RuleSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid trigger rule {:?}: {}; allowed forms: {RULE_FORMS}",
            self.spec, self.problem
        )
    }
}

impl std::error::Error for RuleSpecError {}

fn number(spec: &str, what: &str, text: &str) -> Result<f64, RuleSpecError> {
    let err = |problem: String| RuleSpecError {
        spec: spec.to_string(),
        problem,
    };
    let x: f64 = text
        .trim()
        .parse()
        .map_err(|_| err(format!("{what} must be a number, got {text:?}")))?;
    if !x.is_finite() {
        return Err(err(format!("{what} must be finite, got {text:?}")));
    }
    Ok(x)
}

fn positive(spec: &str, what: &str, text: &str) -> Result<f64, RuleSpecError> {
    let x = number(spec, what, text)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(RuleSpecError {
            spec: spec.to_string(),
            problem: format!("{what} must be > 0, got {text}"),
        })
    }
}

/// Parse one rule spec (see the module docs for the forms). The values are checked with
/// the same ranges as the scenario file's `[trigger.rule]`.
pub fn parse_rule(spec: &str) -> Result<TriggerRule, RuleSpecError> {
    let err = |problem: String| RuleSpecError {
        spec: spec.to_string(),
        problem,
    };
    let trimmed = spec.trim();
    if trimmed.is_empty() {
        return Err(err("the spec is empty".into()));
    }
    let mut parts = trimmed.split(':');
    let kind = parts.next().unwrap_or_default().trim();
    let args: Vec<&str> = parts.collect();
    let arity = |allowed: &[usize]| -> Result<(), RuleSpecError> {
        if allowed.contains(&args.len()) {
            Ok(())
        } else {
            let want = allowed
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(" or ");
            Err(err(format!(
                "`{kind}` takes {want} value(s) after it, got {}",
                args.len()
            )))
        }
    };
    match kind {
        "paper" => {
            arity(&[0])?;
            Ok(TriggerRule::Paper)
        }
        "time" | "time-triggered" => {
            arity(&[0, 1])?;
            let every = match args.first() {
                None => 1,
                Some(n) => {
                    let n = n.trim();
                    let every: u32 = n.parse().map_err(|_| {
                        err(format!(
                            "the period N must be a whole number of samples ≥ 1, got {n:?}"
                        ))
                    })?;
                    if every == 0 {
                        return Err(err("the period N must be ≥ 1 sample, got 0".into()));
                    }
                    every
                }
            };
            Ok(TriggerRule::TimeTriggered { every })
        }
        "fixed" | "fixed-threshold" => {
            arity(&[1])?;
            let m = positive(spec, "the threshold M", args[0])?;
            Ok(TriggerRule::FixedThreshold { m })
        }
        "relative" | "relative-threshold" => {
            arity(&[2])?;
            let delta = number(spec, "D", args[0])?;
            if !(delta > 0.0 && delta < 1.0) {
                return Err(err(format!("D must be in (0, 1), got {}", args[0].trim())));
            }
            let m = positive(spec, "M", args[1])?;
            Ok(TriggerRule::RelativeThreshold { delta, m })
        }
        "sod" | "send-on-delta" => {
            arity(&[1, 3])?;
            let mut delta = [0.0; 3];
            if args.len() == 1 {
                delta = [positive(spec, "D", args[0])?; 3];
            } else {
                for (k, (d, name)) in delta.iter_mut().zip(["DX", "DM", "DN"]).enumerate() {
                    *d = positive(spec, name, args[k])?;
                }
            }
            Ok(TriggerRule::SendOnDelta { delta })
        }
        other => Err(err(format!("unknown rule kind {other:?}"))),
    }
}

/// Parse a comma-separated list of rule specs (e.g. `paper,time:4,fixed:5`). An empty
/// list, or an empty item, is an error.
pub fn parse_rules(list: &str) -> Result<Vec<TriggerRule>, RuleSpecError> {
    if list.trim().is_empty() {
        return Err(RuleSpecError {
            spec: list.to_string(),
            problem: "the list of rules is empty".into(),
        });
    }
    list.split(',').map(parse_rule).collect()
}

/// The short spec of a rule, e.g. `relative:0.1:1`; [`parse_rule`] of it gives the rule
/// back. Send-on-delta with three equal thresholds prints as `sod:D:D:D`.
pub fn rule_spec(rule: &TriggerRule) -> String {
    match rule {
        TriggerRule::Paper => "paper".into(),
        TriggerRule::TimeTriggered { every: 1 } => "time".into(),
        TriggerRule::TimeTriggered { every } => format!("time:{every}"),
        TriggerRule::FixedThreshold { m } => format!("fixed:{m}"),
        TriggerRule::RelativeThreshold { delta, m } => format!("relative:{delta}:{m}"),
        TriggerRule::SendOnDelta { delta } => {
            format!("sod:{}:{}:{}", delta[0], delta[1], delta[2])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper() {
        assert_eq!(parse_rule("paper"), Ok(TriggerRule::Paper));
        assert_eq!(parse_rule(" paper "), Ok(TriggerRule::Paper));
    }

    #[test]
    fn time_triggered_default_and_period() {
        assert_eq!(
            parse_rule("time"),
            Ok(TriggerRule::TimeTriggered { every: 1 })
        );
        assert_eq!(
            parse_rule("time:4"),
            Ok(TriggerRule::TimeTriggered { every: 4 })
        );
        assert_eq!(
            parse_rule("time-triggered:2"),
            Ok(TriggerRule::TimeTriggered { every: 2 })
        );
    }

    #[test]
    fn fixed_threshold() {
        assert_eq!(
            parse_rule("fixed:5"),
            Ok(TriggerRule::FixedThreshold { m: 5.0 })
        );
        assert_eq!(
            parse_rule("fixed-threshold:0.5"),
            Ok(TriggerRule::FixedThreshold { m: 0.5 })
        );
    }

    #[test]
    fn relative_threshold() {
        assert_eq!(
            parse_rule("relative:0.1:1"),
            Ok(TriggerRule::RelativeThreshold { delta: 0.1, m: 1.0 })
        );
    }

    #[test]
    fn send_on_delta_one_or_three_values() {
        assert_eq!(
            parse_rule("sod:5:6:7"),
            Ok(TriggerRule::SendOnDelta {
                delta: [5.0, 6.0, 7.0]
            })
        );
        assert_eq!(
            parse_rule("sod:2"),
            Ok(TriggerRule::SendOnDelta {
                delta: [2.0, 2.0, 2.0]
            })
        );
    }

    #[test]
    fn list_of_rules() {
        let rules = parse_rules("paper,time,fixed:10,relative:0.1:1,sod:5:5:5").unwrap();
        assert_eq!(rules.len(), 5);
        assert_eq!(rules[2], TriggerRule::FixedThreshold { m: 10.0 });
    }

    #[test]
    fn spec_round_trips() {
        for spec in [
            "paper",
            "time",
            "time:4",
            "fixed:5",
            "fixed:0.25",
            "relative:0.1:1",
            "sod:5:5:5",
            "sod:1.5:2:3",
        ] {
            let rule = parse_rule(spec).unwrap();
            assert_eq!(rule_spec(&rule), spec);
            assert_eq!(parse_rule(&rule_spec(&rule)).unwrap(), rule);
        }
    }

    #[test]
    fn bad_specs_name_the_spec_and_the_forms() {
        for (spec, needle) in [
            ("", "empty"),
            ("bogus", "unknown rule kind \"bogus\""),
            ("paper:1", "takes 0 value(s)"),
            ("time:0", "≥ 1"),
            ("time:1.5", "whole number"),
            ("time:4:5", "takes 0 or 1 value(s)"),
            ("fixed", "takes 1 value(s)"),
            ("fixed:-1", "must be > 0"),
            ("fixed:abc", "must be a number"),
            ("fixed:inf", "finite"),
            ("relative:1:1", "(0, 1)"),
            ("relative:0.1", "takes 2 value(s)"),
            ("relative:0.1:0", "M must be > 0"),
            ("sod:1:2", "takes 1 or 3 value(s)"),
            ("sod:1:0:1", "DM must be > 0"),
        ] {
            let e = parse_rule(spec).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(needle), "{spec:?}: {msg}");
            assert!(msg.contains(&format!("{spec:?}")), "{spec:?}: {msg}");
            assert!(msg.contains("allowed forms"), "{spec:?}: {msg}");
        }
        assert!(parse_rules("paper,,time").is_err());
        assert!(parse_rules("  ").is_err());
    }
}

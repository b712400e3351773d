//! Parameter ranges and lists on the command line.
//!
//! A range `A:B:STEP` is `A, A + STEP, …` up to and including `B` (B is included when it
//! lies on the grid, within 1e-9 of a step); a single value `A` is the one-point range.
//! A list is comma-separated values, `A,B,C`. Every value is rounded to the decimal
//! places written in the spec (so `0:0.045:0.005` gives exactly `0.015`, not
//! `0.015000000000000001`), which keeps grid points stable across runs and resumes.

use std::fmt;

/// Largest number of points one range or list may expand to.
pub const MAX_POINTS: usize = 100_000;

/// A range or list that could not be parsed: the option, the text given, and what is
/// wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RangeError {
    /// The option, e.g. `--delay`.
    pub option: String,
    /// The text given.
    pub text: String,
    /// What is wrong with it.
    pub problem: String,
}

impl fmt::Display for RangeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {:?}: {}", self.option, self.text, self.problem)
    }
}

impl std::error::Error for RangeError {}

/// The allowed values of a parameter: a closed interval, and whether its lower end is
/// excluded (a bit rate must be > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Smallest allowed value.
    pub min: f64,
    /// Whether `min` itself is excluded.
    pub min_exclusive: bool,
    /// Largest allowed value.
    pub max: f64,
}

impl Domain {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        Self {
            min,
            min_exclusive: false,
            max,
        }
    }

    /// `(min, max]`.
    pub const fn left_open(min: f64, max: f64) -> Self {
        Self {
            min,
            min_exclusive: true,
            max,
        }
    }

    fn contains(&self, x: f64) -> bool {
        let lo_ok = if self.min_exclusive {
            x > self.min
        } else {
            x >= self.min
        };
        lo_ok && x <= self.max
    }

    fn describe(&self) -> String {
        let open = if self.min_exclusive { '(' } else { '[' };
        format!("{open}{}, {}]", self.min, self.max)
    }
}

/// Decimal places written in a number (`None` for exponent notation).
fn decimals(text: &str) -> Option<usize> {
    let t = text.trim();
    if t.contains(['e', 'E']) {
        return None;
    }
    Some(t.split_once('.').map_or(0, |(_, frac)| frac.len()))
}

/// Round `x` to `places` decimals, or to 12 significant digits if `places` is `None`.
fn round_to(x: f64, places: Option<usize>) -> f64 {
    let s = match places {
        Some(p) => format!("{x:.p$}"),
        None => format!("{x:.11e}"),
    };
    let y: f64 = s.parse().unwrap_or(x);
    // Avoid "-0" in outputs.
    if y == 0.0 {
        0.0
    } else {
        y
    }
}

struct Ctx<'a> {
    option: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, problem: impl Into<String>) -> RangeError {
        RangeError {
            option: self.option.to_string(),
            text: self.text.to_string(),
            problem: problem.into(),
        }
    }

    fn number(&self, part: &str, what: &str) -> Result<f64, RangeError> {
        let x: f64 = part
            .trim()
            .parse()
            .map_err(|_| self.err(format!("{what} must be a number, got {:?}", part.trim())))?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(format!("{what} must be finite, got {}", part.trim())))
        }
    }

    fn check(&self, x: f64, domain: Domain) -> Result<f64, RangeError> {
        if domain.contains(x) {
            Ok(x)
        } else {
            Err(self.err(format!(
                "value {x} is outside the allowed {}",
                domain.describe()
            )))
        }
    }
}

/// Parse `A:B:STEP` (or a single value `A`) for `option`, every value inside `domain`.
///
/// Errors: empty text, a non-number, `STEP ≤ 0`, `A > B` (inverted), a value outside the
/// domain, or more than [`MAX_POINTS`] points.
pub fn parse_range(option: &str, text: &str, domain: Domain) -> Result<Vec<f64>, RangeError> {
    let c = Ctx { option, text };
    if text.trim().is_empty() {
        return Err(c.err("the range is empty; give A:B:STEP or a single value A"));
    }
    let parts: Vec<&str> = text.split(':').collect();
    match parts.as_slice() {
        [a] => Ok(vec![c.check(c.number(a, "the value")?, domain)?]),
        [a, b, step] => {
            let (lo, hi, st) = (
                c.number(a, "the start A")?,
                c.number(b, "the end B")?,
                c.number(step, "the step STEP")?,
            );
            if st <= 0.0 {
                return Err(c.err(format!("the step must be > 0, got {}", step.trim())));
            }
            if lo > hi {
                return Err(c.err(format!(
                    "the range is inverted: start {lo} > end {hi} (give A ≤ B)"
                )));
            }
            let span = (hi - lo) / st;
            if span + 1.0 > MAX_POINTS as f64 {
                return Err(c.err(format!(
                    "{} points, more than the {MAX_POINTS} allowed",
                    span.floor() + 1.0
                )));
            }
            let n = (span + 1e-9).floor() as usize + 1;
            let places = match (decimals(a), decimals(b), decimals(step)) {
                (Some(x), Some(y), Some(z)) => Some(x.max(y).max(z)),
                _ => None,
            };
            (0..n)
                .map(|i| c.check(round_to(lo + i as f64 * st, places), domain))
                .collect()
        }
        _ => Err(c.err(format!(
            "expected A:B:STEP or a single value A, got {} colon-separated parts",
            parts.len()
        ))),
    }
}

/// Parse a comma-separated list of values for `option`, each inside `domain`. Duplicates
/// are an error (they would be the same grid point twice).
pub fn parse_list(option: &str, text: &str, domain: Domain) -> Result<Vec<f64>, RangeError> {
    let c = Ctx { option, text };
    if text.trim().is_empty() {
        return Err(c.err("the list is empty; give values separated by commas"));
    }
    let mut out = Vec::new();
    for part in text.split(',') {
        if part.trim().is_empty() {
            return Err(c.err("the list has an empty item"));
        }
        let x = c.check(c.number(part, "each value")?, domain)?;
        if out.contains(&x) {
            return Err(c.err(format!("the value {x} is given twice")));
        }
        out.push(x);
        if out.len() > MAX_POINTS {
            return Err(c.err(format!("more than the {MAX_POINTS} values allowed")));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: Domain = Domain::closed(0.0, 100.0);

    #[test]
    fn inclusive_range_with_exact_decimals() {
        let v = parse_range("--delay", "0:0.045:0.005", D).unwrap();
        assert_eq!(v.len(), 10);
        assert_eq!(v[3], 0.015);
        assert_eq!(v[9], 0.045);
        let v = parse_range("--loss", "0:0.45:0.05", Domain::closed(0.0, 1.0)).unwrap();
        assert_eq!(v.len(), 10);
        assert_eq!(v[6], 0.3);
    }

    #[test]
    fn end_off_grid_is_not_included() {
        assert_eq!(
            parse_range("--delay", "0:1:0.3", D).unwrap(),
            vec![0.0, 0.3, 0.6, 0.9]
        );
    }

    #[test]
    fn single_value_and_degenerate_range() {
        assert_eq!(parse_range("--delay", "0.25", D).unwrap(), vec![0.25]);
        assert_eq!(parse_range("--delay", "2:2:1", D).unwrap(), vec![2.0]);
    }

    #[test]
    fn bad_ranges_are_rejected_by_name() {
        for (text, needle) in [
            ("", "empty"),
            ("1:0:0.1", "inverted"),
            ("0:1:0", "step must be > 0"),
            ("0:1:-0.1", "step must be > 0"),
            ("0:x:0.1", "end B must be a number"),
            ("0:1", "2 colon-separated parts"),
            ("0:200:50", "outside the allowed [0, 100]"),
            ("0:1:1e-9", "more than the"),
            ("nan", "finite"),
        ] {
            let e = parse_range("--delay", text, D).unwrap_err().to_string();
            assert!(e.starts_with("--delay"), "{text:?}: {e}");
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn lists() {
        let dom = Domain::left_open(0.0, 1e9);
        assert_eq!(
            parse_list("--bitrate", "80, 463,5000", dom).unwrap(),
            vec![80.0, 463.0, 5000.0]
        );
        for (text, needle) in [
            ("", "empty"),
            ("80,,5000", "empty item"),
            ("0", "outside the allowed (0, 1000000000]"),
            ("80,80", "twice"),
            ("fast", "must be a number"),
        ] {
            let e = parse_list("--bitrate", text, dom).unwrap_err().to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }
}

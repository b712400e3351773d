//! The allowed interval of a scenario value, defined once for both the validation and the
//! reference.
//!
//! A field's interval is a [`Range`] constant. The validation checks a value against it
//! ([`Range::check`], whose message is the one `FieldError` shows), and the field carries
//! the same constant as a schema annotation,
//!
//! ```text
//! /// κ1 of (16)-(17).
//! #[schemars(extend("x-range" = Range::POSITIVE))]
//! pub kappa_1: f64,
//! ```
//!
//! which `docs/scenario-reference.md` prints with [`Range`]'s `Display` ([`super::reference`]). A test feeds every
//! annotated field's boundary values through [`Scenario::validate`](super::Scenario::validate),
//! so the two cannot disagree. Ranges that depend on another field (μ_0 > μ_∞, a sample time
//! that divides the horizon) stay in the validation and the field's doc comment.
//!
//! ```
//! use murmur_common::config::Range;
//!
//! assert_eq!(Range::FRACTION.to_string(), "(0, 1]");
//! assert!(Range::FRACTION.contains(1.0) && !Range::FRACTION.contains(0.0));
//! let e = Range::POSITIVE.check("controller.kappa_1", -1.0).unwrap_err();
//! assert_eq!(e.to_string(), "controller.kappa_1: must be finite and > 0, got -1");
//! ```

use super::FieldError;
use serde::{Deserialize, Serialize};
use std::fmt;

/// One end of a [`Range`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum End {
    /// No bound (but the value must be finite).
    Unbounded,
    /// The bound is allowed.
    Closed(f64),
    /// The bound is excluded.
    Open(f64),
}

/// An interval of finite values, optionally without zero. It serialises as itself (the
/// schema annotation `x-range`), which the reference reads back and prints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// The lower end.
    pub lo: End,
    /// The upper end.
    pub hi: End,
    /// Zero excluded (e.g. ϱ, whose square is a determinant).
    pub nonzero: bool,
}

impl Range {
    /// Any finite value.
    pub const FINITE: Range = Range::new(End::Unbounded, End::Unbounded);
    /// Finite and non-zero.
    pub const NONZERO: Range = Range {
        nonzero: true,
        ..Range::FINITE
    };
    /// Finite and > 0.
    pub const POSITIVE: Range = Range::new(End::Open(0.0), End::Unbounded);
    /// Finite and ≥ 0.
    pub const NON_NEGATIVE: Range = Range::new(End::Closed(0.0), End::Unbounded);
    /// (0, 1]: a fraction that may be whole (δ of the funnel, the observer's gain).
    pub const FRACTION: Range = Range::new(End::Open(0.0), End::Closed(1.0));
    /// (0, 1): a fraction strictly inside.
    pub const OPEN_UNIT: Range = Range::new(End::Open(0.0), End::Open(1.0));
    /// [0, 1]: a probability.
    pub const PROBABILITY: Range = Range::new(End::Closed(0.0), End::Closed(1.0));
    /// An integer count ≥ 1.
    pub const AT_LEAST_ONE: Range = Range::new(End::Closed(1.0), End::Unbounded);

    /// The interval between `lo` and `hi`.
    pub const fn new(lo: End, hi: End) -> Self {
        Self {
            lo,
            hi,
            nonzero: false,
        }
    }

    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Self::new(End::Closed(lo), End::Closed(hi))
    }

    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Self::new(End::Open(lo), End::Closed(hi))
    }

    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Self {
        Self::new(End::Open(lo), End::Open(hi))
    }

    /// True if `x` is finite and inside.
    pub fn contains(&self, x: f64) -> bool {
        let lo = match self.lo {
            End::Unbounded => true,
            End::Closed(l) => x >= l,
            End::Open(l) => x > l,
        };
        let hi = match self.hi {
            End::Unbounded => true,
            End::Closed(h) => x <= h,
            End::Open(h) => x < h,
        };
        x.is_finite() && lo && hi && !(self.nonzero && x == 0.0)
    }

    /// What the validation says a value must be: `finite and > 0`, `in (0, 1]`, ….
    pub fn phrase(&self) -> String {
        match (self.lo, self.hi) {
            (End::Unbounded, End::Unbounded) if self.nonzero => "finite and non-zero".into(),
            (End::Unbounded, End::Unbounded) => "finite".into(),
            (End::Unbounded, _) | (_, End::Unbounded) => format!("finite and {self}"),
            _ => format!("in {self}"),
        }
    }

    /// `Ok` if `x` is inside, else the field error `FIELD: must be PHRASE, got X`.
    pub fn check(&self, field: &str, x: f64) -> Result<(), FieldError> {
        if self.contains(x) {
            Ok(())
        } else {
            Err(FieldError {
                field: field.to_string(),
                message: format!("must be {}, got {x}", self.phrase()),
            })
        }
    }

    /// Values just outside each finite end and, for a closed end, the end itself: what a
    /// test feeds through the validation. `(value, allowed)`.
    pub fn probes(&self) -> Vec<(f64, bool)> {
        let mut v = Vec::new();
        let step = |x: f64| 1e-6 * x.abs().max(1.0);
        match self.lo {
            End::Unbounded => {}
            End::Closed(l) => v.extend([(l, true), (l - step(l), false)]),
            End::Open(l) => v.push((l, false)),
        }
        match self.hi {
            End::Unbounded => {}
            End::Closed(h) => v.extend([(h, true), (h + step(h), false)]),
            End::Open(h) => v.push((h, false)),
        }
        if self.nonzero {
            v.push((0.0, false));
        }
        v.push((f64::NAN, false));
        v
    }
}

impl fmt::Display for Range {
    /// `(0, 1]`, `> 0`, `≥ 1`, `finite`, `≠ 0`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.lo, self.hi) {
            (End::Unbounded, End::Unbounded) if self.nonzero => write!(f, "≠ 0"),
            (End::Unbounded, End::Unbounded) => write!(f, "finite"),
            (End::Closed(l), End::Unbounded) => write!(f, "≥ {l}"),
            (End::Open(l), End::Unbounded) => write!(f, "> {l}"),
            (End::Unbounded, End::Closed(h)) => write!(f, "≤ {h}"),
            (End::Unbounded, End::Open(h)) => write!(f, "< {h}"),
            (lo, hi) => {
                match lo {
                    End::Closed(l) => write!(f, "[{l}, ")?,
                    _ => write!(f, "({}, ", end_value(lo))?,
                }
                match hi {
                    End::Closed(h) => write!(f, "{h}]"),
                    _ => write!(f, "{})", end_value(hi)),
                }
            }
        }
    }
}

fn end_value(e: End) -> f64 {
    match e {
        End::Closed(x) | End::Open(x) => x,
        End::Unbounded => f64::NAN,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn texts_and_messages() {
        assert_eq!(Range::POSITIVE.to_string(), "> 0");
        assert_eq!(Range::FRACTION.to_string(), "(0, 1]");
        assert_eq!(Range::closed(0.0, 100.0).to_string(), "[0, 100]");
        assert_eq!(Range::open(0.0, 90.0).to_string(), "(0, 90)");
        let e = Range::POSITIVE.check("a.b", -1.0).unwrap_err();
        assert_eq!(e.to_string(), "a.b: must be finite and > 0, got -1");
        let e = Range::FRACTION.check("d", 1.5).unwrap_err();
        assert_eq!(e.to_string(), "d: must be in (0, 1], got 1.5");
        assert!(Range::NONZERO.check("r", 0.0).is_err());
        assert!(Range::FINITE.check("r", f64::INFINITY).is_err());
    }

    #[test]
    fn probes_sit_on_the_right_side() {
        for r in [
            Range::POSITIVE,
            Range::FRACTION,
            Range::PROBABILITY,
            Range::OPEN_UNIT,
            Range::NONZERO,
            Range::closed(1.0, 4096.0),
        ] {
            for (x, ok) in r.probes() {
                assert_eq!(r.contains(x), ok, "{r} at {x}");
            }
        }
    }
}

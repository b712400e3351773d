//! `--sample KEY=normal(MEAN,SD)` / `KEY=uniform(A,B)` with `--samples N`: Monte-Carlo
//! draws of scenario fields.
//!
//! # The draws
//!
//! All `N × K` values (N draws of the K sampled keys) come from one ChaCha20 stream seeded
//! with `--sample-seed` (`rand_chacha::ChaCha20Rng::seed_from_u64`), in order: draw 0 takes
//! one value of each key in the order the `--sample` options were given, then draw 1, and
//! so on. Every draw is made before any run, whatever `--shard` selects, so every shard,
//! resume and merge sees the same values, and the values of draw i do not depend on N.
//!
//! - `uniform(A, B)`: `A + (B − A) u` with `u` uniform in [0, 1) (53 random bits);
//! - `normal(MEAN, SD)`: `MEAN + SD z`, with `z` from the Box–Muller transform of two such
//!   uniforms, `z = √(−2 ln(1 − u1)) cos(2π u2)` (each normal value uses two uniforms).
//!
//! A drawn value is applied as `--set KEY=VALUE` with a TOML float, so it reaches anything
//! `--set` reaches: the initial state (`initial.eta_m[0]`, `initial.zeta_rad[2]`), vehicle
//! coefficients (`vehicle.overrides.NAME`), gains, funnel and trigger parameters. A draw
//! that the scenario's validation rejects (e.g. an initial error outside the funnel) is
//! recorded as an `invalid` row, not an error (see the sweep's module docs).

use super::vary::{split_key, ArgError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A distribution of one sampled key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Distribution {
    /// Normal with mean `mean` and standard deviation `sd` ≥ 0.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (0: always the mean).
        sd: f64,
    },
    /// Uniform on [`low`, `high`), `low` < `high`.
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
    },
}

impl fmt::Display for Distribution {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Distribution::Normal { mean, sd } => write!(f, "normal({mean}, {sd})"),
            Distribution::Uniform { low, high } => write!(f, "uniform({low}, {high})"),
        }
    }
}

impl Distribution {
    /// One value from `rng` (see the module docs).
    pub fn draw(&self, rng: &mut ChaCha20Rng) -> f64 {
        match *self {
            Distribution::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            Distribution::Normal { mean, sd } => {
                let (u1, u2) = (rng.random::<f64>(), rng.random::<f64>());
                let z = (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                mean + sd * z
            }
        }
    }

    /// A typical value (the mean, or the middle of the interval), used to check a key
    /// before any draw.
    pub fn typical(&self) -> f64 {
        match *self {
            Distribution::Normal { mean, .. } => mean,
            Distribution::Uniform { low, high } => 0.5 * (low + high),
        }
    }
}

/// One `--sample` option: a scenario key and its distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleDim {
    /// The dotted `--set` path.
    pub key: String,
    /// Its distribution.
    pub distribution: Distribution,
}

/// The Monte-Carlo part of a sweep: how many draws, the seed, the sampled keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sampling {
    /// Draws (`--samples`).
    pub count: u32,
    /// Seed of the draws (`--sample-seed`).
    pub seed: u64,
    /// The sampled keys, in draw order.
    pub keys: Vec<SampleDim>,
}

impl Sampling {
    /// Every draw: `count` rows of one value per key (see the module docs).
    pub fn draws(&self) -> Vec<Vec<f64>> {
        let mut rng = ChaCha20Rng::seed_from_u64(self.seed);
        (0..self.count)
            .map(|_| {
                self.keys
                    .iter()
                    .map(|k| k.distribution.draw(&mut rng))
                    .collect()
            })
            .collect()
    }
}

/// Parse `--samples`: a whole number ≥ 1.
pub fn parse_samples(text: &str) -> Result<u32, String> {
    match text.trim().parse::<u32>() {
        Ok(n) if n >= 1 => Ok(n),
        Ok(_) => Err("must be ≥ 1 (the number of Monte-Carlo draws), got 0".into()),
        Err(_) => Err(format!(
            "must be a whole number ≥ 1 (the number of Monte-Carlo draws), got {text:?}"
        )),
    }
}

impl FromStr for SampleDim {
    type Err = ArgError;

    /// Parses `KEY=normal(MEAN,SD)` or `KEY=uniform(A,B)`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        const EXAMPLE: &str = "normal(MEAN,SD) or KEY=uniform(A,B)";
        let (key, spec) = split_key("--sample", text, EXAMPLE)?;
        let err = |problem: String| ArgError {
            option: "--sample",
            text: text.to_string(),
            problem,
        };
        let (name, rest) = spec
            .split_once('(')
            .ok_or_else(|| err(format!("expected {EXAMPLE}, got {spec:?}")))?;
        let inner = rest
            .trim_end()
            .strip_suffix(')')
            .ok_or_else(|| err("the closing ) is missing".into()))?;
        let args: Vec<&str> = inner.split(',').map(str::trim).collect();
        let name = name.trim();
        let [a, b] = args.as_slice() else {
            return Err(err(format!(
                "{name}(…) takes two numbers, got {}",
                args.len()
            )));
        };
        let number = |what: &str, t: &str| -> Result<f64, ArgError> {
            let x: f64 = t
                .parse()
                .map_err(|_| err(format!("{what} must be a number, got {t:?}")))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(err(format!("{what} must be finite, got {t}")))
            }
        };
        let distribution = match name {
            "normal" => {
                let (mean, sd) = (number("MEAN", a)?, number("SD", b)?);
                if sd < 0.0 {
                    return Err(err(format!("SD must be ≥ 0, got {sd}")));
                }
                Distribution::Normal { mean, sd }
            }
            "uniform" => {
                let (low, high) = (number("A", a)?, number("B", b)?);
                if low >= high {
                    return Err(err(format!("A must be < B, got A = {low}, B = {high}")));
                }
                Distribution::Uniform { low, high }
            }
            other => {
                return Err(err(format!(
                    "unknown distribution {other:?}; expected {EXAMPLE}"
                )))
            }
        };
        Ok(SampleDim {
            key: key.to_string(),
            distribution,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_distributions() -> Result<(), ArgError> {
        let s: SampleDim = "initial.eta_m[0]=normal(45, 2.5)".parse()?;
        assert_eq!(s.key, "initial.eta_m[0]");
        assert_eq!(
            s.distribution,
            Distribution::Normal {
                mean: 45.0,
                sd: 2.5
            }
        );
        let s: SampleDim = "initial.zeta_rad[2]=uniform(-3.5,3.25)".parse()?;
        assert_eq!(
            s.distribution,
            Distribution::Uniform {
                low: -3.5,
                high: 3.25
            }
        );
        Ok(())
    }

    #[test]
    fn bad_distributions_are_named() {
        for (text, needle) in [
            ("k=normal(0,-1)", "SD must be ≥ 0, got -1"),
            ("k=uniform(2,2)", "A must be < B"),
            ("k=uniform(3,1)", "A must be < B"),
            ("k=normal(inf,1)", "MEAN must be finite"),
            ("k=normal(0,NaN)", "SD must be finite"),
            ("k=uniform(0,x)", "B must be a number"),
            ("k=normal(1)", "takes two numbers, got 1"),
            ("k=gauss(0,1)", "unknown distribution \"gauss\""),
            ("k=normal(0,1", "closing )"),
            ("k=5", "expected normal(MEAN,SD)"),
            ("normal(0,1)", "expected KEY="),
            ("a[x]=normal(0,1)", "not an array index"),
        ] {
            let e = text.parse::<SampleDim>().expect_err(text).to_string();
            assert!(e.starts_with("--sample "), "{text}: {e}");
            assert!(e.contains(needle), "{text}: {e}");
        }
        assert!(parse_samples("0").unwrap_err().contains("≥ 1"));
        assert!(parse_samples("x").unwrap_err().contains("whole number"));
        assert_eq!(parse_samples("12"), Ok(12));
    }

    #[test]
    fn draws_are_seeded_in_range_and_prefix_stable() {
        let sampling = |count, seed| Sampling {
            count,
            seed,
            keys: vec![
                SampleDim {
                    key: "a".into(),
                    distribution: Distribution::Uniform {
                        low: -1.0,
                        high: 3.0,
                    },
                },
                SampleDim {
                    key: "b".into(),
                    distribution: Distribution::Normal {
                        mean: 10.0,
                        sd: 2.0,
                    },
                },
            ],
        };
        let d = sampling(4000, 7).draws();
        assert_eq!(d, sampling(4000, 7).draws(), "same seed, same draws");
        assert_ne!(d, sampling(4000, 8).draws(), "another seed, other draws");
        assert_eq!(d[..10], sampling(10, 7).draws()[..], "draw i ignores N");
        assert!(d.iter().all(|r| (-1.0..3.0).contains(&r[0])));
        let n = d.len() as f64;
        let mean = |k: usize| d.iter().map(|r| r[k]).sum::<f64>() / n;
        let sd = |k: usize| {
            let m = mean(k);
            (d.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        };
        // Standard errors: uniform mean 0.018, normal mean 0.032, normal sd 0.022.
        assert!((mean(0) - 1.0).abs() < 0.08, "{}", mean(0));
        assert!((mean(1) - 10.0).abs() < 0.13, "{}", mean(1));
        assert!((sd(1) - 2.0).abs() < 0.09, "{}", sd(1));
    }
}

//! The dimensions of a sweep: its definition (what `sweep.toml` records and compares) and
//! its points, in order.
//!
//! # Points
//!
//! A point is the scenario with
//!
//! 1. the `--vary` values and the `--sample` draw of the point applied, in that order, as
//!    `--set` settings ([`Scenario::with_settings`]: validated like the file), then
//! 2. the actuator link of the link grid (`--delay`/`--range`, `--loss`, `--bitrate`), if
//!    there is one, built on that scenario's actuator link ([`LinkPoint`]).
//!
//! Points are ordered link grid first (delay or range, then loss, then bit rate), then the
//! `--vary` keys in the order given (the first outermost), then the Monte-Carlo draws
//! (innermost): every grid point gets the same N draws (common random numbers, as the
//! seeds are).

use super::rows::{Columns, PointKey};
use super::sample::{SampleDim, Sampling};
use super::vary::{cell, VaryDim};
use super::SweepArgs;
use crate::experiments::ranges::{parse_list, parse_range};
use crate::experiments::{
    actuator_link, Distance, LinkPoint, BITRATE_DOMAIN, DELAY_DOMAIN, LOSS_DOMAIN, RANGE_DOMAIN,
};
use anyhow::{bail, Context, Result};
use murmur_common::config::{ConfigError, Scenario, Setting};
use serde::{Deserialize, Serialize};

/// Largest number of runs (points × seeds) one sweep may have.
pub const MAX_RUNS: u64 = 10_000_000;

/// What defines a sweep: two folders with the same definition and scenario hold the same
/// runs. The job count, the transport and the shard are not part of it (they do not
/// change results; each row records its transport).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDefinition {
    /// Fixed propagation delays, s (absent with ranges, or without a link grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delays_s: Option<Vec<f64>>,
    /// Ranges, m (absent with delays, or without a link grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranges_m: Option<Vec<f64>>,
    /// Bernoulli loss probabilities (absent without a link grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub losses: Option<Vec<f64>>,
    /// Bit rates, bits per second (absent: the scenario's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bitrates_bps: Option<Vec<f64>>,
    /// Runs per point.
    pub seeds: u32,
    /// `--vary` dimensions, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vary: Vec<VaryDim>,
    /// `--sample` draws.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample: Option<Sampling>,
}

/// One point of the sweep, with the values its CSV rows carry.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPoint {
    /// The link grid's actuator link (`None`: the scenario's link, untouched).
    pub link: Option<LinkPoint>,
    /// One-way propagation delay of the point's actuator link, s.
    pub delay_s: f64,
    /// Loss probability (`None`: no link grid, the scenario's loss model).
    pub loss: Option<f64>,
    /// Bit rate (`None`: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (`None`: a fixed delay, or no link grid).
    pub range_m: Option<f64>,
    /// The `--vary` and `--sample` settings of the point, in column order.
    pub settings: Vec<Setting>,
    /// Their CSV cells, in the same order.
    pub cells: Vec<String>,
}

impl GridPoint {
    pub(super) fn key(&self) -> PointKey {
        PointKey::new(
            self.delay_s,
            self.loss,
            self.bitrate_bps,
            self.range_m,
            &self.cells,
        )
    }

    /// The scenario of this point's run with seed index `seed_index`: `base` with the
    /// point's settings and link (see the module docs), seed = that scenario's seed +
    /// `seed_index`, validated. An error means the point is not a valid scenario.
    pub fn scenario(&self, base: &Scenario, seed_index: u32) -> Result<Scenario> {
        let s = base
            .with_settings(&self.settings)
            .map_err(anyhow::Error::new)?;
        let seed = s.seed.wrapping_add(u64::from(seed_index));
        match &self.link {
            Some(lp) => lp.scenario(&s, seed),
            None => Ok(Scenario { seed, ..s }),
        }
    }

    /// The point in words, for messages: `delay 0.02 s, loss 0.1, controller.kappa_1=50`.
    pub fn describe(&self, keys: &[String]) -> String {
        let mut parts = Vec::new();
        if self.link.is_some() {
            match self.range_m {
                Some(r) => parts.push(format!("range {r} m")),
                None => parts.push(format!("delay {} s", self.delay_s)),
            }
        }
        if let Some(l) = self.loss {
            parts.push(format!("loss {l}"));
        }
        if let Some(b) = self.bitrate_bps {
            parts.push(format!("bit rate {b} bps"));
        }
        for (k, c) in keys.iter().zip(&self.cells) {
            parts.push(format!("{k}={c}"));
        }
        if parts.is_empty() {
            "the scenario as given".into()
        } else {
            parts.join(", ")
        }
    }
}

impl SweepDefinition {
    /// Parse the sweep options, checking every value. The keys are checked against a
    /// scenario by [`check_keys`](Self::check_keys).
    pub fn from_args(args: &SweepArgs) -> Result<Self> {
        let link_given = args.delay.is_some() || args.range.is_some();
        let (delays_s, ranges_m) = match (&args.delay, &args.range) {
            (Some(d), None) => (Some(parse_range("--delay", d, DELAY_DOMAIN)?), None),
            (None, Some(r)) => (None, Some(parse_list("--range", r, RANGE_DOMAIN)?)),
            (Some(_), Some(_)) => bail!("give either --delay or --range, not both"),
            (None, None) => (None, None),
        };
        let losses = match (&args.loss, link_given) {
            (Some(l), true) => Some(parse_range("--loss", l, LOSS_DOMAIN)?),
            (Some(_), false) => bail!(
                "--loss needs --delay A:B:STEP or --range LIST (the link grid is delay or \
                 range × loss × bit rate); to sweep other fields use --vary KEY=LIST"
            ),
            (None, true) => {
                bail!("--delay and --range need --loss A:B:STEP (use --loss 0 for no loss)")
            }
            (None, false) => None,
        };
        let bitrates_bps = match (&args.bitrate, link_given) {
            (Some(b), true) => Some(parse_list("--bitrate", b, BITRATE_DOMAIN)?),
            (Some(_), false) => bail!("--bitrate needs --delay (or --range) and --loss"),
            (None, _) => None,
        };
        if args.seeds == 0 {
            bail!("--seeds must be ≥ 1");
        }
        let vary = args
            .vary
            .iter()
            .map(|t| t.parse::<VaryDim>())
            .collect::<Result<Vec<_>, _>>()?;
        let sample_keys = args
            .sample
            .iter()
            .map(|t| t.parse::<SampleDim>())
            .collect::<Result<Vec<_>, _>>()?;
        let sample = match (args.sample.is_empty(), args.samples) {
            (true, None) => None,
            (true, Some(_)) => bail!("--samples needs at least one --sample KEY=DIST"),
            (false, None) => bail!("--sample needs --samples N (the number of draws)"),
            (false, Some(0)) => bail!("--samples must be ≥ 1, got 0"),
            (false, Some(count)) => Some(Sampling {
                count,
                seed: args.sample_seed,
                keys: sample_keys,
            }),
        };
        if !link_given && args.vary.is_empty() && sample.is_none() {
            bail!(
                "nothing to sweep: give --delay A:B:STEP (or --range LIST) with --loss \
                 A:B:STEP, --vary KEY=LIST, or --sample KEY=DIST with --samples N"
            );
        }
        let def = Self {
            delays_s,
            ranges_m,
            losses,
            bitrates_bps,
            seeds: args.seeds,
            vary,
            sample,
        };
        let keys = def.keys();
        for (i, k) in keys.iter().enumerate() {
            if keys[..i].contains(k) {
                bail!("the key {k} is given twice in --vary/--sample; give each key once");
            }
        }
        let runs = def.point_count().saturating_mul(u64::from(def.seeds));
        if runs > MAX_RUNS {
            bail!(
                "the sweep has {runs} runs (points × seeds), more than the {MAX_RUNS} allowed; \
                 split it into several sweeps"
            );
        }
        Ok(def)
    }

    /// The `--vary` keys then the `--sample` keys: the extra columns of the CSV files.
    pub fn keys(&self) -> Vec<String> {
        let mut keys: Vec<String> = self.vary.iter().map(|v| v.key.clone()).collect();
        if let Some(s) = &self.sample {
            keys.extend(s.keys.iter().map(|k| k.key.clone()));
        }
        keys
    }

    /// The columns of this sweep's CSV files.
    pub fn columns(&self) -> Columns {
        Columns {
            keys: self.keys(),
            message: self.sample.is_some(),
        }
    }

    fn point_count(&self) -> u64 {
        let len = |v: &Option<Vec<f64>>| v.as_ref().map_or(1, |v| v.len() as u64);
        let distances = match (&self.delays_s, &self.ranges_m) {
            (Some(d), _) => d.len() as u64,
            (None, Some(r)) => r.len() as u64,
            (None, None) => 1,
        };
        let vary = self
            .vary
            .iter()
            .fold(1u64, |n, v| n.saturating_mul(v.values.len() as u64));
        let draws = self.sample.as_ref().map_or(1, |s| u64::from(s.count));
        distances
            .saturating_mul(len(&self.losses))
            .saturating_mul(len(&self.bitrates_bps))
            .saturating_mul(vary)
            .saturating_mul(draws)
    }

    /// Check that every `--vary` and `--sample` key is a field of `base`, with its first
    /// value (or the middle of its distribution) alone. A value out of range is not a key
    /// error (it belongs to a point, see [`GridPoint::scenario`]); an unknown field, a
    /// path through a value, or a value of the wrong type is.
    pub fn check_keys(&self, base: &Scenario) -> Result<()> {
        let mut probes: Vec<(&str, &str, toml::Value)> = Vec::new();
        for v in &self.vary {
            if let Some(first) = v.values.first() {
                probes.push(("--vary", &v.key, first.clone()));
            }
        }
        if let Some(s) = &self.sample {
            for k in &s.keys {
                let x = k.distribution.typical();
                probes.push(("--sample", &k.key, toml::Value::Float(x)));
            }
        }
        for (option, key, value) in probes {
            let setting = Setting::new(key, value).with_context(|| format!("{option} {key}"))?;
            match base.with_settings(&[setting]) {
                Ok(_) => {}
                Err(ConfigError::Invalid(fields)) => {
                    if let Some(f) = fields
                        .iter()
                        .find(|f| f.field == key && f.message.contains("unknown"))
                    {
                        bail!("{option} {key}: {}", f.message);
                    }
                }
                Err(ConfigError::Setting(e)) => bail!("{option} {key}: {}", e.message),
                Err(e) => bail!("{option} {key}: {e}"),
            }
        }
        Ok(())
    }

    /// Every point, in order (see the module docs).
    pub fn points(&self, base: &Scenario) -> Result<Vec<GridPoint>> {
        let base_link = actuator_link(base)?;
        let mut links: Vec<Option<(LinkPoint, Option<f64>)>> = Vec::new();
        if let Some(losses) = &self.losses {
            let distances: Vec<Distance> = match (&self.delays_s, &self.ranges_m) {
                (Some(d), _) => d.iter().map(|x| Distance::Delay(*x)).collect(),
                (None, Some(r)) => r.iter().map(|x| Distance::Range(*x)).collect(),
                (None, None) => Vec::new(),
            };
            let bitrates: Vec<Option<f64>> = match &self.bitrates_bps {
                Some(b) => b.iter().copied().map(Some).collect(),
                None => vec![None],
            };
            for d in &distances {
                for loss in losses {
                    for b in &bitrates {
                        let range = match d {
                            Distance::Range(r) => Some(*r),
                            Distance::Delay(_) => None,
                        };
                        let lp = LinkPoint {
                            distance: *d,
                            loss: *loss,
                            bitrate_bps: *b,
                        };
                        links.push(Some((lp, range)));
                    }
                }
            }
        } else {
            links.push(None);
        }
        // Every combination of --vary values, the first key outermost.
        let mut combos: Vec<Vec<(Setting, String)>> = vec![Vec::new()];
        for v in &self.vary {
            let mut next = Vec::with_capacity(combos.len() * v.values.len());
            for c in &combos {
                for value in &v.values {
                    let mut c = c.clone();
                    c.push((Setting::new(&v.key, value.clone())?, cell(value)));
                    next.push(c);
                }
            }
            combos = next;
        }
        let draws: Vec<Vec<(Setting, String)>> = match &self.sample {
            None => vec![Vec::new()],
            Some(s) => s
                .draws()
                .into_iter()
                .map(|d| {
                    s.keys
                        .iter()
                        .zip(d)
                        .map(|(k, x)| {
                            let value = toml::Value::Float(x);
                            let c = cell(&value);
                            Ok((Setting::new(&k.key, value)?, c))
                        })
                        .collect::<Result<Vec<_>>>()
                })
                .collect::<Result<_>>()?,
        };
        // A key under `links` may change the actuator link, and so the delay column.
        let touches_link = self.keys().iter().any(|k| k.starts_with("links"));
        let mut out = Vec::new();
        for link in &links {
            for combo in &combos {
                for draw in &draws {
                    let (settings, cells): (Vec<Setting>, Vec<String>) =
                        combo.iter().chain(draw).cloned().unzip();
                    let point_link = if touches_link {
                        base.with_settings(&settings)
                            .ok()
                            .and_then(|s| actuator_link(&s).ok())
                            .unwrap_or_else(|| base_link.clone())
                    } else {
                        base_link.clone()
                    };
                    let (lp, range_m) = match link {
                        Some((lp, r)) => (Some(*lp), *r),
                        None => (None, None),
                    };
                    out.push(GridPoint {
                        link: lp,
                        delay_s: lp.map_or_else(
                            || point_link.propagation.delay_s(),
                            |lp| lp.delay_s(&point_link),
                        ),
                        loss: lp.map(|l| l.loss),
                        bitrate_bps: lp.and_then(|l| l.bitrate_bps),
                        range_m,
                        settings,
                        cells,
                    });
                }
            }
        }
        Ok(out)
    }

    /// What differs from `other`, one line per field, naming `other` and `self` as
    /// `other_name` and `this_name` ("the folder has …, this sweep …").
    pub(super) fn differences(
        &self,
        other: &Self,
        other_name: &str,
        this_name: &str,
    ) -> Vec<String> {
        let mut d = Vec::new();
        let mut cmp = |name: &str, a: String, b: String| {
            if a != b {
                d.push(format!("{name}: {other_name} has {a}, {this_name} {b}"));
            }
        };
        cmp(
            "delays_s",
            format!("{:?}", other.delays_s),
            format!("{:?}", self.delays_s),
        );
        cmp(
            "ranges_m",
            format!("{:?}", other.ranges_m),
            format!("{:?}", self.ranges_m),
        );
        cmp(
            "losses",
            format!("{:?}", other.losses),
            format!("{:?}", self.losses),
        );
        cmp(
            "bitrates_bps",
            format!("{:?}", other.bitrates_bps),
            format!("{:?}", self.bitrates_bps),
        );
        cmp("seeds", other.seeds.to_string(), self.seeds.to_string());
        let vary = |def: &Self| {
            let v: Vec<String> = def
                .vary
                .iter()
                .map(|v| {
                    let cells: Vec<String> = v.values.iter().map(cell).collect();
                    format!("{}={}", v.key, cells.join(","))
                })
                .collect();
            format!("[{}]", v.join(" "))
        };
        cmp("vary", vary(other), vary(self));
        let sample = |def: &Self| match &def.sample {
            None => "none".to_string(),
            Some(s) => {
                let keys: Vec<String> = s
                    .keys
                    .iter()
                    .map(|k| format!("{}={}", k.key, k.distribution))
                    .collect();
                format!("{} draws, seed {}, [{}]", s.count, s.seed, keys.join(" "))
            }
        };
        cmp("sample", sample(other), sample(self));
        d
    }
}

//! The dimensions of a sweep: its definition and its grid points.

use super::rows::{point_key, PointKey};
use super::SweepArgs;
use crate::experiments::ranges::{parse_list, parse_range};
use crate::experiments::{
    actuator_link, Distance, LinkPoint, BITRATE_DOMAIN, DELAY_DOMAIN, LOSS_DOMAIN, RANGE_DOMAIN,
};
use anyhow::{bail, Result};
use murmur_common::config::Scenario;
use serde::{Deserialize, Serialize};

/// What defines a sweep: two folders with the same definition and scenario hold the same
/// runs. The job count and the transport are not part of it (they do not change
/// results; each row records its transport).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDefinition {
    /// Fixed propagation delays, s (absent with ranges).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delays_s: Option<Vec<f64>>,
    /// Ranges, m (absent with delays).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranges_m: Option<Vec<f64>>,
    /// Bernoulli loss probabilities.
    pub losses: Vec<f64>,
    /// Bit rates, bits per second (absent: the scenario's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bitrates_bps: Option<Vec<f64>>,
    /// Runs per point.
    pub seeds: u32,
}

/// One point of the grid, with the values its CSV rows carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    /// The link settings.
    pub link: LinkPoint,
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Loss probability.
    pub loss: f64,
    /// Bit rate (`None`: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (`None`: a fixed delay).
    pub range_m: Option<f64>,
}

impl GridPoint {
    pub(super) fn key(&self) -> PointKey {
        point_key(self.delay_s, self.loss, self.bitrate_bps, self.range_m)
    }
}

impl SweepDefinition {
    /// Parse the grid options, checking every value.
    pub fn from_args(args: &SweepArgs) -> Result<Self> {
        let (delays_s, ranges_m) = match (&args.delay, &args.range) {
            (Some(d), None) => (Some(parse_range("--delay", d, DELAY_DOMAIN)?), None),
            (None, Some(r)) => (None, Some(parse_list("--range", r, RANGE_DOMAIN)?)),
            (Some(_), Some(_)) => bail!("give either --delay or --range, not both"),
            (None, None) => bail!("give --delay A:B:STEP or --range LIST"),
        };
        let losses = parse_range("--loss", &args.loss, LOSS_DOMAIN)?;
        let bitrates_bps = args
            .bitrate
            .as_deref()
            .map(|b| parse_list("--bitrate", b, BITRATE_DOMAIN))
            .transpose()?;
        if args.seeds == 0 {
            bail!("--seeds must be ≥ 1");
        }
        Ok(Self {
            delays_s,
            ranges_m,
            losses,
            bitrates_bps,
            seeds: args.seeds,
        })
    }

    /// Every grid point, in order: delay (or range), then loss, then bit rate.
    pub fn points(&self, base: &Scenario) -> Result<Vec<GridPoint>> {
        let link = actuator_link(base)?;
        let distances: Vec<Distance> = match (&self.delays_s, &self.ranges_m) {
            (Some(d), _) => d.iter().map(|x| Distance::Delay(*x)).collect(),
            (None, Some(r)) => r.iter().map(|x| Distance::Range(*x)).collect(),
            (None, None) => Vec::new(),
        };
        let bitrates: Vec<Option<f64>> = match &self.bitrates_bps {
            Some(b) => b.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let mut out = Vec::new();
        for d in &distances {
            for loss in &self.losses {
                for b in &bitrates {
                    let lp = LinkPoint {
                        distance: *d,
                        loss: *loss,
                        bitrate_bps: *b,
                    };
                    out.push(GridPoint {
                        link: lp,
                        delay_s: lp.delay_s(&link),
                        loss: *loss,
                        bitrate_bps: *b,
                        range_m: match d {
                            Distance::Range(r) => Some(*r),
                            Distance::Delay(_) => None,
                        },
                    });
                }
            }
        }
        Ok(out)
    }

    /// What differs from `other`, one line per field.
    pub(super) fn differences(&self, other: &Self) -> Vec<String> {
        let mut d = Vec::new();
        let mut cmp = |name: &str, a: String, b: String| {
            if a != b {
                d.push(format!("{name}: folder has {a}, this sweep {b}"));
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
        d
    }
}

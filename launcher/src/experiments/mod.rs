//! Experiments over many runs, each a subcommand of `murmur`:
//!
//! - [`bandwidth`]: each trigger rule over each channel preset, with its traffic and the
//!   slowest bit rate its traffic fits ([`fit`]);
//! - [`sweep`]: a grid of actuator-link delay × loss (× bit rate), of any scenario field
//!   (`--vary`) or Monte-Carlo draws (`--sample`) × seeds, resumable and shardable, with
//!   per-run and per-point CSV files;
//! - [`frontier`]: for each loss (× bit rate), the largest actuator delay at which the
//!   funnel still holds, by bisection.
//!
//! All of them drive whole runs through a [`Transport`] (in this process by default) and
//! change nothing in the plant, controller or channel: an experiment only edits the
//! scenario it hands to a run. Runs are spread over `--jobs` threads ([`pool`]).
//!
//! A run *succeeds* when it simulated the whole horizon and the funnel held
//! ([`succeeded`]); a run that leaves the funnel stops there.

pub mod bandwidth;
pub mod csvio;
pub mod fit;
pub mod frontier;
pub mod frontier_range;
pub mod frontier_rate;
pub mod modem;
pub mod pool;
pub mod ranges;
pub mod rules;
pub mod sweep;
pub mod table;
pub mod transport;

pub use transport::Transport;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use murmur_common::channel::{
    LinkConfig, LossModel, Propagation, DEFAULT_SOUND_SPEED_M_S, MAX_BITRATE_BPS, MAX_DELAY_S,
    MAX_RANGE_M,
};
use murmur_common::config::{LinkId, LinkSpec, Scenario, Setting};
use murmur_common::trace::Summary;
use ranges::Domain;
use std::path::Path;

/// Allowed actuator delays, s.
pub const DELAY_DOMAIN: Domain = Domain::closed(0.0, MAX_DELAY_S);
/// Allowed loss probabilities.
pub const LOSS_DOMAIN: Domain = Domain::closed(0.0, 1.0);
/// Allowed bit rates, bits per second.
pub const BITRATE_DOMAIN: Domain = Domain::left_open(0.0, MAX_BITRATE_BPS);
/// Allowed ranges, m.
pub const RANGE_DOMAIN: Domain = Domain::closed(0.0, MAX_RANGE_M);

/// Load a scenario file, apply `--set` settings, and validate.
pub fn load_scenario(path: &Path, settings: &[Setting]) -> Result<Scenario> {
    Scenario::from_file_with(path, settings).with_context(|| format!("loading {}", path.display()))
}

/// The scenario's actuator link (controller → plant), resolved.
pub fn actuator_link(s: &Scenario) -> Result<LinkConfig> {
    s.link(LinkId::Actuator)
        .map_err(|e| anyhow::anyhow!("the scenario's actuator link: {e}"))
}

/// Whether a run succeeded: the whole horizon was simulated and the funnel held
/// ([`Summary::held_to_horizon`], which is `funnel_held`).
pub fn succeeded(s: &Summary) -> bool {
    s.held_to_horizon()
}

/// How the actuator link's signal travels at one experiment point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distance {
    /// A fixed one-way delay, s.
    Delay(f64),
    /// A range, m, at the link's speed of sound (1500 m/s unless the scenario's actuator
    /// link gives another).
    Range(f64),
}

/// The actuator-link settings of one experiment point. Everything else about the link
/// (framing, queue, jitter; the bit rate unless given) is the scenario's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPoint {
    /// Propagation.
    pub distance: Distance,
    /// Bernoulli loss probability per packet.
    pub loss: f64,
    /// Bit rate, bits per second; `None` keeps the scenario's.
    pub bitrate_bps: Option<f64>,
}

impl LinkPoint {
    /// The actuator link of `base` with this point's settings.
    pub fn link(&self, base: &LinkConfig) -> LinkConfig {
        let mut cfg = base.clone();
        cfg.propagation = match self.distance {
            Distance::Delay(delay_s) => Propagation::Fixed { delay_s },
            Distance::Range(range_m) => Propagation::Range {
                range_m,
                sound_speed_m_s: base
                    .propagation
                    .sound_speed_m_s()
                    .unwrap_or(DEFAULT_SOUND_SPEED_M_S),
            },
        };
        // A point sets the delay and the loss by hand: no physical layer on top (a fixed
        // delay has no range for it; a range point's loss is the point's own).
        cfg.phy = None;
        cfg.loss = LossModel::Bernoulli { p: self.loss };
        if let Some(r) = self.bitrate_bps {
            cfg.bitrate_bps = Some(r);
        }
        cfg
    }

    /// The one-way propagation delay, s, on the link of `base`.
    pub fn delay_s(&self, base: &LinkConfig) -> f64 {
        self.link(base).propagation.delay_s()
    }

    /// `base` with this point's actuator link and the given seed, validated.
    pub fn scenario(&self, base: &Scenario, seed: u64) -> Result<Scenario> {
        let link = actuator_link(base)?;
        let mut s = base.clone();
        s.links.actuator = LinkSpec::from_custom(self.link(&link));
        s.seed = seed;
        s.validate()
            .context("the scenario with this experiment point's actuator link")?;
        Ok(s)
    }
}

/// The median of `values` (the mean of the two middle ones for an even count); `None`
/// when empty.
pub fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    })
}

/// A progress bar over `len` runs, with rate and ETA, drawn on stderr (hidden when stderr
/// is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template(
        "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} runs (ETA {eta})",
    ) {
        bar.set_style(style);
    }
    bar.set_message(what.to_string());
    bar
}

/// Create `dir` (and its parents) if needed.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians() {
        assert_eq!(median(vec![]), None);
        assert_eq!(median(vec![3.0]), Some(3.0));
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }

    #[test]
    fn link_point_overrides_only_its_fields() {
        let base = murmur_common::channel::preset("whoi-fsk80").unwrap();
        let p = LinkPoint {
            distance: Distance::Delay(0.25),
            loss: 0.1,
            bitrate_bps: None,
        };
        let l = p.link(&base);
        assert_eq!(l.propagation, Propagation::Fixed { delay_s: 0.25 });
        assert_eq!(l.loss, LossModel::Bernoulli { p: 0.1 });
        assert_eq!(l.bitrate_bps, Some(80.0));
        assert_eq!((l.min_frame_bytes, l.queue), (32, base.queue));
        let r = LinkPoint {
            distance: Distance::Range(3000.0),
            loss: 0.0,
            bitrate_bps: Some(463.0),
        };
        assert_eq!(r.link(&base).bitrate_bps, Some(463.0));
        assert!((r.delay_s(&base) - 2.0).abs() < 1e-12);
    }
}

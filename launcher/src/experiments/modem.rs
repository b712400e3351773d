//! The slowest modem, measured in closed loop: by bisection over bit rate, the slowest
//! bit rate at which the funnel holds in at least `min_success` of the seeds.
//!
//! The closed-form `fit noqueue` and `fit stable` rates ([`fit`](super::fit)) are bounds
//! from one run's send times. They ignore that a slower modem changes the run itself: the
//! queueing delay during the first-second burst is what breaks the paper's loop at
//! 9 kbit/s although its fit-stable rate is 9.9 kbit/s. This module answers "which modem
//! does this rule need?" by running the loop at each rate tried.
//!
//! The bit rate of the chosen links (the actuator link by default; both links at once on
//! a half-duplex pair, where TDMA slots derived from airtime shrink with the rate) is
//! replaced, keeping each link's framing, propagation, queue, jitter and loss. The
//! bracket `[min, max]` is bisected geometrically (bit rates span decades) until
//! `max / min ≤ 1 + rel_tol`, assuming the success rate does not decrease with bit rate.

use super::pool::run_jobs;
use super::{succeeded, Transport};
use anyhow::{bail, Context, Result};
use murmur_common::channel::MAX_BITRATE_BPS;
use murmur_common::config::{LinkId, LinkSpec, Scenario};
use std::path::Path;

/// Which links' bit rate a bisection varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RateLinks {
    /// The actuator link (controller → plant).
    Actuator,
    /// The sensor link (plant → controller).
    Sensor,
    /// Both links at once.
    Both,
    /// The actuator link, or both on a half-duplex pair.
    Auto,
}

impl RateLinks {
    /// The links varied for scenario `s`.
    pub fn links(self, s: &Scenario) -> &'static [LinkId] {
        match self {
            RateLinks::Actuator => &[LinkId::Actuator],
            RateLinks::Sensor => &[LinkId::Sensor],
            RateLinks::Both => &[LinkId::Sensor, LinkId::Actuator],
            RateLinks::Auto if s.medium.is_independent() => &[LinkId::Actuator],
            RateLinks::Auto => &[LinkId::Sensor, LinkId::Actuator],
        }
    }

    /// A label for tables: `actuator`, `sensor` or `both`.
    pub fn label(self, s: &Scenario) -> &'static str {
        match self.links(s) {
            [LinkId::Actuator] => "actuator",
            [LinkId::Sensor] => "sensor",
            _ => "both",
        }
    }
}

/// `s` with the bit rate of `links` set to `bps` (each link keeps the rest of its
/// preset or custom table), validated.
pub fn with_bitrate(s: &Scenario, links: &[LinkId], bps: f64) -> Result<Scenario> {
    let mut out = s.clone();
    for id in links {
        let mut cfg = s
            .link(*id)
            .map_err(|e| anyhow::anyhow!("the scenario's {} link: {e}", id.as_str()))?;
        cfg.bitrate_bps = Some(bps);
        let spec = LinkSpec::from_custom(cfg);
        match id {
            LinkId::Sensor => out.links.sensor = spec,
            LinkId::Actuator => out.links.actuator = spec,
        }
    }
    out.validate()
        .with_context(|| format!("the scenario at {bps} bit/s"))?;
    Ok(out)
}

/// A bit-rate bracket and its tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateBracket {
    /// Slowest rate tried, bit/s.
    pub min_bps: f64,
    /// Fastest rate tried, bit/s.
    pub max_bps: f64,
    /// Stop when max / min ≤ 1 + rel_tol.
    pub rel_tol: f64,
}

impl RateBracket {
    /// Checks the bracket, naming the flag at fault.
    pub fn check(&self, flag_prefix: &str) -> Result<()> {
        if !(self.min_bps > 0.0 && self.min_bps < self.max_bps && self.max_bps <= MAX_BITRATE_BPS) {
            bail!(
                "--{flag_prefix}min-bitrate and --{flag_prefix}max-bitrate must satisfy 0 < min < max <= {MAX_BITRATE_BPS} bit/s, got {} and {}",
                self.min_bps,
                self.max_bps
            );
        }
        if !(self.rel_tol > 0.0 && self.rel_tol.is_finite()) {
            bail!("--{flag_prefix}rel-tol must be > 0, got {}", self.rel_tol);
        }
        Ok(())
    }

    /// Rates evaluated by one bisection at most.
    pub fn max_evaluations(&self) -> u64 {
        let steps = ((self.max_bps / self.min_bps).ln() / self.rel_tol.ln_1p())
            .log2()
            .ceil()
            .max(0.0);
        2 + steps as u64
    }
}

/// The outcome of a bit-rate bisection.
#[derive(Debug, Clone, PartialEq)]
pub struct RateBisection {
    /// The slowest passing rate found (`None`: even the fastest fails).
    pub min_bps: Option<f64>,
    /// The success rate there (at the fastest if none passes).
    pub success_rate: f64,
    /// Every (rate, success rate) evaluated, in order.
    pub evaluations: Vec<(f64, f64)>,
}

/// Bisects `bracket` for the slowest rate whose success rate is at least `min_success`,
/// assuming the rate does not decrease with bit rate.
///
/// Evaluates the fastest rate first (if it fails: `None`), then the slowest (if it
/// passes: the slowest), then halves the bracket `(fail, pass]` geometrically until
/// `pass / fail ≤ 1 + rel_tol` and returns its passing end. Stops at the first oracle
/// error.
pub fn bisect_min_bitrate<E>(
    bracket: RateBracket,
    min_success: f64,
    mut oracle: impl FnMut(f64) -> Result<f64, E>,
) -> Result<RateBisection, E> {
    let mut evaluations = Vec::new();
    let mut eval = |r: f64, ev: &mut Vec<(f64, f64)>| -> Result<f64, E> {
        let s = oracle(r)?;
        ev.push((r, s));
        Ok(s)
    };
    let top = eval(bracket.max_bps, &mut evaluations)?;
    if top < min_success {
        return Ok(RateBisection {
            min_bps: None,
            success_rate: top,
            evaluations,
        });
    }
    let bottom = eval(bracket.min_bps, &mut evaluations)?;
    if bottom >= min_success {
        return Ok(RateBisection {
            min_bps: Some(bracket.min_bps),
            success_rate: bottom,
            evaluations,
        });
    }
    let (mut fail, mut pass, mut s_pass) = (bracket.min_bps, bracket.max_bps, top);
    while pass / fail > 1.0 + bracket.rel_tol {
        let mid = (fail * pass).sqrt();
        if mid <= fail || mid >= pass {
            break;
        }
        let s = eval(mid, &mut evaluations)?;
        if s >= min_success {
            (pass, s_pass) = (mid, s);
        } else {
            fail = mid;
        }
    }
    Ok(RateBisection {
        min_bps: Some(pass),
        success_rate: s_pass,
        evaluations,
    })
}

/// How the runs of one bit rate execute.
#[derive(Debug, Clone)]
pub struct SeedRuns<'a> {
    /// Runs per rate; seed `i` is the scenario's seed + `i`.
    pub seeds: u32,
    /// Parallel runs.
    pub jobs: usize,
    /// Where they run.
    pub transport: Transport,
    /// Folder for networked runs' processes.
    pub out: &'a Path,
    /// A tag for run ids.
    pub tag: &'a str,
}

impl SeedRuns<'_> {
    /// The fraction of the seeds of `s` that succeed (whole horizon, funnel held),
    /// calling `done` after each run. When the scenario draws nothing at random
    /// ([`Scenario::draws_at_random`]) every seed gives the same run, so one run stands for
    /// all.
    pub fn success_rate(&self, s: &Scenario, mut done: impl FnMut()) -> Result<f64> {
        let n = if s.draws_at_random() { self.seeds } else { 1 };
        let seeds: Vec<u32> = (0..n).collect();
        let mut ok = 0u32;
        run_jobs(
            &seeds,
            self.jobs,
            |i| {
                let mut s = s.clone();
                s.seed = s.seed.wrapping_add(u64::from(*i));
                let run_id = format!("{}-{}-s{i}", self.tag, std::process::id());
                let run = self
                    .transport
                    .run(&s, &self.out.join("runs").join(&run_id), &run_id)
                    .with_context(|| format!("run seed index {i}"))?;
                Ok(succeeded(&run.summary))
            },
            |_, success| {
                ok += u32::from(success);
                done();
                Ok(())
            },
        )?;
        Ok(f64::from(ok) / f64::from(n.max(1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    fn bracket() -> RateBracket {
        RateBracket {
            min_bps: 10.0,
            max_bps: 1e6,
            rel_tol: 0.02,
        }
    }

    #[test]
    fn finds_the_slowest_passing_rate_within_the_tolerance() {
        for threshold in [10.0, 11.0, 463.0, 5000.0, 9_876.5, 999_000.0] {
            let b = bisect_min_bitrate(bracket(), 0.95, |r| {
                Ok::<_, Infallible>(if r >= threshold { 1.0 } else { 0.0 })
            })
            .unwrap();
            let r = b.min_bps.unwrap();
            assert!(
                r >= threshold && r / threshold <= 1.02 + 1e-12,
                "{threshold}: {r}"
            );
            assert!(b.evaluations.len() as u64 <= bracket().max_evaluations());
        }
    }

    #[test]
    fn none_when_even_the_fastest_fails_and_the_slowest_when_it_passes() {
        let b = bisect_min_bitrate(bracket(), 0.95, |_| Ok::<_, Infallible>(0.9)).unwrap();
        assert_eq!((b.min_bps, b.evaluations.len()), (None, 1));
        let b = bisect_min_bitrate(bracket(), 0.95, |_| Ok::<_, Infallible>(1.0)).unwrap();
        assert_eq!((b.min_bps, b.evaluations.len()), (Some(10.0), 2));
    }

    #[test]
    fn bad_brackets_are_named() {
        let mut b = bracket();
        b.min_bps = 2e6;
        let e = b.check("fit-").unwrap_err().to_string();
        assert!(e.contains("--fit-min-bitrate"), "{e}");
        b = bracket();
        b.rel_tol = 0.0;
        assert!(b.check("").unwrap_err().to_string().contains("--rel-tol"));
    }

    #[test]
    fn bitrate_replaces_only_the_rate() {
        let s = Scenario::from_file(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml"),
        )
        .unwrap();
        let settings: Vec<murmur_common::config::Setting> = ["links.actuator.preset=whoi-psk5000"]
            .iter()
            .map(|x| x.parse().unwrap())
            .collect();
        let s = s.with_settings(&settings).unwrap();
        let t = with_bitrate(&s, RateLinks::Auto.links(&s), 1234.0).unwrap();
        let a = t.link(LinkId::Actuator).unwrap();
        let want = murmur_common::channel::preset("whoi-psk5000").unwrap();
        assert_eq!(a.bitrate_bps, Some(1234.0));
        assert_eq!(
            (a.min_frame_bytes, a.max_payload_bytes, a.propagation),
            (
                want.min_frame_bytes,
                want.max_payload_bytes,
                want.propagation
            )
        );
        assert_eq!(
            t.links.sensor, s.links.sensor,
            "the sensor link is untouched"
        );
        assert_eq!(RateLinks::Auto.label(&s), "actuator");
    }
}

//! `murmur frontier`: for each loss (× bit rate), the largest actuator delay at which the
//! funnel still holds.
//!
//! For each loss probability (and bit rate, if given) of the actuator link, the delay
//! axis `[0, --max-delay]` is bisected for the largest fixed propagation delay at which
//! at least `--min-success` (default 95%) of `--seeds` runs succeed (whole horizon, funnel
//! held; seed `i` is the scenario's seed + `i`, as in the sweep). The bisection assumes
//! the success rate does not increase with delay (monotone), so one threshold separates
//! delays that pass from delays that fail; it is then found to within `--tol`
//! (default 5 ms). If the assumption fails, the result is one passing delay next to a
//! failing one, not necessarily the largest.
//!
//! `DIR/frontier.csv` ([`FRONTIER_HEADER`], [`FrontierRow`]) has one row per loss × bit
//! rate; `DIR/frontier_evaluations.csv` ([`EVALUATIONS_HEADER`]) every delay tried.

use super::csvio;
use super::modem::SeedRuns;
use super::pool::{default_jobs, parse_jobs};
use super::ranges::parse_list;
use super::table::{opt, render};
use super::{
    create_dir, load_scenario, progress_bar, Distance, LinkPoint, Transport, BITRATE_DOMAIN,
    LOSS_DOMAIN,
};
use anyhow::{bail, Context, Result};
use murmur_common::channel::MAX_DELAY_S;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The columns of `frontier.csv`, in order (the fields of [`FrontierRow`]).
pub const FRONTIER_HEADER: [&str; 5] = [
    "loss",
    "bitrate_bps",
    "max_delay_s",
    "seeds",
    "success_rate_at_max",
];

/// The columns of `frontier_evaluations.csv` (the fields of [`EvaluationRow`]).
pub const EVALUATIONS_HEADER: [&str; 5] =
    ["loss", "bitrate_bps", "delay_s", "seeds", "success_rate"];

/// What `murmur frontier` bisects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Over {
    /// The largest actuator delay at which the funnel holds, per loss (× bit rate).
    Delay,
    /// The slowest bit rate at which the funnel holds, per loss (× delay): the slowest
    /// modem, measured in closed loop ([`modem`](super::modem)).
    Bitrate,
    /// The largest station range at which the funnel holds, the delays and losses
    /// following from the geometry and the physical layer
    /// ([`frontier_range`](super::frontier_range)).
    Range,
}

/// Arguments of `murmur frontier`.
#[derive(Debug, Clone, clap::Args)]
pub struct FrontierArgs {
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    pub scenario: PathBuf,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` or `--set medium.kind='"half-duplex-pair"'`
    /// (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<murmur_common::config::Setting>,
    /// What to bisect: the largest delay, or the slowest bit rate.
    #[arg(long, value_enum, default_value_t = Over::Delay)]
    pub over: Over,
    /// Bernoulli loss probabilities, comma-separated (actuator link; with --over bitrate,
    /// the links of --links). Required with --over delay; with --over bitrate the
    /// default is the scenario's loss.
    #[arg(long, value_name = "LIST")]
    pub loss: Option<String>,
    /// Actuator-link bit rates, bits per second, comma-separated (--over delay only;
    /// default: the scenario's).
    #[arg(long, value_name = "LIST")]
    pub bitrate: Option<String>,
    /// Fixed one-way delays, s, comma-separated, of the links of --links (--over bitrate
    /// only; default: the scenario's propagation).
    #[arg(long, value_name = "LIST")]
    pub delay: Option<String>,
    /// Slowest bit rate tried (--over bitrate), bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 10.0)]
    pub min_bitrate: f64,
    /// Fastest bit rate tried (--over bitrate), bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 1e6)]
    pub max_bitrate: f64,
    /// Relative tolerance of --over bitrate: the result is within this ratio of the
    /// threshold.
    #[arg(long, value_name = "R", default_value_t = 0.02)]
    pub rel_tol: f64,
    /// Which links' bit rate --over bitrate varies (auto: the actuator link, or both on a
    /// half-duplex pair).
    #[arg(long, value_enum, default_value_t = super::modem::RateLinks::Auto)]
    pub links: super::modem::RateLinks,
    /// Runs per delay tried; seed i uses the scenario's seed + i.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    pub seeds: u32,
    /// Upper end of the delay bracket [0, S], s.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub max_delay: f64,
    /// Bisection tolerance, s: the result is within this of the threshold.
    #[arg(long, value_name = "S", default_value_t = 0.005)]
    pub tol: f64,
    /// Closest station range tried (--over range), m from the vehicle's start.
    #[arg(long, value_name = "M", default_value_t = 100.0)]
    pub min_range: f64,
    /// Farthest station range tried (--over range), m.
    #[arg(long, value_name = "M", default_value_t = 10_000.0)]
    pub max_range: f64,
    /// Bisection tolerance of --over range, m.
    #[arg(long, value_name = "M", default_value_t = 50.0)]
    pub range_tol: f64,
    /// Success rate a delay needs to pass.
    #[arg(long, value_name = "RATE", default_value_t = 0.95)]
    pub min_success: f64,
    /// Runs in parallel (default: the number of cores).
    #[arg(short, long, default_value_t = default_jobs(), value_parser = parse_jobs)]
    pub jobs: usize,
    /// Output folder for frontier.csv and frontier_evaluations.csv.
    #[arg(short, long, default_value = "out/frontier")]
    pub out: PathBuf,
    /// Where the runs execute.
    #[arg(long, value_enum, default_value_t = Transport::InProcess)]
    pub transport: Transport,
}

/// One row of `frontier.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontierRow {
    /// Bernoulli loss probability.
    pub loss: f64,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Largest passing delay found, s. Equal to `--max-delay` when the whole bracket
    /// passes; empty when even delay 0 fails.
    pub max_delay_s: Option<f64>,
    /// Runs per delay.
    pub seeds: u32,
    /// Success rate at `max_delay_s` (at delay 0 when `max_delay_s` is empty).
    pub success_rate_at_max: f64,
}

/// One row of `frontier_evaluations.csv`: one delay tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRow {
    /// Bernoulli loss probability.
    pub loss: f64,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// The delay tried, s.
    pub delay_s: f64,
    /// Runs.
    pub seeds: u32,
    /// Fraction of them that succeeded.
    pub success_rate: f64,
}

/// The outcome of a bisection.
#[derive(Debug, Clone, PartialEq)]
pub struct Bisection {
    /// The largest passing delay found (`None`: delay 0 fails).
    pub max_delay_s: Option<f64>,
    /// The success rate there (at 0 if none passes).
    pub success_rate: f64,
    /// Every (delay, success rate) evaluated, in order.
    pub evaluations: Vec<(f64, f64)>,
}

/// Bisect `[0, max_delay]` for the largest delay whose success rate is at least
/// `min_success`, assuming the rate does not increase with delay.
///
/// Evaluates 0 first (if it fails: `None`), then `max_delay` (if it passes: `max_delay`),
/// then halves the bracket `[pass, fail)` until it is at most `tol` wide and returns its
/// passing end, which is then within `tol` below the threshold. Stops at the first
/// oracle error.
pub fn bisect_max_delay<E>(
    max_delay: f64,
    tol: f64,
    min_success: f64,
    mut oracle: impl FnMut(f64) -> Result<f64, E>,
) -> Result<Bisection, E> {
    let mut evaluations = Vec::new();
    let mut eval = |d: f64, ev: &mut Vec<(f64, f64)>| -> Result<f64, E> {
        let r = oracle(d)?;
        ev.push((d, r));
        Ok(r)
    };
    let r0 = eval(0.0, &mut evaluations)?;
    if r0 < min_success {
        return Ok(Bisection {
            max_delay_s: None,
            success_rate: r0,
            evaluations,
        });
    }
    let r_max = eval(max_delay, &mut evaluations)?;
    if r_max >= min_success {
        return Ok(Bisection {
            max_delay_s: Some(max_delay),
            success_rate: r_max,
            evaluations,
        });
    }
    let (mut lo, mut r_lo, mut hi) = (0.0_f64, r0, max_delay);
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break; // no float between them
        }
        let r = eval(mid, &mut evaluations)?;
        if r >= min_success {
            (lo, r_lo) = (mid, r);
        } else {
            hi = mid;
        }
    }
    Ok(Bisection {
        max_delay_s: Some(lo),
        success_rate: r_lo,
        evaluations,
    })
}

/// Runs needed by one bisection at most: 0, the bracket's end and the halvings.
fn max_evaluations(max_delay: f64, tol: f64) -> u64 {
    2 + (max_delay / tol).log2().ceil().max(0.0) as u64
}

pub(super) fn check_args(args: &FrontierArgs) -> Result<()> {
    if !(args.max_delay > 0.0 && args.max_delay <= MAX_DELAY_S) {
        bail!(
            "--max-delay must be in (0, {MAX_DELAY_S}] s, got {}",
            args.max_delay
        );
    }
    if !(args.tol > 0.0 && args.tol.is_finite()) {
        bail!("--tol must be > 0 s, got {}", args.tol);
    }
    check_min_success(args)
}

/// `--min-success` is a rate in (0, 1].
pub(super) fn check_min_success(args: &FrontierArgs) -> Result<()> {
    if !(args.min_success > 0.0 && args.min_success <= 1.0) {
        bail!("--min-success must be in (0, 1], got {}", args.min_success);
    }
    Ok(())
}

/// Run `murmur frontier`.
pub fn cmd_frontier(args: &FrontierArgs) -> Result<()> {
    match args.over {
        Over::Bitrate => return super::frontier_rate::cmd_frontier_bitrate(args),
        Over::Range => return super::frontier_range::cmd_frontier_range(args),
        Over::Delay => {}
    }
    check_args(args)?;
    let base = load_scenario(&args.scenario, &args.set)?;
    let Some(loss) = &args.loss else {
        bail!("--loss is required with --over delay (e.g. --loss 0,0.1,0.2)");
    };
    let losses = parse_list("--loss", loss, LOSS_DOMAIN)?;
    let bitrates: Vec<Option<f64>> = match &args.bitrate {
        Some(b) => parse_list("--bitrate", b, BITRATE_DOMAIN)?
            .into_iter()
            .map(Some)
            .collect(),
        None => vec![None],
    };
    let pairs: Vec<(f64, Option<f64>)> = losses
        .iter()
        .flat_map(|l| bitrates.iter().map(move |b| (*l, *b)))
        .collect();
    for (loss, bitrate) in &pairs {
        LinkPoint {
            distance: Distance::Delay(args.max_delay),
            loss: *loss,
            bitrate_bps: *bitrate,
        }
        .scenario(&base, base.seed)
        .with_context(|| format!("loss {loss}"))?;
    }
    create_dir(&args.out)?;
    let per_pair = max_evaluations(args.max_delay, args.tol) * u64::from(args.seeds);
    let bar = progress_bar(per_pair * pairs.len() as u64, "frontier");
    let mut rows = Vec::new();
    let mut evals = Vec::new();
    let path = args.out.join("frontier.csv");
    let epath = args.out.join("frontier_evaluations.csv");
    crate::provenance::record(&args.out, &base)?;
    for (k, (loss, bitrate)) in pairs.iter().enumerate() {
        let tag = format!("frontier-p{k}");
        let runs = SeedRuns {
            seeds: args.seeds,
            jobs: args.jobs,
            transport: args.transport,
            out: &args.out,
            tag: &tag,
        };
        let oracle = |delay: f64| -> Result<f64> {
            let point = LinkPoint {
                distance: Distance::Delay(delay),
                loss: *loss,
                bitrate_bps: *bitrate,
            };
            let s = point.scenario(&base, base.seed)?;
            runs.success_rate(&s, || bar.inc(1))
                .with_context(|| format!("runs at loss {loss}, delay {delay} s"))
        };
        let b = bisect_max_delay(args.max_delay, args.tol, args.min_success, oracle)?;
        // Give back the estimate's unused runs, so the ETA stays honest.
        let used = b.evaluations.len() as u64 * u64::from(args.seeds);
        bar.set_length(
            bar.length()
                .unwrap_or(0)
                .saturating_sub(per_pair - used.min(per_pair)),
        );
        evals.extend(b.evaluations.iter().map(|(d, r)| EvaluationRow {
            loss: *loss,
            bitrate_bps: *bitrate,
            delay_s: *d,
            seeds: args.seeds,
            success_rate: *r,
        }));
        rows.push(FrontierRow {
            loss: *loss,
            bitrate_bps: *bitrate,
            max_delay_s: b.max_delay_s,
            seeds: args.seeds,
            success_rate_at_max: b.success_rate,
        });
        // Rewritten after every pair, so an interrupted frontier keeps what it found.
        csvio::write_csv(&path, &FRONTIER_HEADER, &rows)?;
        csvio::write_csv(&epath, &EVALUATIONS_HEADER, &evals)?;
    }
    bar.finish_and_clear();
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let max = match r.max_delay_s {
                None => "none (fails at 0)".to_string(),
                Some(d) if d >= args.max_delay => format!(">= {d:.3}"),
                Some(d) => format!("{d:.3}"),
            };
            vec![
                r.loss.to_string(),
                r.bitrate_bps.map_or("-".into(), |b| b.to_string()),
                max,
                r.seeds.to_string(),
                opt(Some(r.success_rate_at_max), 2),
            ]
        })
        .collect();
    println!(
        "scenario {}: largest actuator delay with >= {:.0}% of {} seeds succeeding (bracket [0, {}] s, tol {} s)",
        base.name,
        100.0 * args.min_success,
        args.seeds,
        args.max_delay,
        args.tol
    );
    print!(
        "{}",
        render(
            &["loss", "bitrate", "max delay s", "seeds", "success at max"],
            &body,
            0
        )
    );
    println!(
        "wrote {}, {}, scenario.toml and provenance.json",
        path.display(),
        epath.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// A monotone oracle: full success up to `threshold`, then falling.
    fn step(threshold: f64) -> impl FnMut(f64) -> Result<f64, Infallible> {
        move |d| {
            Ok(if d <= threshold {
                1.0
            } else {
                (0.9 - d).max(0.0)
            })
        }
    }

    #[test]
    fn finds_the_threshold_within_tol() {
        for threshold in [0.0, 0.001, 0.1234, 0.5, 1.0, 1.9999] {
            let tol = 0.005;
            let b = bisect_max_delay(2.0, tol, 0.95, step(threshold)).unwrap();
            let d = b.max_delay_s.unwrap();
            assert!(d <= threshold && threshold - d <= tol, "{threshold}: {d}");
            assert_eq!(b.success_rate, 1.0);
            // 0, 2 and ceil(log2(2 / 0.005)) = 9 halvings.
            assert!(b.evaluations.len() <= 11, "{}", b.evaluations.len());
        }
    }

    #[test]
    fn graded_oracle_uses_the_success_threshold() {
        // Success rate falls linearly from 1 at 0 to 0 at 1 s: 0.95 is reached at 0.05 s.
        let b = bisect_max_delay(1.0, 1e-4, 0.95, |d| Ok::<_, Infallible>(1.0 - d)).unwrap();
        let d = b.max_delay_s.unwrap();
        assert!((0.05 - 1e-4..=0.05).contains(&d), "{d}");
        assert!(b.success_rate >= 0.95);
    }

    #[test]
    fn always_fail_and_always_succeed() {
        let b = bisect_max_delay(2.0, 0.005, 0.95, |_| Ok::<_, Infallible>(0.5)).unwrap();
        assert_eq!(b.max_delay_s, None);
        assert_eq!(b.success_rate, 0.5);
        assert_eq!(b.evaluations, vec![(0.0, 0.5)]);
        let b = bisect_max_delay(2.0, 0.005, 0.95, |_| Ok::<_, Infallible>(1.0)).unwrap();
        assert_eq!(b.max_delay_s, Some(2.0));
        assert_eq!(b.evaluations.len(), 2);
    }

    #[test]
    fn oracle_errors_stop_the_bisection() {
        let mut n = 0;
        let r = bisect_max_delay(2.0, 0.005, 0.95, |d| {
            n += 1;
            if d > 0.0 {
                Err("boom")
            } else {
                Ok(1.0)
            }
        });
        assert_eq!(r, Err("boom"));
        assert_eq!(n, 2);
    }

    #[test]
    fn evaluation_budget() {
        assert_eq!(max_evaluations(2.0, 0.005), 11);
    }
}

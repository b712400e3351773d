//! `murmur frontier --over range`: the largest station range at which the funnel holds,
//! the physical version of the delay frontier.
//!
//! The station moves along the line from the vehicle's start through the scenario's
//! `[station]`, to a range `R` from the start; everything else (the geometry delays, the
//! physical layer's losses, the TDMA slots sized for the range when `design_range_m` is
//! unset) follows from the physics. `[--min-range, --max-range]` is bisected, with the
//! delay frontier's bisection ([`bisect_max_delay`] on `R − min`), for the largest `R` at
//! which at least `--min-success` of `--seeds` runs succeed, to within `--range-tol`.
//!
//! `DIR/frontier.csv` ([`RANGE_HEADER`]) has one row; `DIR/frontier_evaluations.csv`
//! ([`RANGE_EVALUATIONS_HEADER`]) every range tried.

use super::csvio;
use super::frontier::{bisect_max_delay, check_min_success, FrontierArgs};
use super::modem::SeedRuns;
use super::table::{opt, render};
use super::{create_dir, load_scenario, progress_bar};
use anyhow::{bail, Context, Result};
use murmur_common::channel::geometry::MIN_STATION_RANGE_M;
use murmur_common::channel::MAX_RANGE_M;
use murmur_common::config::Scenario;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The columns of `frontier.csv` with `--over range` (the fields of [`RangeRow`]).
pub const RANGE_HEADER: [&str; 4] = ["max_range_m", "seeds", "success_rate_at_max", "direction"];

/// The columns of `frontier_evaluations.csv` with `--over range`.
pub const RANGE_EVALUATIONS_HEADER: [&str; 3] = ["range_m", "seeds", "success_rate"];

/// The row of `frontier.csv` with `--over range`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeRow {
    /// Largest passing range found, m. Equal to `--max-range` when the whole bracket
    /// passes; empty when even `--min-range` fails.
    pub max_range_m: Option<f64>,
    /// Runs per range.
    pub seeds: u32,
    /// Success rate at `max_range_m` (at `--min-range` when it is empty).
    pub success_rate_at_max: f64,
    /// The unit vector from the vehicle's start towards the station, NED, as `x y z`.
    pub direction: String,
}

/// One range tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeEvaluation {
    /// Station range from the vehicle's start, m.
    pub range_m: f64,
    /// Runs.
    pub seeds: u32,
    /// Fraction of them that succeeded.
    pub success_rate: f64,
}

/// `base` with its station at `range_m` from the vehicle's start along `direction`.
pub fn at_range(base: &Scenario, direction: &Vector3<f64>, range_m: f64) -> Result<Scenario> {
    let mut s = base.clone();
    let Some(station) = &mut s.station else {
        bail!("--over range needs a [station] in the scenario");
    };
    let p = Vector3::from(base.initial.eta_m) + direction * range_m;
    station.position_m = p.into();
    s.validate()
        .context("the scenario with the station moved")?;
    Ok(s)
}

fn check(args: &FrontierArgs) -> Result<()> {
    if !(args.min_range >= MIN_STATION_RANGE_M && args.min_range < args.max_range) {
        bail!(
            "--min-range must be at least {MIN_STATION_RANGE_M} m and below --max-range, got {}",
            args.min_range
        );
    }
    if args.max_range.is_nan() || args.max_range > MAX_RANGE_M {
        bail!(
            "--max-range must be at most {MAX_RANGE_M} m, got {}",
            args.max_range
        );
    }
    if !(args.range_tol > 0.0 && args.range_tol.is_finite()) {
        bail!("--range-tol must be > 0 m, got {}", args.range_tol);
    }
    check_min_success(args)?;
    if args.loss.is_some() || args.bitrate.is_some() || args.delay.is_some() {
        bail!("--over range takes its delays and losses from the physics: --loss, --bitrate and --delay do not apply");
    }
    Ok(())
}

/// Run `murmur frontier --over range`.
pub fn cmd_frontier_range(args: &FrontierArgs) -> Result<()> {
    check(args)?;
    let base = load_scenario(&args.scenario, &args.set)?;
    let Some(station) = &base.station else {
        bail!(
            "--over range needs a [station] (and links with propagation = {{ kind = \"geometry\" }}) in {}",
            args.scenario.display()
        );
    };
    let offset = station.at(0.0) - Vector3::from(base.initial.eta_m);
    let direction = offset.normalize();
    for r in [args.min_range, args.max_range] {
        at_range(&base, &direction, r).with_context(|| format!("range {r} m"))?;
    }
    create_dir(&args.out)?;
    crate::provenance::record(&args.out, &base)?;
    let halvings = ((args.max_range - args.min_range) / args.range_tol)
        .log2()
        .ceil()
        .max(0.0) as u64;
    let bar = progress_bar((2 + halvings) * u64::from(args.seeds), "frontier");
    let runs = SeedRuns {
        seeds: args.seeds,
        jobs: args.jobs,
        transport: args.transport,
        out: &args.out,
        tag: "frontier-range",
    };
    let oracle = |x: f64| -> Result<f64> {
        let range_m = args.min_range + x;
        let s =
            at_range(&base, &direction, range_m).with_context(|| format!("range {range_m} m"))?;
        runs.success_rate(&s, || bar.inc(1))
            .with_context(|| format!("runs at range {range_m} m"))
    };
    let b = bisect_max_delay(
        args.max_range - args.min_range,
        args.range_tol,
        args.min_success,
        oracle,
    )?;
    bar.finish_and_clear();
    let row = RangeRow {
        max_range_m: b.max_delay_s.map(|x| args.min_range + x),
        seeds: args.seeds,
        success_rate_at_max: b.success_rate,
        direction: format!("{:.6} {:.6} {:.6}", direction.x, direction.y, direction.z),
    };
    let evals: Vec<RangeEvaluation> = b
        .evaluations
        .iter()
        .map(|(x, r)| RangeEvaluation {
            range_m: args.min_range + x,
            seeds: args.seeds,
            success_rate: *r,
        })
        .collect();
    let path = args.out.join("frontier.csv");
    let epath = args.out.join("frontier_evaluations.csv");
    csvio::write_csv(&path, &RANGE_HEADER, std::slice::from_ref(&row))?;
    csvio::write_csv(&epath, &RANGE_EVALUATIONS_HEADER, &evals)?;
    let max = match row.max_range_m {
        None => format!("none (fails at {} m)", args.min_range),
        Some(r) if r >= args.max_range => format!(">= {r:.0}"),
        Some(r) => format!("{r:.0}"),
    };
    println!(
        "scenario {}: largest station range with >= {:.0}% of {} seeds succeeding (bracket [{}, {}] m, tol {} m)",
        base.name,
        100.0 * args.min_success,
        args.seeds,
        args.min_range,
        args.max_range,
        args.range_tol
    );
    let body: Vec<Vec<String>> = evals
        .iter()
        .map(|e| vec![format!("{:.0}", e.range_m), opt(Some(e.success_rate), 2)])
        .collect();
    print!("{}", render(&["range m", "success"], &body, 0));
    println!(
        "max range: {max} m (success {:.2})",
        row.success_rate_at_max
    );
    println!("wrote {}, {}", path.display(), epath.display());
    Ok(())
}

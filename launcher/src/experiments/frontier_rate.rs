//! `murmur frontier --over bitrate`: for each loss (× delay), the slowest bit rate at
//! which the funnel holds in at least `--min-success` of `--seeds` runs, bisected in
//! closed loop ([`modem`](super::modem)).
//!
//! `DIR/frontier_bitrate.csv` ([`RATE_HEADER`], [`RateRow`]) has one row per loss × delay;
//! `DIR/frontier_bitrate_evaluations.csv` ([`RATE_EVALUATIONS_HEADER`]) every rate tried.

use super::csvio;
use super::frontier::FrontierArgs;
use super::modem::{bisect_min_bitrate, with_bitrate, RateBracket, SeedRuns};
use super::ranges::parse_list;
use super::table::{opt, render};
use super::{create_dir, load_scenario, progress_bar, DELAY_DOMAIN, LOSS_DOMAIN};
use anyhow::{bail, Context, Result};
use murmur_common::channel::{LossModel, Propagation};
use murmur_common::config::{LinkId, LinkSpec, Scenario};
use serde::{Deserialize, Serialize};

/// The columns of `frontier_bitrate.csv` (the fields of [`RateRow`]).
pub const RATE_HEADER: [&str; 6] = [
    "loss",
    "delay_s",
    "links",
    "min_bitrate_bps",
    "seeds",
    "success_rate_at_min",
];

/// The columns of `frontier_bitrate_evaluations.csv` (the fields of [`RateEvaluation`]).
pub const RATE_EVALUATIONS_HEADER: [&str; 5] =
    ["loss", "delay_s", "bitrate_bps", "seeds", "success_rate"];

/// One row of `frontier_bitrate.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateRow {
    /// Bernoulli loss probability (empty: the scenario's loss model).
    pub loss: Option<f64>,
    /// Fixed one-way delay, s (empty: the scenario's propagation).
    pub delay_s: Option<f64>,
    /// Which links' bit rate was varied: `actuator`, `sensor` or `both`.
    pub links: String,
    /// Slowest passing bit rate found, bit/s; empty when even `--max-bitrate` fails.
    pub min_bitrate_bps: Option<f64>,
    /// Runs per rate.
    pub seeds: u32,
    /// Success rate at `min_bitrate_bps` (at `--max-bitrate` when empty).
    pub success_rate_at_min: f64,
}

/// One row of `frontier_bitrate_evaluations.csv`: one rate tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateEvaluation {
    /// Bernoulli loss probability (empty: the scenario's).
    pub loss: Option<f64>,
    /// Fixed one-way delay, s (empty: the scenario's).
    pub delay_s: Option<f64>,
    /// The bit rate tried.
    pub bitrate_bps: f64,
    /// Runs.
    pub seeds: u32,
    /// Fraction of them that succeeded.
    pub success_rate: f64,
}

/// `s` with the given loss and delay on `links` (each `None` keeps the scenario's).
fn with_point(
    s: &Scenario,
    links: &[LinkId],
    loss: Option<f64>,
    delay_s: Option<f64>,
) -> Result<Scenario> {
    let mut out = s.clone();
    for id in links {
        let mut cfg = s
            .link(*id)
            .map_err(|e| anyhow::anyhow!("the scenario's {} link: {e}", id.as_str()))?;
        if let Some(p) = loss {
            cfg.loss = LossModel::Bernoulli { p };
        }
        if let Some(d) = delay_s {
            cfg.propagation = Propagation::Fixed { delay_s: d };
        }
        let spec = LinkSpec::from_custom(cfg);
        match id {
            LinkId::Sensor => out.links.sensor = spec,
            LinkId::Actuator => out.links.actuator = spec,
        }
    }
    out.validate()
        .context("the scenario with this frontier point's loss and delay")?;
    Ok(out)
}

/// Run `murmur frontier --over bitrate`.
pub fn cmd_frontier_bitrate(args: &FrontierArgs) -> Result<()> {
    if args.bitrate.is_some() {
        bail!("--bitrate lists bit rates for --over delay; with --over bitrate give --min-bitrate and --max-bitrate");
    }
    if !(args.min_success > 0.0 && args.min_success <= 1.0) {
        bail!("--min-success must be in (0, 1], got {}", args.min_success);
    }
    let bracket = RateBracket {
        min_bps: args.min_bitrate,
        max_bps: args.max_bitrate,
        rel_tol: args.rel_tol,
    };
    bracket.check("")?;
    let base = load_scenario(&args.scenario, &args.set)?;
    let links = args.links.links(&base);
    let label = args.links.label(&base);
    let losses: Vec<Option<f64>> = match &args.loss {
        Some(l) => parse_list("--loss", l, LOSS_DOMAIN)?
            .into_iter()
            .map(Some)
            .collect(),
        None => vec![None],
    };
    let delays: Vec<Option<f64>> = match &args.delay {
        Some(d) => parse_list("--delay", d, DELAY_DOMAIN)?
            .into_iter()
            .map(Some)
            .collect(),
        None => vec![None],
    };
    let points: Vec<(Option<f64>, Option<f64>)> = losses
        .iter()
        .flat_map(|l| delays.iter().map(move |d| (*l, *d)))
        .collect();
    for (loss, delay) in &points {
        with_bitrate(
            &with_point(&base, links, *loss, *delay)?,
            links,
            bracket.max_bps,
        )?;
    }
    create_dir(&args.out)?;
    crate::provenance::record(&args.out, &base)?;
    let per_point = bracket.max_evaluations() * u64::from(args.seeds);
    let bar = progress_bar(per_point * points.len() as u64, "frontier (bit rate)");
    let path = args.out.join("frontier_bitrate.csv");
    let epath = args.out.join("frontier_bitrate_evaluations.csv");
    let (mut rows, mut evals) = (Vec::new(), Vec::new());
    for (k, (loss, delay)) in points.iter().enumerate() {
        let point = with_point(&base, links, *loss, *delay)?;
        let tag = format!("frontier-rate-p{k}");
        let runs = SeedRuns {
            seeds: args.seeds,
            jobs: args.jobs,
            transport: args.transport,
            out: &args.out,
            tag: &tag,
        };
        let b = bisect_min_bitrate(bracket, args.min_success, |bps| {
            runs.success_rate(&with_bitrate(&point, links, bps)?, || bar.inc(1))
                .with_context(|| format!("loss {loss:?}, delay {delay:?} s, {bps} bit/s"))
        })?;
        let used = b.evaluations.len() as u64 * u64::from(args.seeds);
        bar.set_length(
            bar.length()
                .unwrap_or(0)
                .saturating_sub(per_point - used.min(per_point)),
        );
        evals.extend(b.evaluations.iter().map(|(r, sr)| RateEvaluation {
            loss: *loss,
            delay_s: *delay,
            bitrate_bps: *r,
            seeds: args.seeds,
            success_rate: *sr,
        }));
        rows.push(RateRow {
            loss: *loss,
            delay_s: *delay,
            links: label.to_string(),
            min_bitrate_bps: b.min_bps,
            seeds: args.seeds,
            success_rate_at_min: b.success_rate,
        });
        // Rewritten after every point, so an interrupted frontier keeps what it found.
        csvio::write_csv(&path, &RATE_HEADER, &rows)?;
        csvio::write_csv(&epath, &RATE_EVALUATIONS_HEADER, &evals)?;
    }
    bar.finish_and_clear();
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.loss.map_or("scenario".into(), |l| l.to_string()),
                r.delay_s.map_or("scenario".into(), |d| d.to_string()),
                r.min_bitrate_bps
                    .map_or(format!("none (fails at {})", bracket.max_bps), |v| {
                        format!("{v:.0}")
                    }),
                r.seeds.to_string(),
                opt(Some(r.success_rate_at_min), 2),
            ]
        })
        .collect();
    println!(
        "scenario {}: slowest bit rate of the {label} link(s) with >= {:.0}% of {} seeds succeeding (bracket [{}, {}] bit/s, to {:.0}%)",
        base.name,
        100.0 * args.min_success,
        args.seeds,
        bracket.min_bps,
        bracket.max_bps,
        100.0 * bracket.rel_tol
    );
    print!(
        "{}",
        render(
            &[
                "loss",
                "delay s",
                "min bit rate bps",
                "seeds",
                "success at min"
            ],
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

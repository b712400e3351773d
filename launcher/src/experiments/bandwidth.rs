//! `murmur bandwidth`: each trigger rule over each channel preset of the actuator link.
//!
//! Every (rule, channel) pair is one run of the scenario with the scenario's trigger rule
//! replaced by the rule and its actuator link (controller → plant) replaced by the preset;
//! the sensor link stays as in the scenario. One row per pair is printed and written to
//! `DIR/bandwidth.csv` ([`BANDWIDTH_HEADER`]), with the run's actuator traffic, tracking
//! figures, its energy, the two closed-form bounds on the bit rate its traffic needs on
//! that preset's framing (defined in [`fit`](super::fit)), and the slowest bit rate at
//! which the loop actually holds its funnel, measured in closed loop by bisection
//! ([`modem`](super::modem)).

use super::fit::{fit_rates, MessageShape};
use super::modem::{bisect_min_bitrate, with_bitrate, RateBracket, RateLinks, SeedRuns};
use super::pool::{default_jobs, parse_jobs, run_jobs};
use super::rules::{parse_rules, rule_spec};
use super::table::{opt, opt_e, render};
use super::{create_dir, csvio, load_scenario, Transport};
use anyhow::{Context, Result};
use murmur_common::channel::{preset, LinkConfig};
use murmur_common::config::{LinkId, LinkSpec, Scenario, TriggerRule};
use murmur_common::trace::RunStatus;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default `--rules`.
pub const DEFAULT_RULES: &str = "paper,time,fixed:10,relative:0.1:1,sod:5:5:5";

/// The columns of `bandwidth.csv`, in order (the fields of [`BandwidthRow`]).
pub const BANDWIDTH_HEADER: [&str; 26] = [
    "rule",
    "channel",
    "status",
    "funnel_held",
    "simulated_s",
    "samples",
    "events",
    "sent",
    "percent_of_time_triggered",
    "payload_bytes",
    "air_bits",
    "mean_bps",
    "peak_bps_1s",
    "min_inter_event_s",
    "mean_inter_event_s",
    "mse_s1",
    "mse_s2",
    "mse_s3",
    "peak_tau_x",
    "peak_tau_m",
    "peak_tau_n",
    "min_bitrate_no_queue_bps",
    "min_bitrate_stable_bps",
    "fit_closed_loop_bps",
    "energy_tx_j",
    "energy_rx_j",
];

/// Arguments of `murmur bandwidth`.
#[derive(Debug, Clone, clap::Args)]
pub struct BandwidthArgs {
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    pub scenario: PathBuf,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` or `--set medium.kind='"half-duplex-pair"'`
    /// (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<murmur_common::config::Setting>,
    /// Trigger rules, comma-separated: paper | time | time:N | fixed:M | relative:D:M |
    /// sod:D | sod:DX:DM:DN.
    #[arg(long, value_name = "RULES", default_value = DEFAULT_RULES)]
    pub rules: String,
    /// Channel presets of the actuator link, comma-separated: ideal, whoi-fsk80,
    /// whoi-psk5000, nanomodem, sonardyne-9000, evologics-s2cr, desert-ge.
    #[arg(long, value_name = "PRESETS", default_value = "ideal")]
    pub channel: String,
    /// Output folder for bandwidth.csv and scenario.toml.
    #[arg(short, long, default_value = "out/bandwidth")]
    pub out: PathBuf,
    /// Runs in parallel (default: the number of cores).
    #[arg(short, long, default_value_t = default_jobs(), value_parser = parse_jobs)]
    pub jobs: usize,
    /// Skip the closed-loop bisection of the slowest bit rate (fit_closed_loop_bps).
    #[arg(long)]
    pub no_fit: bool,
    /// Runs per bit rate tried in the closed-loop fit; seed i is the scenario's seed + i.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub fit_seeds: u32,
    /// Success rate a bit rate needs to pass in the closed-loop fit.
    #[arg(long, value_name = "RATE", default_value_t = 0.95)]
    pub min_success: f64,
    /// Slowest bit rate the closed-loop fit tries, bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 10.0)]
    pub fit_min_bitrate: f64,
    /// Fastest bit rate the closed-loop fit tries, bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 1e6)]
    pub fit_max_bitrate: f64,
    /// Relative tolerance of the closed-loop fit: it stops when the passing and failing
    /// rates are within this ratio.
    #[arg(long, value_name = "R", default_value_t = 0.02)]
    pub fit_rel_tol: f64,
    /// Which links' bit rate the closed-loop fit varies (auto: the actuator link, or
    /// both on a half-duplex pair).
    #[arg(long, value_enum, default_value_t = RateLinks::Auto)]
    pub fit_links: RateLinks,
}

/// One row of `bandwidth.csv`: one rule on one actuator channel.
///
/// Traffic figures are the actuator link's: `events` offers by the trigger, `sent` of them
/// transmitted (fewer on a busy keep-latest modem), and their bytes, bits and rates as
/// the channel model counted them. Empty cells are values that do not exist (no MSE for a
/// run that ended before the steady-state window; no inter-event time with fewer than two
/// events; no fitting bit rate).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandwidthRow {
    /// The rule's spec, e.g. `relative:0.1:1`.
    pub rule: String,
    /// The actuator channel preset.
    pub channel: String,
    /// How the run ended.
    pub status: RunStatus,
    /// Whether the run reached its horizon inside the funnel (`summary.json`
    /// `funnel_held`: false for a run that stopped early).
    pub funnel_held: bool,
    /// Simulated span, s.
    pub simulated_s: f64,
    /// Samples simulated.
    pub samples: u64,
    /// Trigger events: commands offered to the actuator link.
    pub events: u64,
    /// Commands transmitted on the actuator link.
    pub sent: u64,
    /// `sent` as a percentage of a time-triggered sender (one per sample).
    pub percent_of_time_triggered: f64,
    /// Payload bytes transmitted.
    pub payload_bytes: u64,
    /// Bits on the air, framing and padding included.
    pub air_bits: u64,
    /// Air bits ÷ simulated span, bits per second.
    pub mean_bps: f64,
    /// Most air bits in any 1 s window, bits per second.
    pub peak_bps_1s: f64,
    /// Shortest time between events, s.
    pub min_inter_event_s: Option<f64>,
    /// Mean time between events, s.
    pub mean_inter_event_s: Option<f64>,
    /// Steady-state MSE of s1, m².
    pub mse_s1: Option<f64>,
    /// Steady-state MSE of s2, m².
    pub mse_s2: Option<f64>,
    /// Steady-state MSE of s3, m².
    pub mse_s3: Option<f64>,
    /// Peak |τX| applied, N.
    pub peak_tau_x: f64,
    /// Peak |τM| applied, N m.
    pub peak_tau_m: f64,
    /// Peak |τN| applied, N m.
    pub peak_tau_n: f64,
    /// Slowest bit rate at which no command waits for the channel (see
    /// [`fit`](super::fit)), bits per second.
    pub min_bitrate_no_queue_bps: Option<f64>,
    /// Slowest bit rate at which the FIFO backlog stays bounded (see
    /// [`fit`](super::fit)), bits per second.
    pub min_bitrate_stable_bps: Option<f64>,
    /// Slowest bit rate at which the funnel holds in ≥ `--min-success` of
    /// `--fit-seeds` runs, measured by bisection in closed loop
    /// ([`modem`](super::modem)); empty when not measured (`--no-fit`) or when even
    /// `--fit-max-bitrate` fails.
    pub fit_closed_loop_bps: Option<f64>,
    /// Energy the modems spent transmitting the actuator link's messages, J (empty: the
    /// channel has no power figures).
    pub energy_tx_j: Option<f64>,
    /// Energy the receiving modem spent on them, J.
    pub energy_rx_j: Option<f64>,
}

/// One (rule, channel) pair to run.
#[derive(Debug, Clone)]
struct Pair {
    rule: TriggerRule,
    channel: String,
    link: LinkConfig,
}

/// What the closed-loop fit needs.
#[derive(Debug, Clone, Copy)]
struct FitOptions {
    bracket: RateBracket,
    seeds: u32,
    min_success: f64,
    links: RateLinks,
}

/// Run one rule on one channel and measure it (and, with `fit`, bisect the slowest bit
/// rate at which it holds).
fn measure(base: &Scenario, pair: &Pair, fit: Option<FitOptions>) -> Result<BandwidthRow> {
    let mut s = base.clone();
    s.trigger.rule = pair.rule.clone();
    s.links.actuator = LinkSpec::from_preset(&pair.channel);
    let what = || format!("rule {} on channel {}", rule_spec(&pair.rule), pair.channel);
    s.validate().with_context(what)?;
    let fit_closed_loop_bps = match fit {
        None => None,
        Some(f) => {
            let runs = SeedRuns {
                seeds: f.seeds,
                jobs: 1,
                transport: Transport::InProcess,
                out: std::path::Path::new(""),
                tag: "bandwidth-fit",
            };
            let links = f.links.links(&s);
            bisect_min_bitrate(f.bracket, f.min_success, |bps| {
                runs.success_rate(&with_bitrate(&s, links, bps)?, || {})
            })
            .with_context(|| format!("{}: closed-loop fit", what()))?
            .min_bps
        }
    };
    let run = Transport::InProcess
        .run(&s, std::path::Path::new(""), "bandwidth")
        .with_context(what)?;
    let sum = &run.summary;
    let links = sum
        .links
        .as_ref()
        .with_context(|| format!("{}: the run reported no link traffic", what()))?;
    let act = &links.actuator;
    let sample_ns = s.time.sample().as_nanos();
    let times: Vec<u64> = run
        .trace
        .iter()
        .enumerate()
        .filter(|(_, r)| r.event != 0)
        .map(|(k, _)| k as u64 * sample_ns)
        .collect();
    let shape =
        MessageShape::of(&pair.link, s.payload_bytes(LinkId::Actuator)).with_context(what)?;
    let bounds = fit_rates(&times, &shape);
    Ok(BandwidthRow {
        rule: rule_spec(&pair.rule),
        channel: pair.channel.clone(),
        status: sum.status,
        funnel_held: sum.funnel_held,
        simulated_s: sum.simulated_s,
        samples: sum.samples,
        events: sum.events,
        sent: act.report.stats.sent,
        percent_of_time_triggered: act.percent_of_time_triggered,
        payload_bytes: act.report.stats.payload_bytes,
        air_bits: act.report.stats.air_bits,
        mean_bps: act.report.mean_bps,
        peak_bps_1s: act.report.peak_bps_1s,
        min_inter_event_s: sum.min_inter_event_s,
        mean_inter_event_s: sum.mean_inter_event_s,
        mse_s1: sum.mse[0],
        mse_s2: sum.mse[1],
        mse_s3: sum.mse[2],
        peak_tau_x: sum.peak_tau[0],
        peak_tau_m: sum.peak_tau[1],
        peak_tau_n: sum.peak_tau[2],
        min_bitrate_no_queue_bps: bounds.no_queue_bps,
        min_bitrate_stable_bps: bounds.stable_bps,
        fit_closed_loop_bps,
        energy_tx_j: act.report.energy_j.map(|e| e.tx),
        energy_rx_j: act.report.energy_j.map(|e| e.rx),
    })
}

/// The channel presets of a comma-separated list, checked.
fn parse_channels(list: &str) -> Result<Vec<(String, LinkConfig)>> {
    if list.trim().is_empty() {
        anyhow::bail!("--channel: the list of presets is empty");
    }
    list.split(',')
        .map(|name| {
            let name = name.trim();
            let cfg = preset(name).with_context(|| format!("--channel {list:?}"))?;
            Ok((name.to_string(), cfg))
        })
        .collect()
}

/// The printed table of the rows.
pub fn bandwidth_table(rows: &[BandwidthRow]) -> String {
    let headers = [
        "rule",
        "channel",
        "funnel",
        "sent",
        "%TT",
        "payload B",
        "air bits",
        "mean bps",
        "peak1s bps",
        "min IET s",
        "mean IET s",
        "MSE s1",
        "MSE s2",
        "MSE s3",
        "|tauX|",
        "|tauM|",
        "|tauN|",
        "tx J",
        "bound noqueue bps",
        "bound stable bps",
        "closed-loop bps",
    ];
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.rule.clone(),
                r.channel.clone(),
                match (r.funnel_held, r.status) {
                    (true, _) => "held".to_string(),
                    (false, RunStatus::FunnelViolation) => "left".to_string(),
                    (false, other) => other.as_str().to_string(),
                },
                r.sent.to_string(),
                format!("{:.2}", r.percent_of_time_triggered),
                r.payload_bytes.to_string(),
                r.air_bits.to_string(),
                format!("{:.0}", r.mean_bps),
                format!("{:.0}", r.peak_bps_1s),
                opt(r.min_inter_event_s, 3),
                opt(r.mean_inter_event_s, 4),
                opt_e(r.mse_s1, 3),
                opt_e(r.mse_s2, 3),
                opt_e(r.mse_s3, 3),
                format!("{:.0}", r.peak_tau_x),
                format!("{:.0}", r.peak_tau_m),
                format!("{:.0}", r.peak_tau_n),
                r.energy_tx_j.map_or("-".into(), |v| format!("{v:.1}")),
                r.min_bitrate_no_queue_bps
                    .map_or("none".into(), |v| format!("{v:.0}")),
                r.min_bitrate_stable_bps
                    .map_or("none".into(), |v| format!("{v:.0}")),
                r.fit_closed_loop_bps
                    .map_or("-".into(), |v| format!("{v:.0}")),
            ]
        })
        .collect();
    render(&headers, &body, 2)
}

/// Run `murmur bandwidth`.
pub fn cmd_bandwidth(args: &BandwidthArgs) -> Result<()> {
    let base = load_scenario(&args.scenario, &args.set)?;
    let fit = if args.no_fit {
        None
    } else {
        let bracket = RateBracket {
            min_bps: args.fit_min_bitrate,
            max_bps: args.fit_max_bitrate,
            rel_tol: args.fit_rel_tol,
        };
        bracket.check("fit-")?;
        if !(args.min_success > 0.0 && args.min_success <= 1.0) {
            anyhow::bail!("--min-success must be in (0, 1], got {}", args.min_success);
        }
        Some(FitOptions {
            bracket,
            seeds: args.fit_seeds,
            min_success: args.min_success,
            links: args.fit_links,
        })
    };
    let rules = parse_rules(&args.rules).context("--rules")?;
    let channels = parse_channels(&args.channel)?;
    let pairs: Vec<Pair> = rules
        .iter()
        .flat_map(|rule| {
            channels.iter().map(|(name, link)| Pair {
                rule: rule.clone(),
                channel: name.clone(),
                link: link.clone(),
            })
        })
        .collect();
    create_dir(&args.out)?;
    let bar = super::progress_bar(pairs.len() as u64, "bandwidth");
    let mut rows: Vec<Option<BandwidthRow>> = vec![None; pairs.len()];
    let indexed: Vec<(usize, &Pair)> = pairs.iter().enumerate().collect();
    run_jobs(
        &indexed,
        args.jobs,
        |(_, pair)| measure(&base, pair, fit),
        |(i, _), row| {
            rows[*i] = Some(row);
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let rows: Vec<BandwidthRow> = rows.into_iter().flatten().collect();
    let csv = args.out.join("bandwidth.csv");
    csvio::write_csv(&csv, &BANDWIDTH_HEADER, &rows)?;
    crate::provenance::record(&args.out, &base)?;
    println!(
        "scenario {}  ({} rules × {} channels; actuator link = channel, sensor link as in the scenario)",
        base.name,
        rules.len(),
        channels.len()
    );
    print!("{}", bandwidth_table(&rows));
    println!(
        "bound noqueue: slowest rate at which no command waits for the channel; bound stable: slowest rate at which a FIFO backlog stays bounded (both closed-form bounds from the run's send times and the channel's framing)"
    );
    if let Some(f) = fit {
        println!(
            "closed-loop: slowest bit rate of the {} link(s), on the channel's framing, at which the funnel holds in >= {:.0}% of {} seeds (bisected in [{}, {}] bit/s to {:.0}%; '-': fails even at the top)",
            f.links.label(&base),
            100.0 * f.min_success,
            f.seeds,
            f.bracket.min_bps,
            f.bracket.max_bps,
            100.0 * f.bracket.rel_tol
        );
    }
    println!("wrote {}, scenario.toml and provenance.json", csv.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_the_row_fields() {
        let row = BandwidthRow {
            rule: "paper".into(),
            channel: "ideal".into(),
            status: RunStatus::Complete,
            funnel_held: true,
            simulated_s: 1.0,
            samples: 200,
            events: 10,
            sent: 10,
            percent_of_time_triggered: 5.0,
            payload_bytes: 410,
            air_bits: 3280,
            mean_bps: 3280.0,
            peak_bps_1s: 3280.0,
            min_inter_event_s: Some(0.005),
            mean_inter_event_s: None,
            mse_s1: Some(1.0),
            mse_s2: None,
            mse_s3: None,
            peak_tau_x: 1.0,
            peak_tau_m: 2.0,
            peak_tau_n: 3.0,
            min_bitrate_no_queue_bps: None,
            min_bitrate_stable_bps: Some(0.0),
            fit_closed_loop_bps: Some(9000.0),
            energy_tx_j: None,
            energy_rx_j: Some(0.5),
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), BANDWIDTH_HEADER.join(","));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.csv");
        csvio::write_csv(&p, &BANDWIDTH_HEADER, std::slice::from_ref(&row)).unwrap();
        let back: Vec<BandwidthRow> = csvio::read_csv(&p, &BANDWIDTH_HEADER).unwrap();
        assert_eq!(back, vec![row]);
    }

    #[test]
    fn unknown_channel_is_named() {
        let e = format!("{:#}", parse_channels("ideal,bogus").unwrap_err());
        assert!(e.contains("bogus") && e.contains("whoi-fsk80"), "{e}");
        assert!(parse_channels("").is_err());
    }
}

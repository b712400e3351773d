//! `murmur bandwidth`: each trigger rule over each channel preset of the actuator link.
//!
//! Every (rule, channel) pair is one run of the scenario with the scenario's trigger rule
//! replaced by the rule and its actuator link (controller → plant) replaced by the preset;
//! the sensor link stays as in the scenario. One row per pair is printed and written to
//! `DIR/bandwidth.csv` ([`BANDWIDTH_HEADER`]), with the run's actuator traffic, tracking
//! figures and the two slowest bit rates its traffic fits on that preset's framing
//! (defined in [`fit`](super::fit)).

use super::fit::{fit_rates, MessageShape};
use super::pool::{default_jobs, parse_jobs, run_jobs};
use super::rules::{parse_rules, rule_spec};
use super::table::{opt, opt_e, render};
use super::{create_dir, csvio, load_scenario, Transport};
use anyhow::{Context, Result};
use murmur_common::channel::{preset, LinkConfig};
use murmur_common::config::{LinkSpec, Scenario, TriggerRule};
use murmur_common::trace::RunStatus;
use murmur_common::wire::ActuatorCommand;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The default `--rules`.
pub const DEFAULT_RULES: &str = "paper,time,fixed:10,relative:0.1:1,sod:5:5:5";

/// The columns of `bandwidth.csv`, in order (the fields of [`BandwidthRow`]).
pub const BANDWIDTH_HEADER: [&str; 23] = [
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
    /// whoi-psk5000, nanomodem, sonardyne-9000, desert-ge.
    #[arg(long, value_name = "PRESETS", default_value = "ideal")]
    pub channel: String,
    /// Output folder for bandwidth.csv and scenario.toml.
    #[arg(short, long, default_value = "out/bandwidth")]
    pub out: PathBuf,
    /// Runs in parallel (default: the number of cores).
    #[arg(short, long, default_value_t = default_jobs(), value_parser = parse_jobs)]
    pub jobs: usize,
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
    /// Whether the funnel held over the simulated span.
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
}

/// One (rule, channel) pair to run.
#[derive(Debug, Clone)]
struct Pair {
    rule: TriggerRule,
    channel: String,
    link: LinkConfig,
}

/// Run one rule on one channel and measure it.
fn measure(base: &Scenario, pair: &Pair) -> Result<BandwidthRow> {
    let mut s = base.clone();
    s.trigger.rule = pair.rule.clone();
    s.links.actuator = LinkSpec::from_preset(&pair.channel);
    let what = || format!("rule {} on channel {}", rule_spec(&pair.rule), pair.channel);
    s.validate().with_context(what)?;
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
    let shape = MessageShape::of(&pair.link, ActuatorCommand::ENCODED_LEN).with_context(what)?;
    let fit = fit_rates(&times, &shape);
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
        min_bitrate_no_queue_bps: fit.no_queue_bps,
        min_bitrate_stable_bps: fit.stable_bps,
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
        "fit noqueue bps",
        "fit stable bps",
    ];
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.rule.clone(),
                r.channel.clone(),
                if r.funnel_held { "held" } else { "left" }.to_string(),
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
                r.min_bitrate_no_queue_bps
                    .map_or("none".into(), |v| format!("{v:.0}")),
                r.min_bitrate_stable_bps
                    .map_or("none".into(), |v| format!("{v:.0}")),
            ]
        })
        .collect();
    render(&headers, &body, 2)
}

/// Run `murmur bandwidth`.
pub fn cmd_bandwidth(args: &BandwidthArgs) -> Result<()> {
    let base = load_scenario(&args.scenario, &args.set)?;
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
        |(_, pair)| measure(&base, pair),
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
        "fit noqueue: slowest rate at which no command waits for the channel; fit stable: slowest rate at which a FIFO backlog stays bounded (both from the run's send times and the channel's framing)"
    );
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

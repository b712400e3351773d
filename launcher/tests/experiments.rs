//! The experiment subcommands end to end: CSV schemas, a small sweep, resuming an
//! interrupted sweep, the frontier, and the rejection of bad input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use clap::Parser;
use murmur_common::config::Scenario;
use murmur_launcher::experiments::{bandwidth, frontier, sweep};
use std::fs;
use std::path::{Path, PathBuf};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Subcommand)]
enum Cmd {
    Bandwidth(bandwidth::BandwidthArgs),
    Sweep(sweep::SweepArgs),
    Frontier(frontier::FrontierArgs),
}

/// Parse a command line as `murmur` would and run it.
fn murmur(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("murmur").chain(args.iter().copied()))?;
    match cli.cmd {
        Cmd::Bandwidth(a) => bandwidth::cmd_bandwidth(&a),
        Cmd::Sweep(a) => sweep::cmd_sweep(&a),
        Cmd::Frontier(a) => frontier::cmd_frontier(&a),
    }
}

fn err(args: &[&str]) -> String {
    format!("{:#}", murmur(args).expect_err("the command must fail"))
}

/// The paper scenario shortened to a 2 s horizon (steady state from 1 s), written to `dir`.
fn short_scenario(dir: &Path) -> PathBuf {
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let mut s = Scenario::from_file(&paper).unwrap();
    s.time.horizon_s = 2.0;
    s.time.steady_state_from_s = 1.0;
    s.validate().unwrap();
    let p = dir.join("short.toml");
    fs::write(&p, s.to_toml()).unwrap();
    p
}

fn header(path: &Path) -> String {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string()
}

fn data_lines(path: &Path) -> Vec<String> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

const RUNS: &str = "delay_s,loss,bitrate_bps,range_m,seed_index,seed,status,success,funnel_held,\
violation_t_s,violation_axis,simulated_s,samples,events,event_ratio,mse_s1,mse_s2,mse_s3,\
min_inter_event_s,mean_inter_event_s,peak_tau_x,peak_tau_m,peak_tau_n,peak_roll_rad,\
act_offered,act_sent,act_lost,act_queue_dropped,act_delivered,act_stale_discarded,\
act_air_bits,act_mean_bps,act_peak_bps_1s,act_latency_mean_s,transport";
const GRID: &str = "delay_s,loss,bitrate_bps,range_m,runs,funnel_success_rate,median_mse_s1,\
median_mse_s2,median_mse_s3,median_event_ratio";
const FRONTIER: &str = "loss,bitrate_bps,max_delay_s,seeds,success_rate_at_max";
const BANDWIDTH: &str = "rule,channel,status,funnel_held,simulated_s,samples,events,sent,\
percent_of_time_triggered,payload_bytes,air_bits,mean_bps,peak_bps_1s,min_inter_event_s,\
mean_inter_event_s,mse_s1,mse_s2,mse_s3,peak_tau_x,peak_tau_m,peak_tau_n,\
min_bitrate_no_queue_bps,min_bitrate_stable_bps,fit_closed_loop_bps,energy_tx_j,energy_rx_j";

#[test]
fn csv_schemas_are_exactly_the_published_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let (bw, sw, fr) = (
        tmp.path().join("bw"),
        tmp.path().join("sw"),
        tmp.path().join("fr"),
    );
    murmur(&[
        "bandwidth",
        s(&scen),
        "--rules",
        "time:4",
        "--no-fit",
        "--out",
        s(&bw),
    ])
    .unwrap();
    murmur(&[
        "sweep",
        s(&scen),
        "--delay",
        "0",
        "--loss",
        "0",
        "--out",
        s(&sw),
    ])
    .unwrap();
    murmur(&[
        "frontier",
        s(&scen),
        "--loss",
        "0",
        "--seeds",
        "1",
        "--max-delay",
        "0.01",
        "--tol",
        "0.01",
        "--out",
        s(&fr),
    ])
    .unwrap();
    assert_eq!(header(&bw.join("bandwidth.csv")), BANDWIDTH);
    assert_eq!(header(&sw.join("runs.csv")), RUNS);
    assert_eq!(header(&sw.join("grid.csv")), GRID);
    assert_eq!(header(&fr.join("frontier.csv")), FRONTIER);
    assert_eq!(bandwidth::BANDWIDTH_HEADER.join(","), BANDWIDTH);
    assert_eq!(sweep::RUNS_HEADER.join(","), RUNS);
    assert_eq!(sweep::GRID_HEADER.join(","), GRID);
    assert_eq!(frontier::FRONTIER_HEADER.join(","), FRONTIER);
    // One row each, as many cells as columns.
    for (file, cols) in [
        (bw.join("bandwidth.csv"), BANDWIDTH),
        (sw.join("runs.csv"), RUNS),
        (sw.join("grid.csv"), GRID),
        (fr.join("frontier.csv"), FRONTIER),
    ] {
        let rows = data_lines(&file);
        assert_eq!(rows.len(), 1, "{}", file.display());
        assert_eq!(
            rows[0].split(',').count(),
            cols.split(',').count(),
            "{}",
            file.display()
        );
    }
    // time:4 sends every 4th sample: 100 of 400 samples over 2 s, 20 ms apart.
    let bw_row = &data_lines(&bw.join("bandwidth.csv"))[0];
    assert!(
        bw_row.starts_with("time:4,ideal,complete,true,2.0,400,100,100,25.0,4100,32800,"),
        "{bw_row}"
    );
    assert!(bw_row.ends_with(",16400.0,16400.0,,,"), "{bw_row}");
}

fn sweep_2x2x2(scen: &Path, out: &Path) -> anyhow::Result<()> {
    murmur(&[
        "sweep",
        s(scen),
        "--delay",
        "0:0.02:0.02",
        "--loss",
        "0:0.2:0.2",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--out",
        s(out),
    ])
}

fn read_runs(out: &Path) -> Vec<sweep::RunRow> {
    let mut r = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    r.deserialize().map(Result::unwrap).collect()
}

fn read_grid(out: &Path) -> Vec<sweep::GridRow> {
    let mut r = csv::Reader::from_path(out.join("grid.csv")).unwrap();
    r.deserialize().map(Result::unwrap).collect()
}

#[test]
fn sweep_2_delays_2_losses_2_seeds_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("sw");
    sweep_2x2x2(&scen, &out).unwrap();

    let runs = read_runs(&out);
    assert_eq!(runs.len(), 8);
    let mut keys: Vec<(u64, u64, u32)> = runs
        .iter()
        .map(|r| (r.delay_s.to_bits(), r.loss.unwrap().to_bits(), r.seed_index))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), 8, "every (point, seed) exactly once");
    for r in &runs {
        assert!([0.0, 0.02].contains(&r.delay_s) && [Some(0.0), Some(0.2)].contains(&r.loss));
        assert_eq!(
            r.seed,
            1 + u64::from(r.seed_index),
            "seed i = scenario seed + i"
        );
        assert!(r.samples > 0 && r.samples <= 400);
        assert!(r.event_ratio > 0.0 && r.event_ratio <= 1.0);
        assert_eq!(r.act_offered, r.events);
        if r.loss == Some(0.0) {
            assert_eq!(r.act_lost, 0);
        }
        assert_eq!(r.success, r.funnel_held && r.samples == 400);
    }
    let lossy: u64 = runs
        .iter()
        .filter(|r| r.loss > Some(0.0))
        .map(|r| r.act_lost)
        .sum();
    assert!(lossy > 0, "20% loss loses something");

    let grid = read_grid(&out);
    assert_eq!(grid.len(), 4);
    let ideal = &grid[0];
    assert_eq!((ideal.delay_s, ideal.loss, ideal.runs), (0.0, Some(0.0), 2));
    assert_eq!(ideal.funnel_success_rate, Some(1.0));
    for m in [
        ideal.median_mse_s1,
        ideal.median_mse_s2,
        ideal.median_mse_s3,
    ] {
        let m = m.unwrap();
        assert!(m.is_finite() && m >= 0.0);
    }
    assert!(ideal.median_event_ratio.unwrap() > 0.0);
    // Zero loss: both seeds give the same run.
    let zero: Vec<_> = runs
        .iter()
        .filter(|r| r.delay_s == 0.0 && r.loss == Some(0.0))
        .collect();
    assert_eq!(zero[0].events, zero[1].events);
    assert_eq!(zero[0].mse_s1, zero[1].mse_s1);

    let rec = fs::read_to_string(out.join("sweep.toml")).unwrap();
    assert!(rec.contains(&format!(
        "murmur_version = \"{}\"",
        env!("CARGO_PKG_VERSION")
    )));
    assert!(rec.contains("git_revision = "));
    assert!(
        rec.contains("[scenario.time]") && rec.contains("horizon_s = 2.0"),
        "{rec}"
    );
    assert!(
        rec.contains("losses = [\n    0.0,\n    0.2,\n]") || rec.contains("losses = [0.0, 0.2]"),
        "{rec}"
    );

    // Rerunning a finished sweep runs nothing and keeps the rows.
    let before = fs::read_to_string(out.join("runs.csv")).unwrap();
    sweep_2x2x2(&scen, &out).unwrap();
    assert_eq!(fs::read_to_string(out.join("runs.csv")).unwrap(), before);
}

#[test]
fn an_interrupted_sweep_resumes_to_the_same_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let whole = tmp.path().join("whole");
    sweep_2x2x2(&scen, &whole).unwrap();

    let cut = tmp.path().join("cut");
    sweep_2x2x2(&scen, &cut).unwrap();
    // As if interrupted after 3 runs, in the middle of writing the 4th.
    let text = fs::read_to_string(cut.join("runs.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut torn = lines[..4].join("\n");
    torn.push('\n');
    torn.push_str(&lines[4][..lines[4].len() / 2]);
    fs::write(cut.join("runs.csv"), &torn).unwrap();
    fs::remove_file(cut.join("grid.csv")).unwrap();

    sweep_2x2x2(&scen, &cut).unwrap();

    let mut a = data_lines(&whole.join("runs.csv"));
    let mut b = data_lines(&cut.join("runs.csv"));
    assert_eq!(b.len(), 8, "no duplicates, nothing missing: {b:#?}");
    a.sort();
    b.sort();
    assert_eq!(a, b);
    let mut dedup = b.clone();
    dedup.dedup();
    assert_eq!(dedup.len(), 8);
    assert_eq!(
        fs::read_to_string(whole.join("grid.csv")).unwrap(),
        fs::read_to_string(cut.join("grid.csv")).unwrap()
    );
}

#[test]
fn a_folder_of_another_sweep_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("sw");
    murmur(&[
        "sweep",
        s(&scen),
        "--delay",
        "0",
        "--loss",
        "0",
        "--out",
        s(&out),
    ])
    .unwrap();

    let e = err(&[
        "sweep",
        s(&scen),
        "--delay",
        "0",
        "--loss",
        "0.1",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("holds a different sweep") && e.contains("losses"),
        "{e}"
    );
    let e = err(&[
        "sweep",
        s(&scen),
        "--delay",
        "0",
        "--loss",
        "0",
        "--seeds",
        "3",
        "--out",
        s(&out),
    ]);
    assert!(e.contains("different sweep") && e.contains("seeds"), "{e}");
    // The same grid on another scenario.
    let other = tmp.path().join("other.toml");
    let mut sc = Scenario::from_file(&scen).unwrap();
    sc.controller.kappa_2 = 2.0;
    fs::write(&other, sc.to_toml()).unwrap();
    let e = err(&[
        "sweep",
        s(&other),
        "--delay",
        "0",
        "--loss",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(
        e.contains("different sweep") && e.contains("scenario"),
        "{e}"
    );

    let busy = tmp.path().join("busy");
    fs::create_dir(&busy).unwrap();
    fs::write(busy.join("notes.txt"), "mine").unwrap();
    let e = err(&[
        "sweep",
        s(&scen),
        "--delay",
        "0",
        "--loss",
        "0",
        "--out",
        s(&busy),
    ]);
    assert!(
        e.contains("not empty") && e.contains("no sweep.toml"),
        "{e}"
    );
}

#[test]
fn bad_input_is_rejected_with_the_problem_named() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("never");
    let o = s(&out);
    let sc = s(&scen);
    for (args, needle) in [
        (
            vec!["sweep", sc, "--delay", "1:0:0.1", "--loss", "0", "--out", o],
            "inverted",
        ),
        (
            vec!["sweep", sc, "--delay", "", "--loss", "0", "--out", o],
            "empty",
        ),
        (
            vec!["sweep", sc, "--delay", "0:1:0", "--loss", "0", "--out", o],
            "--delay \"0:1:0\": the step must be > 0",
        ),
        (
            vec!["sweep", sc, "--delay", "0", "--loss", "0:2:0.5", "--out", o],
            "--loss",
        ),
        (
            vec![
                "sweep",
                sc,
                "--delay",
                "0",
                "--loss",
                "0",
                "--bitrate",
                "0",
                "--out",
                o,
            ],
            "--bitrate",
        ),
        (
            vec![
                "sweep", sc, "--delay", "0", "--loss", "0", "--range", "10", "--out", o,
            ],
            "cannot be used with",
        ),
        (vec!["sweep", sc, "--loss", "0", "--out", o], "--delay"),
        (
            vec![
                "sweep", sc, "--delay", "0", "--loss", "0", "--seeds", "0", "--out", o,
            ],
            "--seeds",
        ),
        (
            vec![
                "sweep", sc, "--delay", "0", "--loss", "0", "--jobs", "0", "--out", o,
            ],
            "--jobs",
        ),
        (
            vec![
                "sweep",
                "no/such.toml",
                "--delay",
                "0",
                "--loss",
                "0",
                "--out",
                o,
            ],
            "no/such.toml",
        ),
        (
            vec!["bandwidth", sc, "--rules", "paper,bogus:1", "--out", o],
            "unknown rule kind \"bogus\"",
        ),
        (
            vec!["bandwidth", sc, "--rules", "time:0", "--out", o],
            "allowed forms",
        ),
        (
            vec!["bandwidth", sc, "--channel", "ideal,wifi", "--out", o],
            "unknown channel preset \"wifi\"",
        ),
        (
            vec![
                "frontier",
                sc,
                "--loss",
                "0",
                "--max-delay",
                "0",
                "--out",
                o,
            ],
            "--max-delay",
        ),
        (
            vec!["frontier", sc, "--loss", "0", "--tol", "0", "--out", o],
            "--tol",
        ),
        (vec!["frontier", sc, "--loss", "1.5", "--out", o], "--loss"),
        (
            vec![
                "frontier",
                sc,
                "--loss",
                "0",
                "--min-success",
                "2",
                "--out",
                o,
            ],
            "--min-success",
        ),
    ] {
        let e = err(&args);
        assert!(e.contains(needle), "{args:?}: {e}");
    }
}

#[test]
fn frontier_end_to_end_on_the_short_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("fr");
    murmur(&[
        "frontier",
        s(&scen),
        "--loss",
        "0,1",
        "--seeds",
        "2",
        "--max-delay",
        "0.4",
        "--tol",
        "0.1",
        "--out",
        s(&out),
    ])
    .unwrap();
    let mut r = csv::Reader::from_path(out.join("frontier.csv")).unwrap();
    let rows: Vec<frontier::FrontierRow> = r.deserialize().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 2);
    // No loss: delay 0 passes; the result lies in the bracket.
    let d = rows[0].max_delay_s.expect("delay 0 passes without loss");
    assert!((0.0..=0.4).contains(&d));
    assert!(rows[0].success_rate_at_max >= 0.95);
    // Every command lost: the plant never gets a command, and fails even at delay 0.
    assert_eq!(rows[1].max_delay_s, None, "{:?}", rows[1]);
    assert!(rows[1].success_rate_at_max < 0.95);
    let evals = data_lines(&out.join("frontier_evaluations.csv"));
    assert!(evals.len() >= 2);
}

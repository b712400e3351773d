//! The slowest modem measured in closed loop: `murmur bandwidth`'s `fit_closed_loop_bps`
//! and `murmur frontier --over bitrate` find a real threshold (the loop holds at the
//! rate found and fails within the tolerance below it), and bad input is named.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use clap::Parser;
use murmur_common::config::Scenario;
use murmur_launcher::experiments::modem::with_bitrate;
use murmur_launcher::experiments::{bandwidth, frontier, succeeded};
use murmur_launcher::inprocess;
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
    Frontier(frontier::FrontierArgs),
}

fn murmur(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("murmur").chain(args.iter().copied()))?;
    match cli.cmd {
        Cmd::Bandwidth(a) => bandwidth::cmd_bandwidth(&a),
        Cmd::Frontier(a) => frontier::cmd_frontier(&a),
    }
}

/// The paper scenario shortened to 1.5 s (steady state from 1 s), written to `dir`.
fn short_scenario(dir: &Path) -> (PathBuf, Scenario) {
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let mut s = Scenario::from_file(&paper).unwrap();
    s.time.horizon_s = 1.5;
    s.time.steady_state_from_s = 1.0;
    s.validate().unwrap();
    let p = dir.join("short.toml");
    fs::write(&p, s.to_toml()).unwrap();
    (p, s)
}

fn holds(s: &Scenario, bps: f64) -> bool {
    let links = [murmur_common::config::LinkId::Actuator];
    succeeded(
        &inprocess::run(&with_bitrate(s, &links, bps).unwrap())
            .unwrap()
            .summary,
    )
}

fn csv(path: &Path) -> Vec<csv::StringRecord> {
    csv::Reader::from_path(path)
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect()
}

#[test]
fn bandwidth_measures_the_slowest_bit_rate_in_closed_loop() {
    let dir = tempfile::tempdir().unwrap();
    let (path, s) = short_scenario(dir.path());
    let out = dir.path().join("bw");
    murmur(&[
        "bandwidth",
        path.to_str().unwrap(),
        "--rules",
        "paper",
        "--fit-seeds",
        "1",
        "--fit-rel-tol",
        "0.05",
        "-o",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let rows = csv(&out.join("bandwidth.csv"));
    let header = csv::Reader::from_path(out.join("bandwidth.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let fit: f64 = rows[0][col("fit_closed_loop_bps")].parse().unwrap();
    // A real threshold: the loop holds at the rate found, and not 5 % below it.
    assert!(holds(&s, fit), "holds at {fit}");
    assert!(!holds(&s, fit / 1.05), "fails below {fit}");
    // It is a measurement, not one of the bounds.
    let stable: f64 = rows[0][col("min_bitrate_stable_bps")].parse().unwrap();
    assert_ne!(fit, stable);
    assert_eq!(&rows[0][col("energy_tx_j")], "", "ideal: no modem power");
}

#[test]
fn frontier_bisects_bit_rate_per_loss_and_delay() {
    let dir = tempfile::tempdir().unwrap();
    let (path, s) = short_scenario(dir.path());
    let out = dir.path().join("fr");
    murmur(&[
        "frontier",
        path.to_str().unwrap(),
        "--over",
        "bitrate",
        "--delay",
        "0,0.01",
        "--seeds",
        "1",
        "--rel-tol",
        "0.05",
        "-o",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let rows = csv(&out.join("frontier_bitrate.csv"));
    assert_eq!(rows.len(), 2);
    let at0: f64 = rows[0][3].parse().unwrap();
    assert!(holds(&s, at0) && !holds(&s, at0 / 1.05));
    // A delay on top of the airtime needs a faster modem (or none does).
    match rows[1][3].parse::<f64>() {
        Ok(at10) => assert!(at10 >= at0, "{at10} < {at0}"),
        Err(_) => assert_eq!(&rows[1][3], ""),
    }
    let evals = csv(&out.join("frontier_bitrate_evaluations.csv"));
    assert!(evals.len() >= 4, "the bracket ends and some halvings");
}

#[test]
fn bad_bit_rate_brackets_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = short_scenario(dir.path());
    let p = path.to_str().unwrap();
    let e = format!(
        "{:#}",
        murmur(&[
            "frontier",
            p,
            "--over",
            "bitrate",
            "--min-bitrate",
            "5000",
            "--max-bitrate",
            "100"
        ])
        .unwrap_err()
    );
    assert!(
        e.contains("--min-bitrate") && e.contains("--max-bitrate"),
        "{e}"
    );
    let e = format!(
        "{:#}",
        murmur(&["frontier", p, "--over", "bitrate", "--bitrate", "100"]).unwrap_err()
    );
    assert!(e.contains("--bitrate") && e.contains("--over delay"), "{e}");
    let e = format!("{:#}", murmur(&["frontier", p]).unwrap_err());
    assert!(e.contains("--loss is required"), "{e}");
    let e = format!(
        "{:#}",
        murmur(&["bandwidth", p, "--fit-rel-tol", "0"]).unwrap_err()
    );
    assert!(e.contains("--fit-rel-tol"), "{e}");
}

//! `murmur`: run the paper's scenario and experiments.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use murmur_common::config::{LinkSpec, Scenario};
use murmur_launcher::experiments::{bandwidth, frontier, sweep};
use murmur_launcher::{inprocess, output, report};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "murmur",
    version,
    about = "Co-simulation of an underactuated AUV and its adaptive event-triggered controller over an emulated acoustic link"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one scenario and print its tracking summary against the paper.
    Run {
        /// The scenario TOML file (e.g. scenarios/paper.toml).
        scenario: PathBuf,
        /// Run plant and controller in this process (the only mode until the networked
        /// co-simulation lands).
        #[arg(long)]
        in_process: bool,
        /// Output folder for trace.csv, summary.json and scenario.toml.
        #[arg(short, long, default_value = "out/run")]
        out: PathBuf,
        /// Channel preset of the actuator link (controller → plant), overriding the
        /// scenario: ideal, whoi-fsk80, whoi-psk5000, nanomodem, sonardyne-9000, desert-ge.
        #[arg(long, value_name = "PRESET")]
        channel: Option<String>,
        /// Channel preset of the sensor link (plant → controller), overriding the scenario.
        #[arg(long, value_name = "PRESET")]
        sensor_channel: Option<String>,
        /// Seed of the channel's random draws, overriding the scenario's.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Each trigger rule over each actuator channel preset: traffic, tracking, and the
    /// slowest bit rate the traffic fits.
    Bandwidth(bandwidth::BandwidthArgs),
    /// A resumable grid of actuator-link delay × loss (× bit rate) × seeds.
    Sweep(sweep::SweepArgs),
    /// The largest actuator delay at which the funnel holds, per loss (× bit rate).
    Frontier(frontier::FrontierArgs),
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            in_process: _,
            out,
            channel,
            sensor_channel,
            seed,
        } => {
            let mut s = Scenario::from_file(&scenario)
                .with_context(|| format!("loading {}", scenario.display()))?;
            if let Some(p) = channel {
                s.links.actuator = LinkSpec::from_preset(&p);
            }
            if let Some(p) = sensor_channel {
                s.links.sensor = LinkSpec::from_preset(&p);
            }
            if let Some(seed) = seed {
                s.seed = seed;
            }
            s.validate()
                .context("the scenario with the command-line overrides")?;
            let run = inprocess::run(&s).context("starting the run")?;
            output::write_run(&out, &s, &run)
                .with_context(|| format!("writing {}", out.display()))?;
            print!("{}", report::tracking_table(&run.summary));
            print!("{}", report::bandwidth_table(&run.summary));
            println!(
                "wrote {}/trace.csv, summary.json, scenario.toml",
                out.display()
            );
        }
        Command::Bandwidth(args) => bandwidth::cmd_bandwidth(&args)?,
        Command::Sweep(args) => sweep::cmd_sweep(&args)?,
        Command::Frontier(args) => frontier::cmd_frontier(&args)?,
    }
    Ok(())
}

//! `murmur`: run the paper's scenario and experiments.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use murmur_common::config::Scenario;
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
    },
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
        } => {
            let s = Scenario::from_file(&scenario)
                .with_context(|| format!("loading {}", scenario.display()))?;
            let run = inprocess::run(&s).context("starting the run")?;
            output::write_run(&out, &s, &run)
                .with_context(|| format!("writing {}", out.display()))?;
            print!("{}", report::tracking_table(&run.summary));
            println!(
                "wrote {}/trace.csv, summary.json, scenario.toml",
                out.display()
            );
        }
    }
    Ok(())
}

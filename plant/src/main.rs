//! `murmur-plant`: the plant node of the networked co-simulation (see
//! [`murmur_plant::node`]).

use anyhow::Context;
use clap::Parser;
use murmur_plant::node::{self, PlantArgs};
use std::io::IsTerminal;
use std::process::ExitCode;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| murmur_common::net::DEFAULT_LOG_FILTER.into()),
        )
        // Colours only on a terminal: a run folder's log is a file.
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    // A usage error is a setup error: exit code 1 (2 means the peer was lost).
    let args = match PlantArgs::try_parse() {
        Ok(args) => args,
        Err(e) => {
            let code = if e.use_stderr() { 1 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match node::run(&args).with_context(|| format!("murmur-plant ({})", args.node.config.display()))
    {
        Ok(exit) => {
            match &exit {
                node::Exit::PeerLost(why) | node::Exit::PeerInterrupted(why) => {
                    eprintln!("murmur-plant: run incomplete: {why}");
                }
                node::Exit::Interrupted(why) => {
                    eprintln!("murmur-plant: {why}: stopped at the current sample, partial outputs written");
                }
                node::Exit::Complete => {}
            }
            ExitCode::from(exit.code())
        }
        Err(e) => {
            eprintln!("Error: {}", murmur_common::net::error_chain(e.as_ref()));
            ExitCode::from(1)
        }
    }
}

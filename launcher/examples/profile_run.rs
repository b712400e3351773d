//! Profiling helper: run scenarios in one process, as the `scenario` bench does, without
//! criterion's repetitions (for `valgrind --tool=callgrind` or `perf record`).
//!
//! `cargo build --release -p murmur-launcher --example profile_run`, then
//! `target/release/examples/profile_run scenarios/acoustic-1km.toml [repeats]`.
#![allow(missing_docs)]

use murmur_common::config::Scenario;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: profile_run SCENARIO [REPEATS]")?;
    let repeats: u32 = args.next().map(|r| r.parse()).transpose()?.unwrap_or(1);
    let scenario = Scenario::from_file(std::path::Path::new(&path))?;
    for _ in 0..repeats {
        let start = Instant::now();
        let run = murmur_launcher::inprocess::run(&scenario)?;
        println!(
            "{path}: {} events, {:?}, {:.1} ms",
            run.summary.events,
            run.summary.status,
            start.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(())
}

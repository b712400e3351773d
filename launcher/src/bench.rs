//! `murmur bench`: wall-clock timing of whole runs, in one process and as two processes
//! over Zenoh on loopback, side by side, with a check that both give the same trace.
//!
//! The cases are the 60 s paper scenario (`scenarios/paper.toml`, with both links forced
//! to ideal), `scenarios/bench-1km.toml` (a 1 km actuator link), `scenarios/pair-1km.toml`
//! (the paper's loop on a 1 km half-duplex modem pair with TDMA; it leaves the funnel at
//! 0.69 s) and `scenarios/bench-pair-1km.toml` (60 s on that pair, detuned). The in-process time
//! is [`inprocess::run`] alone; the two-process time is from
//! spawning the first node to the exit of the last (Zenoh sessions, handshake, the run
//! and the nodes' output files included; the launcher's assembling afterwards is not).
//! Figures are only meaningful from a release build.

use crate::network::{self, Binaries, NetOptions};
use crate::{inprocess, output};
use anyhow::{bail, Context, Result};
use murmur_common::config::{LinksConfig, Scenario};
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Target for any in-process run, s.
pub const IN_PROCESS_TARGET_S: f64 = 0.05;

/// One benchmarked scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Short name in the table.
    pub name: &'static str,
    /// File name in the scenarios folder.
    pub file: &'static str,
    /// Force both links to ideal.
    pub ideal_links: bool,
    /// Target for the two-process run, s.
    pub two_process_target_s: f64,
}

/// The cases `murmur bench` runs.
pub const CASES: [Case; 4] = [
    Case {
        name: "paper",
        file: "paper.toml",
        ideal_links: true,
        two_process_target_s: 2.5,
    },
    Case {
        name: "bench-1km",
        file: "bench-1km.toml",
        ideal_links: false,
        two_process_target_s: 0.5,
    },
    // The paper's loop on a 1 km modem pair: it leaves the funnel at 0.69 s (a result).
    Case {
        name: "pair-1km",
        file: "pair-1km.toml",
        ideal_links: false,
        two_process_target_s: 0.5,
    },
    // A whole 60 s on the same pair (detuned, wide funnel): the lookahead under TDMA.
    Case {
        name: "bench-pair-1km",
        file: "bench-pair-1km.toml",
        ideal_links: false,
        two_process_target_s: 0.5,
    },
];

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Timed runs per case and mode (≥ 1).
    pub runs: usize,
    /// The node executables.
    pub binaries: Binaries,
    /// The folder holding `paper.toml` and `bench-1km.toml`.
    pub scenarios: PathBuf,
    /// Where the runs' outputs go (`<out>/<case>/in-process`, `<out>/<case>/two-process`).
    pub out: PathBuf,
}

/// Wall times of repeated runs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timing {
    /// One entry per run, in run order.
    pub runs: Vec<Duration>,
}

impl Timing {
    /// The median, s (the mean of the two middle runs for an even count).
    pub fn median_s(&self) -> f64 {
        let mut v: Vec<f64> = self.runs.iter().map(Duration::as_secs_f64).collect();
        v.sort_by(f64::total_cmp);
        match v.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => v[n / 2],
            n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
        }
    }

    /// The fastest run, s.
    pub fn min_s(&self) -> f64 {
        self.runs
            .iter()
            .map(Duration::as_secs_f64)
            .min_by(f64::total_cmp)
            .unwrap_or(f64::NAN)
    }
}

/// The result of one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Simulated time of one run, s.
    pub simulated_s: f64,
    /// In-process timings.
    pub in_process: Timing,
    /// Two-process timings.
    pub two_process: Timing,
    /// How many two-process runs gave a `trace.csv` byte-identical to the in-process one.
    pub identical_traces: usize,
}

/// The scenarios folder: `./scenarios` if it exists, else the one of this source tree.
pub fn default_scenarios_dir() -> PathBuf {
    let here = PathBuf::from("scenarios");
    if here.is_dir() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn load(o: &BenchOptions, c: &Case) -> Result<Scenario> {
    let path = o.scenarios.join(c.file);
    let mut s =
        Scenario::from_file(&path).with_context(|| format!("loading {}", path.display()))?;
    if c.ideal_links {
        s.links = LinksConfig::default();
    }
    s.validate()
        .with_context(|| format!("{} for the bench", path.display()))?;
    Ok(s)
}

/// Run every case of [`CASES`], reporting each run through `progress`.
pub fn run(o: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<Vec<CaseResult>> {
    if o.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let mut results = Vec::new();
    for c in CASES {
        let s = load(o, &c)?;
        let dir = o.out.join(c.name);
        let mut in_process = Timing::default();
        let mut reference = None;
        for k in 0..o.runs {
            let t0 = Instant::now();
            let run = inprocess::run(&s).with_context(|| format!("{}: in-process run", c.name))?;
            let dt = t0.elapsed();
            in_process.runs.push(dt);
            progress(&format!(
                "{} in-process {}/{}: {:.4} s",
                c.name,
                k + 1,
                o.runs,
                dt.as_secs_f64()
            ));
            if reference.is_none() {
                let d = dir.join("in-process");
                output::write_run(&d, &s, &run)
                    .with_context(|| format!("writing {}", d.display()))?;
                let trace = fs::read(d.join("trace.csv")).context("reading trace.csv")?;
                reference = Some((trace, run.summary.simulated_s));
            }
        }
        let (ref_trace, simulated_s) = reference.context("no in-process run")?;
        let mut two_process = Timing::default();
        let mut identical_traces = 0;
        let d = dir.join("two-process");
        for k in 0..o.runs {
            let net = network::run(&s, &d, &NetOptions::new(o.binaries.clone()))
                .with_context(|| format!("{}: two-process run", c.name))?;
            let problems = net.problems();
            let collected = match (&net.collected, problems.is_empty()) {
                (Ok(col), true) => col,
                _ => bail!(
                    "{}: two-process run {} failed: {}; logs in {}",
                    c.name,
                    k + 1,
                    problems.join("; "),
                    d.display()
                ),
            };
            output::write_run(&d, &net.scenario, &collected.run)
                .with_context(|| format!("writing {}", d.display()))?;
            let trace = fs::read(d.join("trace.csv")).context("reading trace.csv")?;
            let same = trace == ref_trace;
            identical_traces += usize::from(same);
            two_process.runs.push(net.wall);
            progress(&format!(
                "{} two-process {}/{}: {:.3} s, trace {}",
                c.name,
                k + 1,
                o.runs,
                net.wall.as_secs_f64(),
                if same { "identical" } else { "DIFFERS" }
            ));
        }
        results.push(CaseResult {
            case: c,
            simulated_s,
            in_process,
            two_process,
            identical_traces,
        });
    }
    Ok(results)
}

/// The side-by-side table of the results, with the targets and the trace check.
pub fn table(results: &[CaseResult], runs: usize) -> String {
    let mut o = String::new();
    let build = if cfg!(debug_assertions) {
        "DEBUG build: figures are not meaningful, use --release"
    } else {
        "release build"
    };
    let _ = writeln!(
        o,
        "murmur bench: {runs} run(s) per row, wall-clock seconds, {build}"
    );
    let _ = writeln!(
        o,
        "{:<10} {:<12} {:>10} {:>10} {:>11} {:>9} {:>5}",
        "scenario", "mode", "median [s]", "min [s]", "x real time", "target", "met"
    );
    let _ = writeln!(o, "{}", "-".repeat(73));
    for r in results {
        for (mode, t, target) in [
            ("in-process", &r.in_process, IN_PROCESS_TARGET_S),
            ("two-process", &r.two_process, r.case.two_process_target_s),
        ] {
            let med = t.median_s();
            let _ = writeln!(
                o,
                "{:<10} {:<12} {:>10.4} {:>10.4} {:>11.0} {:>9} {:>5}",
                r.case.name,
                mode,
                med,
                t.min_s(),
                r.simulated_s / med,
                format!("<= {target}"),
                if med <= target { "yes" } else { "NO" }
            );
        }
    }
    let _ = writeln!(o);
    for r in results {
        let n = r.two_process.runs.len();
        let _ = writeln!(
            o,
            "{}: two-process trace.csv equals the in-process one byte for byte: {} ({} of {n} runs)",
            r.case.name,
            if r.identical_traces == n { "yes" } else { "NO" },
            r.identical_traces
        );
    }
    o
}

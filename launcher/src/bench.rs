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
//!
//! The in-process runs go round the cases (run 1 of every case, then run 2 of every case,
//! …) before any two-process run, so a machine whose speed drifts during the bench (this
//! project's moved 1.7× within an hour) slows every case alike, and the ratios the
//! targets are stated in (the predictor against the paper, the fleet against one vehicle)
//! measure the code rather than the hour.
//!
//! For each ideal-link case (the paper), the bench also times the Zenoh floor
//! ([`crate::floor`]): a bare two-process ping-pong of one round trip per sample
//! (the round trips the lockstep needs there) with the nodes' own transport, alternating
//! with the two-process runs (floor, two-process, floor, …) so that a changing load on
//! the machine affects both alike. Its row is `zenoh-floor`, with the ratio of the
//! medians.

use crate::floor::{self, Echo, FloorPlan};
use crate::network::{self, Binaries, NetOptions};
use crate::{inprocess, output};
use anyhow::{bail, Context, Result};
use murmur_common::config::{LinksConfig, Scenario, Setting};
use murmur_common::wire::{self, SensorFrame, SyncMsg};
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Target for an in-process run of a timing case, s.
pub const IN_PROCESS_TARGET_S: f64 = 0.05;

/// What an in-process run is held to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InProcessTarget {
    /// At most this many seconds.
    Seconds(f64),
    /// At most this multiple of the paper case's in-process median per simulated second,
    /// when the paper case is in the same bench (issue 8's bound on the predictor).
    PaperPerSimulatedSecond(f64),
    /// At most this multiple of the named case's in-process median, when that case is in
    /// the same bench (issue 19's bound on a fleet).
    MultipleOf(&'static str, f64),
}

/// A fleet of four's bound: at most 4.5× one `acoustic-1km` run in one process.
pub const FLEET_RATIO_TARGET: f64 = 4.5;

/// A fleet as separate processes: at most this multiple of its own in-process median.
pub const FLEET_PROCESSES_RATIO_TARGET: f64 = 2.0;

/// The predictor's bound: at most 3× the paper scenario's in-process time per simulated
/// second.
pub const PREDICTOR_PAPER_RATIO_TARGET: f64 = 3.0;

/// Target for an ideal-link two-process run: at most this multiple of the Zenoh floor's
/// median in the same bench.
pub const FLOOR_RATIO_TARGET: f64 = 1.15;

/// One benchmarked scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Short name in the table.
    pub name: &'static str,
    /// File name in the scenarios folder.
    pub file: &'static str,
    /// Force both links to ideal.
    pub ideal_links: bool,
    /// Target for the in-process run.
    pub in_process_target: InProcessTarget,
    /// Target for the two-process run, s.
    pub two_process_target_s: f64,
    /// A fleet (`[fleet]`, [`crate::fleet_run`]): timed in one process and with each plant
    /// in its own process ([`crate::fleet_net`]), the station in this one.
    pub fleet: bool,
}

/// The cases `murmur bench` runs.
pub const CASES: [Case; 6] = [
    Case {
        name: "paper",
        file: "paper.toml",
        ideal_links: true,
        in_process_target: InProcessTarget::Seconds(IN_PROCESS_TARGET_S),
        two_process_target_s: 2.5,
        fleet: false,
    },
    Case {
        name: "bench-1km",
        file: "bench-1km.toml",
        ideal_links: false,
        in_process_target: InProcessTarget::Seconds(IN_PROCESS_TARGET_S),
        two_process_target_s: 0.5,
        fleet: false,
    },
    // The paper's loop on a 1 km modem pair: it leaves the funnel at 0.69 s (a result).
    Case {
        name: "pair-1km",
        file: "pair-1km.toml",
        ideal_links: false,
        in_process_target: InProcessTarget::Seconds(IN_PROCESS_TARGET_S),
        two_process_target_s: 0.5,
        fleet: false,
    },
    // A whole 60 s on the same pair (detuned, wide funnel): the lookahead under TDMA.
    Case {
        name: "bench-pair-1km",
        file: "bench-pair-1km.toml",
        ideal_links: false,
        in_process_target: InProcessTarget::Seconds(IN_PROCESS_TARGET_S),
        two_process_target_s: 0.5,
        fleet: false,
    },
    // The predictor over the 1 km pair, 120 s (issue 8: under 1 s as two processes, and in
    // one process at most 3x the paper's time per simulated second; `cargo bench --bench
    // scenario` has both in-process runs too).
    Case {
        name: "acoustic-1km",
        file: "acoustic-1km.toml",
        ideal_links: false,
        in_process_target: InProcessTarget::PaperPerSimulatedSecond(PREDICTOR_PAPER_RATIO_TARGET),
        two_process_target_s: 1.0,
        fleet: false,
    },
    // Four vehicles of acoustic-1km on one water (issue 19: at most 4.5x one acoustic-1km
    // run in one process).
    Case {
        name: "fleet-4",
        file: "fleet-4.toml",
        ideal_links: false,
        in_process_target: InProcessTarget::MultipleOf("acoustic-1km", FLEET_RATIO_TARGET),
        two_process_target_s: f64::NAN,
        fleet: true,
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
    /// Where the runs' outputs go (`<out>/<case>/in-process`, `<out>/<case>/two-process`,
    /// `<out>/<case>/zenoh-floor`).
    pub out: PathBuf,
    /// Only the cases of these names (all when empty).
    pub cases: Vec<String>,
    /// Scenario settings applied to every case (e.g. a shorter horizon).
    pub settings: Vec<Setting>,
    /// The executable with the hidden `zenoh-floor` subcommand (`murmur` itself), or
    /// `None` to skip the floor.
    pub floor_exe: Option<PathBuf>,
    /// Where the floor's pong side answers.
    pub floor_echo: Echo,
    /// A controller of your own (`murmur run --controller CMD`), timed as two processes
    /// in the same run, interleaved with murmur-controller's two-process runs.
    pub controller: Option<String>,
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
    /// The Zenoh floor's timings (ideal-link cases), interleaved with the two-process runs.
    pub floor: Option<Floor>,
    /// `--controller CMD`'s two-process timings, interleaved with the others.
    pub outside: Option<Timing>,
}

/// The Zenoh floor of a case.
#[derive(Debug, Clone)]
pub struct Floor {
    /// What was run.
    pub plan: FloorPlan,
    /// Its timings.
    pub timing: Timing,
}

impl CaseResult {
    /// The two-process median over the floor's, if the floor was measured.
    pub fn floor_ratio(&self) -> Option<f64> {
        self.floor
            .as_ref()
            .map(|f| self.two_process.median_s() / f.timing.median_s())
    }
}

/// The floor of scenario `s` (ideal links: one round trip per sample): the ping as long
/// as a sensor frame, the pong as long as the controller's `Done` of the last sample.
pub fn floor_plan(s: &Scenario, exe: PathBuf, echo: Echo) -> Result<FloorPlan> {
    let done = SyncMsg::Done {
        until_ns: s.time.horizon().as_nanos(),
        actuator_published: s.time.samples(),
    };
    Ok(FloorPlan {
        rounds: s.time.samples(),
        ping_bytes: SensorFrame::ENCODED_LEN,
        pong_bytes: wire::encoded_len(&done).context("sizing a Done")?,
        echo,
        exe,
    })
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
    let mut s = Scenario::from_file(&path)
        .with_context(|| format!("loading {}", path.display()))?
        .with_settings(&o.settings)
        .with_context(|| format!("{} with the --set settings", path.display()))?;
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
    if let Some(bad) = o
        .cases
        .iter()
        .find(|n| !CASES.iter().any(|c| c.name == n.as_str()))
    {
        let names: Vec<&str> = CASES.iter().map(|c| c.name).collect();
        bail!("no bench case {bad:?}; the cases are {}", names.join(", "));
    }
    let cases: Vec<Case> = CASES
        .into_iter()
        .filter(|c| o.cases.is_empty() || o.cases.iter().any(|n| n == c.name))
        .collect();
    let scenarios = (cases.iter().map(|c| load(o, c))).collect::<Result<Vec<_>>>()?;
    // Round the cases (module docs).
    let mut timed: Vec<InProcess> = cases.iter().map(|_| InProcess::default()).collect();
    for k in 0..o.runs {
        for ((c, s), t) in cases.iter().zip(&scenarios).zip(&mut timed) {
            let dt = t.time_one(c, s, &o.out.join(c.name))?;
            progress(&format!(
                "{} in-process {}/{}: {:.4} s",
                c.name,
                k + 1,
                o.runs,
                dt.as_secs_f64()
            ));
        }
    }
    let mut results = Vec::new();
    for ((c, s), t) in cases.into_iter().zip(&scenarios).zip(timed) {
        let dir = o.out.join(c.name);
        if c.fleet {
            results.push(time_fleet(o, &c, s, &dir, t, &mut progress)?);
            continue;
        }
        let (in_process, simulated_s) = (t.timing, t.simulated_s);
        let ref_trace = t.reference.context("no in-process run")?;
        let mut two_process = Timing::default();
        let mut identical_traces = 0;
        let d = dir.join("two-process");
        let mut outside = o.controller.as_ref().map(|_| Timing::default());
        let mut floor = match (&o.floor_exe, c.ideal_links) {
            (Some(exe), true) => Some(Floor {
                plan: floor_plan(s, exe.clone(), o.floor_echo)?,
                timing: Timing::default(),
            }),
            _ => None,
        };
        for k in 0..o.runs {
            if let Some(f) = &mut floor {
                let wall = floor::measure(&f.plan, &dir.join("zenoh-floor"))
                    .with_context(|| format!("{}: the Zenoh floor", c.name))?;
                f.timing.runs.push(wall);
                progress(&format!(
                    "{} zenoh-floor {}/{}: {:.3} s ({} round trips)",
                    c.name,
                    k + 1,
                    o.runs,
                    wall.as_secs_f64(),
                    f.plan.rounds
                ));
            }
            let net = network::run(s, &d, &NetOptions::new(o.binaries.clone()))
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
            if let (Some(t), Some(cmd)) = (&mut outside, &o.controller) {
                let mut no = NetOptions::new(o.binaries.clone());
                no.controller_cmd = Some(cmd.clone());
                let d = dir.join("controller-cmd");
                let net = network::run(s, &d, &no)
                    .with_context(|| format!("{}: two-process run with --controller", c.name))?;
                let problems = net.problems();
                if !problems.is_empty() || net.collected.is_err() {
                    bail!(
                        "{}: the run with --controller {cmd:?} failed: {}; logs in {}",
                        c.name,
                        problems.join("; "),
                        d.display()
                    );
                }
                t.runs.push(net.wall);
                progress(&format!(
                    "{} controller-cmd {}/{}: {:.3} s",
                    c.name,
                    k + 1,
                    o.runs,
                    net.wall.as_secs_f64()
                ));
            }
        }
        results.push(CaseResult {
            case: c,
            simulated_s,
            in_process,
            two_process,
            identical_traces,
            floor,
            outside,
        });
    }
    Ok(results)
}

/// A case's in-process runs: their times, and the first run's outputs to compare the
/// other modes with.
#[derive(Debug, Default)]
struct InProcess {
    timing: Timing,
    simulated_s: f64,
    /// The first run's `trace.csv` (not for a fleet: its folder is read back instead).
    reference: Option<Vec<u8>>,
}

impl InProcess {
    /// Time one in-process run of `c`, writing the first one into `dir/in-process`.
    fn time_one(&mut self, c: &Case, s: &Scenario, dir: &Path) -> Result<Duration> {
        let first = self.timing.runs.is_empty();
        let d = dir.join("in-process");
        let context = || format!("{}: in-process run", c.name);
        let t0 = Instant::now();
        let dt = if c.fleet {
            let run = crate::fleet_run::run(s).with_context(context)?;
            let dt = t0.elapsed();
            if first {
                crate::fleet_run::write_folder(&d, s, &run, false)?;
                self.simulated_s =
                    (run.summary.members.first()).map_or(0.0, |m| m.summary.simulated_s);
            }
            dt
        } else {
            let run = inprocess::run(s).with_context(context)?;
            let dt = t0.elapsed();
            if first {
                output::write_run(&d, s, &run)
                    .with_context(|| format!("writing {}", d.display()))?;
                self.reference = Some(fs::read(d.join("trace.csv")).context("reading trace.csv")?);
                self.simulated_s = run.summary.simulated_s;
            }
            dt
        };
        self.timing.runs.push(dt);
        Ok(dt)
    }
}

/// A fleet case after its in-process runs: its runs as separate processes (module docs).
fn time_fleet(
    o: &BenchOptions,
    c: &Case,
    s: &Scenario,
    dir: &Path,
    timed: InProcess,
    progress: &mut impl FnMut(&str),
) -> Result<CaseResult> {
    let InProcess {
        timing: in_process,
        simulated_s,
        ..
    } = timed;
    let reference = fleet_bytes(&dir.join("in-process"), s.vehicles())?;
    let mut processes = Timing::default();
    let mut identical = 0;
    let d = dir.join("processes");
    for k in 0..o.runs {
        let t0 = Instant::now();
        let run = crate::fleet_net::run(
            s,
            &d,
            &o.binaries,
            crate::fleet_net::DEFAULT_STEP_TIMEOUT,
            &[],
            false,
        )
        .with_context(|| format!("{}: the run as separate processes", c.name))?;
        let dt = t0.elapsed();
        processes.runs.push(dt);
        crate::fleet_run::write_folder(&d, s, &run, false)?;
        let same = fleet_bytes(&d, s.vehicles())? == reference;
        identical += usize::from(same);
        progress(&format!(
            "{} processes {}/{}: {:.3} s, outputs {}",
            c.name,
            k + 1,
            o.runs,
            dt.as_secs_f64(),
            if same { "identical" } else { "DIFFER" }
        ));
    }
    Ok(CaseResult {
        case: *c,
        simulated_s,
        in_process,
        two_process: processes,
        identical_traces: identical,
        floor: None,
        outside: None,
    })
}

/// A fleet folder's outputs compared between runs: its summary, its channel log, and every
/// vehicle's trace.
fn fleet_bytes(dir: &Path, vehicles: usize) -> Result<Vec<Vec<u8>>> {
    let mut files = vec![dir.join("summary.json"), dir.join("fleet-links.csv")];
    files.extend((0..vehicles).map(|k| dir.join(format!("vehicle-{k}/trace.csv"))));
    files
        .iter()
        .map(|f| fs::read(f).with_context(|| format!("reading {}", f.display())))
        .collect()
}

/// A case's in-process median per simulated second (none for an empty run).
fn per_simulated_second(c: &CaseResult) -> Option<f64> {
    (c.simulated_s > 0.0).then(|| c.in_process.median_s() / c.simulated_s)
}

/// The paper case's in-process median per simulated second, if it was run.
fn paper_per_simulated_second(results: &[CaseResult]) -> Option<f64> {
    per_simulated_second(results.iter().find(|r| r.case.name == "paper")?)
}

/// `r`'s in-process median per simulated second over the paper case's, if both ran.
fn paper_ratio(r: &CaseResult, results: &[CaseResult]) -> Option<f64> {
    Some(per_simulated_second(r)? / paper_per_simulated_second(results)?)
}

/// The in-process target of `r` in seconds (none when it is relative to a paper case that
/// was not run).
fn in_process_target(r: &CaseResult, results: &[CaseResult]) -> Option<f64> {
    match r.case.in_process_target {
        InProcessTarget::Seconds(s) => Some(s),
        InProcessTarget::PaperPerSimulatedSecond(k) => {
            Some(k * paper_per_simulated_second(results)? * r.simulated_s)
        }
        InProcessTarget::MultipleOf(name, k) => results
            .iter()
            .find(|x| x.case.name == name)
            .map(|x| k * x.in_process.median_s()),
    }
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
        let floor_target = r
            .floor
            .as_ref()
            .map(|f| FLOOR_RATIO_TARGET * f.timing.median_s());
        let mut rows = vec![("in-process", &r.in_process, in_process_target(r, results))];
        if r.case.fleet {
            rows.push((
                "processes",
                &r.two_process,
                Some(FLEET_PROCESSES_RATIO_TARGET * r.in_process.median_s()),
            ));
        } else {
            rows.push((
                "two-process",
                &r.two_process,
                Some(match floor_target {
                    Some(f) => f.min(r.case.two_process_target_s),
                    None => r.case.two_process_target_s,
                }),
            ));
        }
        if let Some(f) = &r.floor {
            rows.push(("zenoh-floor", &f.timing, None));
        }
        if let Some(t) = &r.outside {
            rows.push(("controller-cmd", t, None));
        }
        for (mode, t, target) in rows {
            let med = t.median_s();
            let (target, met) = match target {
                Some(x) => (format!("<= {x:.4}"), if med <= x { "yes" } else { "NO" }),
                None => ("-".to_string(), "-"),
            };
            let _ = writeln!(
                o,
                "{:<10} {:<12} {:>10.4} {:>10.4} {:>11.0} {:>9} {:>5}",
                r.case.name,
                mode,
                med,
                t.min_s(),
                r.simulated_s / med,
                target,
                met
            );
        }
    }
    let _ = writeln!(o);
    for r in results {
        if let (InProcessTarget::PaperPerSimulatedSecond(k), Some(ratio)) =
            (r.case.in_process_target, paper_ratio(r, results))
        {
            let _ = writeln!(
                o,
                "{}: in-process median per simulated second / paper's = {ratio:.2} (target <= {k})",
                r.case.name
            );
        }
        if let (Some(f), Some(ratio)) = (&r.floor, r.floor_ratio()) {
            let _ = writeln!(
                o,
                "{}: two-process median / zenoh-floor median = {ratio:.3} (target <= {FLOOR_RATIO_TARGET}); \
                 the floor: {} round trips, {} B pings, {} B pongs answered in the {}, two processes, \
                 alternating with the two-process runs",
                r.case.name,
                f.plan.rounds,
                f.plan.ping_bytes,
                f.plan.pong_bytes,
                match f.plan.echo {
                    Echo::Callback => "subscriber callback",
                    Echo::Task => "node task",
                }
            );
        }
        if let Some(t) = &r.outside {
            let _ = writeln!(
                o,
                "{}: --controller two-process median / murmur-controller's = {:.2}",
                r.case.name,
                t.median_s() / r.two_process.median_s()
            );
        }
        if let InProcessTarget::MultipleOf(name, k) = r.case.in_process_target {
            if let Some(x) = results.iter().find(|x| x.case.name == name) {
                let _ = writeln!(
                    o,
                    "{}: in-process median / {name}'s = {:.2} (target <= {k})",
                    r.case.name,
                    r.in_process.median_s() / x.in_process.median_s()
                );
            }
        }
        if r.case.fleet {
            let n = r.two_process.runs.len();
            let _ = writeln!(
                o,
                "{}: processes median / in-process median = {:.2} (target <= {FLEET_PROCESSES_RATIO_TARGET}); \
                 each plant in its own process, the station in murmur; outputs equal to the in-process \
                 run byte for byte: {} ({} of {n} runs)",
                r.case.name,
                r.two_process.median_s() / r.in_process.median_s(),
                if r.identical_traces == n { "yes" } else { "NO" },
                r.identical_traces
            );
            continue;
        }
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn result(name: &str, simulated_s: f64, in_process_s: f64) -> CaseResult {
        let case = CASES.iter().find(|c| c.name == name).copied().unwrap();
        let timing = |s: f64| Timing {
            runs: vec![Duration::from_secs_f64(s); 3],
        };
        CaseResult {
            case,
            simulated_s,
            in_process: timing(in_process_s),
            two_process: timing(0.5),
            identical_traces: 3,
            floor: None,
            outside: None,
        }
    }

    #[test]
    fn the_predictor_case_is_held_to_three_times_the_paper_per_simulated_second() {
        // 60 s of paper in 0.05 s; 120 s of acoustic-1km may take 3 x 0.1 = 0.3 s.
        let paper = result("paper", 60.0, 0.05);
        let held = result("acoustic-1km", 120.0, 0.29);
        let missed = result("acoustic-1km", 120.0, 0.31);
        let both = [paper.clone(), held.clone()];
        let target = in_process_target(&held, &both).unwrap();
        assert!((target - 0.3).abs() < 1e-12, "{target}");
        assert!((paper_ratio(&held, &both).unwrap() - 2.9).abs() < 1e-9);
        let t = table(&both, 3);
        assert!(t.contains("acoustic-1km in-process"), "{t}");
        assert!(
            t.contains("per simulated second / paper's = 2.90 (target <= 3)"),
            "{t}"
        );
        let t = table(&[paper, missed.clone()], 3);
        let row = t
            .lines()
            .find(|l| l.starts_with("acoustic-1km in-process"))
            .unwrap();
        assert!(row.ends_with("NO"), "{row}");
        // Without the paper case there is no target to hold it to.
        assert_eq!(
            in_process_target(&missed, std::slice::from_ref(&missed)),
            None
        );
        let t = table(&[missed], 3);
        let row = t
            .lines()
            .find(|l| l.starts_with("acoustic-1km in-process"))
            .unwrap();
        assert!(row.ends_with('-'), "{row}");
    }
}

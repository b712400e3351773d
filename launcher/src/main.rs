//! `murmur`: run the paper's scenario and experiments.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use murmur_common::config::{LinkSpec, Scenario};
use murmur_launcher::experiments::{bandwidth, frontier, sweep};
use murmur_launcher::network::{self, Binaries, NetOptions};
use murmur_launcher::{bench, inprocess, output, record, report, secure, signals};
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

mod scenario_cmd;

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
    /// Run one scenario and print its tracking and bandwidth summary against the paper.
    ///
    /// By default the plant and the controller run as two processes (murmur-plant,
    /// murmur-controller) talking over Zenoh on a free loopback port; --in-process runs
    /// both in this process. Both give the same trace.
    Run {
        /// The scenario TOML file (e.g. scenarios/paper.toml).
        scenario: PathBuf,
        /// Run plant and controller in this process instead of as two processes.
        #[arg(long)]
        in_process: bool,
        /// Output folder for trace.csv, summary.json and scenario.toml (networked runs
        /// also leave plant.csv/json, controller.csv/json and the nodes' logs there).
        #[arg(short, long, default_value = "out/run")]
        out: PathBuf,
        #[command(flatten)]
        overrides: Overrides,
        /// Pace the plant at FACTOR times real time (1 without a value; write
        /// --realtime=F before the scenario). Never changes results. With --in-process only
        /// together with --live (the in-process runner paces only its live view).
        #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1")]
        realtime: Option<f64>,
        /// Serve the run live over the Foxglove WebSocket protocol on ADDR while it runs
        /// (127.0.0.1:8765 without a value; write --live=ADDR before the scenario). Open
        /// it in Foxglove with "Open connection", ws://ADDR.
        #[arg(long, value_name = "ADDR", num_args = 0..=1,
              default_missing_value = murmur_launcher::record::DEFAULT_LIVE_ADDR,
              value_parser = murmur_launcher::record::parse_live_addr)]
        live: Option<SocketAddr>,
        /// Do not write the Foxglove recording OUT/run.mcap.
        #[arg(long)]
        no_mcap: bool,
        /// Keep every N-th sample in trace.csv (and on run.mcap's per-row channels); the
        /// summary still uses every sample.
        #[arg(long, value_name = "N", default_value_t = 1,
              value_parser = clap::value_parser!(u64).range(1..))]
        trace_every: u64,
        /// Seconds each node waits for its peer (to appear, or for its next message)
        /// before giving up [nodes' default: 5].
        #[arg(long, value_name = "SECS", conflicts_with = "in_process")]
        peer_timeout: Option<f64>,
        /// Kill both processes if the run has not ended after SECS of wall time
        /// [default: 60 + 2 ms per sample, plus the paced duration with --realtime].
        #[arg(long, value_name = "SECS", conflicts_with = "in_process")]
        timeout: Option<f64>,
        /// Folder of murmur-plant and murmur-controller [default: $MURMUR_BIN_DIR, else
        /// next to this executable].
        #[arg(long, value_name = "DIR", conflicts_with = "in_process")]
        bin_dir: Option<PathBuf>,
        /// Skip the run's figures (otherwise drawn into OUT/figures/ as PNG and SVG).
        #[arg(long)]
        no_plot: bool,
        /// Authenticate the controller to the plant and apply an access-control policy
        /// (only the controller may steer the plant, only the plant may feed the
        /// controller): fresh random credentials and Zenoh configurations are written
        /// into OUT/secure/ (see docs/secure/README.md). Results are unchanged.
        #[arg(long, conflicts_with = "in_process")]
        secure: bool,
        /// Run your own controller instead of murmur-controller: the command line CMD (a
        /// program and its arguments, run by `sh -c 'exec CMD "$@"'`) gets the node
        /// arguments murmur-controller would get appended (-c SCENARIO -e ENDPOINT
        /// --no-multicast-scouting --run-id ID --out DIR …; see docs/protocol.md) and
        /// MURMUR_SCENARIO_HASH in its environment, e.g. --controller 'python3
        /// my_controller.py'. Its messages cross the same channel model and are counted
        /// like murmur's own.
        #[arg(long, value_name = "CMD", conflicts_with = "in_process")]
        controller: Option<String>,
        /// A fleet's run only: also connect the station and every plant to this Zenoh
        /// endpoint (repeatable), e.g. a tap that counts the link frames on
        /// `murmur/<run>/fleet/*/link/*` or a router on another host.
        #[arg(
            short = 'e',
            long = "connect",
            value_name = "ENDPOINT",
            conflicts_with = "in_process"
        )]
        connect: Vec<String>,
        /// A fleet's run only: where its controllers run, all in the station's process
        /// (`station`, the usual case at sea) or each in its own (`processes`:
        /// `murmur-controller --fleet-vehicle K`). Either gives the same bytes.
        #[arg(long, value_enum, default_value_t = FleetControllers::Station, conflicts_with = "in_process")]
        fleet_controllers: FleetControllers,
    },
    /// Time the paper scenario, bench-1km, pair-1km, bench-pair-1km, acoustic-1km and fleet-4
    /// (with each plant in its own process), in-process and as two processes over
    /// Zenoh, and check that both give the same trace (use a release build).
    Bench {
        /// Timed runs per scenario and mode.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Folder holding the bench scenarios (paper.toml, bench-1km.toml, …) [default: ./scenarios, else the
        /// source tree's].
        #[arg(long, value_name = "DIR")]
        scenarios: Option<PathBuf>,
        /// Output folder of the runs.
        #[arg(short, long, default_value = "out/bench")]
        out: PathBuf,
        /// Folder of murmur-plant and murmur-controller [default: $MURMUR_BIN_DIR, else
        /// next to this executable].
        #[arg(long, value_name = "DIR")]
        bin_dir: Option<PathBuf>,
        /// Only this case: paper, bench-1km, pair-1km, bench-pair-1km, acoustic-1km, fleet-4 (repeatable).
        #[arg(long, value_name = "NAME")]
        case: Vec<String>,
        /// Change one field of every case's scenario, KEY=VALUE (repeatable), e.g.
        /// `--set time.horizon_s=1` for a quick check.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<murmur_common::config::Setting>,
        /// Where the Zenoh floor's pong side answers: in the subscriber callback (bare
        /// Zenoh) or in its task after the callback's channel (as a node answers).
        #[arg(long, value_enum, default_value = "callback")]
        floor_echo: murmur_launcher::floor::Echo,
        /// Do not measure the Zenoh floor.
        #[arg(long)]
        no_floor: bool,
        /// Also time this controller of your own (as `murmur run --controller CMD`) as two
        /// processes on every case, interleaved with murmur-controller's runs, and print
        /// its median over murmur-controller's.
        #[arg(long, value_name = "CMD")]
        controller: Option<String>,
    },
    /// One end of `murmur bench`'s Zenoh ping-pong (internal).
    #[command(hide = true)]
    ZenohFloor(murmur_launcher::floor::FloorArgs),
    /// Assemble the outputs of murmur-plant and a controller started by hand into the
    /// run's folder, as `murmur run` does: DIR must hold plant.csv, plant.links.csv,
    /// plant.actuator.links.csv and plant.json, and should hold controller.csv and
    /// controller.json (give both nodes `--out DIR`, or copy them there from two hosts;
    /// without the controller's files the run is marked incomplete). Writes
    /// DIR/trace.csv, links.csv, summary.json, scenario.toml and the figures, and prints
    /// the tables.
    Collect {
        /// The folder holding both nodes' outputs.
        dir: PathBuf,
        /// The scenario both nodes ran (their -c/--config).
        #[arg(short = 'c', long, value_name = "FILE")]
        config: PathBuf,
        /// The overrides the nodes were given, if any.
        #[command(flatten)]
        overrides: Overrides,
        /// Skip the figures.
        #[arg(long)]
        no_plot: bool,
        /// Do not write the Foxglove recording DIR/run.mcap.
        #[arg(long)]
        no_mcap: bool,
        /// Keep every N-th sample in trace.csv (and on run.mcap's per-row channels); the
        /// summary still uses every sample.
        #[arg(long, value_name = "N", default_value_t = 1,
              value_parser = clap::value_parser!(u64).range(1..))]
        trace_every: u64,
    },
    /// Serve a run's recording (DIR/run.mcap) over the Foxglove WebSocket protocol, as
    /// `murmur run --live` serves a running one.
    ///
    /// Waits for a client to subscribe, then sends every message at its log time
    /// (simulation time) times --speed; after the last message it waits 2 s and exits.
    Replay {
        /// A run folder holding run.mcap (or the .mcap file itself).
        dir: PathBuf,
        /// Where to serve [default: 127.0.0.1:8765].
        #[arg(long, value_name = "ADDR", num_args = 0..=1,
              default_value = murmur_launcher::record::DEFAULT_LIVE_ADDR,
              default_missing_value = murmur_launcher::record::DEFAULT_LIVE_ADDR,
              value_parser = murmur_launcher::record::parse_live_addr)]
        live: SocketAddr,
        /// Multiple of real time (the recording's log times are simulation time).
        #[arg(long, value_name = "F", default_value_t = 1.0)]
        speed: f64,
        /// Give up (exit 0, nothing sent) if no client has subscribed after SECS
        /// [default: wait until interrupted].
        #[arg(long, value_name = "SECS")]
        wait: Option<f64>,
    },
    /// Print the tracking and bandwidth tables of a run folder again, from its
    /// summary.json alone.
    Report {
        /// A run folder (as written by `murmur run` or `murmur collect`).
        dir: PathBuf,
    },
    /// Draw the figures of a run folder (trace.csv) or a sweep folder (grid.csv,
    /// frontier.csv) into DIR/figures/.
    Plot(murmur_launcher::plot::PlotArgs),
    /// Each trigger rule over each actuator channel preset: traffic, tracking, and the
    /// slowest bit rate the traffic fits.
    Bandwidth(bandwidth::BandwidthArgs),
    /// A resumable grid of actuator-link delay × loss (× bit rate), of any scenario field
    /// (--vary) or Monte-Carlo draws (--sample) × seeds; --shard K/N runs one slice, and
    /// `murmur sweep merge OUT DIR…` combines the slices.
    Sweep(sweep::SweepArgs),
    /// The largest actuator delay at which the funnel holds, per loss (× bit rate).
    Frontier(frontier::FrontierArgs),
    /// The station of a fleet whose plants are started by hand (on this host or others):
    /// it holds the fleet's medium and every controller, waits for each `murmur-plant -c
    /// FLEET.toml --fleet-vehicle K -e ENDPOINT --run-id ID`, runs the fleet and writes its
    /// folder as `murmur run` does.
    Station {
        /// The fleet's scenario TOML file.
        scenario: PathBuf,
        /// Listen on this Zenoh endpoint for the plants (repeatable), e.g.
        /// tcp/0.0.0.0:7447.
        #[arg(short = 'l', long = "listen", value_name = "ENDPOINT", required = true)]
        listen: Vec<String>,
        /// Also connect to this Zenoh endpoint (repeatable).
        #[arg(short = 'e', long = "connect", value_name = "ENDPOINT")]
        connect: Vec<String>,
        /// The run's id: the plants must be given the same.
        #[arg(long, value_name = "ID")]
        run_id: String,
        /// How long the plants may take to come up, s.
        #[arg(long, value_name = "SECS", default_value_t = 120.0)]
        wait: f64,
        /// How long one step of a plant may take, s.
        #[arg(long, value_name = "SECS", default_value_t = 30.0)]
        peer_timeout: f64,
        /// Output folder.
        #[arg(short, long, default_value = "out/run")]
        out: PathBuf,
        /// Change one scenario field, KEY=VALUE (repeatable; the plants must be given the
        /// same).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<murmur_common::config::Setting>,
        /// Do not draw the figures.
        #[arg(long)]
        no_plot: bool,
        /// Do not write run.mcap.
        #[arg(long)]
        no_mcap: bool,
        /// Where the controllers run: in the station (`station`) or each in its own
        /// process started by hand (`processes`: `murmur-controller -c FLEET.toml
        /// --fleet-vehicle K -e ENDPOINT --run-id ID`).
        #[arg(long, value_enum, default_value_t = FleetControllers::Station)]
        fleet_controllers: FleetControllers,
    },
    /// How many vehicles one acoustic channel keeps inside their funnels, per triggering
    /// rule: fleets of 1 to 8 (--vehicles) on one water under TDMA, over seeds; a table,
    /// OUT/capacity.csv and OUT/capacity.json, with the largest fleet held.
    Capacity(murmur_launcher::capacity::CapacityArgs),
    /// The link budget of each modem preset against range, from murmur's physical layer
    /// (TL, received level, noise, SNR, Eb/N0, PER of one packet, one-way delay): a
    /// table, OUT/budget.csv and OUT/link_budget.png.
    Budget(murmur_launcher::budget::BudgetArgs),
    /// The scenario reference (`reference`: every field, its unit, default and range), or
    /// one scenario's effective values and where each came from (`explain FILE`).
    Scenario(scenario_cmd::ScenarioArgs),
}

/// Where a fleet's controllers run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FleetControllers {
    /// All in the station's process.
    Station,
    /// Each in its own process.
    Processes,
}

/// Command-line overrides of a scenario's links and seed.
#[derive(clap::Args, Debug)]
struct Overrides {
    /// Channel preset of the actuator link (controller → plant), overriding the
    /// scenario: ideal, whoi-fsk80, whoi-psk5000, nanomodem, sonardyne-9000, evologics-s2cr, desert-ge.
    #[arg(long, value_name = "PRESET")]
    channel: Option<String>,
    /// Channel preset of the sensor link (plant → controller), overriding the scenario.
    #[arg(long, value_name = "PRESET")]
    sensor_channel: Option<String>,
    /// Seed of the channel's random draws, overriding the scenario's.
    #[arg(long)]
    seed: Option<u64>,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` or `--set medium.kind='"half-duplex-pair"'`
    /// (repeatable, applied in order before --channel/--sensor-channel/--seed; validated
    /// like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<murmur_common::config::Setting>,
}

fn positive(name: &str, x: Option<f64>) -> Result<()> {
    match x {
        Some(v) if !(v.is_finite() && v > 0.0) => {
            bail!("{name} must be a finite number > 0, got {v}")
        }
        _ => Ok(()),
    }
}

/// `murmur report DIR | head`: when the reader of stdout goes away, stop as a shell tool
/// does (status 141, 128 + SIGPIPE) instead of panicking with a backtrace. Printing to
/// stdout is the last thing every command does after its files are written, so nothing
/// is lost. Any other panic keeps the default report.
fn quiet_on_a_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Print an error with its chain of causes (without a backtrace, whatever
/// `RUST_BACKTRACE` says) and exit with status 1, or 128 + the signal's number when a
/// signal interrupted the command (its partial outputs are written).
fn main() -> ExitCode {
    quiet_on_a_closed_stdout();
    let result = run();
    if let Some(i) = signals::interrupted() {
        if let Err(e) = &result {
            eprintln!("murmur: {e:#}");
        }
        return ExitCode::from(i.exit_code());
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e}");
            let causes: Vec<String> = e.chain().skip(1).map(|c| c.to_string()).collect();
            if !causes.is_empty() {
                eprintln!("\nCaused by:");
                for (i, c) in causes.iter().enumerate() {
                    eprintln!("    {i}: {c}");
                }
            }
            ExitCode::FAILURE
        }
    }
}

/// The pre-run check of the delay-feasible funnel (rules R1–R3,
/// `murmur_common::feasibility`): a warning per failed rule and axis, before the run starts.
fn warn_infeasible(s: &murmur_common::config::Scenario) {
    let f = s.feasibility();
    for w in &f.warnings {
        tracing::warn!(
            scenario = %s.name,
            first_command_s = s.first_command_s(),
            rule = %w,
            "the funnel may not be holdable over these links"
        );
    }
    for w in s.geometry_warnings() {
        tracing::warn!(scenario = %s.name, warning = %w, "the vehicle leaves the range the TDMA slots were sized for");
    }
    for w in s.link_warnings() {
        tracing::warn!(scenario = %s.name, warning = %w, "a link named ideal is not ideal");
    }
}

fn run() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| murmur_common::net::DEFAULT_LOG_FILTER.into()),
        )
        // Colours only on a terminal.
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    signals::install().context("installing the signal handlers")?;
    match cli.command {
        Command::Run {
            scenario,
            in_process,
            out,
            overrides,
            realtime,
            peer_timeout,
            timeout,
            bin_dir,
            no_plot,
            live,
            no_mcap,
            trace_every,
            secure,
            controller,
            connect,
            fleet_controllers,
        } => {
            positive("--realtime", realtime)?;
            if controller.as_deref().is_some_and(|c| c.trim().is_empty()) {
                bail!("--controller: the command is empty (give the command that starts your controller, e.g. 'python3 my_controller.py')");
            }
            positive("--peer-timeout", peer_timeout)?;
            positive("--timeout", timeout)?;
            if in_process && realtime.is_some() && live.is_none() {
                bail!(
                    "--realtime cannot be used with --in-process unless --live is given (the \
                     in-process runner paces only its live view)"
                );
            }
            let s = load_with_overrides(&scenario, overrides)?;
            if s.vehicles() == 1 && s.fleet.as_ref().is_some_and(|f| !f.mac.is_tdma()) {
                tracing::warn!(
                    scenario = %s.name,
                    mac = s.fleet.as_ref().map_or("tdma", |f| f.mac.as_str()),
                    "fleet.mac is not used: a fleet of one vehicle runs as its own pair (its [medium])"
                );
            }
            if s.vehicles() > 1 {
                return run_fleet(
                    &scenario,
                    &s,
                    &out,
                    (!in_process).then_some((
                        bin_dir.as_deref(),
                        connect.as_slice(),
                        fleet_controllers == FleetControllers::Processes,
                    )),
                    !no_plot,
                    !no_mcap && cfg!(feature = "foxglove"),
                    live.is_some() || realtime.is_some() || controller.is_some() || secure,
                );
            }
            if !connect.is_empty() {
                bail!("--connect: applies to a fleet's run (fleet.vehicles > 1) so far; a pair's nodes take -e/-l when started by hand (docs/running.md)");
            }
            warn_infeasible(&s);
            let live = live
                .map(|addr| start_live(addr, &s, realtime.filter(|_| in_process)))
                .transpose()?;
            let options = stream_options(no_mcap, trace_every);
            if in_process {
                let mut live = live;
                let run = inprocess::run_to_folder(&s, &out, options, |r| {
                    if let Some(l) = live.as_mut() {
                        l.round(r);
                    }
                });
                let finished = match run {
                    Ok(f) => f,
                    Err(e @ inprocess::RunError::Output(_)) => {
                        return Err(
                            anyhow::Error::new(e).context(format!("writing {}", out.display()))
                        )
                    }
                    Err(e) => return Err(anyhow::Error::new(e).context("starting the run")),
                };
                let plot = !no_plot && signals::interrupted().is_none();
                if let Some(l) = live {
                    l.finish(&finished.summary, finished.samples, None);
                }
                report_written(
                    &out,
                    &finished.summary,
                    plot,
                    finished.recording.map_err(anyhow::Error::new),
                )?;
                if let Some(i) = signals::interrupted() {
                    bail!(
                        "{i}: the run stopped at the current sample; its partial folder is {}",
                        out.display()
                    );
                }
            } else {
                let mut o = NetOptions::new(Binaries::locate(bin_dir.as_deref())?);
                o.realtime = realtime;
                o.peer_timeout = peer_timeout;
                o.timeout = timeout.map(Duration::from_secs_f64);
                o.progress = true;
                o.stream = Some(options);
                o.controller_cmd = controller;
                if secure && live.is_some() {
                    bail!(
                        "--live cannot be combined with --secure for a two-process run yet: the \
                         run's access-control policy admits only the two nodes, not the live \
                         view's telemetry subscriber (use --in-process --live, or drop --secure)"
                    );
                }
                if secure {
                    let files = secure::generate(&out.join("secure"))
                        .context("writing the run's credentials and Zenoh configurations")?;
                    o.plant_zenoh_config = Some(files.plant_config);
                    o.controller_zenoh_config = Some(files.controller_config);
                }
                run_networked(&s, &out, o, !no_plot, live)?;
            }
        }
        Command::ZenohFloor(a) => murmur_launcher::floor::serve(&a)?,
        Command::Bench {
            runs,
            scenarios,
            out,
            bin_dir,
            case,
            set,
            floor_echo,
            no_floor,
            controller,
        } => {
            if cfg!(debug_assertions) {
                eprintln!(
                    "warning: this is a debug build; for meaningful figures run \
                     `cargo build --release --workspace && target/release/murmur bench`"
                );
            }
            let o = bench::BenchOptions {
                runs,
                binaries: Binaries::locate(bin_dir.as_deref())?,
                scenarios: scenarios.unwrap_or_else(bench::default_scenarios_dir),
                out,
                cases: case,
                settings: set,
                floor_exe: if no_floor {
                    None
                } else {
                    Some(std::env::current_exe().context("finding the murmur executable")?)
                },
                floor_echo,
                controller,
            };
            let results = bench::run(&o, |line| eprintln!("{line}"))?;
            print!("{}", bench::table(&results, runs));
            if results
                .iter()
                .any(|r| r.identical_traces != r.two_process.runs.len())
            {
                bail!("a two-process trace differs from the in-process one");
            }
        }
        Command::Collect {
            dir,
            config,
            overrides,
            no_plot,
            no_mcap,
            trace_every,
        } => {
            let s = load_with_overrides(&config, overrides)?;
            let options = stream_options(no_mcap, trace_every);
            let c = network::collect_to_folder(&s, &dir, options, None)
                .with_context(|| format!("assembling the node outputs in {}", dir.display()))?;
            let recording = recording_of(&c);
            report_written(&dir, &c.run.summary, !no_plot, recording)?;
        }
        Command::Replay {
            dir,
            live,
            speed,
            wait,
        } => {
            positive("--speed", Some(speed))?;
            positive("--wait", wait)?;
            let o = murmur_launcher::record::ReplayOptions {
                dir: dir.clone(),
                addr: live,
                speed,
                wait_for_client: wait.map(Duration::from_secs_f64),
            };
            let r = murmur_launcher::record::replay(&o, |bound, url| {
                eprintln!(
                    "replaying {} on ws://{bound}, waiting for a client (Foxglove: Open connection; {url})",
                    dir.display()
                )
            })
            .with_context(|| format!("replaying {}", dir.display()))?;
            if r.played {
                println!(
                    "replayed {} messages on {} channels: {:.2} s of simulation in {:.2} s",
                    r.messages, r.channels, r.span_s, r.wall_s
                );
            } else {
                println!("no client subscribed within --wait; nothing replayed");
            }
        }
        Command::Report { dir } => {
            let path = dir.join("summary.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            let summary: murmur_common::trace::Summary = serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", path.display()))?;
            print!("{}", report::tracking_table(&summary));
            print!("{}", report::bandwidth_table(&summary));
        }
        Command::Plot(args) => murmur_launcher::plot::cmd_plot(&args)?,
        Command::Bandwidth(args) => bandwidth::cmd_bandwidth(&args)?,
        Command::Sweep(args) => sweep::cmd_sweep(&args)?,
        Command::Capacity(args) => murmur_launcher::capacity::cmd(&args)?,
        Command::Station {
            scenario,
            listen,
            connect,
            run_id,
            wait,
            peer_timeout,
            out,
            set,
            no_plot,
            no_mcap,
            fleet_controllers,
        } => {
            positive("--wait", Some(wait))?;
            positive("--peer-timeout", Some(peer_timeout))?;
            let s = Scenario::from_file_with(&scenario, &set)
                .with_context(|| format!("loading {}", scenario.display()))?;
            s.validate()
                .with_context(|| format!("validating {}", scenario.display()))?;
            if s.vehicles() < 2 {
                bail!(
                    "{}: murmur station runs a fleet (fleet.vehicles > 1); a pair's nodes are \
                     started as murmur-plant and murmur-controller",
                    scenario.display()
                );
            }
            let st = murmur_launcher::fleet_net::Station {
                listen,
                connect,
                run_id,
                timeout: Duration::from_secs_f64(peer_timeout.min(1e6)),
                wait: Duration::from_secs_f64(wait.min(1e6)),
                spawn: None,
                controller_processes: fleet_controllers == FleetControllers::Processes,
            };
            eprintln!(
                "station of {} vehicles listening on {}: start each plant with `murmur-plant -c {} --fleet-vehicle K -e ENDPOINT --run-id {}`",
                s.vehicles(),
                st.listen.join(", "),
                scenario.display(),
                st.run_id
            );
            let run = murmur_launcher::fleet_net::station(&s, &out, &st)
                .with_context(|| format!("the station of {}", scenario.display()))?;
            finish_fleet(
                &s,
                &out,
                &run,
                !no_plot,
                !no_mcap && cfg!(feature = "foxglove"),
            )?;
        }
        Command::Frontier(args) => frontier::cmd_frontier(&args)?,
        Command::Budget(args) => murmur_launcher::budget::cmd_budget(&args)?,
        Command::Scenario(args) => scenario_cmd::cmd_scenario(&args)?,
    }
    Ok(())
}

/// The networked `murmur run`: spawn, wait, assemble, write, print; an error naming the
/// failed process(es) after writing whatever exists.
fn run_networked(
    s: &Scenario,
    out: &Path,
    mut o: NetOptions,
    plot: bool,
    live: Option<record::Live>,
) -> Result<()> {
    let every = o.stream.map_or(1, |x| x.trace_every);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let feed = live.map(|mut l| {
        let (tx, rx) = std::sync::mpsc::channel();
        o.telemetry = Some(tx);
        let stop = stop.clone();
        std::thread::spawn(move || {
            use std::sync::mpsc::RecvTimeoutError;
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(batch) => l.telemetry(batch),
                    Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) => {
                        if stop.load(std::sync::atomic::Ordering::Relaxed) {
                            break;
                        }
                    }
                }
            }
            l
        })
    });
    let net = network::run(s, out, &o);
    // Whatever the feed has not received by now, Live::finish sends from the outputs.
    o.telemetry = None;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let live = feed.and_then(|f| f.join().ok());
    let net = net?;
    let mut wrote = false;
    let mut recording = Ok(());
    if let Ok(c) = &net.collected {
        let samples = c.streamed.as_ref().map_or(0, |x| x.samples);
        if let Some(l) = live {
            l.finish(&c.run.summary, samples, Some((out, every)));
        }
        recording = report_written(out, &c.run.summary, false, recording_of(c));
        wrote = true;
        for (role, rejects) in c.rejects() {
            let kinds: Vec<String> = rejects
                .iter()
                .filter(|(_, n)| **n > 0)
                .map(|(k, n)| format!("{k} {n}"))
                .collect();
            println!("{role} rejected malformed messages: {}", kinds.join(", "));
        }
    }
    println!(
        "two processes over Zenoh (run id {}, tcp/127.0.0.1:{}): {:.2} s wall; plant {}, controller {}",
        net.run_id,
        net.port,
        net.wall.as_secs_f64(),
        net.plant,
        net.controller
    );
    println!(
        "the nodes' own outputs and logs: {}/plant.*, controller.*, *.log",
        out.display()
    );
    recording?;
    let problems = net.problems();
    if wrote && plot && net.interrupted.is_none() {
        match plot_figures(out) {
            Err(e) if problems.is_empty() => return Err(e),
            // A failed run's own error matters more than its figures.
            Err(e) => eprintln!("warning: {e:#}"),
            Ok(()) => {}
        }
    }
    if problems.is_empty() {
        return Ok(());
    }
    for role in [
        murmur_common::keys::Role::Plant,
        murmur_common::keys::Role::Controller,
    ] {
        let end = if role == murmur_common::keys::Role::Plant {
            &net.plant
        } else {
            &net.controller
        };
        if !end.success() {
            eprintln!(
                "--- last lines of {}/{role}.log:\n{}",
                out.display(),
                network::log_tail(out, role, 10)
            );
        }
    }
    bail!("{}", problems.join("; "))
}

/// Print the tables of a written run folder, and draw its figures if `plot`. A failed
/// `recording` is returned after the tables and figures (the run's data is on disk).
fn report_written(
    out: &Path,
    summary: &murmur_common::trace::Summary,
    plot: bool,
    recording: Result<bool>,
) -> Result<()> {
    print!("{}", report::tracking_table(summary));
    print!("{}", report::bandwidth_table(summary));
    println!(
        "wrote {}/trace.csv, links.csv, summary.json, scenario.toml, provenance.json{}",
        out.display(),
        if matches!(recording, Ok(true)) {
            ", run.mcap"
        } else {
            ""
        }
    );
    if plot {
        plot_figures(out)?;
    }
    recording
        .map(|_| ())
        .context("the run's recording (--no-mcap skips it)")
}

/// Whether a streamed collection wrote `run.mcap`, or why not.
fn recording_of(c: &network::Collected) -> Result<bool> {
    match &c.streamed {
        Some(x) => x.recording.clone().map_err(|e| anyhow::anyhow!(e)),
        None => Ok(false),
    }
}

/// The outputs to write: `run.mcap` unless `--no-mcap` (or this build has no `foxglove`
/// feature, which is said once on stderr), and every `trace_every`-th sample.
fn stream_options(no_mcap: bool, trace_every: u64) -> output::StreamOptions {
    let mcap = !no_mcap && cfg!(feature = "foxglove");
    if !no_mcap && !mcap {
        eprintln!("note: this murmur was built without the `foxglove` feature: no run.mcap");
    }
    output::StreamOptions { trace_every, mcap }
}

/// `murmur run` of a fleet (`fleet.vehicles` > 1), written to `out`: each plant in its own
/// process (`processes`: the node binaries' folder, if given) or all in this one.
fn run_fleet(
    file: &Path,
    s: &Scenario,
    out: &Path,
    processes: Option<(Option<&Path>, &[String], bool)>,
    plot: bool,
    mcap: bool,
    unsupported: bool,
) -> Result<()> {
    if unsupported {
        bail!(
            "{}: a fleet (fleet.vehicles = {}) runs without --live, --realtime, --controller or \
             --secure so far",
            file.display(),
            s.vehicles()
        );
    }
    let run = match processes {
        None => murmur_launcher::fleet_run::run(s),
        Some((bin_dir, connect, controller_processes)) => murmur_launcher::fleet_net::run(
            s,
            out,
            &Binaries::locate(bin_dir)?,
            murmur_launcher::fleet_net::DEFAULT_STEP_TIMEOUT,
            connect,
            controller_processes,
        ),
    }
    .with_context(|| format!("running the fleet of {}", file.display()))?;
    finish_fleet(s, out, &run, plot, mcap)
}

/// Writes a fleet's folder, prints its summary and draws its figure.
fn finish_fleet(
    s: &Scenario,
    out: &Path,
    run: &murmur_launcher::fleet_run::FleetRun,
    plot: bool,
    mcap: bool,
) -> Result<()> {
    murmur_launcher::fleet_run::write_folder(out, s, run, mcap)?;
    print!("{}", murmur_launcher::fleet_run::text(&run.summary));
    if plot {
        let figures = out.join("figures");
        std::fs::create_dir_all(&figures)
            .with_context(|| format!("creating {}", figures.display()))?;
        let st = murmur_launcher::plot::style::Style::new(None)?;
        let f =
            murmur_launcher::plot::fleet::plot_fleet(&figures, run, &st).with_context(|| {
                format!(
                    "drawing the fleet's figure (its data is written in {}; --no-plot skips this)",
                    out.display()
                )
            })?;
        println!("drew {}", f.display());
    }
    println!("wrote {}", out.display());
    if let Some(i) = signals::interrupted() {
        bail!(
            "{i}: the fleet stopped at the current round; its partial folder is {}",
            out.display()
        );
    }
    Ok(())
}

/// Start the live view on `addr` and say where it is.
fn start_live(addr: SocketAddr, s: &Scenario, realtime: Option<f64>) -> Result<record::Live> {
    let live = record::Live::start(addr, s, realtime).context("--live")?;
    eprintln!(
        "live view on ws://{} (Foxglove: Open connection; {})",
        live.addr(),
        live.app_url()
    );
    Ok(live)
}

/// Draw a written run's figures into `out/figures/` and say where they went. Called after
/// the run's data is on disk, so a plotting error never loses a run.
fn plot_figures(out: &Path) -> Result<()> {
    let files = murmur_launcher::plot::plot_run(out, murmur_launcher::plot::Format::Both)
        .with_context(|| {
            format!(
                "drawing the figures of {} (the run's data is written; --no-plot skips this)",
                out.display()
            )
        })?;
    println!(
        "wrote {} figures to {}/figures/",
        files.len(),
        out.display()
    );
    Ok(())
}

/// The scenario at `path` with the command line's settings, channel and seed overrides,
/// validated.
fn load_with_overrides(path: &Path, o: Overrides) -> Result<Scenario> {
    let mut s = Scenario::from_file_with(path, &o.set)
        .with_context(|| format!("loading {}", path.display()))?;
    if let Some(p) = o.channel {
        s.links.actuator = LinkSpec::from_preset(&p);
    }
    if let Some(p) = o.sensor_channel {
        s.links.sensor = LinkSpec::from_preset(&p);
    }
    if let Some(seed) = o.seed {
        s.seed = seed;
    }
    s.validate()
        .context("the scenario with the command-line overrides")?;
    Ok(s)
}

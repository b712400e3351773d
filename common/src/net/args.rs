//! The command-line arguments both node binaries take.

use crate::config::Setting;
use crate::keys::Role;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The default `--peer-timeout`, s.
pub const DEFAULT_PEER_TIMEOUT_S: f64 = 5.0;

/// The command-line arguments of both node binaries (`#[command(flatten)]` them).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct NodeArgs {
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: PathBuf,
    /// A Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'e', long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable). Without
    /// one (and without listen endpoints in --zenoh-config), a node with
    /// --no-multicast-scouting listens nowhere.
    #[arg(short = 'l', long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Disable Zenoh's multicast scouting (use the explicit endpoints only).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// A Zenoh configuration file (JSON5), e.g. docs/secure/plant.json5: authentication,
    /// access control. murmur's own settings (peer mode, connect retry, scouting,
    /// the low-latency transport) are applied over it, and --connect / --listen, when
    /// given, replace its endpoints.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// The run id: every key of the run is under murmur/ID/ ([A-Za-z0-9_-], 1 to 64
    /// characters). Both nodes of a run must use the same.
    #[arg(long, value_name = "ID", default_value = "default")]
    pub run_id: String,
    /// Output folder, created if missing [default: out/ROLE, i.e. out/plant or
    /// out/controller].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Wall-clock seconds to wait for the peer to appear at start, and for any message
    /// from it during the run, before giving up (exit code 2).
    #[arg(long, value_name = "SECS", default_value_t = DEFAULT_PEER_TIMEOUT_S, value_parser = parse_secs)]
    pub peer_timeout: f64,
    /// Stop (writing the partial outputs, status interrupted, exit code 129) as soon as
    /// process PID is no longer this node's parent: `murmur run` passes its own pid, so
    /// that its nodes never outlive it, even when it is killed with SIGKILL.
    #[arg(long, value_name = "PID")]
    pub watch_parent: Option<u32>,
    /// Channel preset of the actuator link (controller → plant), overriding the scenario:
    /// ideal, whoi-fsk80, whoi-psk5000, nanomodem, sonardyne-9000, evologics-s2cr, desert-ge. Give both
    /// nodes the same overrides.
    #[arg(long, value_name = "PRESET")]
    pub channel: Option<String>,
    /// Channel preset of the sensor link (plant → controller), overriding the scenario.
    #[arg(long, value_name = "PRESET")]
    pub sensor_channel: Option<String>,
    /// Seed of the channel's random draws, overriding the scenario's.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` (repeatable, applied in order before the other
    /// overrides). Give both nodes the same settings.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Setting>,
    /// Also publish batches of the rows and link events this node records on
    /// murmur/ID/telemetry/ROLE, for a live view (`murmur run --live` sets it). Never
    /// link traffic; off by default, and then nothing is published.
    #[arg(long)]
    pub telemetry: bool,
}

/// Parses a positive, finite number of seconds (at most 1e6).
pub fn parse_secs(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|e| format!("not a number of seconds: {e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1e6 {
        Ok(v)
    } else {
        Err(format!("must be > 0 and at most 1e6 seconds, got {s}"))
    }
}

impl NodeArgs {
    /// Minimal arguments: `config`, no endpoints, defaults elsewhere.
    pub fn new(config: impl Into<PathBuf>) -> Self {
        Self {
            config: config.into(),
            connect: Vec::new(),
            listen: Vec::new(),
            no_multicast_scouting: false,
            zenoh_config: None,
            run_id: "default".into(),
            out: None,
            peer_timeout: DEFAULT_PEER_TIMEOUT_S,
            watch_parent: None,
            channel: None,
            sensor_channel: None,
            seed: None,
            set: Vec::new(),
            telemetry: false,
        }
    }

    /// The output folder: `--out`, or `out/<role>`.
    pub fn out_dir(&self, role: Role) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| Path::new("out").join(role.as_str()))
    }

    /// `--peer-timeout` as a duration.
    pub fn peer_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.peer_timeout.clamp(1e-3, 1e6))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        node: NodeArgs,
    }

    fn parse(args: &[&str]) -> NodeArgs {
        Cli::try_parse_from(std::iter::once("node").chain(args.iter().copied()))
            .unwrap()
            .node
    }

    #[test]
    fn cli_defaults_and_repeats() {
        let a = parse(&[
            "-c",
            "s.toml",
            "-e",
            "tcp/127.0.0.1:7447",
            "--connect",
            "tcp/127.0.0.1:7448",
            "-l",
            "tcp/127.0.0.1:7449",
        ]);
        assert_eq!(a.config, PathBuf::from("s.toml"));
        assert_eq!(a.connect, ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448"]);
        assert_eq!(a.listen, ["tcp/127.0.0.1:7449"]);
        assert!(!a.no_multicast_scouting);
        assert_eq!(a.run_id, "default");
        assert_eq!(a.peer_timeout, 5.0);
        assert_eq!(a.zenoh_config, None);
        assert_eq!(a.watch_parent, None);
        assert_eq!(a.out_dir(Role::Plant), Path::new("out").join("plant"));
        assert_eq!(
            a.out_dir(Role::Controller),
            Path::new("out").join("controller")
        );
        let b = parse(&[
            "--config",
            "x.toml",
            "--no-multicast-scouting",
            "--run-id",
            "r1",
            "--out",
            "/tmp/o",
            "--peer-timeout",
            "0.5",
            "--channel",
            "whoi-fsk80",
            "--sensor-channel",
            "ideal",
            "--seed",
            "7",
            "--zenoh-config",
            "z.json5",
            "--watch-parent",
            "42",
        ]);
        assert!(b.no_multicast_scouting);
        assert_eq!(b.out_dir(Role::Plant), PathBuf::from("/tmp/o"));
        assert_eq!(b.peer_timeout(), Duration::from_millis(500));
        assert_eq!(b.channel.as_deref(), Some("whoi-fsk80"));
        assert_eq!(b.seed, Some(7));
        assert_eq!(b.zenoh_config, Some(PathBuf::from("z.json5")));
        assert_eq!(b.watch_parent, Some(42));
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(
                Cli::try_parse_from(["node", "-c", "s", "--peer-timeout", bad]).is_err(),
                "{bad}"
            );
        }
        assert!(
            Cli::try_parse_from(["node"]).is_err(),
            "--config is required"
        );
    }
}

//! Shared helpers for murmur's cross-crate and multi-process tests.
//!
//! The multi-process tests start the real binaries (`murmur-plant`, `murmur-controller`,
//! `murmur`) from the cargo target folder of the running test executable
//! (`target/<profile>/deps/<test>` → `target/<profile>/`). `cargo test --workspace`
//! builds them before any test runs, because the plant, controller and launcher packages
//! each have integration tests (cargo builds a package's binaries for its integration
//! tests). Zenoh here: explicit loopback endpoints on free ports, no multicast scouting,
//! and a timeout on every wait; [`Proc`] kills its child when dropped, so a failing test
//! leaves no process behind.

#![allow(clippy::panic)] // test support: a missing fixture or a timeout is a test failure

use murmur_common::config::{LinkSpec, Scenario};
use murmur_common::keys::Role;
use murmur_launcher::{inprocess, output};
use std::fmt::Display;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default()
}

/// `r`'s value, or a panic naming `what` and the error.
pub fn must<T, E: Display>(r: Result<T, E>, what: &str) -> T {
    match r {
        Ok(v) => v,
        Err(e) => panic!("{what}: {e}"),
    }
}

/// The paper scenario, `scenarios/paper.toml`.
pub fn paper_scenario() -> Scenario {
    must(
        Scenario::from_file(workspace_root().join("scenarios/paper.toml")),
        "scenarios/paper.toml",
    )
}

/// A custom link from its TOML table (the form of `[links.<link>.custom]`).
pub fn custom_link(toml_table: &str) -> LinkSpec {
    let text = format!("[custom]\n{toml_table}\n");
    must(toml::from_str(&text), "custom link TOML")
}

/// The paper scenario over lossy, delayed links (the funnel still holds; about 70%
/// events): actuator 10 ms + up to 4 ms jitter with 20% loss, sensor 5 ms with 10% loss.
pub fn lossy_scenario() -> Scenario {
    let mut s = paper_scenario();
    s.name = "paper-lossy".into();
    s.links.actuator = custom_link(
        r#"propagation = { kind = "fixed", delay_s = 0.01 }
jitter = { kind = "uniform", max_s = 0.004 }
loss = { kind = "bernoulli", p = 0.2 }"#,
    );
    s.links.sensor = custom_link(
        r#"propagation = { kind = "fixed", delay_s = 0.005 }
loss = { kind = "bernoulli", p = 0.1 }"#,
    );
    must(s.validate(), "the lossy scenario");
    s
}

/// The cargo target profile folder holding the binaries (`target/debug` for
/// `target/debug/deps/<this test>`).
pub fn bin_dir() -> PathBuf {
    let exe = must(std::env::current_exe(), "current_exe");
    let deps = exe.parent().unwrap_or(Path::new("."));
    if deps.file_name().is_some_and(|n| n == "deps") {
        deps.parent().unwrap_or(deps).to_path_buf()
    } else {
        deps.to_path_buf()
    }
}

/// The path of binary `name` in [`bin_dir`]; panics, saying how to build it, if it is
/// absent or older than one of its sources ([`stale_source`]), so that a test never runs
/// an outdated binary (`cargo test -p murmur-tests` alone does not rebuild them).
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    let how = "the multi-process tests need the workspace binaries built from the current \
               sources: run `cargo test --workspace` (it builds them before any test runs), \
               or `cargo build --workspace` first";
    if !p.is_file() {
        panic!("{} not found; {how}", p.display());
    }
    if let Some(src) = stale_source(&p) {
        panic!(
            "{} is older than its source {}; {how}",
            p.display(),
            src.display()
        );
    }
    p
}

/// A source file newer than the binary `exe`, from the dep-info file cargo writes next
/// to it (`<exe>.d`, which lists the workspace sources it was built from), if any.
pub fn stale_source(exe: &Path) -> Option<PathBuf> {
    let built = fs::metadata(exe).and_then(|m| m.modified()).ok()?;
    let mut dep = exe.as_os_str().to_owned();
    dep.push(".d");
    let text = fs::read_to_string(PathBuf::from(dep)).ok()?;
    // `target: src1 src2 …`, spaces in paths escaped as `\ `.
    let (_, deps) = text.split_once(": ")?;
    let deps = deps.replace("\\\n", " ").replace("\\ ", "\u{0}");
    deps.split_whitespace()
        .map(|s| PathBuf::from(s.replace('\u{0}', " ")))
        .find(|src| {
            fs::metadata(src)
                .and_then(|m| m.modified())
                .is_ok_and(|t| t > built)
        })
}

/// The node binary of `role`.
pub fn node_bin(role: Role) -> PathBuf {
    bin(match role {
        Role::Plant => "murmur-plant",
        Role::Controller => "murmur-controller",
    })
}

/// A free TCP port on 127.0.0.1 (bind port 0, read it, close).
pub fn free_port() -> u16 {
    let l = must(
        std::net::TcpListener::bind(("127.0.0.1", 0)),
        "bind 127.0.0.1:0",
    );
    must(l.local_addr(), "local_addr").port()
}

/// `tcp/127.0.0.1:<port>`.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A run id unique to this test process and call.
pub fn run_id(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "t-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A fresh folder under the system temp folder, removed on drop unless the test is
/// failing (then it is kept, and its path printed, for inspection).
pub struct TempDir {
    path: PathBuf,
}

impl TempDir {
    /// `<tmp>/murmur-<tag>-<pid>-<n>`, created empty.
    pub fn new(tag: &str) -> Self {
        let path = std::env::temp_dir().join(format!("murmur-{}", run_id(tag)));
        let _ = fs::remove_dir_all(&path);
        must(fs::create_dir_all(&path), "creating a temp dir");
        Self { path }
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A sub-folder, created.
    pub fn sub(&self, name: &str) -> PathBuf {
        let p = self.path.join(name);
        must(fs::create_dir_all(&p), "creating a sub-folder");
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept {} for inspection", self.path.display());
        } else {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

/// Write `s` as TOML to `dir/<name>` and return the path.
pub fn write_scenario(dir: &Path, name: &str, s: &Scenario) -> PathBuf {
    let p = dir.join(name);
    must(fs::write(&p, s.to_toml()), "writing a scenario");
    p
}

/// A child process that is killed (SIGKILL) and reaped when dropped, with its stdout and
/// stderr in a log file.
pub struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    /// Start `exe args…` with stdout and stderr going to `log`.
    pub fn spawn(name: &str, exe: &Path, args: &[String], log: &Path) -> Self {
        let f = must(fs::File::create(log), "creating a log file");
        let f2 = must(f.try_clone(), "cloning a log file");
        let child = must(
            Command::new(exe)
                .args(args)
                .stdin(Stdio::null())
                .stdout(f)
                .stderr(f2)
                .spawn(),
            &format!("starting {}", exe.display()),
        );
        Self {
            name: name.into(),
            child,
            log: log.to_path_buf(),
            status: None,
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its exit status if it has exited.
    pub fn try_status(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = must(self.child.try_wait(), "try_wait");
        }
        self.status
    }

    /// Wait for it to exit; after `timeout`, kill it and panic (with its log's tail).
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.try_status() {
                return s;
            }
            if t0.elapsed() > timeout {
                self.kill();
                panic!(
                    "{} did not exit within {:.0} s; its log ends:\n{}",
                    self.name,
                    timeout.as_secs_f64(),
                    self.log_tail(20)
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// SIGKILL it and reap it.
    pub fn kill(&mut self) {
        if self.try_status().is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Its whole log so far.
    pub fn log(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The last `n` lines of its log.
    pub fn log_tail(&self, n: usize) -> String {
        let text = self.log();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// The command line of one node.
#[derive(Debug, Clone)]
pub struct NodeArgs {
    /// `-c`.
    pub config: PathBuf,
    /// `-l`, repeatable.
    pub listen: Vec<String>,
    /// `-e`, repeatable.
    pub connect: Vec<String>,
    /// `--run-id`.
    pub run_id: String,
    /// `--out`.
    pub out: PathBuf,
    /// Anything else (`--realtime=10`, `--peer-timeout`, `2`, …).
    pub extra: Vec<String>,
}

impl NodeArgs {
    /// The arguments, with `--no-multicast-scouting`.
    pub fn to_vec(&self) -> Vec<String> {
        let mut a = vec!["-c".to_string(), self.config.display().to_string()];
        for l in &self.listen {
            a.extend(["-l".to_string(), l.clone()]);
        }
        for e in &self.connect {
            a.extend(["-e".to_string(), e.clone()]);
        }
        a.extend([
            "--no-multicast-scouting".to_string(),
            "--run-id".to_string(),
            self.run_id.clone(),
            "--out".to_string(),
            self.out.display().to_string(),
        ]);
        a.extend(self.extra.iter().cloned());
        a
    }

    /// Start node `role` with these arguments, logging to `<out>/<role>.log`.
    pub fn spawn(&self, role: Role) -> Proc {
        must(fs::create_dir_all(&self.out), "creating --out");
        Proc::spawn(
            &format!("{role} ({})", self.run_id),
            &node_bin(role),
            &self.to_vec(),
            &self.out.join(format!("{role}.log")),
        )
    }
}

/// The files of a finished run that the tests compare.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFiles {
    /// `trace.csv`, byte for byte.
    pub trace: Vec<u8>,
    /// `summary.json`, parsed, with every `zenoh_bytes` set to null.
    pub summary: serde_json::Value,
}

/// Read `trace.csv` and `summary.json` from `dir`.
pub fn read_run_files(dir: &Path) -> RunFiles {
    let trace = must(fs::read(dir.join("trace.csv")), "reading trace.csv");
    let text = must(
        fs::read_to_string(dir.join("summary.json")),
        "reading summary.json",
    );
    let mut summary: serde_json::Value = must(serde_json::from_str(&text), "parsing summary.json");
    null_zenoh_bytes(&mut summary);
    RunFiles { trace, summary }
}

/// Set every `zenoh_bytes` field (at any depth) to null: the in-process run has none.
pub fn null_zenoh_bytes(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if k == "zenoh_bytes" {
                    *x = serde_json::Value::Null;
                } else {
                    null_zenoh_bytes(x);
                }
            }
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(null_zenoh_bytes),
        _ => {}
    }
}

/// Run `s` in process, write its folder to `dir`, and read it back.
pub fn in_process_files(s: &Scenario, dir: &Path) -> RunFiles {
    let run = must(inprocess::run(s), "in-process run");
    must(
        output::write_run(dir, s, &run),
        "writing the in-process run",
    );
    read_run_files(dir)
}

/// Assemble the node outputs in `dir` (as `murmur run` does), write the run folder there
/// and read it back.
pub fn assemble_node_outputs(s: &Scenario, dir: &Path) -> RunFiles {
    let c = match murmur_launcher::network::collect(s, dir) {
        Ok(c) => c,
        Err(e) => panic!("collecting the node outputs in {}: {e:#}", dir.display()),
    };
    must(output::write_run(dir, s, &c.run), "writing the run");
    read_run_files(dir)
}

/// Assert that two runs' files are equal, with a readable message (the first differing
/// trace line, or both summaries) if not.
pub fn assert_same_run(what: &str, got: &RunFiles, want: &RunFiles) {
    if got.trace != want.trace {
        let (g, w) = (
            String::from_utf8_lossy(&got.trace),
            String::from_utf8_lossy(&want.trace),
        );
        let diff = g
            .lines()
            .zip(w.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(i, (a, b))| format!("line {}:\n  got  {a}\n  want {b}", i + 1))
            .unwrap_or_else(|| {
                format!(
                    "one is a prefix of the other ({} vs {} lines)",
                    g.lines().count(),
                    w.lines().count()
                )
            });
        panic!("{what}: trace.csv differs from the in-process one at {diff}");
    }
    assert!(
        got.summary == want.summary,
        "{what}: summary.json differs from the in-process one (zenoh_bytes nulled):\n got  {}\n want {}",
        got.summary,
        want.summary
    );
}

/// A Zenoh peer config for a test session: connect to `connect`, listen nowhere, no
/// multicast scouting, a short connect retry.
pub fn zenoh_config(connect: &[String]) -> zenoh::Config {
    let eps = serde_json::to_string(connect).unwrap_or_else(|_| "[]".into());
    let text = format!(
        r#"{{
  mode: "peer",
  connect: {{ endpoints: {eps}, retry: {{ period_init_ms: 50, period_max_ms: 200, period_increase_factor: 2 }} }},
  listen: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }} }}
}}"#
    );
    must(zenoh::Config::from_json5(&text), "zenoh test config")
}

/// Whether `python3 -c "import zenoh"` works here (the Python Zenoh client, a third
/// party; `.ci/run` installs it). A test that needs it says so when it skips.
pub fn python_zenoh() -> bool {
    std::process::Command::new("python3")
        .args(["-c", "import zenoh"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The Zenoh configuration of a tap that connects to `connect` (the plant) and listens on
/// `listen` (the controller is given it with `-e` too, so that the tap hears the
/// controller's frames from its first on, not only once gossip has connected the two),
/// with the nodes' transport settings.
pub fn zenoh_tap_config(connect: &[String], listen: &[String]) -> zenoh::Config {
    let c = serde_json::to_string(connect).unwrap_or_else(|_| "[]".into());
    let l = serde_json::to_string(listen).unwrap_or_else(|_| "[]".into());
    let text = format!(
        r#"{{
  mode: "peer",
  connect: {{ endpoints: {c}, retry: {{ period_init_ms: 50, period_max_ms: 200, period_increase_factor: 2 }} }},
  listen: {{ endpoints: {l} }},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{ unicast: {{ lowlatency: true, qos: {{ enabled: false }} }} }}
}}"#
    );
    must(zenoh::Config::from_json5(&text), "zenoh tap config")
}

/// Read `dir/<role>.json` as JSON.
pub fn read_side_json(dir: &Path, role: Role) -> serde_json::Value {
    let p = dir.join(format!("{role}.json"));
    let text = must(fs::read_to_string(&p), &format!("reading {}", p.display()));
    must(
        serde_json::from_str(&text),
        &format!("parsing {}", p.display()),
    )
}

/// Open a test Zenoh session connected to `port`, and wait until `n` sensor frames of
/// run `keys` have been seen on it (the run is then under way).
pub fn tap_until_sensor_frames(
    port: u16,
    keys: &murmur_common::keys::Keys,
    n: usize,
    timeout: Duration,
) -> zenoh::Session {
    use zenoh::Wait;
    let session = must(
        zenoh::open(zenoh_config(&[endpoint(port)])).wait(),
        "open a test session",
    );
    let sub = must(
        session.declare_subscriber(keys.sensor()).wait(),
        "subscribe to the sensor key",
    );
    let t0 = Instant::now();
    let mut seen = 0;
    while seen < n {
        let left = timeout.saturating_sub(t0.elapsed());
        if left.is_zero() {
            panic!(
                "saw only {seen} of {n} sensor frames on {} within {timeout:?}",
                keys.sensor()
            );
        }
        if let Ok(Some(s)) = sub.recv_timeout(left.min(Duration::from_millis(200))) {
            assert_eq!(
                s.payload().len(),
                murmur_common::wire::SensorFrame::ENCODED_LEN,
                "a sensor frame"
            );
            seen += 1;
        }
    }
    drop(sub);
    session
}

/// The pid of the child of `parent` whose command name starts with `name` (Linux /proc).
pub fn child_pid(parent: u32, name: &str) -> Option<u32> {
    for e in fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Some((comm, _, ppid)) = proc_stat(pid) else {
            continue;
        };
        // The kernel truncates comm to 15 bytes. (Not a prefix match: between fork and
        // exec the child still has its parent's name.)
        let want: String = name.chars().take(15).collect();
        if ppid == parent && comm == want {
            return Some(pid);
        }
    }
    None
}

/// (command name, state, parent pid) of process `pid`, from /proc/PID/stat.
pub fn proc_stat(pid: u32) -> Option<(String, char, u32)> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // pid (comm) state ppid …; comm may contain spaces, so split at the last ')'.
    let (open, close) = (stat.find('(')?, stat.rfind(')')?);
    let comm = stat[open + 1..close].to_string();
    let mut rest = stat[close + 1..].split_whitespace();
    let state = rest.next()?.chars().next()?;
    let ppid = rest.next()?.parse().ok()?;
    Some((comm, state, ppid))
}

/// Whether process `pid` still runs (exists and is not a zombie).
pub fn running(pid: u32) -> bool {
    proc_stat(pid).is_some_and(|(_, state, _)| state != 'Z' && state != 'X')
}

/// The value after `flag` on the command line of process `pid`.
pub fn cmdline_arg(pid: u32, flag: &str) -> Option<String> {
    let raw = fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let args: Vec<String> = raw
        .split(|b| *b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

/// `kill -SIG pid` (SIG as `INT`, `TERM`, `KILL`, `STOP`, `CONT`).
pub fn send_signal(pid: u32, sig: &str) {
    let st = must(
        Command::new("kill")
            .args([format!("-{sig}"), pid.to_string()])
            .status(),
        "running kill",
    );
    assert!(st.success(), "kill -{sig} {pid}");
}

/// The two nodes `murmur` (pid `launcher`) spawned, once both are up.
pub fn nodes_of(launcher: &mut Proc, timeout: Duration) -> (u32, u32) {
    let t0 = Instant::now();
    loop {
        if let (Some(p), Some(c)) = (
            child_pid(launcher.pid(), "murmur-plant"),
            child_pid(launcher.pid(), "murmur-controller"),
        ) {
            return (p, c);
        }
        if launcher.try_status().is_some() {
            panic!(
                "murmur exited before its nodes were seen:\n{}",
                launcher.log()
            );
        }
        if t0.elapsed() > timeout {
            panic!("no nodes spawned within {timeout:?}:\n{}", launcher.log());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Taps the run of the nodes of `murmur` through the plant's listener until `n` sensor
/// frames have been seen (the run is then under way).
pub fn tap_launched_run(plant: u32, n: usize, timeout: Duration) -> zenoh::Session {
    let listen = cmdline_arg(plant, "-l").unwrap_or_else(|| panic!("the plant's -l"));
    let port: u16 = must(
        listen.rsplit(':').next().unwrap_or_default().parse(),
        "the plant's port",
    );
    let id = cmdline_arg(plant, "--run-id").unwrap_or_else(|| panic!("the plant's --run-id"));
    let keys = must(murmur_common::keys::Keys::new(id), "run id");
    tap_until_sensor_frames(port, &keys, n, timeout)
}

/// Waits until process `pid` (not a child of this one) no longer runs.
pub fn wait_gone(pid: u32, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while running(pid) {
        if t0.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    true
}

/// Whether `text` holds an ANSI escape sequence.
pub fn has_ansi(text: &str) -> bool {
    text.contains('\u{1b}')
}

/// The number of data rows of a CSV file with a header row.
pub fn csv_rows(path: &Path) -> usize {
    let text = must(
        fs::read_to_string(path),
        &format!("reading {}", path.display()),
    );
    text.lines().count().saturating_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_older_than_a_listed_source_is_stale() {
        let d = TempDir::new("stale");
        let exe = d.path().join("bin");
        let old = d.path().join("old src.rs");
        let new = d.path().join("new.rs");
        fs::write(&old, "").unwrap();
        std::thread::sleep(Duration::from_millis(20));
        fs::write(&exe, "").unwrap();
        let dep = |srcs: &[&Path]| {
            let list: Vec<String> = srcs
                .iter()
                .map(|p| p.display().to_string().replace(' ', "\\ "))
                .collect();
            fs::write(
                d.path().join("bin.d"),
                format!("{}: {}\n", exe.display(), list.join(" ")),
            )
            .unwrap();
        };
        dep(&[&old]);
        assert_eq!(stale_source(&exe), None);
        std::thread::sleep(Duration::from_millis(20));
        fs::write(&new, "").unwrap();
        dep(&[&old, &new]);
        assert_eq!(stale_source(&exe), Some(new));
    }
}

//! Helpers shared by the sweep tests: a short scenario, the `murmur` command line parsed
//! as the binary parses it, and CSV readers.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use clap::Parser;
use murmur_common::config::Scenario;
use murmur_launcher::experiments::sweep;
use murmur_launcher::plot::{self, PlotArgs};
use std::fs;
use std::path::{Path, PathBuf};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per test command
enum Cmd {
    Sweep(sweep::SweepArgs),
    Plot(PlotArgs),
}

/// Parse a command line as `murmur` would and run it.
pub fn murmur(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("murmur").chain(args.iter().copied()))?;
    match cli.cmd {
        Cmd::Sweep(a) => sweep::cmd_sweep(&a),
        Cmd::Plot(a) => plot::cmd_plot(&a),
    }
}

/// The error of a command that must fail, with its causes.
pub fn err(args: &[&str]) -> String {
    format!("{:#}", murmur(args).expect_err("the command must fail"))
}

/// The paper scenario shortened to a 2 s horizon (steady state from 1 s), written to `dir`.
pub fn short_scenario(dir: &Path) -> PathBuf {
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let mut s = Scenario::from_file(&paper).unwrap();
    s.time.horizon_s = 2.0;
    s.time.steady_state_from_s = 1.0;
    s.validate().unwrap();
    let p = dir.join("short.toml");
    fs::write(&p, s.to_toml()).unwrap();
    p
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A CSV file as its header and its rows of cells.
pub struct Csv {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    pub fn read(path: &Path) -> Csv {
        let mut r =
            csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let header = r.headers().unwrap().iter().map(str::to_string).collect();
        let rows = r
            .records()
            .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
            .collect();
        Csv { header, rows }
    }

    /// Column `name`'s index.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// Column `name`, as text.
    pub fn column(&self, name: &str) -> Vec<&str> {
        let i = self.col(name);
        self.rows.iter().map(|r| r[i].as_str()).collect()
    }
}

/// The data lines of a file, sorted.
pub fn sorted_lines(path: &Path) -> Vec<String> {
    let mut l: Vec<String> = fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect();
    l.sort();
    l
}

/// Run the real `murmur` binary with `args` (no backtraces) and wait for it.
pub fn murmur_bin(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_murmur"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("run murmur")
}

/// A command's standard output, as text.
pub fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A command's standard error, as text.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A path in the repository, as text.
pub fn repo(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
        .display()
        .to_string()
}

//! `murmur scenario`: the scenario reference, one scenario's effective values, and what a
//! fleet would ask of its water (`murmur scenario fleet`, [`murmur_launcher::fleet_plan`]).
//!
//! `murmur scenario reference` prints `docs/scenario-reference.md`, generated from the
//! config types' schema ([`murmur_common::config::reference`]). `murmur scenario explain
//! FILE [--set KEY=VALUE …]` parses and validates FILE with the settings exactly as `murmur
//! run` does, then prints every field with its effective value (defaults filled in) and
//! where it came from: `file`, `--set`, `default`, or `file+--set` for an array the file
//! gives and a setting changes one element of.

use anyhow::{Context, Result};
use murmur_common::config::reference::{self, Explained, Source};
use murmur_common::config::Setting;
use std::path::PathBuf;

/// `murmur scenario`.
#[derive(clap::Args, Debug)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    command: ScenarioCommand,
}

#[derive(clap::Subcommand, Debug)]
enum ScenarioCommand {
    /// Print the scenario reference (Markdown): every field of a scenario file with its
    /// type, unit, default, allowed range and source, generated from the code
    /// (`murmur scenario reference > docs/scenario-reference.md`).
    Reference,
    /// Print the effective scenario: every field with its value, defaults filled in, and
    /// where the value came from (file, --set or default). Validates like `murmur run`.
    Explain {
        /// The scenario TOML file (e.g. scenarios/paper.toml).
        file: PathBuf,
        /// Change one scenario field, KEY=VALUE, as `murmur run --set` does (repeatable,
        /// applied in order).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<Setting>,
        /// Print JSON (fields with value, source and settings; the whole effective
        /// scenario) instead of the aligned table.
        #[arg(long)]
        json: bool,
    },
    /// Print what the scenario's `[fleet]` would ask of its one water, before it runs (the
    /// fleet itself does not run yet, issue 19): each vehicle's modem, seed, start and range
    /// to the station; TDMA over every modem (slot, cycle, how often each vehicle reports);
    /// station polling (the round); the station's packets one per vehicle or as one
    /// broadcast. Needs `[station]`.
    Fleet {
        /// The scenario TOML file.
        file: PathBuf,
        /// Change one scenario field, KEY=VALUE, as `murmur run --set` does (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<Setting>,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `murmur scenario …`.
pub fn cmd_scenario(args: &ScenarioArgs) -> Result<()> {
    match &args.command {
        ScenarioCommand::Reference => {
            print!("{}", reference::markdown());
            Ok(())
        }
        ScenarioCommand::Fleet { file, set, json } => {
            let s = murmur_common::config::Scenario::from_file_with(file, set)
                .with_context(|| format!("loading {}", file.display()))?;
            let p = murmur_launcher::fleet_plan::plan(&s)
                .with_context(|| format!("the fleet of {}", file.display()))?;
            match *json {
                true => println!("{}", serde_json::to_string_pretty(&p)?),
                false => print!("{}", murmur_launcher::fleet_plan::text(&p)),
            }
            Ok(())
        }
        ScenarioCommand::Explain { file, set, json } => {
            let (scenario, rows) = reference::explain(file, set)
                .with_context(|| format!("scenario {}", file.display()))?;
            if *json {
                let fields: Vec<serde_json::Value> = rows
                    .iter()
                    .map(|r| {
                        let mut m = serde_json::json!({
                            "field": r.path,
                            "value": r.value,
                            "source": r.source.label(),
                        });
                        let s = r.source.settings();
                        if !s.is_empty() {
                            m["settings"] = serde_json::json!(s);
                        }
                        m
                    })
                    .collect();
                let out = serde_json::json!({
                    "file": file.display().to_string(),
                    "name": scenario.name,
                    "settings": set.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
                    "fields": fields,
                    "scenario": serde_json::to_value(&scenario)?,
                    // What the nodes put in `Hello::scenario_hash` for this scenario and
                    // these settings: FNV-1a of its canonical TOML (docs/protocol.md).
                    "scenario_hash": murmur_common::wire::fingerprint(scenario.to_toml().as_bytes()),
                });
                println!("{}", serde_json::to_string_pretty(&out)?);
            } else {
                print!("{}", table(&file.display().to_string(), set, &rows));
            }
            Ok(())
        }
    }
}

/// The aligned form: one line per field, `FIELD  VALUE  SOURCE`.
fn table(file: &str, settings: &[Setting], rows: &[Explained]) -> String {
    let value = |r: &Explained| reference::toml_text(&r.value);
    let source = |r: &Explained| match &r.source {
        Source::Set(s) if !s.starts_with(&format!("{}=", r.path)) => {
            format!("--set ({s})")
        }
        Source::Mixed(s) => format!("file+--set ({})", s.join(" ")),
        other => other.label().to_string(),
    };
    let wf = rows
        .iter()
        .map(|r| r.path.chars().count())
        .max()
        .unwrap_or(5);
    let wv = rows
        .iter()
        .map(|r| value(r).chars().count())
        .max()
        .unwrap_or(5)
        .min(60);
    let mut out = format!("scenario {file}");
    for s in settings {
        out.push_str(&format!(" --set {s}"));
    }
    out.push('\n');
    out.push_str(&format!("{:wf$}  {:wv$}  source\n", "field", "value"));
    let mut counts = [0usize; 3];
    for r in rows {
        let v = value(r);
        counts[match r.source {
            Source::File => 0,
            Source::Default => 2,
            _ => 1,
        }] += 1;
        out.push_str(&format!("{:wf$}  {v:wv$}  {}\n", r.path, source(r)));
    }
    out.push_str(&format!(
        "{} values: {} from the file, {} from --set, {} defaults\n",
        rows.len(),
        counts[0],
        counts[1],
        counts[2]
    ));
    out
}

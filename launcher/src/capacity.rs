//! `murmur capacity`: how many vehicles one acoustic channel keeps inside their funnels,
//! per triggering rule and MAC (issue 19).
//!
//! For each fleet size N, rule, MAC and seed, the scenario's fleet is set to N vehicles in a
//! line (vehicle k offset k times the step between the scenario's first two offsets, or
//! [`DEFAULT_STEP_M`] north without them) and run on one water
//! ([`crate::fleet_run::run`]: TDMA with a station modem per controller or one shared,
//! ALOHA with one per controller, or station polling with one; a fleet of one runs the same
//! way, so that every size is measured alike). Each cell reports the share of vehicle-runs
//! that held their funnel, the channel's utilisation, the share of messages lost to
//! collisions and the transmit energy per vehicle; the largest fleet held is the largest N
//! up to which every N' ≤ N had every vehicle hold in at least [`HELD_SHARE`] of its runs.

use crate::experiments::pool::run_jobs;
use anyhow::{bail, Context, Result};
use murmur_common::config::fleet::FleetMacKind;
use murmur_common::config::{Scenario, Setting};
use serde::Serialize;

/// The line's step without offsets in the scenario, m (north).
pub const DEFAULT_STEP_M: [f64; 3] = [50.0, 0.0, 0.0];

/// A fleet size holds if this share of its vehicle-runs held.
pub const HELD_SHARE: f64 = 0.95;

/// One rule of the experiment: a name and its `trigger.rule` setting.
#[derive(Debug, Clone)]
pub struct Rule {
    /// Its name in the table.
    pub name: String,
    /// The `trigger.rule` value, a TOML inline table.
    pub value: String,
}

impl Rule {
    /// `paper`, `time-triggered` (every slot) or `NAME={ kind = ..., ... }`.
    pub fn parse(text: &str) -> Result<Self> {
        let text = text.trim();
        let (name, value) = match text {
            "paper" => ("paper", "{ kind = \"paper\" }"),
            "time-triggered" => ("time-triggered", "{ kind = \"time-triggered\", every = 1 }"),
            _ => match text.split_once('=') {
                Some((n, v)) if !n.trim().is_empty() && v.trim().starts_with('{') => {
                    (n.trim(), v.trim())
                }
                _ => bail!(
                    "--rules: {text:?} is not `paper`, `time-triggered` or NAME={{ kind = \"...\", ... }} \
                     (a trigger.rule table)"
                ),
            },
        };
        Ok(Self {
            name: name.into(),
            value: value.into(),
        })
    }
}

/// Parse `--macs`: a comma-separated list of `tdma`, `polling` and `aloha`.
pub fn parse_macs(text: &str) -> Result<Vec<FleetMacKind>> {
    let mut out = Vec::new();
    for m in text.split(',').map(str::trim).filter(|m| !m.is_empty()) {
        let mac = match m {
            "tdma" => FleetMacKind::Tdma,
            "polling" => FleetMacKind::Polling,
            "aloha" => FleetMacKind::Aloha,
            _ => {
                bail!("--macs: {m:?} is not a MAC of the fleet's run: `tdma`, `polling` or `aloha`")
            }
        };
        if !out.contains(&mac) {
            out.push(mac);
        }
    }
    if out.is_empty() {
        bail!("--macs: give at least one MAC, `tdma`, `polling` or `aloha`");
    }
    Ok(out)
}

/// Parse `--vehicles`: `A:B` (A ≤ B, both 1 to 64) or one number.
pub fn parse_sizes(text: &str) -> Result<Vec<usize>> {
    let bad = || anyhow::anyhow!("--vehicles: must be N or A:B with 1 ≤ A ≤ B ≤ 64, got {text:?}");
    let (a, b) = match text.split_once(':') {
        Some((a, b)) => (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        ),
        None => {
            let n: usize = text.trim().parse().map_err(|_| bad())?;
            (n, n)
        }
    };
    if a == 0 || a > b || b > murmur_common::config::fleet::MAX_VEHICLES {
        return Err(bad());
    }
    Ok((a..=b).collect())
}

/// One cell: a fleet size, a rule, over the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// N.
    pub vehicles: usize,
    /// The rule's name.
    pub rule: String,
    /// The MAC, `tdma`, `polling` or `aloha`.
    pub mac: &'static str,
    /// Fleet runs (seeds).
    pub runs: usize,
    /// Vehicle-runs that held their funnel, over N × runs.
    pub held_share: f64,
    /// The fewest vehicles held in one run.
    pub min_held: usize,
    /// The channel's utilisation, mean over the runs.
    pub utilisation: f64,
    /// The share of messages lost to a collision at their receivers, over every message
    /// of the runs (0 where nothing was sent).
    pub collision_share: f64,
    /// Packets sent per vehicle, mean.
    pub packets_per_vehicle: f64,
    /// Transmit energy per vehicle (its modem and its controller's), J, mean; `None`
    /// without a modem power.
    pub tx_energy_per_vehicle_j: Option<f64>,
}

/// What one fleet run gives its cell.
#[derive(Debug, Clone)]
struct Outcome {
    job: usize,
    held: usize,
    utilisation: f64,
    collisions: u64,
    fates: u64,
    packets: u64,
    energy_j: Option<f64>,
}

/// The largest fleet held by one rule under one MAC.
#[derive(Debug, Clone, Serialize)]
pub struct Largest {
    /// The rule's name.
    pub rule: String,
    /// The MAC.
    pub mac: &'static str,
    /// The largest N held (module docs; 0 if not even one).
    pub vehicles: usize,
}

/// The experiment's result.
#[derive(Debug, Clone, Serialize)]
pub struct Capacity {
    /// The cells, by rule, then MAC, then size.
    pub cells: Vec<Cell>,
    /// Per rule and MAC, the largest fleet held.
    pub largest_held: Vec<Largest>,
}

impl Capacity {
    /// The name of the line of `rule` under `mac` in a table or figure: the rule's alone
    /// when the experiment ran one MAC.
    pub fn line_name(&self, rule: &str, mac: &str) -> String {
        if self.cells.iter().all(|c| c.mac == mac) {
            rule.to_string()
        } else {
            format!("{rule}, {mac}")
        }
    }
}

/// The scenario of a fleet of `n` in a line, with `rule`, `mac` and `seed`.
pub fn fleet_of(
    s: &Scenario,
    n: usize,
    rule: &Rule,
    mac: FleetMacKind,
    seed: u64,
) -> Result<Scenario> {
    let step = s
        .fleet
        .as_ref()
        .filter(|f| f.offsets_m.len() >= 2)
        .map_or(DEFAULT_STEP_M, |f| {
            let (a, b) = (f.offsets_m[0], f.offsets_m[1]);
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]]
        });
    let offsets: Vec<String> = (0..n)
        .map(|k| {
            let k = k as f64;
            format!("[{:?}, {:?}, {:?}]", step[0] * k, step[1] * k, step[2] * k)
        })
        .collect();
    // The scenario's station modems under TDMA (polling has one, ALOHA one per controller).
    let station = s
        .fleet
        .as_ref()
        .and_then(|f| f.station_modems)
        .filter(|_| mac == FleetMacKind::Tdma)
        .map_or(String::new(), |m| {
            format!(", station_modems = \"{}\"", m.as_str())
        });
    let settings = [
        format!(
            "fleet={{ vehicles = {n}, offsets_m = [{}], mac = \"{}\"{station} }}",
            offsets.join(", "),
            mac.as_str()
        ),
        format!("trigger.rule={}", rule.value),
        format!("seed={seed}"),
    ];
    let settings: Vec<Setting> = settings
        .iter()
        .map(|t| t.parse().map_err(|e| anyhow::anyhow!("{e}")))
        .collect::<Result<_>>()?;
    s.with_settings(&settings).with_context(|| {
        format!(
            "the fleet of {n} with rule {} under {}",
            rule.name,
            mac.as_str()
        )
    })
}

/// Runs the experiment on `jobs` threads, calling `progress(done, total)` as runs end.
pub fn run(
    s: &Scenario,
    sizes: &[usize],
    rules: &[Rule],
    macs: &[FleetMacKind],
    seeds: u64,
    jobs: usize,
    mut progress: impl FnMut(usize, usize),
) -> Result<Capacity> {
    if seeds == 0 {
        bail!("--seeds: must be at least 1");
    }
    let mut scenarios = Vec::new();
    for rule in rules {
        for &mac in macs {
            for &n in sizes {
                for i in 0..seeds {
                    scenarios.push(fleet_of(s, n, rule, mac, s.seed + i)?);
                }
            }
        }
    }
    let jobs_list: Vec<usize> = (0..scenarios.len()).collect();
    let total = jobs_list.len();
    let mut outcomes: Vec<Option<Outcome>> = vec![None; total];
    let mut done = 0;
    run_jobs(
        &jobs_list,
        jobs,
        |&j| {
            let f = crate::fleet_run::run(&scenarios[j])?;
            let sm = &f.summary;
            let energy: Option<f64> = sm
                .channel
                .modems
                .iter()
                .map(|m| m.tx_energy_j)
                .sum::<Option<f64>>();
            Ok(Outcome {
                job: j,
                held: sm.held,
                utilisation: sm.channel.utilisation,
                collisions: sm.channel.fates.collisions,
                fates: sm.channel.fates.total(),
                packets: sm.members.iter().map(|m| m.summary.events).sum(),
                energy_j: energy,
            })
        },
        |_, o: Outcome| {
            let j = o.job;
            outcomes[j] = Some(o);
            done += 1;
            progress(done, total);
            Ok(())
        },
    )?;
    let mut cells = Vec::new();
    let mut largest_held = Vec::new();
    let mut j = 0;
    for rule in rules {
        for &mac in macs {
            let mut largest = 0;
            let mut unbroken = true;
            for &n in sizes {
                let runs: Vec<Outcome> = (0..seeds as usize)
                    .filter_map(|i| outcomes[j + i].clone())
                    .collect();
                j += seeds as usize;
                let cell = cell(n, rule, mac, &runs);
                if unbroken && cell.held_share >= HELD_SHARE {
                    largest = n;
                } else {
                    unbroken = false;
                }
                cells.push(cell);
            }
            largest_held.push(Largest {
                rule: rule.name.clone(),
                mac: mac.as_str(),
                vehicles: largest,
            });
        }
    }
    Ok(Capacity {
        cells,
        largest_held,
    })
}

/// The cell of fleets of `n` with `rule` under `mac`, from its `runs`.
fn cell(n: usize, rule: &Rule, mac: FleetMacKind, runs: &[Outcome]) -> Cell {
    let r = runs.len().max(1) as f64;
    let held: usize = runs.iter().map(|o| o.held).sum();
    Cell {
        vehicles: n,
        rule: rule.name.clone(),
        mac: mac.as_str(),
        runs: runs.len(),
        held_share: held as f64 / (n as f64 * r),
        min_held: runs.iter().map(|o| o.held).min().unwrap_or(0),
        utilisation: runs.iter().map(|o| o.utilisation).sum::<f64>() / r,
        collision_share: runs.iter().map(|o| o.collisions).sum::<u64>() as f64
            / runs.iter().map(|o| o.fates).sum::<u64>().max(1) as f64,
        packets_per_vehicle: runs.iter().map(|o| o.packets as f64).sum::<f64>() / (n as f64 * r),
        tx_energy_per_vehicle_j: runs
            .iter()
            .map(|o| o.energy_j)
            .sum::<Option<f64>>()
            .map(|e| e / (n as f64 * r)),
    }
}

/// The result as a text table.
pub fn text(c: &Capacity) -> String {
    let mut out = format!(
        "{:<18} {:<8} {:>8} {:>5} {:>7} {:>9} {:>12} {:>9} {:>10} {:>12}\n",
        "rule",
        "mac",
        "vehicles",
        "runs",
        "held",
        "min held",
        "utilisation",
        "collided",
        "packets/v",
        "tx J/vehicle"
    );
    for c in &c.cells {
        out += &format!(
            "{:<18} {:<8} {:>8} {:>5} {:>6.0}% {:>9} {:>12.3} {:>8.1}% {:>10.1} {:>12}\n",
            c.rule,
            c.mac,
            c.vehicles,
            c.runs,
            c.held_share * 100.0,
            c.min_held,
            c.utilisation,
            c.collision_share * 100.0,
            c.packets_per_vehicle,
            c.tx_energy_per_vehicle_j
                .map_or("-".into(), |e| format!("{e:.1}"))
        );
    }
    for l in &c.largest_held {
        out += &format!(
            "largest fleet held ({}% of vehicle-runs at every size up to it), {}: {}\n",
            HELD_SHARE * 100.0,
            c.line_name(&l.rule, l.mac),
            l.vehicles
        );
    }
    out
}

/// `murmur capacity`'s arguments.
#[derive(Debug, clap::Args)]
pub struct CapacityArgs {
    /// The fleet's scenario (e.g. scenarios/fleet-4.toml): its mission, modems, station
    /// and TDMA guard; its `[fleet]` gives the line's step.
    pub scenario: std::path::PathBuf,
    /// Fleet sizes: A:B (both included) or one number.
    #[arg(long, default_value = "1:8")]
    pub vehicles: String,
    /// Triggering rules, comma-separated: `paper`, `time-triggered` (a packet every
    /// slot) or NAME={ kind = "...", ... } (a `trigger.rule` table).
    #[arg(long, default_value = "paper,time-triggered")]
    pub rules: String,
    /// MACs, comma-separated: `tdma` (a slot per modem, a station modem per controller),
    /// `polling` (one station modem polls each vehicle in turn) and `aloha` (a station
    /// modem per controller, each loop on its own cycle at a phase drawn from the seed);
    /// default: the scenario's `fleet.mac`.
    #[arg(long)]
    pub macs: Option<String>,
    /// Runs per size and rule; seed i is the scenario's seed + i.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Change one scenario field, KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Setting>,
    /// Runs in parallel (default: the number of cores).
    #[arg(short, long, default_value_t = crate::experiments::pool::default_jobs(), value_parser = crate::experiments::pool::parse_jobs)]
    pub jobs: usize,
    /// Output folder for capacity.csv, capacity.json and capacity.png.
    #[arg(short, long, default_value = "out/capacity")]
    pub out: std::path::PathBuf,
    /// Do not draw capacity.png.
    #[arg(long)]
    pub no_plot: bool,
}

/// Splits `text` at the commas outside braces.
fn split_rules(text: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth) = (Vec::new(), String::new(), 0i32);
    for c in text.chars() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur);
    out.into_iter().filter(|r| !r.trim().is_empty()).collect()
}

/// `murmur capacity`.
pub fn cmd(a: &CapacityArgs) -> Result<()> {
    let s = Scenario::from_file_with(&a.scenario, &a.set)
        .with_context(|| format!("loading {}", a.scenario.display()))?;
    s.validate()
        .with_context(|| format!("validating {}", a.scenario.display()))?;
    let sizes = parse_sizes(&a.vehicles)?;
    let rules: Vec<Rule> = split_rules(&a.rules)
        .iter()
        .map(|r| Rule::parse(r))
        .collect::<Result<_>>()?;
    if rules.is_empty() {
        bail!("--rules: give at least one rule");
    }
    let macs = match &a.macs {
        Some(m) => parse_macs(m)?,
        None => vec![s.fleet.as_ref().map(|f| f.mac).unwrap_or_default()],
    };
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} fleet runs, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let c = run(&s, &sizes, &rules, &macs, a.seeds, a.jobs, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    crate::output::write_rows(&a.out.join("capacity.csv"), &c.cells)
        .with_context(|| format!("writing {}", a.out.join("capacity.csv").display()))?;
    std::fs::write(
        a.out.join("capacity.json"),
        serde_json::to_string_pretty(&c)? + "\n",
    )
    .with_context(|| format!("writing {}", a.out.join("capacity.json").display()))?;
    print!("{}", text(&c));
    if !a.no_plot {
        let st = crate::plot::style::Style::new(None)?;
        let name = a
            .scenario
            .file_name()
            .map_or_else(|| s.name.clone(), |f| f.to_string_lossy().into_owned());
        let file = crate::plot::capacity::plot_capacity(&a.out, &c, &name, &st)
            .with_context(|| format!("drawing {} (the tables are written)", a.out.display()))?;
        println!("drew {}", file.display());
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_rules_parse_and_bad_ones_name_the_option() {
        assert_eq!(parse_sizes("1:4").unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(parse_sizes("3").unwrap(), vec![3]);
        for bad in ["0:3", "4:2", "1:65", "x", "1:"] {
            let e = parse_sizes(bad).unwrap_err().to_string();
            assert!(e.contains("--vehicles"), "{bad}: {e}");
        }
        let r = split_rules(r#"paper,time-triggered,f={ kind = "fixed-threshold", m = 0.5 }"#);
        assert_eq!(r.len(), 3);
        let rules: Vec<Rule> = r.iter().map(|t| Rule::parse(t).unwrap()).collect();
        assert_eq!(rules[1].value, r#"{ kind = "time-triggered", every = 1 }"#);
        assert_eq!(rules[2].name, "f");
        assert!(Rule::parse("sometimes")
            .unwrap_err()
            .to_string()
            .contains("--rules"));
        assert_eq!(
            parse_macs("polling, tdma,polling,aloha").unwrap(),
            vec![
                FleetMacKind::Polling,
                FleetMacKind::Tdma,
                FleetMacKind::Aloha
            ]
        );
        for bad in ["csma", "", "tdma,csma"] {
            let e = parse_macs(bad).unwrap_err().to_string();
            assert!(e.contains("--macs"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_fleet_of_n_is_a_line_of_the_scenarios_step_with_its_rule_and_seed() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/fleet-4.toml");
        let s = Scenario::from_file(path).unwrap();
        let rule = Rule::parse("time-triggered").unwrap();
        let f = fleet_of(&s, 6, &rule, FleetMacKind::Tdma, 9).unwrap();
        let fleet = f.fleet.as_ref().unwrap();
        assert_eq!(fleet.vehicles, 6);
        assert_eq!(fleet.mac, FleetMacKind::Tdma);
        let p = fleet_of(&s, 2, &rule, FleetMacKind::Polling, 9).unwrap();
        assert_eq!(p.fleet.as_ref().unwrap().mac, FleetMacKind::Polling);
        // The scenario's one station modem is kept under TDMA, and left to the MAC otherwise.
        let one: Setting = "fleet.station_modems=\"one\"".parse().unwrap();
        let s1 = s.with_settings(&[one]).unwrap();
        let t = fleet_of(&s1, 3, &rule, FleetMacKind::Tdma, 9).unwrap();
        assert!(t.fleet.as_ref().unwrap().shared_station());
        let a = fleet_of(&s1, 3, &rule, FleetMacKind::Aloha, 9).unwrap();
        assert!(!a.fleet.as_ref().unwrap().shared_station());
        assert_eq!(fleet.offsets_m[5], [250.0, 0.0, 0.0]);
        assert_eq!(f.seed, 9);
        assert!(f.to_toml().contains("time-triggered"));
    }
}

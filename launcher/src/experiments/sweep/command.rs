//! `murmur sweep SCENARIO …`: run the points × seeds (of one shard), appending each run to
//! `runs.csv`, then write `grid.csv`.

use super::folder::{open_runs, prepare_folder};
use super::rows::{grid_table, PointKey, MAX_TABLE_ROWS};
use super::{
    grid_rows, Columns, FolderLock, GridPoint, GridRow, RunRow, Shard, SweepArgs, SweepDefinition,
    SweepOptions, SweepRecord,
};
use crate::experiments::csvio;
use crate::experiments::pool::run_jobs;
use crate::experiments::{create_dir, load_scenario, progress_bar};
use anyhow::{Context, Result};
use murmur_common::config::Scenario;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::time::Instant;

/// The run index `j = point × seeds + seed_index` of every point's seeds.
pub(super) fn run_index(point: usize, seed_index: u32, seeds: u32) -> usize {
    point * seeds as usize + seed_index as usize
}

/// Check every point of a grid (a sweep without `--sample`) before the first run; an
/// invalid point is an error naming the first one and counting the others.
fn validate_grid(def: &SweepDefinition, base: &Scenario, points: &[GridPoint]) -> Result<()> {
    let keys = def.keys();
    let mut first = None;
    let mut invalid = 0usize;
    for p in points {
        if let Err(e) = p.scenario(base, 0) {
            invalid += 1;
            first.get_or_insert((p, e));
        }
    }
    match first {
        None => Ok(()),
        Some((p, e)) => Err(e.context(format!(
            "{invalid} of the {} grid points {} not valid scenarios, so the sweep does not start; \
             the first is {} (a Monte-Carlo sweep, with --sample, records such points as \
             invalid rows instead)",
            points.len(),
            if invalid == 1 { "is" } else { "are" },
            p.describe(&keys)
        ))),
    }
}

/// Write `grid.csv` for `points` from `rows` and return its rows.
pub(super) fn write_grid(
    dir: &Path,
    columns: &Columns,
    points: &[GridPoint],
    rows: &[RunRow],
) -> Result<Vec<GridRow>> {
    let grid = grid_rows(points, rows);
    let cells = grid
        .iter()
        .map(|g| columns.grid_cells(g))
        .collect::<Result<Vec<_>>>()?;
    let header = columns.grid_header();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    csvio::write_csv(&dir.join("grid.csv"), &header, &cells)?;
    Ok(grid)
}

/// Print the grid as a table, or a summary when it is long.
pub(super) fn print_grid(grid: &[GridRow], keys: &[String]) {
    if grid.len() <= MAX_TABLE_ROWS {
        print!("{}", grid_table(grid, keys));
        return;
    }
    let runs: u64 = grid.iter().map(|g| g.runs).sum();
    let ok: f64 = grid
        .iter()
        .filter_map(|g| g.funnel_success_rate.map(|r| r * g.runs as f64))
        .sum();
    let invalid = grid
        .iter()
        .filter(|g| g.message.is_some() && g.runs == 0)
        .count();
    println!(
        "{} points (table not printed, see grid.csv): funnel success in {:.0} of {runs} runs ({:.1} %){}",
        grid.len(),
        ok,
        if runs > 0 { 100.0 * ok / runs as f64 } else { 0.0 },
        if invalid > 0 {
            format!("; {invalid} points are invalid scenarios")
        } else {
            String::new()
        }
    );
}

/// Run `murmur sweep SCENARIO …`.
pub(super) fn run_sweep(args: &SweepArgs) -> Result<()> {
    let started = Instant::now();
    let scenario_file = args
        .scenario
        .as_deref()
        .context("give the scenario file: murmur sweep SCENARIO …")?;
    let base = load_scenario(scenario_file, &args.set)?;
    let def = SweepDefinition::from_args(args)?;
    def.check_keys(&base)?;
    let points = def.points(&base)?;
    let keys = def.keys();
    let columns = def.columns();
    let sampling = def.sample.is_some();
    if !sampling {
        validate_grid(&def, &base, &points)?;
    }
    let shard = args.shard;
    let owns = |j: usize| shard.is_none_or(|s: Shard| s.owns(j));
    let record = SweepRecord {
        murmur_version: crate::provenance::MURMUR_VERSION.to_string(),
        git_revision: crate::provenance::GIT_REVISION.to_string(),
        scenario_file: scenario_file.display().to_string(),
        shard,
        merged_from: Vec::new(),
        options: SweepOptions {
            delay: args.delay.clone(),
            loss: args.loss.clone(),
            bitrate: args.bitrate.clone(),
            range: args.range.clone(),
            vary: args.vary.clone(),
            sample: args.sample.clone(),
            transport: args.transport,
        },
        sweep: def.clone(),
        scenario: base.clone(),
    };
    create_dir(&args.out)?;
    let _lock = FolderLock::acquire(&args.out)?;
    prepare_folder(&args.out, &record)?;
    let runs_path = args.out.join("runs.csv");
    let (mut runs_csv, existing) = open_runs(&args.out, &columns)?;
    let index: HashMap<PointKey, usize> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (p.key(), i))
        .collect();
    let mut done: HashSet<usize> = HashSet::new();
    let mut rows = Vec::with_capacity(existing.len());
    for r in existing {
        let describe = |r: &RunRow| {
            format!(
                "delay {} s, loss {}, {}seed index {}",
                r.delay_s,
                r.loss.map_or("-".into(), |l| l.to_string()),
                keys.iter()
                    .zip(&r.values)
                    .map(|(k, v)| format!("{k}={v}, "))
                    .collect::<String>(),
                r.seed_index
            )
        };
        let j = match index.get(&r.point_key()) {
            Some(&i) if r.seed_index < def.seeds => run_index(i, r.seed_index, def.seeds),
            _ => {
                eprintln!(
                    "warning: {} has a row outside this sweep ({}); it is ignored",
                    runs_path.display(),
                    describe(&r)
                );
                continue;
            }
        };
        if !owns(j) {
            eprintln!(
                "warning: {} has a row of another shard ({}); it is ignored",
                runs_path.display(),
                describe(&r)
            );
        } else if done.insert(j) {
            rows.push(r);
        } else {
            eprintln!(
                "warning: {} has a duplicate row ({}); the first is used",
                runs_path.display(),
                describe(&r)
            );
        }
    }
    let resumed = rows.len();
    let all_runs = points.len() * def.seeds as usize;
    let jobs: Vec<usize> = (0..all_runs)
        .filter(|j| owns(*j) && !done.contains(j))
        .collect();
    let total = resumed + jobs.len();
    let shard_text = shard.map_or(String::new(), |s| format!(" (shard {s})"));
    tracing::info!(
        points = points.len(),
        seeds = def.seeds,
        runs = total,
        resumed,
        shard = %shard.map_or("all".to_string(), |s| s.to_string()),
        jobs = args.jobs,
        out = %args.out.display(),
        "sweep starting"
    );
    if resumed > 0 {
        println!(
            "resuming {}{shard_text}: {resumed} of {total} runs already done",
            args.out.display()
        );
    }
    let bar = progress_bar(jobs.len() as u64, "sweep");
    let pid = std::process::id();
    let transport = args.transport;
    let mcap = args.mcap;
    let runs_dir = args.out.join("runs");
    let seeds = def.seeds;
    run_jobs(
        &jobs,
        args.jobs,
        |&j| {
            let (i, seed_index) = (j / seeds as usize, (j % seeds as usize) as u32);
            let p = &points[i];
            let what = || format!("run {}, seed index {seed_index}", p.describe(&keys));
            let s = match p.scenario(&base, seed_index) {
                Ok(s) => s,
                Err(e) if sampling => {
                    let seed = base.seed.wrapping_add(u64::from(seed_index));
                    return Ok(RunRow::invalid(
                        p,
                        seed_index,
                        seed,
                        &format!("{e:#}"),
                        transport,
                    ));
                }
                Err(e) => return Err(e.context(what())),
            };
            let run_id = format!("sweep-{pid}-p{i}-s{seed_index}");
            let run_dir = runs_dir.join(&run_id);
            let run = transport.run(&s, &run_dir, &run_id).with_context(what)?;
            if mcap {
                std::fs::create_dir_all(&run_dir)
                    .with_context(|| format!("creating {}", run_dir.display()))?;
                let path = run_dir.join("run.mcap");
                crate::record::write_mcap(&path, &s, &run)
                    .with_context(|| format!("writing {}", path.display()))
                    .with_context(what)?;
            }
            RunRow::from_summary(p, seed_index, s.seed, &run.summary, transport).with_context(what)
        },
        |&j, row| {
            runs_csv.append(&columns.run_cells(&row)?)?;
            tracing::debug!(
                run = j,
                seed_index = row.seed_index,
                status = ?row.status,
                success = row.success,
                "run finished"
            );
            rows.push(row);
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let shard_points: Vec<GridPoint> = match shard {
        None => points,
        Some(_) => points
            .into_iter()
            .enumerate()
            .filter(|(i, _)| (0..seeds).any(|s| owns(run_index(*i, s, seeds))))
            .map(|(_, p)| p)
            .collect(),
    };
    let grid = write_grid(&args.out, &columns, &shard_points, &rows)?;
    print_grid(&grid, &keys);
    let invalid = rows.iter().filter(|r| !r.ran()).count();
    println!(
        "{} runs ({} new, {resumed} resumed{}) over {} points{shard_text} in {:.1} s; wrote {}, {}, {}",
        rows.len(),
        rows.len() - resumed,
        if invalid > 0 {
            format!(", {invalid} invalid")
        } else {
            String::new()
        },
        shard_points.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("sweep.toml").display(),
        runs_path.display(),
        args.out.join("grid.csv").display()
    );
    Ok(())
}

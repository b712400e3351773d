//! `murmur sweep`: the command.

use super::folder::prepare_folder;
use super::grid_rows;
use super::rows::{grid_table, PointKey};
use super::{
    FolderLock, GridPoint, RunRow, SweepArgs, SweepDefinition, SweepOptions, SweepRecord,
    GRID_HEADER, RUNS_HEADER,
};
use crate::experiments::csvio::{self, AppendCsv};
use crate::experiments::pool::run_jobs;
use crate::experiments::{create_dir, load_scenario, progress_bar};
use anyhow::{Context, Result};
use std::collections::HashSet;
use std::time::Instant;

/// Run `murmur sweep`.
pub fn cmd_sweep(args: &SweepArgs) -> Result<()> {
    let started = Instant::now();
    let base = load_scenario(&args.scenario, &args.set)?;
    let def = SweepDefinition::from_args(args)?;
    let points = def.points(&base)?;
    // Check every point's link before touching the folder.
    for p in &points {
        p.link
            .scenario(&base, base.seed)
            .with_context(|| format!("grid point delay {} s, loss {}", p.delay_s, p.loss))?;
    }
    let record = SweepRecord {
        murmur_version: crate::provenance::MURMUR_VERSION.to_string(),
        git_revision: crate::provenance::GIT_REVISION.to_string(),
        scenario_file: args.scenario.display().to_string(),
        options: SweepOptions {
            delay: args.delay.clone(),
            loss: args.loss.clone(),
            bitrate: args.bitrate.clone(),
            range: args.range.clone(),
            transport: args.transport,
        },
        sweep: def.clone(),
        scenario: base.clone(),
    };
    create_dir(&args.out)?;
    let _lock = FolderLock::acquire(&args.out)?;
    prepare_folder(&args.out, &record)?;
    let runs_path = args.out.join("runs.csv");
    let (mut runs_csv, mut rows, repair) = AppendCsv::open::<RunRow>(&runs_path, &RUNS_HEADER)?;
    if repair.torn_bytes > 0 {
        eprintln!(
            "note: cut a partial last line ({} bytes, an interrupted write) from {}",
            repair.torn_bytes,
            runs_path.display()
        );
    }
    let known: HashSet<PointKey> = points.iter().map(GridPoint::key).collect();
    let mut done: HashSet<(PointKey, u32)> = HashSet::new();
    let mut kept = Vec::with_capacity(rows.len());
    for r in rows.drain(..) {
        let k = (r.point_key(), r.seed_index);
        if !known.contains(&k.0) || r.seed_index >= def.seeds {
            eprintln!(
                "warning: {} has a row outside this sweep (delay {} s, loss {}, seed index {}); it is ignored",
                runs_path.display(),
                r.delay_s,
                r.loss,
                r.seed_index
            );
            continue;
        }
        if done.insert(k) {
            kept.push(r);
        } else {
            eprintln!(
                "warning: {} has a duplicate row (delay {} s, loss {}, seed index {}); the first is used",
                runs_path.display(),
                r.delay_s,
                r.loss,
                r.seed_index
            );
        }
    }
    let mut rows = kept;
    let resumed = rows.len();
    let jobs: Vec<(usize, u32)> = points
        .iter()
        .enumerate()
        .flat_map(|(i, p)| (0..def.seeds).map(move |s| (i, s, p.key())))
        .filter(|(_, s, k)| !done.contains(&(*k, *s)))
        .map(|(i, s, _)| (i, s))
        .collect();
    let total = points.len() * def.seeds as usize;
    if resumed > 0 {
        println!(
            "resuming {}: {resumed} of {total} runs already done",
            args.out.display()
        );
    }
    let bar = progress_bar(jobs.len() as u64, "sweep");
    let pid = std::process::id();
    let transport = args.transport;
    let runs_dir = args.out.join("runs");
    run_jobs(
        &jobs,
        args.jobs,
        |(i, seed_index)| {
            let p = &points[*i];
            let seed = base.seed.wrapping_add(u64::from(*seed_index));
            let what = || {
                format!(
                    "run delay {} s, loss {}, seed index {seed_index}",
                    p.delay_s, p.loss
                )
            };
            let s = p.link.scenario(&base, seed).with_context(what)?;
            let run_id = format!("sweep-{pid}-p{i}-s{seed_index}");
            let run = transport
                .run(&s, &runs_dir.join(&run_id), &run_id)
                .with_context(what)?;
            RunRow::from_summary(p, *seed_index, seed, &run.summary, transport).with_context(what)
        },
        |_, row| {
            runs_csv.append(&row)?;
            rows.push(row);
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let grid = grid_rows(&points, &rows);
    let grid_path = args.out.join("grid.csv");
    csvio::write_csv(&grid_path, &GRID_HEADER, &grid)?;
    print!("{}", grid_table(&grid));
    println!(
        "{} runs ({} new, {resumed} resumed) over {} grid points in {:.1} s; wrote {}, {}, {}",
        rows.len(),
        rows.len() - resumed,
        points.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("sweep.toml").display(),
        runs_path.display(),
        grid_path.display()
    );
    Ok(())
}

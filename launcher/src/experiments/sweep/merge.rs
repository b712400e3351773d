//! `murmur sweep merge OUT DIR…`: combine the folders of one sweep's shards into one.
//!
//! 1. Every `DIR/sweep.toml` must hold the same sweep: the same definition (link grid,
//!    `--vary`, `--sample` with its seed and distributions, seeds) and the same scenario,
//!    or the merge is refused naming the folder and what differs. Two folders of the same
//!    shard are refused too. (Another murmur version or git revision only warns.)
//! 2. Every row of every `DIR/runs.csv` must be a run of that sweep. A run found in two
//!    folders is an error naming the run and both folders; a duplicate inside one folder
//!    is warned about and its first row used (as a resumed sweep does). A row outside its
//!    folder's shard is warned about and ignored.
//! 3. Every run of the sweep must be present, or the merge is refused, counting the
//!    missing runs per shard (a shard that did not finish is resumed by running its own
//!    command again); `--allow-missing` merges what there is.
//! 4. `OUT` (new, or empty) gets `sweep.toml` (the sweep, no shard, `merged_from`),
//!    `runs.csv` with every row in run order (point, then seed) and `grid.csv` rebuilt
//!    over every point. `OUT` is then the folder of the unsharded sweep: running that
//!    sweep with `--out OUT` finds nothing left to do, or runs what was missing.

use super::command::{print_grid, run_index, write_grid};
use super::folder::{
    is_new_or_empty, read_record, read_runs, record_differences, warn_if_other_code, write_record,
};
use super::rows::PointKey;
use super::{FolderLock, RunRow, Shard, SweepRecord};
use crate::experiments::{create_dir, csvio};
use anyhow::{bail, Context, Result};
use std::collections::hash_map::Entry;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `murmur sweep merge`.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// The folder to write the merged sweep into (must be new or empty).
    pub out: PathBuf,
    /// The sweep folders to merge, e.g. one per shard (out/roa-1 out/roa-2 …).
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
    /// Merge even if runs are missing (they are counted; running the unsharded sweep with
    /// --out OUT afterwards runs just those).
    #[arg(long)]
    pub allow_missing: bool,
}

/// Run `murmur sweep merge`.
pub fn cmd_merge(args: &MergeArgs) -> Result<()> {
    let started = Instant::now();
    let Some(first_dir) = args.dirs.first() else {
        bail!("give the sweep folders to merge: murmur sweep merge OUT DIR…");
    };
    if !is_new_or_empty(&args.out)? {
        bail!(
            "{} is not empty; merge into a new folder (or delete it first)",
            args.out.display()
        );
    }
    let records: Vec<SweepRecord> = args
        .dirs
        .iter()
        .map(|d| read_record(d).with_context(|| format!("{} is not a sweep folder", d.display())))
        .collect::<Result<_>>()?;
    let first = &records[0];
    let mut shards: BTreeMap<Shard, &PathBuf> = BTreeMap::new();
    for (dir, rec) in args.dirs.iter().zip(&records) {
        let diffs = record_differences(
            first,
            rec,
            &first_dir.display().to_string(),
            &dir.display().to_string(),
        );
        if !diffs.is_empty() {
            bail!(
                "{} holds a different sweep from {}:\n  {}\nmerge only the shards of one sweep",
                dir.display(),
                first_dir.display(),
                diffs.join("\n  ")
            );
        }
        warn_if_other_code(dir, rec, first);
        if let Some(s) = rec.shard {
            if let Some(other) = shards.insert(s, dir) {
                bail!(
                    "{} and {} both hold shard {s}; give each shard's folder once",
                    other.display(),
                    dir.display()
                );
            }
        }
        if dir.join("sweep.lock").exists() {
            eprintln!(
                "warning: {} has a sweep.lock: a sweep may still be writing it (or was killed)",
                dir.display()
            );
        }
    }
    let def = &first.sweep;
    let base = &first.scenario;
    let points = def.points(base)?;
    let keys = def.keys();
    let columns = def.columns();
    let index: HashMap<PointKey, usize> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (p.key(), i))
        .collect();
    let describe = |j: usize| {
        let (i, s) = (j / def.seeds as usize, j % def.seeds as usize);
        format!("{}, seed index {s}", points[i].describe(&keys))
    };
    let mut found: HashMap<usize, (usize, RunRow)> = HashMap::new();
    for (d, (dir, rec)) in args.dirs.iter().zip(&records).enumerate() {
        for r in read_runs(dir, &columns)? {
            let j = match index.get(&r.point_key()) {
                Some(&i) if r.seed_index < def.seeds => run_index(i, r.seed_index, def.seeds),
                _ => bail!(
                    "{}/runs.csv has a row that is not a run of its sweep (delay {} s, seed index {}, keys {:?})",
                    dir.display(),
                    r.delay_s,
                    r.seed_index,
                    r.values
                ),
            };
            if rec.shard.is_some_and(|s| !s.owns(j)) {
                eprintln!(
                    "warning: {}/runs.csv has a row of another shard ({}); it is ignored",
                    dir.display(),
                    describe(j)
                );
                continue;
            }
            match found.entry(j) {
                Entry::Vacant(e) => {
                    e.insert((d, r));
                }
                Entry::Occupied(e) if e.get().0 == d => eprintln!(
                    "warning: {}/runs.csv has a duplicate row ({}); the first is used",
                    dir.display(),
                    describe(j)
                ),
                Entry::Occupied(e) => bail!(
                    "the run {} is in both {} and {}: the folders overlap (merge each shard once)",
                    describe(j),
                    args.dirs[e.get().0].display(),
                    dir.display()
                ),
            }
        }
    }
    let all = points.len() * def.seeds as usize;
    let missing: Vec<usize> = (0..all).filter(|j| !found.contains_key(j)).collect();
    if !missing.is_empty() {
        let report = missing_report(&missing, &records, &args.dirs, &describe);
        if !args.allow_missing {
            bail!(
                "{} of {all} runs are missing from the folders given:\n  {report}\nresume each \
                 incomplete shard with its own command (the same --shard and --out), add the \
                 missing folders, or give --allow-missing to merge what there is",
                missing.len()
            );
        }
        eprintln!(
            "warning: {} of {all} runs are missing:\n  {report}",
            missing.len()
        );
    }
    create_dir(&args.out)?;
    let _lock = FolderLock::acquire(&args.out)?;
    let mut record = first.clone();
    record.shard = None;
    record.merged_from = args.dirs.iter().map(|d| d.display().to_string()).collect();
    write_record(&args.out, &record)?;
    let mut ordered: Vec<(usize, RunRow)> = found.into_iter().map(|(j, (_, r))| (j, r)).collect();
    ordered.sort_by_key(|(j, _)| *j);
    let rows: Vec<RunRow> = ordered.into_iter().map(|(_, r)| r).collect();
    let cells = rows
        .iter()
        .map(|r| columns.run_cells(r))
        .collect::<Result<Vec<_>>>()?;
    let header = columns.runs_header();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    csvio::write_csv(&args.out.join("runs.csv"), &header, &cells)?;
    let grid = write_grid(&args.out, &columns, &points, &rows)?;
    print_grid(&grid, &keys);
    tracing::info!(
        folders = args.dirs.len(),
        runs = rows.len(),
        missing = missing.len(),
        out = %args.out.display(),
        "merged"
    );
    println!(
        "merged {} folders: {} of {all} runs over {} points in {:.1} s; wrote {}, {}, {}",
        args.dirs.len(),
        rows.len(),
        points.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("sweep.toml").display(),
        args.out.join("runs.csv").display(),
        args.out.join("grid.csv").display()
    );
    Ok(())
}

/// "1 run", "3 runs".
fn runs(n: usize) -> String {
    format!("{n} run{}", if n == 1 { "" } else { "s" })
}

/// The missing runs in words: per shard when the folders are shards of one count, else
/// the first few runs.
fn missing_report(
    missing: &[usize],
    records: &[SweepRecord],
    dirs: &[PathBuf],
    describe: &dyn Fn(usize) -> String,
) -> String {
    let counts: BTreeSet<u32> = records
        .iter()
        .filter_map(|r| r.shard)
        .map(|s| s.count)
        .collect();
    if let (Some(&n), 1, true) = (
        counts.iter().next(),
        counts.len(),
        records.iter().all(|r| r.shard.is_some()),
    ) {
        let mut per: BTreeMap<Shard, usize> = BTreeMap::new();
        for &j in missing {
            *per.entry(Shard::of(j, n)).or_default() += 1;
        }
        return per
            .iter()
            .map(
                |(s, k)| match records.iter().zip(dirs).find(|(r, _)| r.shard == Some(*s)) {
                    Some((_, d)) => format!("shard {s} ({}): {} missing", d.display(), runs(*k)),
                    None => format!("shard {s}: no folder given ({})", runs(*k)),
                },
            )
            .collect::<Vec<_>>()
            .join("\n  ");
    }
    const SHOWN: usize = 5;
    let mut lines: Vec<String> = missing.iter().take(SHOWN).map(|&j| describe(j)).collect();
    if missing.len() > SHOWN {
        lines.push(format!("and {} more", missing.len() - SHOWN));
    }
    lines.join("\n  ")
}

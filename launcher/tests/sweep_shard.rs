//! `murmur sweep --shard K/N` and `murmur sweep merge`: shards are disjoint and cover the
//! sweep, merged shards equal the unsharded sweep, and merging the wrong folders is
//! refused naming what is wrong.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use support::{err, murmur, s, short_scenario, sorted_lines, Csv};

/// A link grid × a --vary key × 2 seeds: 3 delays × 2 losses × 2 values × 2 seeds = 24 runs.
fn grid_args<'a>(scen: &'a str, out: &'a str, shard: Option<&'a str>) -> Vec<&'a str> {
    let mut a = vec![
        "sweep",
        scen,
        "--delay",
        "0:0.02:0.01",
        "--loss",
        "0:0.2:0.2",
        "--vary",
        "controller.kappa_1=50,100",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--out",
        out,
    ];
    if let Some(k) = shard {
        a.extend(["--shard", k]);
    }
    a
}

/// A Monte-Carlo study with invalid draws: 10 draws × 2 seeds = 20 runs.
fn mc_args<'a>(scen: &'a str, out: &'a str, shard: Option<&'a str>) -> Vec<&'a str> {
    let mut a = vec![
        "sweep",
        scen,
        "--sample",
        "initial.eta_m[0]=uniform(0,100)",
        "--samples",
        "10",
        "--seeds",
        "2",
        "--jobs",
        "2",
        "--out",
        out,
    ];
    if let Some(k) = shard {
        a.extend(["--shard", k]);
    }
    a
}

fn shard_dirs(root: &Path, name: &str) -> Vec<PathBuf> {
    (1..=3).map(|k| root.join(format!("{name}-{k}"))).collect()
}

/// Run the sweep whole, as 3 shards, merge them, and compare.
fn check_three_shards_equal_the_whole(
    make: for<'a> fn(&'a str, &'a str, Option<&'a str>) -> Vec<&'a str>,
    root: &Path,
    scen: &Path,
    name: &str,
    runs: usize,
) {
    let whole = root.join(format!("{name}-whole"));
    murmur(&make(s(scen), s(&whole), None)).unwrap();
    let dirs = shard_dirs(root, name);
    let mut union = Vec::new();
    for (k, d) in dirs.iter().enumerate() {
        let shard = format!("{}/3", k + 1);
        murmur(&make(s(scen), s(d), Some(&shard))).unwrap();
        let lines = sorted_lines(&d.join("runs.csv"));
        let want = runs / 3 + usize::from(k < runs % 3);
        assert_eq!(lines.len(), want, "shard {shard} has its share of the runs");
        union.extend(lines);
    }
    union.sort();
    let whole_lines = sorted_lines(&whole.join("runs.csv"));
    assert_eq!(whole_lines.len(), runs);
    assert_eq!(
        union, whole_lines,
        "the shards are disjoint and cover the sweep"
    );

    let merged = root.join(format!("{name}-merged"));
    let mut args = vec!["sweep", "merge", s(&merged)];
    args.extend(dirs.iter().map(|d| s(d)));
    murmur(&args).unwrap();
    assert_eq!(
        fs::read_to_string(merged.join("grid.csv")).unwrap(),
        fs::read_to_string(whole.join("grid.csv")).unwrap(),
        "the same grid.csv"
    );
    assert_eq!(sorted_lines(&merged.join("runs.csv")), whole_lines);
    let rec = fs::read_to_string(merged.join("sweep.toml")).unwrap();
    assert!(
        rec.contains("merged_from") && !rec.contains("shard = "),
        "{rec}"
    );
    // The merged folder is the unsharded sweep's: running it there finds nothing to do.
    let before = fs::read_to_string(merged.join("runs.csv")).unwrap();
    murmur(&make(s(scen), s(&merged), None)).unwrap();
    assert_eq!(fs::read_to_string(merged.join("runs.csv")).unwrap(), before);
}

#[test]
fn three_shards_merged_give_the_unsharded_grid_and_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    check_three_shards_equal_the_whole(grid_args, tmp.path(), &scen, "grid", 24);
}

#[test]
fn three_monte_carlo_shards_merged_give_the_unsharded_study_with_its_invalid_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    check_three_shards_equal_the_whole(mc_args, tmp.path(), &scen, "mc", 20);
    let runs = Csv::read(&tmp.path().join("mc-merged/runs.csv"));
    let status: BTreeSet<&str> = runs.column("status").into_iter().collect();
    assert!(
        status.contains("invalid") && status.contains("complete"),
        "{status:?}"
    );
}

#[test]
fn a_shard_resumes_only_itself_and_refuses_another_shards_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let d = tmp.path().join("s2");
    murmur(&grid_args(s(&scen), s(&d), Some("2/3"))).unwrap();
    let before = sorted_lines(&d.join("runs.csv"));
    // Interrupted: the last two rows lost.
    let text = fs::read_to_string(d.join("runs.csv")).unwrap();
    let keep: Vec<&str> = text.lines().take(text.lines().count() - 2).collect();
    fs::write(d.join("runs.csv"), keep.join("\n") + "\n").unwrap();
    murmur(&grid_args(s(&scen), s(&d), Some("2/3"))).unwrap();
    assert_eq!(sorted_lines(&d.join("runs.csv")), before);
    let e = err(&grid_args(s(&scen), s(&d), Some("3/3")));
    assert!(
        e.contains("holds a different sweep")
            && e.contains("shard: folder has shard 2/3, this sweep shard 3/3"),
        "{e}"
    );
    let e = err(&grid_args(s(&scen), s(&d), None));
    assert!(e.contains("the whole sweep"), "{e}");
}

#[test]
fn merge_refuses_other_sweeps_overlaps_and_missing_runs_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let scen = short_scenario(root);
    let dirs = shard_dirs(root, "g");
    for (k, d) in dirs.iter().enumerate() {
        murmur(&grid_args(s(&scen), s(d), Some(&format!("{}/3", k + 1)))).unwrap();
    }
    let out = root.join("out");
    let o = s(&out);
    let (d1, d2, d3) = (s(&dirs[0]), s(&dirs[1]), s(&dirs[2]));

    // Another definition: the same grid with other values of the key.
    let other_def = root.join("other-def");
    let mut a = grid_args(s(&scen), s(&other_def), Some("2/3"));
    a[7] = "controller.kappa_1=50,150";
    murmur(&a).unwrap();
    let e = err(&["sweep", "merge", o, d1, s(&other_def), d3]);
    assert!(
        e.contains(&format!(
            "{} holds a different sweep from {d1}",
            other_def.display()
        )) && e.contains("vary:")
            && e.contains("controller.kappa_1=50,150"),
        "{e}"
    );
    // Another scenario: the same sweep with kappa_2 changed.
    let other = root.join("other.toml");
    let text = fs::read_to_string(&scen).unwrap();
    fs::write(&other, text.replace("kappa_2 = 1.0", "kappa_2 = 2.0")).unwrap();
    let other_scen = root.join("other-scen");
    murmur(&grid_args(s(&other), s(&other_scen), Some("2/3"))).unwrap();
    let e = err(&["sweep", "merge", o, d1, s(&other_scen), d3]);
    assert!(
        e.contains("scenario") && e.contains("controller.kappa_2"),
        "{e}"
    );
    // The same shard twice, and overlapping folders.
    let e = err(&["sweep", "merge", o, d1, d2, d2, d3]);
    assert!(e.contains("both hold shard 2/3"), "{e}");
    let whole = root.join("whole");
    murmur(&grid_args(s(&scen), s(&whole), None)).unwrap();
    let e = err(&["sweep", "merge", o, d1, s(&whole)]);
    assert!(e.contains("is in both") && e.contains("seed index"), "{e}");
    // A missing shard, and a shard with a run missing.
    let e = err(&["sweep", "merge", o, d1, d3]);
    assert!(
        e.contains("8 of 24 runs are missing") && e.contains("shard 2/3: no folder given (8 runs)"),
        "{e}"
    );
    let text = fs::read_to_string(dirs[2].join("runs.csv")).unwrap();
    let cut: Vec<&str> = text.lines().take(text.lines().count() - 1).collect();
    fs::write(dirs[2].join("runs.csv"), cut.join("\n") + "\n").unwrap();
    let e = err(&["sweep", "merge", o, d1, d2, d3]);
    assert!(
        e.contains("1 of 24 runs are missing")
            && e.contains(&format!("shard 3/3 ({d3}): 1 run missing")),
        "{e}"
    );
    assert!(!out.exists(), "nothing written by a refused merge");
    // --allow-missing merges what there is; the unsharded sweep then completes it.
    murmur(&["sweep", "merge", o, d1, d2, d3, "--allow-missing"]).unwrap();
    assert_eq!(sorted_lines(&out.join("runs.csv")).len(), 23);
    murmur(&grid_args(s(&scen), o, None)).unwrap();
    assert_eq!(
        sorted_lines(&out.join("runs.csv")),
        sorted_lines(&whole.join("runs.csv"))
    );
    assert_eq!(
        fs::read_to_string(out.join("grid.csv")).unwrap(),
        fs::read_to_string(whole.join("grid.csv")).unwrap()
    );
    // OUT must be new or empty; a folder that is not a sweep is named.
    let e = err(&["sweep", "merge", o, d1, d2, d3]);
    assert!(e.contains("is not empty"), "{e}");
    let e = err(&["sweep", "merge", s(&root.join("o2")), d1, s(root)]);
    assert!(e.contains("is not a sweep folder"), "{e}");
}

#[test]
fn bad_shards_are_rejected_with_the_problem_named() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let out = tmp.path().join("never");
    for (shard, needle) in [
        ("0/3", "K = 0"),
        ("4/3", "K = 4 is greater than N = 3"),
        ("3/3/3", "N must be a whole number"),
        ("1/0", "N must be ≥ 1"),
        ("two/3", "K must be a whole number"),
        ("/3", "K is empty"),
        ("3", "expected K/N"),
    ] {
        let e = err(&grid_args(s(&scen), s(&out), Some(shard)));
        assert!(e.contains("--shard") && e.contains(needle), "{shard}: {e}");
    }
    assert!(!out.exists());
}

#[test]
fn the_binary_runs_a_shard_and_merges_it() {
    let tmp = tempfile::tempdir().unwrap();
    let scen = short_scenario(tmp.path());
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_murmur"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let d = tmp.path().join("only");
    let (ok, _, e) = run(&[
        "sweep",
        s(&scen),
        "--vary",
        "controller.kappa_1=50,100",
        "--shard",
        "1/1",
        "--out",
        s(&d),
    ]);
    assert!(ok, "{e}");
    let m = tmp.path().join("m");
    let (ok, stdout, e) = run(&["sweep", "merge", s(&m), s(&d)]);
    assert!(ok, "{e}");
    assert!(stdout.contains("merged 1 folders: 2 of 2 runs"), "{stdout}");
    let (ok, _, e) = run(&["sweep", "merge", s(&tmp.path().join("m2"))]);
    assert!(!ok && e.contains("DIRS"), "{e}");
    let (ok, stdout, _) = run(&["sweep", "--help"]);
    assert!(
        ok && stdout.contains("merge") && stdout.contains("--shard"),
        "{stdout}"
    );
}

//! Records the git revision murmur is built from (`MURMUR_GIT_REVISION`), so every output
//! folder can name the code that made it. `unknown` outside a git checkout; a `-dirty`
//! suffix when a file the binary is built from differs from the commit.
//!
//! # A build that does not repeat itself
//!
//! The revision must be right after a commit, a checkout or an edit, yet a build with no
//! change must compile nothing, even after a `git status`. Two rules give both:
//!
//! - **The script never writes the repository.** A plain `git status` refreshes the stat
//!   information in `.git/index` and rewrites it when timestamps moved (after a `touch`, a
//!   checkout, a copy); every git command here runs with `--no-optional-locks`
//!   (`GIT_OPTIONAL_LOCKS=0`), which reads the index without refreshing it.
//! - **It reruns on what changes its answer, not on the index file.** The index is
//!   rewritten by any `git status` the user runs, with no change to the revision or to any
//!   file, so it is not watched. The revision changes only when HEAD, the branch it names,
//!   `packed-refs` or HEAD's reflog (`logs/HEAD`, appended by every commit, checkout and
//!   reset) change; the dirty state only when the content of a file the binary is built
//!   from changes, and those are the workspace's `Cargo.toml` and `Cargo.lock` and the
//!   manifests and sources of the crates murmur is built from ([`BUILT_FROM`]), which are
//!   watched (cargo compares their modification times, as it does for the sources
//!   themselves: touching one of them recompiles anyway).
//!
//! So `-dirty` says that the binary's own sources differ from the commit: an edited
//! README, scenario or test does not make a binary dirty, because it is not part of it.
//! (A file only staged with `git add`, with no other change, is not seen until the next
//! edit or commit: staging changes the index alone.)
//!
//! Check by hand: `cargo build -p murmur-launcher`, `touch README.md`, `git status`,
//! `cargo build -p murmur-launcher -v`: every unit is `Fresh`. `.ci/fresh-build` checks
//! the same.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What the `murmur` binary is built from, relative to the workspace root: the workspace
/// manifest and lockfile, and the manifest and sources of each crate `murmur-launcher`
/// depends on by path (add a crate here when the launcher gains one). Their tests,
/// benches and examples are not part of the binary.
const BUILT_FROM: [&str; 11] = [
    "Cargo.toml",
    "Cargo.lock",
    "common/Cargo.toml",
    "common/src",
    "plant/Cargo.toml",
    "plant/src",
    "controller/Cargo.toml",
    "controller/src",
    "launcher/Cargo.toml",
    "launcher/src",
    "launcher/build.rs",
];

/// `git -C dir --no-optional-locks ARGS`, its trimmed standard output if it succeeded.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .arg("--no-optional-locks")
        .env("GIT_OPTIONAL_LOCKS", "0")
        .args(args)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8(out.stdout).ok()?.trim().to_string())
}

/// The absolute path of `path` inside the git directory (worktree-aware: HEAD and its
/// reflog are the worktree's, refs and `packed-refs` the common directory's).
fn git_path(dir: &Path, path: &str) -> Option<PathBuf> {
    git(
        dir,
        &["rev-parse", "--path-format=absolute", "--git-path", path],
    )
    .map(PathBuf::from)
}

fn main() {
    let Some(manifest) = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from) else {
        println!("cargo:rustc-env=MURMUR_GIT_REVISION=unknown");
        return;
    };
    let root = manifest.parent().unwrap_or(&manifest).to_path_buf();
    let revision = match git(&root, &["rev-parse", "HEAD"]) {
        Some(rev) if !rev.is_empty() => {
            let mut args = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            args.extend(BUILT_FROM);
            let dirty = git(&root, &args).is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{rev}-dirty")
            } else {
                rev
            }
        }
        _ => "unknown".to_string(),
    };
    println!("cargo:rustc-env=MURMUR_GIT_REVISION={revision}");

    // What changes the revision. Only paths that exist: cargo reruns a build script on
    // every build while a path it watches is missing.
    let mut watch: Vec<PathBuf> = ["HEAD", "logs/HEAD", "packed-refs"]
        .iter()
        .filter_map(|p| git_path(&root, p))
        .collect();
    if let Some(head_ref) = git(&root, &["symbolic-ref", "-q", "HEAD"]) {
        watch.extend(git_path(&root, &head_ref));
    }
    // What changes the dirty state: the content the binary is built from.
    watch.extend(BUILT_FROM.iter().map(|p| root.join(p)));
    for p in watch.iter().filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
}

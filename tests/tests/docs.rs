//! Docs that cannot rot: the front page and the manual (`README.md`, `docs/**/*.md`) are
//! checked here, with no network.
//!
//! 1. Every relative link and `#anchor` resolves: the file exists, and an anchor into a
//!    Markdown file is one of its headings' GitHub slugs ([`slug`]).
//! 2. Every heading of the old front page (`docs/.old-readme-sections`, generated with
//!    `git show 915c63f:README.md`) is a heading of `docs/README.md` or of a page it links to.
//! 3. Every shell block (a fence marked `sh`, `bash` or `shell`) is run with `bash`
//!    (`set -eo pipefail`) in a scratch folder holding symlinks to `scenarios/` and `docs/`,
//!    one folder per page (a page's blocks run in order, as a reader would run them).
//!    `murmur`, `murmur-plant` and `murmur-controller`, on the `PATH` and as
//!    `./target/release/…`, are this build's binaries ([`bin_dir`]). `cargo build …` in a
//!    block does nothing (the binaries are built) and `cargo test --workspace` is the
//!    command running this check; any other `cargo` command fails the block. The comment
//!    line right before a block may say:
//!    - `<!-- docs-check: scale: ARGS (why) -->`: run it with `ARGS` added to every
//!      `murmur run`, `collect`, `bandwidth`, `sweep` (not `sweep merge`), `frontier` and
//!      `bench`, and to both nodes (for commands that run for minutes);
//!    - `<!-- docs-check: expect: TEXT | TEXT… (why) -->`: run it as written, and each
//!      `TEXT` must be in its output (the figures a page quotes from that output);
//!    - `<!-- docs-check: skip: why -->`: do not run it.
//!
//!    A marker without a reason is an error. The files whose owners keep them as their
//!    studies wrote them are exempt as a whole, with the reason in [`EXEMPT`].
//!
//! `MURMUR_DOCS_ONLY=PART` runs only the blocks of the files whose path contains `PART`
//! (for working on one page); CI sets nothing and runs them all.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_tests::{bin_dir, workspace_root, TempDir};
use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Component, Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Files whose shell blocks are not run, and why (their contents are kept as their owners
/// wrote them; a marker there would be an edit of that content).
const EXEMPT: &[(&str, &str)] = &[
    (
        "docs/acoustic-design.md",
        "the design study's harness, `cargo run --release --example acoustic_design -- --study`: \
         a second release build and about 12 min",
    ),
    (
        "docs/roa.md",
        "4,000 runs of 60 s (222 s in release) after a release build; \
         launcher/tests/sweep_*.rs test `--sample`, `--x`/`--y` and the scatter",
    ),
    (
        "docs/slurm.md",
        "Slurm batch scripts for a cluster; launcher/tests/sweep_shard.rs tests that merged \
         shards equal the unsharded sweep",
    ),
];

/// Pages another branch is writing, linked before they exist: a link to one of them passes
/// while the file is missing (saying so), and is checked like any other once it exists.
/// Remove an entry when its page has been merged.
const PENDING: &[(&str, &str)] = &[];

/// The longest one block may run before it is killed and reported.
const BLOCK_TIMEOUT: Duration = Duration::from_secs(900);

// ---------------------------------------------------------------------------------------
// Markdown, as much of it as the checks need

/// A fenced code block.
#[derive(Debug, Clone)]
struct Block {
    /// 1-based line of the opening fence.
    line: usize,
    /// The info string's first word (`sh`, `toml`, …; empty if none).
    lang: String,
    /// The lines between the fences.
    body: String,
    /// The last non-empty line before the fence, if it is an HTML comment.
    comment: Option<String>,
}

/// What the checks need of one Markdown file.
#[derive(Debug, Default)]
struct Doc {
    /// Heading texts, in order.
    headings: Vec<String>,
    /// The anchors GitHub makes for them, plus explicit `<a id=…>` / `<a name=…>` anchors.
    anchors: BTreeSet<String>,
    /// `(line, target)` of every link and image outside code.
    links: Vec<(usize, String)>,
    /// Every fenced code block.
    blocks: Vec<Block>,
}

/// GitHub's anchor for a heading: lower-cased, everything but letters, digits, `_`, `-`
/// and spaces dropped, spaces made `-` (repeats get `-1`, `-2`, … in [`parse`]).
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The text with inline code spans (`` `…` ``) removed.
fn strip_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(i) = rest.find('`') {
        out.push_str(&rest[..i]);
        let ticks = rest[i..].chars().take_while(|&c| c == '`').count();
        let fence = "`".repeat(ticks);
        let after = &rest[i + ticks..];
        match after.find(&fence) {
            Some(j) => rest = &after[j + ticks..],
            None => {
                out.push_str(&rest[i..]);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// A heading's text as GitHub renders it for the slug: links reduced to their text, and
/// emphasis and code markers left in (the slug drops them as punctuation).
fn heading_text(raw: &str) -> String {
    let mut s = String::new();
    let mut rest = raw.trim().trim_end_matches('#').trim_end();
    // [text](target) -> text
    while let Some(i) = rest.find('[') {
        s.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        match after
            .find("](")
            .and_then(|j| after[j..].find(')').map(|k| (j, j + k)))
        {
            Some((j, k)) => {
                s.push_str(&after[..j]);
                rest = &after[k + 1..];
            }
            None => {
                s.push('[');
                rest = after;
            }
        }
    }
    s.push_str(rest);
    s
}

/// Parse a Markdown file.
fn parse(text: &str) -> Doc {
    let mut doc = Doc::default();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut fence: Option<(String, Block)> = None;
    let mut last_nonempty: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some((marker, block)) = fence.as_mut() {
            if trimmed.starts_with(marker.as_str()) && trimmed.trim_end() == marker.as_str() {
                doc.blocks.push(block.clone());
                fence = None;
                last_nonempty = None;
            } else {
                block.body.push_str(line);
                block.body.push('\n');
            }
            continue;
        }
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            let ch = trimmed.chars().next().unwrap_or('`');
            let n = trimmed.chars().take_while(|&c| c == ch).count();
            let marker: String = std::iter::repeat_n(ch, n).collect();
            let lang = trimmed[n..]
                .split(|c: char| c.is_whitespace() || c == ',' || c == '{')
                .next()
                .unwrap_or("")
                .to_string();
            let comment = last_nonempty
                .as_ref()
                .filter(|l| l.trim_start().starts_with("<!--"))
                .cloned();
            fence = Some((
                marker,
                Block {
                    line: i + 1,
                    lang,
                    body: String::new(),
                    comment,
                },
            ));
            continue;
        }
        if !line.trim().is_empty() {
            last_nonempty = Some(line.to_string());
        }
        let hashes = trimmed.chars().take_while(|&c| c == '#').count();
        if (1..=6).contains(&hashes) && line.starts_with('#') && trimmed[hashes..].starts_with(' ')
        {
            let text = heading_text(&trimmed[hashes..]);
            let base = slug(&text);
            let n = seen.entry(base.clone()).or_insert(0);
            let anchor = if *n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            };
            *n += 1;
            doc.anchors.insert(anchor);
            doc.headings.push(text.trim().to_string());
        }
        let plain = strip_code_spans(line);
        for key in ["<a id=\"", "<a name=\""] {
            let mut rest = plain.as_str();
            while let Some(j) = rest.find(key) {
                let after = &rest[j + key.len()..];
                if let Some(k) = after.find('"') {
                    doc.anchors.insert(after[..k].to_string());
                }
                rest = after;
            }
        }
        let mut rest = plain.as_str();
        while let Some(j) = rest.find("](") {
            let after = &rest[j + 2..];
            // `\]` is an escaped bracket, not the end of a link's text.
            if rest[..j].ends_with('\\') {
                rest = after;
                continue;
            }
            let end = after.find([')', ' ']).unwrap_or(after.len());
            let target = after[..end].trim_matches(|c| c == '<' || c == '>');
            if !target.is_empty() {
                doc.links.push((i + 1, target.to_string()));
            }
            rest = &after[end..];
        }
    }
    doc
}

/// `README.md` and every `docs/**/*.md`, as paths relative to the root.
fn doc_files(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = fs::read_dir(dir).unwrap().flatten().collect();
        entries.sort_by_key(|e| e.path());
        for e in entries {
            let p = e.path();
            if p.is_dir() {
                walk(&p, root, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut files = vec![PathBuf::from("README.md")];
    walk(&root.join("docs"), root, &mut files);
    files
}

/// `base/rel` with `.` and `..` resolved lexically (links are resolved that way); a path
/// above `base`'s root keeps its leading `..`.
fn join_lexically(base: &Path, rel: &str) -> PathBuf {
    let joined = base.join(rel);
    let mut parts: Vec<Component> = Vec::new();
    for c in joined.components() {
        match c {
            Component::ParentDir => match parts.last() {
                Some(Component::Normal(_)) => {
                    parts.pop();
                }
                _ => parts.push(c),
            },
            Component::CurDir => {}
            other => parts.push(other),
        }
    }
    parts.iter().collect()
}

/// `docs[p]`, parsed from `root/p` on first use; `None` if the file cannot be read.
fn load<'a>(docs: &'a mut BTreeMap<PathBuf, Doc>, root: &Path, p: &Path) -> Option<&'a Doc> {
    if !docs.contains_key(p) {
        let text = fs::read_to_string(root.join(p)).ok()?;
        docs.insert(p.to_path_buf(), parse(&text));
    }
    docs.get(p)
}

/// Every broken link of the files `files` (relative to `root`), as `file:line: why`.
fn broken_links(root: &Path, files: &[PathBuf]) -> Vec<String> {
    let mut docs: BTreeMap<PathBuf, Doc> = BTreeMap::new();
    let mut bad = Vec::new();
    for f in files {
        let Some(doc) = load(&mut docs, root, f) else {
            bad.push(format!("{}: cannot be read", f.display()));
            continue;
        };
        let links = doc.links.clone();
        for (line, target) in links {
            if target.contains("://") || target.starts_with("mailto:") {
                continue; // not checked: no network
            }
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let dest = if path.is_empty() {
                f.clone()
            } else {
                join_lexically(f.parent().unwrap_or(Path::new("")), path)
            };
            let at = format!("{}:{line}: {target}", f.display());
            if dest.components().next() == Some(Component::ParentDir) || dest.has_root() {
                bad.push(format!("{at}: leaves the repository"));
                continue;
            }
            if !root.join(&dest).exists() {
                if let Some((_, why)) = PENDING.iter().find(|(p, _)| Path::new(p) == dest) {
                    println!("{at}: pending, not checked: {why}");
                    continue;
                }
                bad.push(format!("{at}: no file {}", dest.display()));
                continue;
            }
            if let Some(a) = anchor {
                if dest.extension().is_some_and(|x| x == "md") {
                    let found = load(&mut docs, root, &dest).is_some_and(|d| d.anchors.contains(a));
                    if !found {
                        bad.push(format!(
                            "{at}: no heading with anchor #{a} in {}",
                            dest.display()
                        ));
                    }
                }
            }
        }
    }
    bad
}

#[test]
fn slugs_follow_github() {
    assert_eq!(slug("A run's folder"), "a-runs-folder");
    assert_eq!(
        slug("One modem pair: the shared medium, sensor rules, energy"),
        "one-modem-pair-the-shared-medium-sensor-rules-energy"
    );
    assert_eq!(slug("Live, while it runs"), "live-while-it-runs");
    assert_eq!(
        slug("`murmur run` --out out/paper"),
        "murmur-run---out-outpaper"
    );
    assert_eq!(slug("Issue 8 × études_2"), "issue-8--études_2");
    let doc = parse("# T\n## Same\n## Same\n```sh\n# not a heading\n```\n");
    assert_eq!(doc.headings, ["T", "Same", "Same"]);
    assert!(doc.anchors.contains("same") && doc.anchors.contains("same-1"));
    assert!(!doc.anchors.contains("not-a-heading"));
}

#[test]
fn the_link_checker_finds_a_missing_file_and_a_missing_anchor() {
    let tmp = TempDir::new("docs-links");
    fs::create_dir_all(tmp.path().join("docs")).unwrap();
    fs::write(
        tmp.path().join("README.md"),
        "# Top\n[ok](docs/a.md#part-two) [gone](docs/none.md) [bad](docs/a.md#part-3)\n\
         `[in code](docs/none.md)` [web](https://example.invalid/x) [self](#top) \\[v\\](0)\n",
    )
    .unwrap();
    fs::write(
        tmp.path().join("docs/a.md"),
        "# A\n## Part two\n[up](../README.md#nope)\n",
    )
    .unwrap();
    let files = [PathBuf::from("README.md"), PathBuf::from("docs/a.md")];
    let bad = broken_links(tmp.path(), &files);
    assert_eq!(bad.len(), 3, "{bad:#?}");
    assert!(bad[0].contains("docs/none.md") && bad[0].contains("no file"));
    assert!(bad[1].contains("#part-3"));
    assert!(bad[2].starts_with("docs/a.md:3:") && bad[2].contains("#nope"));
}

#[test]
fn every_relative_link_and_anchor_in_the_docs_resolves() {
    let root = workspace_root();
    let files = doc_files(&root);
    assert!(files.len() > 10, "found only {files:?}");
    let bad = broken_links(&root, &files);
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

#[test]
fn every_section_of_the_old_readme_is_findable_from_the_index() {
    let root = workspace_root();
    let index = PathBuf::from("docs/README.md");
    let list = fs::read_to_string(root.join("docs/.old-readme-sections")).unwrap();
    let old: Vec<&str> = list
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    assert!(
        old.len() >= 20,
        "docs/.old-readme-sections has only {old:?}"
    );
    let idx = parse(&fs::read_to_string(root.join(&index)).unwrap());
    let mut pages = BTreeSet::from([index.clone()]);
    for (_, target) in &idx.links {
        let path = target.split('#').next().unwrap_or("");
        if !path.is_empty() && path.ends_with(".md") && !target.contains("://") {
            pages.insert(join_lexically(Path::new("docs"), path));
        }
    }
    let mut where_: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for p in &pages {
        let Ok(text) = fs::read_to_string(root.join(p)) else {
            continue; // a missing page is the link test's failure
        };
        for h in parse(&text).headings {
            where_.entry(h).or_default().push(p.display().to_string());
        }
    }
    let missing: Vec<&&str> = old.iter().filter(|h| !where_.contains_key(**h)).collect();
    assert!(
        missing.is_empty(),
        "old README sections that are no heading of docs/README.md or a page it links to \
         ({} pages): {missing:?}",
        pages.len()
    );
}

// ---------------------------------------------------------------------------------------
// Shell blocks

/// What to do with one shell block.
#[derive(Debug, PartialEq)]
enum Plan {
    /// Run it as written.
    Run,
    /// Run it with these arguments added to murmur's long commands.
    Scale(String),
    /// Run it as written; each of these must be in its output.
    Expect(Vec<String>),
    /// Do not run it, for this reason.
    Skip(String),
}

/// The plan for a block from the comment before it; an error for a malformed marker.
fn plan(comment: Option<&str>) -> Result<Plan, String> {
    let Some(c) = comment else {
        return Ok(Plan::Run);
    };
    let inner = c
        .trim()
        .trim_start_matches("<!--")
        .trim_end_matches("-->")
        .trim();
    let Some(rest) = inner.strip_prefix("docs-check:") else {
        return Ok(Plan::Run); // another comment
    };
    let rest = rest.trim();
    if let Some(why) = rest.strip_prefix("skip:") {
        let why = why.trim();
        if why.is_empty() {
            return Err(format!("`{c}`: a skip needs its reason"));
        }
        return Ok(Plan::Skip(why.to_string()));
    }
    for (key, what) in [("scale:", "ARGS"), ("expect:", "TEXT | TEXT…")] {
        let Some(s) = rest.strip_prefix(key) else {
            continue;
        };
        let (args, why) = s.rsplit_once(" (").unwrap_or((s, ""));
        let why = why.trim().trim_end_matches(')').trim();
        if args.trim().is_empty() || why.is_empty() {
            return Err(format!("`{c}`: write `{key} {what} (why)`"));
        }
        return Ok(if key == "scale:" {
            Plan::Scale(args.trim().to_string())
        } else {
            Plan::Expect(args.split(" | ").map(|t| t.trim().to_string()).collect())
        });
    }
    Err(format!(
        "`{c}`: a docs-check marker is `skip: why`, `scale: ARGS (why)` or \
         `expect: TEXT | TEXT… (why)`"
    ))
}

fn is_shell(lang: &str) -> bool {
    matches!(lang, "sh" | "bash" | "shell")
}

#[test]
fn markers_parse_and_need_a_reason() {
    assert_eq!(plan(None), Ok(Plan::Run));
    assert_eq!(plan(Some("<!-- a note -->")), Ok(Plan::Run));
    assert_eq!(
        plan(Some("<!-- docs-check: skip: two hosts -->")),
        Ok(Plan::Skip("two hosts".into()))
    );
    assert_eq!(
        plan(Some(
            "<!-- docs-check: scale: --set time.horizon_s=1 (minutes in debug) -->"
        )),
        Ok(Plan::Scale("--set time.horizon_s=1".into()))
    );
    assert_eq!(
        plan(Some(
            "<!-- docs-check: expect: MSE s1 (t >= 10 s) | 1811 / 12000 (the page's table) -->"
        )),
        Ok(Plan::Expect(vec![
            "MSE s1 (t >= 10 s)".into(),
            "1811 / 12000".into()
        ]))
    );
    assert!(plan(Some("<!-- docs-check: expect: (why) -->")).is_err());
    assert!(plan(Some("<!-- docs-check: skip: -->")).is_err());
    assert!(plan(Some("<!-- docs-check: scale: --set a=1 -->")).is_err());
    assert!(plan(Some("<!-- docs-check: later -->")).is_err());
}

/// The scratch folder of one page: `scenarios` and `docs` linked from the repository,
/// `target/release/` holding wrappers of this build's binaries (adding the scale's
/// arguments from `$DOCS_CHECK_SCALE`) and a `cargo` that does what the module doc says.
fn scratch(root: &Path, bins: &Path, tag: &str) -> TempDir {
    use std::os::unix::fs::{symlink, PermissionsExt};
    let tmp = TempDir::new(tag);
    for d in ["scenarios", "docs"] {
        symlink(root.join(d), tmp.path().join(d)).unwrap();
    }
    let rel = tmp.sub("target/release");
    let write = |name: &str, text: String| {
        let p = rel.join(name);
        fs::write(&p, text).unwrap();
        fs::set_permissions(&p, fs::Permissions::from_mode(0o755)).unwrap();
    };
    write(
        "murmur",
        format!(
            "#!/bin/sh\n# docs check: this build's murmur, with $DOCS_CHECK_SCALE on long commands\n\
             real='{}'\n\
             case \"$1\" in\n\
             sweep) [ \"$2\" = merge ] && exec \"$real\" \"$@\"; exec \"$real\" \"$@\" $DOCS_CHECK_SCALE ;;\n\
             run|collect|bandwidth|frontier|bench) exec \"$real\" \"$@\" $DOCS_CHECK_SCALE ;;\n\
             *) exec \"$real\" \"$@\" ;;\n\
             esac\n",
            bins.join("murmur").display()
        ),
    );
    for node in ["murmur-plant", "murmur-controller"] {
        write(
            node,
            format!(
                "#!/bin/sh\nexec '{}' \"$@\" $DOCS_CHECK_SCALE\n",
                bins.join(node).display()
            ),
        );
    }
    write(
        "cargo",
        "#!/bin/sh\n\
         case \"$*\" in\n\
         build*) echo \"docs check: 'cargo $*' not run: the binaries are this test build's\" ;;\n\
         'test --workspace'*) echo \"docs check: 'cargo $*' is the command running this check\" ;;\n\
         *) echo \"docs check: 'cargo $*' in a shell block: mark the block (docs/README.md)\" >&2; exit 1 ;;\n\
         esac\n"
            .to_string(),
    );
    tmp
}

/// Run `script` with bash in `dir`: its time and output, or `Err` with the output's tail if
/// it fails or times out.
fn run_block(dir: &Path, script: &str, scale: &str) -> Result<(Duration, String), String> {
    use std::os::unix::process::CommandExt;
    let path = std::env::var("PATH").unwrap_or_default();
    let bin = dir.join("target/release");
    let out = dir.join("block.out");
    let log = fs::File::create(&out).unwrap();
    let start = Instant::now();
    let mut child = Command::new("bash")
        .arg("-c")
        .arg(format!("set -eo pipefail\n{script}"))
        .current_dir(dir)
        .env("PATH", format!("{}:{path}", bin.display()))
        .env("DOCS_CHECK_SCALE", scale)
        .stdin(Stdio::null())
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .process_group(0)
        .spawn()
        .map_err(|e| format!("starting bash: {e}"))?;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if start.elapsed() > BLOCK_TIMEOUT {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .status();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = fs::read_to_string(&out).unwrap_or_default();
    let tail: Vec<&str> = text.lines().rev().take(25).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    match status {
        Some(st) if st.success() => Ok((start.elapsed(), text)),
        Some(st) => Err(format!("{st}; output's tail:\n{}", tail.join("\n"))),
        None => Err(format!(
            "timed out after {BLOCK_TIMEOUT:?}; output's tail:\n{}",
            tail.join("\n")
        )),
    }
}

#[test]
fn a_failing_block_is_reported_with_its_output() {
    if Command::new("bash").arg("-c").arg("true").status().is_err() {
        println!("skipped: no bash on this machine");
        return;
    }
    let tmp = TempDir::new("docs-fail");
    let err = run_block(tmp.path(), "echo before\nfalse\necho after", "").unwrap_err();
    assert!(err.contains("before") && !err.contains("after"), "{err}");
    let (_, out) = run_block(tmp.path(), "echo fine | cat", "").unwrap();
    assert_eq!(out, "fine\n");
    assert!(
        run_block(tmp.path(), "false | cat", "").is_err(),
        "pipefail"
    );
}

#[test]
fn every_shell_block_in_the_docs_runs_or_says_why_not() {
    let root = workspace_root();
    if Command::new("bash").arg("-c").arg("true").status().is_err() {
        println!("skipped: the docs' shell blocks need bash, and this machine has none");
        return;
    }
    let bins = bin_dir();
    for b in ["murmur", "murmur-plant", "murmur-controller"] {
        murmur_tests::bin(b); // panics, saying how to build them, if absent or stale
    }
    let only = std::env::var("MURMUR_DOCS_ONLY").unwrap_or_default();
    let mut failures = Vec::new();
    let (mut ran, mut skipped) = (0, 0);
    for f in doc_files(&root) {
        let name = f.display().to_string();
        let doc = parse(&fs::read_to_string(root.join(&f)).unwrap());
        let shells: Vec<&Block> = doc.blocks.iter().filter(|b| is_shell(&b.lang)).collect();
        if shells.is_empty() {
            continue;
        }
        if let Some((_, why)) = EXEMPT.iter().find(|(p, _)| *p == name) {
            println!("{name}: {} shell block(s) not run: {why}", shells.len());
            skipped += shells.len();
            continue;
        }
        let mut dir: Option<TempDir> = None;
        for b in shells {
            let at = format!("{name}:{}", b.line);
            let plan = match plan(b.comment.as_deref()) {
                Ok(p) => p,
                Err(e) => {
                    failures.push(format!("{at}: {e}"));
                    continue;
                }
            };
            let (scale, expect) = match plan {
                Plan::Skip(why) => {
                    println!("{at}: not run: {why}");
                    skipped += 1;
                    continue;
                }
                Plan::Scale(args) => (args, vec![]),
                Plan::Expect(texts) => (String::new(), texts),
                Plan::Run => (String::new(), vec![]),
            };
            if !only.is_empty() && !name.contains(&only) {
                continue;
            }
            let d = dir.get_or_insert_with(|| {
                let tag: String = name
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
                    .collect();
                scratch(&root, &bins, &format!("docs-{tag}"))
            });
            match run_block(d.path(), &b.body, &scale) {
                Ok((t, output)) => {
                    ran += 1;
                    let absent: Vec<&String> = expect
                        .iter()
                        .filter(|e| !output.contains(e.as_str()))
                        .collect();
                    if !absent.is_empty() {
                        failures.push(format!(
                            "{at}: the output lacks {absent:?}, which the page quotes\n\
                             --- the output:\n{output}"
                        ));
                    }
                    let how = if scale.is_empty() {
                        String::new()
                    } else {
                        format!(" with {scale}")
                    };
                    println!("{at}: ran{how} in {:.1} s", t.as_secs_f64());
                }
                Err(e) => failures.push(format!("{at}: {e}\n--- the block:\n{}", b.body)),
            }
        }
    }
    println!("{ran} shell block(s) ran, {skipped} not run (reasons above)");
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

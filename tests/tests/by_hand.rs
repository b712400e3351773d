//! The README's by-hand recipe: start `murmur-plant` (listening) and `murmur-controller`
//! (connecting) as two separate commands, then `murmur collect` their folder. The result
//! equals the in-process run of the same scenario; `collect` refuses another scenario than
//! the nodes ran, and names missing files.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_common::keys::Role;
use murmur_tests::*;
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

/// `murmur collect DIR -c CFG EXTRA…`.
fn collect(dir: &Path, cfg: &Path, extra: &[&str]) -> Output {
    Command::new(bin("murmur"))
        .arg("collect")
        .arg(dir)
        .arg("-c")
        .arg(cfg)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn nodes_started_by_hand_then_collected_equal_the_in_process_run() {
    let tmp = TempDir::new("by-hand");
    let mut s = lossy_scenario();
    s.time.horizon_s = 5.0;
    s.time.steady_state_from_s = 1.0;
    s.validate().unwrap();
    let want = in_process_files(&s, &tmp.sub("in-process"));
    let cfg = write_scenario(tmp.path(), "short.toml", &s);

    let out = tmp.sub("by-hand");
    let port = free_port();
    let plant = NodeArgs {
        config: cfg.clone(),
        listen: vec![endpoint(port)],
        connect: vec![],
        run_id: run_id("hand"),
        out: out.clone(),
        extra: vec![],
    };
    let ctl = NodeArgs {
        listen: vec![],
        connect: vec![endpoint(port)],
        ..plant.clone()
    };
    let mut procs = [plant.spawn(Role::Plant), ctl.spawn(Role::Controller)];
    for p in procs.iter_mut() {
        let st = p.wait(RUN_TIMEOUT);
        assert!(st.success(), "a node failed ({st}):\n{}", p.log_tail(30));
    }

    let o = collect(&out, &cfg, &["--no-plot"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "murmur collect failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("status complete"), "{stdout}");
    assert!(stdout.contains("bytes handed to Zenoh"), "{stdout}");
    assert_same_run("collected by hand", &read_run_files(&out), &want);

    // Collecting with another scenario than the nodes ran (here another seed) is refused.
    let o = collect(&out, &cfg, &["--seed", "99", "--no-plot"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("plant.json") && e.contains("another scenario"),
        "{e}"
    );

    // A folder without the node outputs is named in the error.
    let empty = tmp.sub("empty");
    let o = collect(&empty, &cfg, &[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("plant.csv"), "{e}");
}

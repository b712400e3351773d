//! The paper scenario in one process: the claims of Section 4 that must hold.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

use murmur_launcher::{inprocess, output};
use murmur_tests::paper_scenario;

#[test]
fn paper_scenario_funnel_holds_events_in_range_and_all_finite() {
    let s = paper_scenario();
    let run = inprocess::run(&s).expect("run starts");
    let sum = &run.summary;
    assert_eq!(
        sum.samples, 12_000,
        "the whole 60 s at 5 ms: {:?}",
        sum.status_detail
    );
    assert!(sum.funnel_held, "funnel left: {:?}", sum.violation);
    // Every sample strictly inside its bounds, on all three axes.
    for row in &run.trace {
        for (s_i, lo, hi) in [
            (row.s1, row.lower1, row.upper1),
            (row.s2, row.lower2, row.upper2),
            (row.s3, row.lower3, row.upper3),
        ] {
            assert!(
                lo < s_i && s_i < hi,
                "t={} s={s_i} not in ({lo}, {hi})",
                row.t_s
            );
        }
    }
    let ratio = sum.event_ratio;
    assert!((0.05..=0.40).contains(&ratio), "event ratio {ratio}");
    assert_eq!(
        sum.events,
        run.trace.iter().filter(|r| r.event == 1).count() as u64
    );
    // No Zeno: inter-event times are at least one sample.
    assert!(sum.min_inter_event_s.expect("events") >= 0.005 - 1e-12);
    // All values finite.
    let mut buf = Vec::new();
    {
        let mut w = csv::Writer::from_writer(&mut buf);
        for r in &run.trace {
            w.serialize(r).expect("row");
        }
    }
    let text = String::from_utf8(buf).expect("utf8");
    for field in text.lines().skip(1).flat_map(|l| l.split(',')) {
        let v: f64 = field.parse().expect("numeric");
        assert!(v.is_finite(), "non-finite value in trace");
    }
    assert!(sum
        .mse
        .iter()
        .all(|m| m.is_some_and(|m| m.is_finite() && m > 0.0)));
}

#[test]
fn two_runs_give_byte_identical_traces() {
    let s = paper_scenario();
    let dir = std::env::temp_dir().join(format!("murmur-det-{}", std::process::id()));
    let mut bytes = Vec::new();
    for k in 0..2 {
        let run = inprocess::run(&s).expect("run");
        let d = dir.join(format!("run{k}"));
        output::write_run(&d, &s, &run).expect("write");
        bytes.push((
            std::fs::read(d.join("trace.csv")).expect("trace"),
            std::fs::read(d.join("summary.json")).expect("summary"),
        ));
    }
    assert!(bytes[0].0.len() > 1_000_000, "trace too small");
    assert!(bytes[0] == bytes[1], "traces differ between two runs");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn leaving_the_funnel_stops_the_run_with_axis_and_time() {
    let mut s = paper_scenario();
    // A funnel far too tight for this vehicle: μ3 collapses to 1 cm within a second.
    s.controller.performance.mu_inf = [2.0, 1.0, 0.01];
    s.controller.performance.g = [1.1, 1.05, 8.0];
    s.validate().expect("still a valid scenario");
    let run = inprocess::run(&s).expect("run");
    let sum = &run.summary;
    assert!(!sum.funnel_held);
    let v = sum.violation.clone().expect("violation recorded");
    assert!(v.t < 60.0 && (1..=3).contains(&v.axis));
    assert_eq!(sum.samples as usize, run.trace.len());
    assert!(run.trace.len() < 12_000, "the run stops at the violation");
    assert!(run
        .trace
        .iter()
        .all(|r| r.s1.is_finite() && r.s2.is_finite() && r.s3.is_finite()));
}

//! The modems' geometry in real runs of the `murmur` binary: each message's range in
//! `links.csv` is the distance computed from the vehicle's positions in `trace.csv`, a path
//! that leaves the range the TDMA slots were sized for is warned about before the run and
//! counted as slot overruns, and the physical layer's losses grow with the station's range.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use std::path::Path;
use std::process::Output;
use support::{murmur_bin, repo, Csv};

/// `murmur run --in-process SCENARIO -o OUT --no-plot --no-mcap --set …`.
fn run(scenario: &str, out: &Path, sets: &[&str]) -> Output {
    let scenario = repo(scenario);
    let mut args = vec![
        "run",
        "--in-process",
        &scenario,
        "-o",
        out.to_str().unwrap(),
        "--no-plot",
        "--no-mcap",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    murmur_bin(&args)
}

#[test]
fn the_range_of_every_message_is_the_distance_in_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        "scenarios/acoustic-range.toml",
        dir.path(),
        &["time.horizon_s=30.0"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let trace = Csv::read(&dir.path().join("trace.csv"));
    let (t, x, y, z) = (
        trace.col("t_s"),
        trace.col("x"),
        trace.col("y"),
        trace.col("z"),
    );
    let f = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
    let track: Vec<(f64, [f64; 3])> = trace
        .rows
        .iter()
        .map(|r| (f(r, t), [f(r, x), f(r, y), f(r, z)]))
        .collect();
    // The vehicle at time `s`, linearly between the two samples around it.
    let at = |s: f64| -> [f64; 3] {
        let k = track
            .partition_point(|(ts, _)| *ts <= s)
            .clamp(1, track.len() - 1);
        let ((t0, p0), (t1, p1)) = (track[k - 1], track[k]);
        let w = ((s - t0) / (t1 - t0)).clamp(0.0, 1.0);
        [0, 1, 2].map(|i| p0[i] + w * (p1[i] - p0[i]))
    };
    let station = [3000.0, 0.0, 0.0];
    let links = Csv::read(&dir.path().join("links.csv"));
    let (end, range) = (links.col("tx_end_s"), links.col("range_m"));
    let mut checked = 0;
    for r in &links.rows {
        if r[range].is_empty() || r[end].is_empty() {
            continue;
        }
        let e = f(r, end);
        if e > track.last().unwrap().0 {
            continue; // past the trace's last sample
        }
        let p = at(e);
        let d = (0..3)
            .map(|i| (p[i] - station[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        // The link model extrapolates the vehicle from a track point at or before the
        // transmission's start; over < 1 s on the helix that is millimetres.
        assert!(
            (f(r, range) - d).abs() < 0.05,
            "message {r:?}: range {} m, trace {d} m",
            f(r, range)
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} messages checked");
}

#[test]
fn a_path_beyond_the_slots_design_range_is_warned_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    // Slots sized for 600 m while the vehicle stays 970-1030 m from the buoy.
    let o = run(
        "scenarios/acoustic-1km.toml",
        dir.path(),
        &[
            "time.horizon_s=10.0",
            "time.steady_state_from_s=5.0",
            "links.sensor.propagation={ kind = \"geometry\", design_range_m = 600.0 }",
            "links.actuator.propagation={ kind = \"geometry\", design_range_m = 600.0 }",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the vehicle leaves the range the TDMA slots were sized for")
            && err.contains("links.sensor")
            && err.contains("design_range_m"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let overruns = s["links"]["sensor"]["slot_overruns"].as_u64().unwrap_or(0);
    assert!(overruns > 0, "{}", s["links"]["sensor"]);
    // A reception that outlasts its slot overlaps the receiving modem's own transmission
    // in its next slot, which it cannot hear through: deaf.
    let deaf = s["links"]["sensor"]["lost"]["deaf"].as_u64().unwrap_or(0)
        + s["links"]["actuator"]["lost"]["deaf"].as_u64().unwrap_or(0);
    assert!(deaf > 0, "{}", s["links"]);
    // The scenario as written is sized for 1 km: no warning, no overrun.
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        "scenarios/acoustic-1km.toml",
        dir.path(),
        &["time.horizon_s=10.0", "time.steady_state_from_s=5.0"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("slots were sized"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert!(s["links"]["sensor"]["slot_overruns"].is_null());
    assert!(
        s["links"]["sensor"]["path"]["sinr_db"]["min"]
            .as_f64()
            .unwrap()
            > 40.0
    );
}

#[test]
fn losses_to_the_snr_grow_with_the_station_range() {
    // The same seeds at 1 km and 6 km: nothing lost to the SNR near the buoy, losses far
    // from it (Rayleigh fading on a 7 dB mean SNR margin).
    let lost = |x: &str| -> u64 {
        let dir = tempfile::tempdir().unwrap();
        let o = run(
            "scenarios/acoustic-range.toml",
            dir.path(),
            &["time.horizon_s=40.0", &format!("station.position_m[0]={x}")],
        );
        assert!(dir.path().join("summary.json").is_file(), "{o:?}");
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        let l = &s["links"];
        l["sensor"]["lost"]["snr"].as_u64().unwrap_or(0)
            + l["actuator"]["lost"]["snr"].as_u64().unwrap_or(0)
    };
    assert_eq!(lost("1000.0"), 0);
    assert!(lost("6000.0") > 0);
}

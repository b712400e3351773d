//! `murmur budget`, run as the real binary: the WHOI PSK link budget matches
//! `shared/channel-facts.md`'s table ("Link budgets from these formulas", wind 1 m/s), the
//! PER only grows with range, the figure is written, and bad flags are named.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may panic

mod support;

use std::path::Path;
use support::{murmur_bin as murmur, stderr};

/// `(range_km, snr_db, per)` per row of `dir/budget.csv`, with the preset column checked.
fn read_budget(dir: &Path, preset: &str) -> Vec<(f64, f64, f64)> {
    let mut r = csv::Reader::from_path(dir.join("budget.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (p, km, snr, per) = (col("preset"), col("range_km"), col("snr_db"), col("per"));
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            assert_eq!(&rec[p], preset);
            let f = |i: usize| rec[i].parse::<f64>().unwrap();
            (f(km), f(snr), f(per))
        })
        .collect()
}

#[test]
fn whoi_psk5000_matches_the_facts_link_budget_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("budget");
    let o = murmur(&[
        "budget",
        "--preset",
        "whoi-psk5000",
        "--range-km",
        "1,3,5,8",
        "--noise-band",
        "carrier",
        "--payload-bytes",
        "256",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "stderr:\n{}", stderr(&o));
    let rows = read_budget(&out, "whoi-psk5000");
    let ranges: Vec<f64> = rows.iter().map(|r| r.0).collect();
    assert_eq!(ranges, [1.0, 3.0, 5.0, 8.0]);
    // channel-facts.md: 185 dB, 25 kHz, 5 kHz, 5000 bps, 256-byte frame, wind 1 m/s.
    for (&(km, snr, _), facts) in rows.iter().zip([67.0, 48.0, 33.0, 11.0]) {
        assert!(
            (snr - facts).abs() <= 1.0,
            "SNR at {km} km: {snr} dB, the facts say {facts} dB"
        );
    }
    let per_8km = rows[3].2;
    assert!(
        (1e-4..=5e-4).contains(&per_8km),
        "PER at 8 km: {per_8km}, the facts say 2e-4"
    );
    assert!(
        rows.windows(2).all(|w| w[0].2 <= w[1].2),
        "PER must not fall with range: {rows:?}"
    );
    let png = std::fs::metadata(out.join("link_budget.png")).unwrap();
    assert!(png.len() > 10_000, "link_budget.png is {} bytes", png.len());
}

#[test]
fn per_never_falls_with_range_for_any_preset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("budget");
    let o = murmur(&["budget", "--no-plot", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "stderr:\n{}", stderr(&o));
    assert!(
        !out.join("link_budget.png").exists(),
        "--no-plot draws nothing"
    );
    let mut r = csv::Reader::from_path(out.join("budget.csv")).unwrap();
    let mut by_preset: Vec<(String, Vec<f64>)> = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        let per: f64 = rec[7].parse().unwrap();
        match by_preset.iter_mut().find(|(p, _)| p == &rec[0]) {
            Some((_, v)) => v.push(per),
            None => by_preset.push((rec[0].to_string(), vec![per])),
        }
    }
    let names: Vec<&str> = by_preset.iter().map(|(p, _)| p.as_str()).collect();
    assert_eq!(
        names,
        [
            "whoi-fsk80",
            "whoi-psk5000",
            "nanomodem",
            "sonardyne-9000",
            "evologics-s2cr"
        ]
    );
    for (p, per) in &by_preset {
        assert_eq!(per.len(), 9, "{p}: the nine default ranges");
        assert!(per.windows(2).all(|w| w[0] <= w[1]), "{p}: {per:?}");
    }
}

#[test]
fn bad_flags_fail_naming_the_flag_and_what_it_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("budget");
    let out = out.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (&["--range-km", "1,-2"], &["--range-km", "[0, 100]", "-2"]),
        (&["--range-km", "-0.5"], &["--range-km", "[0, 100]", "-0.5"]),
        (&["--range-km", "1,x"], &["--range-km", "\"x\""]),
        (&["--wind", "-1"], &["--wind", "[0, 50]"]),
        (&["--shipping", "1.5"], &["--shipping", "[0, 1]"]),
        (
            &["--sound-speed", "343"],
            &["--sound-speed", "[1400, 1600]"],
        ),
        (
            &["--preset", "whoi-psk9000"],
            &["--preset whoi-psk9000", "whoi-psk5000", "nanomodem"],
        ),
        (
            &["--preset", "ideal"],
            &["--preset ideal", "no physical layer", "whoi-fsk80"],
        ),
        (&["--payload-bytes", "0"], &["--payload-bytes"]),
        (
            &["--noise-band", "loud"],
            &["--noise-band", "integrated", "carrier"],
        ),
    ];
    for (flags, needles) in cases {
        let mut args = vec!["budget", "--no-plot", "-o", out];
        args.extend_from_slice(flags);
        let o = murmur(&args);
        let e = stderr(&o);
        assert!(!o.status.success(), "{flags:?} must fail, stderr:\n{e}");
        for n in *needles {
            assert!(e.contains(n), "{flags:?}: stderr lacks {n:?}:\n{e}");
        }
    }
    assert!(
        !Path::new(out).join("budget.csv").exists(),
        "nothing is written on bad input"
    );
}

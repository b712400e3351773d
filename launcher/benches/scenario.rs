//! Criterion bench: the whole 60 s paper scenario in one process (target ≤ 50 ms), and the
//! 120 s `acoustic-1km` mission with the predictor (issue 8: at most 3× the paper's time).
#![allow(clippy::panic, missing_docs)] // a bench without its scenario cannot run; criterion macros are undocumented
//!
//! `cargo bench -p murmur-launcher --bench scenario`

use criterion::{criterion_group, criterion_main, Criterion};
use murmur_common::config::Scenario;
use std::hint::black_box;
use std::path::Path;

fn scenario(file: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file);
    match Scenario::from_file(&path) {
        Ok(s) => s,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

fn bench(c: &mut Criterion) {
    let s = scenario("paper.toml");
    let acoustic = scenario("acoustic-1km.toml");
    let mut g = c.benchmark_group("in_process");
    g.sample_size(20);
    g.bench_function("paper_scenario_60s", |b| {
        b.iter(|| {
            let run = murmur_launcher::inprocess::run(black_box(&s));
            black_box(run.map(|r| r.summary.events).unwrap_or(0))
        })
    });
    g.sample_size(10);
    g.bench_function("acoustic_1km_120s", |b| {
        b.iter(|| {
            let run = murmur_launcher::inprocess::run(black_box(&acoustic));
            black_box(run.map(|r| r.summary.events).unwrap_or(0))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Criterion bench: the whole 60 s paper scenario in one process (target ≤ 50 ms).
#![allow(clippy::panic, missing_docs)] // a bench without its scenario cannot run; criterion macros are undocumented
//!
//! `cargo bench -p murmur-launcher --bench scenario`

use criterion::{criterion_group, criterion_main, Criterion};
use murmur_common::config::Scenario;
use std::hint::black_box;
use std::path::Path;

fn paper() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    match Scenario::from_file(&path) {
        Ok(s) => s,
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

fn bench(c: &mut Criterion) {
    let s = paper();
    let mut g = c.benchmark_group("in_process");
    g.sample_size(20);
    g.bench_function("paper_scenario_60s", |b| {
        b.iter(|| {
            let run = murmur_launcher::inprocess::run(black_box(&s));
            black_box(run.map(|r| r.summary.events).unwrap_or(0))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

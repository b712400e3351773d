//! RK4 steps of the full REMUS 100 model per second (Throughput::Elements = steps).
//!
//! Run with `cargo bench -p murmur-plant --bench rk4`. The target is ≥ 1,000,000 steps/s.

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use murmur_common::params::VehicleParams;
use murmur_common::{Actuation, SimTime, VehicleState};
use murmur_plant::{rk4_step, Dynamics, PlantSim};
use nalgebra::{Vector3, Vector6};

/// Steps per measured iteration.
const STEPS: u64 = 1_000;

fn manoeuvre() -> (VehicleState, Actuation) {
    let x0 = VehicleState {
        eta: Vector3::new(45.0, 5.0, 5.0),
        zeta: Vector3::new(0.1, -0.1, 0.3),
        varpi: Vector6::new(1.2, 0.2, 0.15, 0.05, 0.3, -0.35),
    };
    let tau = Actuation {
        tau_x_n: 6.0,
        tau_m_nm: 2.0,
        tau_n_nm: -1.5,
    };
    (x0, tau)
}

fn bench_rk4(c: &mut Criterion) {
    let dynamics = Dynamics::new(&VehicleParams::prestero()).expect("valid parameters");
    let (x0, tau) = manoeuvre();
    let mut group = c.benchmark_group("rk4");
    group.throughput(Throughput::Elements(STEPS));

    group.bench_function("rk4_step full model, 1 ms", |b| {
        b.iter(|| {
            let mut x = black_box(x0);
            for _ in 0..STEPS {
                x = rk4_step(&dynamics, black_box(&x), black_box(&tau), 1e-3);
            }
            x
        })
    });

    group.bench_function("PlantSim::advance_to full model, 1 ms", |b| {
        b.iter(|| {
            let mut sim =
                PlantSim::new(dynamics.clone(), x0, SimTime::from_millis(1)).expect("valid step");
            sim.advance_to(SimTime::from_millis(STEPS), black_box(&tau))
                .expect("finite run");
            *sim.state()
        })
    });
    group.finish();

    c.bench_function("derivative full model", |b| {
        b.iter(|| dynamics.derivative(black_box(&x0), black_box(&tau)))
    });
}

criterion_group!(benches, bench_rk4);
criterion_main!(benches);

//! Criterion benches of the tree algorithms (`dynamics::multibody`) on the
//! library robots: one call of RNEA, CRBA, ABA, the Coriolis matrix and the
//! regressor, with a preallocated workspace (no allocation per call); and
//! the PID-SMC closed loop of the standard test on the general path
//! (`arm/run/*`: one run; `arm/batch/*`: a batch of 16 samples, each
//! `robot.mass[0]` perturbed, on a one-thread pool, so in SIMD lanes),
//! reported per simulation-step (one RK4 step of one sample: the
//! throughput is in sample-steps, set-up included).
//!
//! `cargo bench --profile ci -p pidsmc-dynamics --bench multibody`;
//! `PIDSMC_BENCH_QUICK=1` for 1 s measurements.

use std::hint::black_box;
use std::time::Duration;

use criterion::Throughput;
use criterion::{criterion_group, criterion_main, Criterion};
use dynamics::arm::{run_arm_batch, simulate_arm, ArmScenario};
use dynamics::multibody::library;
use dynamics::sweep::{BatchOptions, Overrides};
use dynamics::{ControllerSpec, SimOptions};
use nalgebra::DMatrix;

/// The closed loop's horizon, s, and step (the robots' grid step of
/// `benches/robots.py`).
const T_FINAL: f64 = 0.2;
const DT: f64 = 1e-4;
/// Samples of the batch bench.
const BATCH: usize = 16;

fn closed_loop(c: &mut Criterion) {
    let law = ControllerSpec::by_name("pid_smc").expect("a law");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    for name in ["planar_2r", "puma560", "panda"] {
        let mut sc = ArmScenario::standard(&library::by_name(name).expect("library robot"));
        sc.t_final = T_FINAL;
        sc.events.time = vec![0.1];
        let steps = (T_FINAL / DT).round() as u64;
        let mut g = c.benchmark_group(format!("arm/{name}"));
        g.throughput(Throughput::Elements(steps));
        g.bench_function("run", |b| {
            b.iter(|| {
                let mut opts = SimOptions::new(DT);
                opts.check_stability = false;
                simulate_arm(black_box(&sc), &law, &opts).expect("runs")
            })
        });
        let m0 = sc.robot.mass[0];
        let col: Vec<f64> = (0..BATCH).map(|i| m0 * (1.0 + 0.01 * i as f64)).collect();
        let ov = Overrides::new(&sc, &["robot.mass[0]".into()], vec![col], BATCH).expect("overrides");
        g.throughput(Throughput::Elements(steps * BATCH as u64));
        g.bench_function(format!("batch_{BATCH}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    run_arm_batch(
                        black_box(&sc),
                        &law,
                        &ov,
                        &BatchOptions::new(DT).with_check(false),
                    )
                })
            })
        });
        g.finish();
    }
}

fn config() -> Criterion {
    let c = Criterion::default();
    if std::env::var("PIDSMC_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0") {
        c.measurement_time(Duration::from_secs(1))
            .sample_size(10)
            .warm_up_time(Duration::from_millis(300))
    } else {
        c
    }
}

fn benches(c: &mut Criterion) {
    for name in ["planar_2r", "scara", "puma560", "panda"] {
        let model = library::by_name(name).expect("library robot");
        let n = model.dof();
        let mut ws = model.workspace();
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
        let mut out = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let mut y = DMatrix::zeros(n, 10 * n);
        let mut g = c.benchmark_group(format!("multibody/{name}"));
        g.bench_function("rnea", |b| {
            b.iter(|| model.rnea(&mut ws, black_box(&q), &qd, &qd, &mut out))
        });
        g.bench_function("crba", |b| {
            b.iter(|| model.mass_matrix(&mut ws, black_box(&q), &mut m))
        });
        g.bench_function("aba", |b| {
            b.iter(|| model.aba(&mut ws, black_box(&q), &qd, &qd, &mut out))
        });
        g.bench_function("coriolis", |b| {
            b.iter(|| model.coriolis_matrix(&mut ws, black_box(&q), &qd, &mut m))
        });
        g.bench_function("regressor", |b| {
            b.iter(|| model.regressor(&mut ws, black_box(&q), &qd, &qd, &qd, &mut y))
        });
        g.finish();
    }
}

criterion_group! {
    name = multibody;
    config = config();
    targets = benches, closed_loop
}
criterion_main!(multibody);

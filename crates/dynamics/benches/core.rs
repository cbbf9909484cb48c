//! Criterion benches of the core, through its public API only.
//!
//! Run from the repository root with `cargo bench` (the full profile), or
//! `PIDSMC_BENCH_QUICK=1 cargo bench` for the short CI profile (a smoke
//! test: they build and run): 0.5 s measurement, 10 samples, 0.2 s
//! warm-up, and shorter horizons.
//!
//! | group | what one iteration is | throughput unit |
//! |---|---|---|
//! | `derivative/<law>` | `closed_loop::Derivative::eval`: the closed-loop right-hand side one RK4 stage evaluates (time signals given) | evaluations |
//! | `standard_test/<law>` | `simulate` of the paper's standard test, 10 s at `dt = 1e-4` (quick: 1 s), step-size check on | RK4 steps |
//! | `rk4_step/<law>` | `simulate` with `t_final = dt`: one RK4 step **plus the set-up** of a run (validation, plant phases, the extra boundary evaluation), step-size check off | RK4 steps |
//! | `rk4_100_steps/<law>` | the same with `t_final = 100 dt`; `(t_100 - t_1) / 99` is the marginal cost of one step | RK4 steps |
//! | `batch_256/pid_smc_*` | `sweep::run_batch` of 256 samples of the standard test (`robot.mass[0]` in 0.8..1.2 kg), 10 s (quick: 0.1 s), on all cores and on 1 thread; step-size check off (it is `step_bound` per sample, benched below; Python's `run_batch(validate=True)` adds it) | simulation x RK4 steps |
//! | `batch_64_laws/<law>` | `sweep::run_batch` of 64 samples (`robot.mass[0]` in 0.8..1.2 kg) of the standard test under each law, 2 s (quick: 0.2 s), on 1 thread, step-size check off: the per-law cost of the batch kernel | simulation x RK4 steps |
//! | `step_bound/<law>` | `stability::step_bound` of the standard test (36 Jacobians and their eigenvalues) | bounds |

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, SamplingMode, Throughput};
use dynamics::closed_loop::{Derivative, State};
use dynamics::sweep::{run_batch, BatchOptions, Overrides};
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions};

const DT: f64 = 1e-4;
const LAWS: [&str; 4] = ["pid_smc", "ctc", "smc", "iosmc"];
const BATCH: usize = 256;

/// `PIDSMC_BENCH_QUICK=1` (any value but empty or `0`) selects the CI profile.
fn quick() -> bool {
    std::env::var("PIDSMC_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0")
}

fn config() -> Criterion {
    let c = Criterion::default();
    if quick() {
        c.measurement_time(Duration::from_millis(500))
            .sample_size(10)
            .warm_up_time(Duration::from_millis(200))
    } else {
        c
    }
}

/// Long iterations: in the full profile, 10 flat samples within `secs`.
fn long_group(group: &mut BenchmarkGroup<'_, WallTime>, secs: u64) {
    if !quick() {
        group
            .sample_size(10)
            .sampling_mode(SamplingMode::Flat)
            .measurement_time(Duration::from_secs(secs));
    }
}

fn scenario(t_final: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.t_final = t_final;
    sc
}

fn steps(t_final: f64) -> u64 {
    (t_final / DT).round() as u64
}

fn law(name: &str) -> ControllerSpec {
    ControllerSpec::by_name(name).expect("known controller")
}

fn standard_test(c: &mut Criterion) {
    let t_final = if quick() { 1.0 } else { 10.0 };
    let sc = scenario(t_final);
    let mut group = c.benchmark_group("standard_test");
    long_group(&mut group, 20);
    group.throughput(Throughput::Elements(steps(t_final)));
    for name in LAWS {
        let ctrl = law(name);
        group.bench_function(name, |b| {
            b.iter(|| simulate(black_box(&sc), &ctrl, &SimOptions::new(DT)).expect("run"))
        });
    }
    group.finish();
}

fn derivative(c: &mut Criterion) {
    let sc = Scenario::paper();
    let mut group = c.benchmark_group("derivative");
    group.throughput(Throughput::Elements(1));
    for name in LAWS {
        let ctrl = law(name);
        // At 2.5 s: every disturbance term on, before the event.
        let d = Derivative::new(&sc, &ctrl, 2.5).expect("derivative");
        let x = State::initial(&sc, &ctrl);
        group.bench_function(name, |b| b.iter(|| d.eval(black_box(&x))));
    }
    group.finish();
}

fn rk4_steps(c: &mut Criterion) {
    for (group_name, n) in [("rk4_step", 1u64), ("rk4_100_steps", 100)] {
        let sc = scenario(n as f64 * DT);
        let mut opts = SimOptions::new(DT);
        opts.check_stability = false;
        let mut group = c.benchmark_group(group_name);
        group.throughput(Throughput::Elements(n));
        for name in LAWS {
            let ctrl = law(name);
            group.bench_function(name, |b| {
                b.iter(|| simulate(black_box(&sc), &ctrl, &opts).expect("run"))
            });
        }
        group.finish();
    }
}

fn batch(c: &mut Criterion) {
    let t_final = if quick() { 0.1 } else { 10.0 };
    let sc = scenario(t_final);
    let masses: Vec<f64> = (0..BATCH)
        .map(|i| 0.8 + 0.4 * i as f64 / (BATCH - 1) as f64)
        .collect();
    let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], BATCH).expect("overrides");
    let ctrl = law("pid_smc");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let unchecked = BatchOptions::new(DT).with_check(false);
    let mut group = c.benchmark_group("batch_256");
    long_group(&mut group, 120);
    group.throughput(Throughput::Elements(BATCH as u64 * steps(t_final)));
    group.bench_function("pid_smc_all_cores", |b| {
        b.iter(|| run_batch(black_box(&sc), &ctrl, &ov, &unchecked))
    });
    group.bench_function("pid_smc_1_thread", |b| {
        b.iter(|| one.install(|| run_batch(black_box(&sc), &ctrl, &ov, &unchecked)))
    });
    group.finish();
}

/// Each law's batch on one thread (the comparison a sweep of the four
/// laws makes; issue 13: each at most 2x PID-SMC's cost per step).
fn batch_laws(c: &mut Criterion) {
    const N: usize = 64;
    let t_final = if quick() { 0.2 } else { 2.0 };
    let sc = scenario(t_final);
    let masses: Vec<f64> = (0..N).map(|i| 0.8 + 0.4 * i as f64 / (N - 1) as f64).collect();
    let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], N).expect("overrides");
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let unchecked = BatchOptions::new(DT).with_check(false);
    let mut group = c.benchmark_group("batch_64_laws");
    long_group(&mut group, 30);
    group.throughput(Throughput::Elements(N as u64 * steps(t_final)));
    for name in LAWS {
        let ctrl = law(name);
        group.bench_function(name, |b| {
            b.iter(|| one.install(|| run_batch(black_box(&sc), &ctrl, &ov, &unchecked)))
        });
    }
    group.finish();
}

fn step_bound(c: &mut Criterion) {
    let sc = Scenario::paper();
    let mut group = c.benchmark_group("step_bound");
    group.throughput(Throughput::Elements(1));
    for name in LAWS {
        let ctrl = law(name);
        group.bench_function(name, |b| {
            b.iter(|| dynamics::stability::step_bound(black_box(&sc), &ctrl))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = config();
    targets = derivative, standard_test, rk4_steps, batch, batch_laws, step_bound
}
criterion_main!(benches);

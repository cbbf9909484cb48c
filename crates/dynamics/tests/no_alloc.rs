//! No heap allocation in the RK4 loop (issue 5): a counting global
//! allocator sees the same number of allocations for a run of 30,100 steps
//! and of 35,000 steps, for every law, for a single run and for a batch, on
//! every SIMD level this CPU has (issue 13: each level is its own copy of
//! the kernels). All allocation happens in set-up (plant phases, signal
//! generators, rows).
//!
//! This file is its own test binary with one test, so no other test
//! allocates concurrently.

mod common;

use common::{allocations, assert_steps_do_not_allocate, Counting};

use dynamics::simd::{self, Level};
use dynamics::sweep::{run_batch, BatchOptions, Overrides};
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn rk4_loop_does_not_allocate() {
    let dt = 1e-4;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let levels = [Level::Baseline, Level::V3].into_iter().filter(|l| l.available());
    for (level, name) in levels.flat_map(|l| ["pid_smc", "ctc", "smc", "iosmc"].map(|n| (l, n))) {
        simd::force(level).unwrap();
        let c = ControllerSpec::by_name(name).unwrap();
        let count = |t_final: f64, measured: bool| {
            let mut sc = Scenario::paper();
            sc.t_final = t_final;
            if measured {
                sc.measurement.mode = dynamics::measurement::Mode::Measured;
                sc.measurement.noise_std = [1e-4; 3];
            }
            let mut opts = SimOptions::new(dt);
            opts.check_stability = false;
            let single = allocations(|| {
                simulate(&sc, &c, &opts).unwrap();
            });
            let masses: Vec<f64> = (0..8).map(|i| 0.8 + 0.05 * i as f64).collect();
            let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], 8).unwrap();
            let batch = allocations(|| {
                pool.install(|| run_batch(&sc, &c, &ov, &BatchOptions::new(dt).with_check(false)));
            });
            (single, batch)
        };
        for measured in [false, true] {
            // Both horizons hold every switch and the event at 3 s, so the
            // set-up is the same and only the number of steps differs.
            let what = format!("{name} on {level} (measured {measured})");
            assert_steps_do_not_allocate(&what, 3.01, 3.5, |t| count(t, measured));
        }
    }
}

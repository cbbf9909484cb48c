//! No heap allocation in the general path's RK4 loop (issue 11): a counting
//! global allocator sees the same number of allocations for a run of 400
//! steps and of 800 steps, for every law, on the Panda and the planar 2R
//! arm, for a single run and for a batch, with exact and measured
//! feedback. All allocation happens in set-up (scratch space sized once per
//! run, the rows).
//!
//! This file is its own test binary with one test, so no other test
//! allocates concurrently.

mod common;

use common::{allocations, assert_steps_do_not_allocate, Counting};

use dynamics::arm::{run_arm_batch, simulate_arm, ArmScenario};
use dynamics::multibody::library;
use dynamics::params::Params;
use dynamics::sweep::{BatchOptions, Overrides};
use dynamics::{ControllerSpec, SimOptions};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The robot's standard test with every disturbance switch and the payload
/// event inside the first 0.015 s, so two horizons past it differ only in
/// their number of steps.
fn early(robot: &str, t_final: f64, measured: bool) -> ArmScenario {
    let mut sc = ArmScenario::standard(&library::by_name(robot).unwrap());
    sc.set("disturbance.t_on", &[0.0, 0.005, 0.01]).unwrap();
    sc.set("events.time", &[0.015]).unwrap();
    sc.set("t_final", &[t_final]).unwrap();
    if measured {
        assert!(sc.set_option("measurement.mode", "measured").unwrap());
        sc.set("measurement.noise_std", &[1e-4]).unwrap();
    }
    sc
}

#[test]
fn the_general_rk4_loop_does_not_allocate() {
    let dt = 5e-5;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    for robot in ["panda", "planar_2r"] {
        for name in ["pid_smc", "ctc", "smc", "iosmc"] {
            let c = ControllerSpec::by_name(name).unwrap();
            let count = |t_final: f64, measured: bool| {
                let sc = early(robot, t_final, measured);
                let mut opts = SimOptions::new(dt);
                opts.check_stability = false;
                let single = allocations(|| {
                    simulate_arm(&sc, &c, &opts).unwrap();
                });
                let masses: Vec<f64> = (0..8).map(|i| 0.8 + 0.05 * i as f64).collect();
                let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], 8).unwrap();
                let batch = allocations(|| {
                    let rows = pool
                        .install(|| run_arm_batch(&sc, &c, &ov, &BatchOptions::new(dt).with_check(false)));
                    assert_eq!(rows.len(), 8);
                });
                (single, batch)
            };
            for measured in [false, true] {
                let what = format!("{robot} {name} (measured {measured})");
                assert_steps_do_not_allocate(&what, 0.02, 0.04, |t| count(t, measured));
            }
        }
    }
}

//! A batch of the standard test on a library robot, for profiling the
//! lane path: `arm_batch ROBOT LAW T_FINAL SAMPLES` (each sample's
//! `robot.mass[0]` perturbed), on the current rayon pool (set
//! `RAYON_NUM_THREADS=1` for one core). Under callgrind, two horizons give
//! the marginal instructions per sample-step: `valgrind --tool=callgrind
//! target/release/examples/arm_batch panda pid_smc 0.05 8`.

use dynamics::arm::{run_arm_batch, ArmScenario};
use dynamics::multibody::library;
use dynamics::sweep::{BatchOptions, Overrides};
use dynamics::ControllerSpec;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = args.get(1).map_or("panda", String::as_str);
    let law = args.get(2).map_or("pid_smc", String::as_str);
    let t_final: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.05);
    let samples: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(8);
    let mut sc = ArmScenario::standard(&library::by_name(robot).expect("a library robot"));
    sc.t_final = t_final;
    sc.events.time = vec![t_final];
    let m0 = sc.robot.mass[0];
    let col: Vec<f64> = (0..samples).map(|i| m0 * (1.0 + 0.01 * i as f64)).collect();
    let ov = Overrides::new(&sc, &["robot.mass[0]".into()], vec![col], samples).expect("overrides");
    let c = ControllerSpec::by_name(law).expect("a law");
    let rows = run_arm_batch(&sc, &c, &ov, &BatchOptions::new(2.5e-5).with_check(false));
    println!(
        "{robot} {law} {} rows, first {:?} iae {:?}",
        rows.len(),
        rows[0].status,
        rows[0].metrics[0]
    );
}

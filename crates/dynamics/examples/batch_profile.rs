//! One batch of the standard test, for profilers (instruction counts
//! under valgrind, `perf`): `batch_profile LAW N T_FINAL [THREADS]` runs
//! `N` mass-perturbed samples of `LAW` for `T_FINAL` s at `dt = 1e-4` on
//! `THREADS` threads (default 1) and prints the wall time per
//! sample-step. Two horizons' difference removes the set-up from a count.

use std::time::Instant;

use dynamics::sweep::{run_batch, BatchOptions, Overrides};
use dynamics::{ControllerSpec, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let law = args.get(1).map_or("pid_smc", |s| s.as_str());
    let n: usize = args.get(2).map_or(64, |s| s.parse().expect("N"));
    let t_final: f64 = args.get(3).map_or(0.2, |s| s.parse().expect("T_FINAL"));
    let threads: usize = args.get(4).map_or(1, |s| s.parse().expect("THREADS"));
    let dt = 1e-4;
    let mut sc = Scenario::paper();
    sc.t_final = t_final;
    let masses: Vec<f64> = (0..n)
        .map(|i| 0.8 + 0.4 * i as f64 / (n.max(2) - 1) as f64)
        .collect();
    let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], n).expect("overrides");
    let ctrl = ControllerSpec::by_name(law).expect("law");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let start = Instant::now();
    let rows = pool.install(|| run_batch(&sc, &ctrl, &ov, &BatchOptions::new(dt).with_check(false)));
    let secs = start.elapsed().as_secs_f64();
    let steps = (t_final / dt).round() as usize * n;
    // A digest of every row's metrics, to compare builds bit for bit.
    let digest = rows.iter().fold(0u64, |h, r| {
        let m = &r.metrics;
        [m.iae, m.isv, m.max_error, m.chattering]
            .iter()
            .flat_map(|v| v.iter())
            .fold(h, |h, x| h.rotate_left(7) ^ x.to_bits())
    });
    println!(
        "{law}: {n} samples x {t_final} s: {:.1} ns per sample-step, metrics digest {digest:016x}",
        secs * 1e9 / steps as f64
    );
}

//! One run (or one batch) of the standard test, for instruction counting
//! and quick timing:
//!
//! ```text
//! cargo build --release --example one_run
//! valgrind --tool=callgrind target/release/examples/one_run 0.1 pid_smc
//! target/release/examples/one_run 10 pid_smc batch 64     # 64 samples, all cores
//! RAYON_NUM_THREADS=1 target/release/examples/one_run 10 pid_smc batch 64
//! ```
//!
//! Arguments: horizon `t_final` in s (default 0.1), controller (default
//! `pid_smc`), then `check` to include the step-size bound (off by
//! default, so the count is validation, set-up and the RK4 loop), `bound`
//! to time `stability::step_bound` alone, `check_step` to time
//! `stability::check_step` (what a sample's validation pays) alone, or
//! `batch N` for `sweep::run_batch` of N samples (`robot.mass[0]` in
//! 0.8..1.2 kg, step-size check off), or `validate N` to time
//! `sweep::validate_batch` of those samples (what `validate=True` adds;
//! on rayon's global pool: `RAYON_NUM_THREADS=1` for one thread's cost).
//! Two horizons give the marginal count of one RK4 step:
//! `(I(t2) - I(t1)) / ((t2 - t1) / dt)`.
use std::time::Instant;

use dynamics::sweep::{run_batch, validate_batch, BatchOptions, Overrides};
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions};

fn main() {
    let mut args = std::env::args().skip(1);
    let t_final: f64 = args.next().map_or(0.1, |s| s.parse().expect("t_final in s"));
    let name = args.next().unwrap_or_else(|| "pid_smc".into());
    let mode = args.next().unwrap_or_default();
    let mut sc = Scenario::paper();
    sc.t_final = t_final;
    let controller = ControllerSpec::by_name(&name).expect("controller");
    let dt = 1e-4;
    let steps = (t_final / dt).round();
    if mode == "bound" {
        let reps = 200;
        let start = Instant::now();
        let mut b = dynamics::stability::step_bound(&sc, &controller);
        for _ in 1..reps {
            b = dynamics::stability::step_bound(std::hint::black_box(&sc), &controller);
        }
        let secs = start.elapsed().as_secs_f64() / reps as f64;
        println!(
            "{name} step_bound: {:.1} us, max_dt {:.6e}, {}",
            secs * 1e6,
            b.max_dt,
            b.mode()
        );
        return;
    }
    if mode == "check_step" {
        let reps = 200;
        let start = Instant::now();
        for _ in 0..reps {
            dynamics::stability::check_step(std::hint::black_box(&sc), &controller, dt).expect("dt admitted");
        }
        let secs = start.elapsed().as_secs_f64() / reps as f64;
        println!("{name} check_step at dt = {dt:e}: {:.1} us", secs * 1e6);
        return;
    }
    if mode == "batch" || mode == "validate" {
        let n: usize = args.next().map_or(64, |s| s.parse().expect("batch size"));
        let masses = (0..n)
            .map(|i| 0.8 + 0.4 * i as f64 / (n.max(2) - 1) as f64)
            .collect();
        let ov = Overrides::new(&sc, &["robot.mass[0]".to_string()], vec![masses], n).expect("overrides");
        if mode == "validate" {
            let reps = 20;
            let start = Instant::now();
            for _ in 0..reps {
                validate_batch(std::hint::black_box(&sc), &controller, &ov, dt, None).expect("valid");
            }
            let secs = start.elapsed().as_secs_f64() / reps as f64;
            // Wall time over the pool's threads: per sample and thread it
            // is this times the thread count.
            println!(
                "{name} validate_batch {n}: {:.1} us per sample on {} threads",
                secs * 1e6 / n as f64,
                rayon::current_num_threads()
            );
            return;
        }
        let start = Instant::now();
        let rows = run_batch(&sc, &controller, &ov, &BatchOptions::new(dt).with_check(false));
        let secs = start.elapsed().as_secs_f64();
        let ok = rows.iter().filter(|r| r.status == dynamics::Status::Ok).count();
        println!(
            "{name} batch {n} ({ok} ok) t_final {t_final}: {secs:.3} s, {:.1} ns per sim-step, iae[0] of sample 0 {:.9e}",
            secs * 1e9 / (n as f64 * steps),
            rows[0].metrics.iae[0]
        );
        return;
    }
    let mut opts = SimOptions::new(dt);
    opts.check_stability = mode == "check";
    let start = Instant::now();
    let out = simulate(&sc, &controller, &opts).expect("run");
    let secs = start.elapsed().as_secs_f64();
    let m = out.metrics;
    println!(
        "{name} t_final {t_final} steps {} {} iae {:.9e} {:.9e} {:.9e} ({secs:.4} s, {:.1} ns/step)",
        out.steps,
        out.status,
        m.iae[0],
        m.iae[1],
        m.iae[2],
        secs * 1e9 / steps
    );
}

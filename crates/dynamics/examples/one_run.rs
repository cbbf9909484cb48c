//! One run of the standard test, for instruction counting:
//!
//! ```text
//! cargo build --release --example one_run
//! valgrind --tool=callgrind target/release/examples/one_run 0.1 pid_smc
//! ```
//!
//! Arguments: horizon `t_final` in s (default 0.1), controller (default
//! `pid_smc`), and `check` to include the step-size bound (off by default,
//! so the count is validation, set-up and the RK4 loop). Two horizons give
//! the marginal count of one RK4 step: `(I(t2) - I(t1)) / ((t2 - t1) / dt)`.
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions};

fn main() {
    let mut args = std::env::args().skip(1);
    let t_final: f64 = args.next().map_or(0.1, |s| s.parse().expect("t_final in s"));
    let name = args.next().unwrap_or_else(|| "pid_smc".into());
    let check = args.next().is_some_and(|s| s == "check");
    let mut sc = Scenario::paper();
    sc.t_final = t_final;
    let controller = ControllerSpec::by_name(&name).expect("controller");
    let mut opts = SimOptions::new(1e-4);
    opts.check_stability = check;
    let out = simulate(&sc, &controller, &opts).expect("run");
    let m = out.metrics;
    println!(
        "{name} t_final {t_final} steps {} {:?} iae {:.9e} {:.9e} {:.9e}",
        out.steps, out.status, m.iae[0], m.iae[1], m.iae[2]
    );
}

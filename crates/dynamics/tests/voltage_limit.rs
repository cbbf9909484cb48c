//! The amplifiers' voltage limit `actuator.u_max` on the paper's SCARA.

use dynamics::params::Params;
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions};

fn limited(u: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.t_final = 1.0;
    sc.set("actuator.u_max", &[u]).unwrap();
    sc
}

/// The motors never see more than `u_max`, the command may ask for more,
/// and the limit changes the run; recorded and unrecorded runs agree bit for
/// bit (the recorded one takes the general path, the other the lane kernel).
#[test]
fn the_limit_bounds_the_applied_voltage() {
    let c = ControllerSpec::by_name("pid_smc").unwrap();
    let sc = limited(5.0);
    let mut rec = SimOptions::new(1e-4);
    rec.record_every = 1;
    let out = simulate(&sc, &c, &rec).unwrap();
    let r = out.recording.as_ref().unwrap();
    assert!(r.u.iter().flatten().all(|u| u.abs() <= 5.0));
    assert!(r.u_cmd.iter().flatten().any(|u| u.abs() > 5.0));
    let plain = simulate(&sc, &c, &SimOptions::new(1e-4)).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(out.metrics.iae.as_slice()),
        bits(plain.metrics.iae.as_slice())
    );
    let mut free = Scenario::paper();
    free.t_final = 1.0;
    let unlimited = simulate(&free, &c, &SimOptions::new(1e-4)).unwrap();
    assert!(unlimited.metrics.isv[2] > plain.metrics.isv[2]);
}

/// No limit leaves the JSON as it was (no `u_max` key); a limit round-trips,
/// infinite entries as `null`; zero or NaN is refused naming the element.
#[test]
fn json_and_validation() {
    let paper = Scenario::paper();
    assert!(!serde_json::to_string(&paper).unwrap().contains("u_max"));
    let mut sc = Scenario::paper();
    sc.set("actuator.u_max[1]", &[12.0]).unwrap();
    let text = serde_json::to_string(&sc).unwrap();
    assert!(text.contains(r#""u_max":[null,12.0,null]"#), "{text}");
    let back: Scenario = serde_json::from_str(&text).unwrap();
    assert_eq!(back, sc);
    let err = sc.set("actuator.u_max[2]", &[0.0]).unwrap_err();
    assert!(err.to_string().contains("actuator.u_max[2]"), "{err}");
}

//! The closed loop on any manipulator (`dynamics::arm`): against the
//! SCARA's own path, physical invariants, and the standard test on the
//! library robots.

use dynamics::arm::{
    simulate_arm, ArmActuators, ArmDisturbance, ArmEvents, ArmReference, ArmRobot, ArmScenario,
};
use dynamics::multibody::library;
use dynamics::params::Params;
use dynamics::{simulate, ControllerSpec, Scenario, SimOptions, Status};

/// The paper's standard test without its 3 s event, as a SCARA scenario
/// and as the same robot built as a tree.
fn scara_pair() -> (Scenario, ArmScenario) {
    let mut sc = Scenario::paper();
    sc.set_params(&[("events.count", &[0.0])]).unwrap();
    let model = library::scara(&sc.robot).unwrap();
    let a = &sc.actuator;
    let d = &sc.disturbance;
    let arm = ArmScenario {
        robot: ArmRobot::from_model(&model),
        actuator: ArmActuators {
            jm: a.jm.to_vec(),
            dm: a.dm.to_vec(),
            gear: a.gear.to_vec(),
            kt: a.kt.to_vec(),
            u_max: vec![f64::INFINITY; 3],
        },
        trajectory: ArmReference {
            offset: sc.trajectory.offset.to_vec(),
            amplitude: sc.trajectory.amplitude.clone(),
            omega: sc.trajectory.omega.clone(),
            phase: sc.trajectory.phase.clone(),
        },
        disturbance: ArmDisturbance {
            scale: d.scale,
            t_on: d.t_on.clone(),
            amplitude: d.amplitude.clone(),
            omega: d.omega.clone(),
            phase: d.phase.clone(),
        },
        events: ArmEvents {
            time: vec![],
            mass_delta: vec![],
            viscous: vec![],
            coulomb: vec![],
        },
        initial_q: sc.initial.q.to_vec(),
        initial_qd: sc.initial.qd.to_vec(),
        t_final: sc.t_final,
        settle_time: sc.settle_time,
        measurement: dynamics::arm::ArmMeasurement::ideal(3),
    };
    (sc, arm)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

/// The general path on the SCARA built as a tree (CRBA/ABA with the rotors
/// as armature, the laws on `n` joints) gives the SCARA path's folded
/// formulas' IAE, ISV and chattering to 1e-12 (relative), max |e| to
/// 1e-12 rad, for the four laws (IOSMC without
/// adaptation: the tree adapts ten parameters per body, the SCARA path its
/// three masses, so only the non-adaptive part is the same law). Measured:
/// at most ~1e-14 apart.
#[test]
fn scara_as_a_tree_gives_the_scara_paths_metrics() {
    let (sc, arm) = scara_pair();
    let mut opts = SimOptions::new(1e-4);
    opts.check_stability = false;
    for name in ["pid_smc", "ctc", "smc", "iosmc"] {
        let mut c = ControllerSpec::by_name(name).unwrap();
        if name == "iosmc" {
            c.set("adaptation_gain", &[0.0]).unwrap();
        }
        let a = simulate(&sc, &c, &opts).unwrap();
        let b = simulate_arm(&arm, &c, &opts).unwrap();
        assert_eq!(b.status, Status::Ok);
        for j in 0..3 {
            for (x, y, what) in [
                (a.metrics.iae[j], b.iae[j], "iae"),
                (a.metrics.isv[j], b.isv[j], "isv"),
                (a.metrics.chattering[j], b.chattering[j], "chattering"),
            ] {
                assert!(rel(x, y) < 1e-12, "{name} {what}_{}: {x} vs {y}", j + 1);
            }
            // An instantaneous sample of ~3e-4 rad: its rounding is absolute.
            let (x, y) = (a.metrics.max_error[j], b.max_error[j]);
            assert!((x - y).abs() < 1e-12, "{name} max_error_{}: {x} vs {y}", j + 1);
        }
    }
}

/// The general bound on the SCARA as a tree is the SCARA path's bound (the
/// same linearisation, `M` from CRBA instead of the folded formulas), and a
/// step beyond it is refused.
#[test]
fn the_step_bound_on_the_scara_tree_is_the_scara_paths() {
    let (sc, arm) = scara_pair();
    for name in ["pid_smc", "ctc", "smc", "iosmc"] {
        let c = ControllerSpec::by_name(name).unwrap();
        let want = dynamics::stability::step_bound(&sc, &c).max_dt;
        let law = dynamics::arm::ArmLaw::from_spec(&c, 3).unwrap();
        let got = dynamics::arm::step_bound(&arm, &law).max_dt;
        assert!(rel(want, got) < 1e-9, "{name}: {want} vs {got}");
        // A step on the grid of the events (0.5 s divides them) beyond it.
        let dt = [0.005, 0.05, 0.5].into_iter().find(|&h| h > got).unwrap();
        let err = simulate_arm(&arm, &c, &SimOptions::new(dt)).unwrap_err();
        assert!(matches!(err, dynamics::Error::StepTooLarge { .. }), "{err}");
    }
}

/// Without gravity, friction, damping, input or disturbance the kinetic
/// energy `qd^T (M(q) + N^2 Jm) qd / 2` of the Panda is conserved (to
/// RK4's accuracy).
#[test]
fn panda_energy_is_conserved_without_friction_and_input() {
    let mut model = library::by_name("panda").unwrap();
    model.gravity = nalgebra::Vector3::zeros();
    let mut s = ArmScenario::standard(&model);
    let n = s.dof();
    s.set_params(&[
        ("events.count", &[0.0]),
        ("robot.viscous", &[0.0]),
        ("robot.coulomb", &[0.0]),
        ("actuator.dm", &[0.0]),
        ("actuator.jm", &[1e-4]),
        ("actuator.gear", &[10.0]),
        ("disturbance.scale", &[0.0]),
        ("initial.qd", &[0.8, -0.5, 0.6, 0.7, -0.9, 1.0, 1.2]),
        ("t_final", &[2.0]),
    ])
    .unwrap();
    let mut opts = SimOptions::new(1e-3);
    opts.record_every = 100;
    let c = ControllerSpec::by_name("open_loop").unwrap();
    let out = simulate_arm(&s, &c, &opts).unwrap();
    let rec = out.recording.unwrap();
    let m_model = s.robot.nominal();
    let mut ws = m_model.workspace();
    let mut m = nalgebra::DMatrix::zeros(n, n);
    let energy: Vec<f64> = (0..rec.t.len())
        .map(|k| {
            let q = &rec.q[k * n..(k + 1) * n];
            let qd = nalgebra::DVector::from_column_slice(&rec.qd[k * n..(k + 1) * n]);
            m_model.mass_matrix(&mut ws, q, &mut m);
            for i in 0..n {
                m[(i, i)] += 1e-4 * 100.0;
            }
            0.5 * qd.dot(&(&m * &qd))
        })
        .collect();
    assert!(rec.t.len() == 21 && energy[0] > 0.1);
    // The robot moves (the energy is not trivially constant) ...
    assert!(rec.q[20 * n] != rec.q[0]);
    for e in &energy {
        assert!(rel(*e, energy[0]) < 1e-9, "energy {e} vs {}", energy[0]);
    }
}

/// An event at `t_final` never acts (its phase starts after the last
/// step), one at 3 s does, from its step on.
#[test]
fn a_payload_acts_from_its_time() {
    let m = library::by_name("planar_2r").unwrap();
    let mut s = ArmScenario::standard(&m);
    s.t_final = 4.0;
    let opts = SimOptions::new(1e-4);
    let c = ControllerSpec::by_name("smc").unwrap();
    let with = simulate_arm(&s, &c, &opts).unwrap();
    let mut none = s.clone();
    none.set_params(&[("events.count", &[0.0])]).unwrap();
    let mut late = s.clone();
    late.set_params(&[("events.time", &[4.0])]).unwrap();
    let none = simulate_arm(&none, &c, &opts).unwrap();
    let late = simulate_arm(&late, &c, &opts).unwrap();
    assert_eq!(none.iae, late.iae);
    assert!(with.iae[1] != none.iae[1]);
    // Before 3 s the runs are the same: cut both at 3 s.
    let (mut a, mut b) = (s.clone(), s.clone());
    a.t_final = 3.0;
    b.t_final = 3.0;
    b.set_params(&[("events.count", &[0.0])]).unwrap();
    assert_eq!(
        simulate_arm(&a, &c, &opts).unwrap().iae,
        simulate_arm(&b, &c, &opts).unwrap().iae
    );
}

/// The amplifier's limit holds the applied voltage in `[-u_max, u_max]`
/// and changes the run; the command itself is not limited.
#[test]
fn the_voltage_limit_bounds_the_applied_voltage() {
    let m = library::by_name("planar_2r").unwrap();
    let mut s = ArmScenario::standard(&m);
    s.t_final = 2.0;
    let mut opts = SimOptions::new(1e-4);
    opts.record_every = 10;
    let c = ControllerSpec::by_name("smc").unwrap();
    let free = simulate_arm(&s, &c, &opts).unwrap();
    s.set_params(&[("actuator.u_max", &[2.0])]).unwrap();
    let held = simulate_arm(&s, &c, &opts).unwrap();
    let rec = held.recording.as_ref().unwrap();
    assert!(rec.u.iter().all(|u| u.abs() <= 2.0));
    assert!(rec.u_cmd.iter().any(|u| u.abs() > 2.0));
    assert!(free.recording.unwrap().u.iter().any(|u| u.abs() > 2.0));
    assert!(held.isv[0] < free.isv[0]);
    let bad = s.set_params(&[("actuator.u_max", &[0.0])]).unwrap_err();
    assert!(bad.to_string().contains("actuator.u_max[0]"), "{bad}");
}

/// Gains of three different values do not fit a 7-joint robot: refused
/// naming the gain; uniform ones are broadcast.
#[test]
fn gains_are_per_joint_or_broadcast() {
    let s = ArmScenario::standard(&library::by_name("panda").unwrap());
    let mut c = ControllerSpec::by_name("pid_smc").unwrap();
    c.set("kp", &[50.0, 40.0, 30.0]).unwrap();
    let err = simulate_arm(&s, &c, &SimOptions::new(1e-3)).unwrap_err();
    assert!(err.to_string().contains("kp"), "{err}");
    let arm = dynamics::arm::ArmLaw::from_spec(&ControllerSpec::by_name("pid_smc").unwrap(), 7).unwrap();
    assert_eq!(arm.states(7), 7);
}

/// A controller given seven gains for one name is a 7-joint controller:
/// its uniform gains are broadcast to seven, the law holds exactly the
/// given ones, the SCARA refuses it naming that gain, and a non-uniform
/// gain of another length cannot be stretched.
#[test]
fn seven_gains_make_a_seven_joint_controller() {
    let kd1: Vec<f64> = (0..7).map(|i| 40.0 + i as f64).collect();
    let mut c = ControllerSpec::by_name("pid_smc").unwrap();
    c.resize_gains("kd1", 7).unwrap();
    c.set("kd1", &kd1).unwrap();
    assert_eq!(c.get("kp").unwrap(), vec![50.0; 7]);
    match dynamics::arm::ArmLaw::from_spec(&c, 7).unwrap() {
        dynamics::arm::ArmLaw::PidSmc { gains, .. } => {
            assert_eq!(gains[1], kd1);
            assert_eq!(gains[0], vec![50.0; 7]);
        }
        other => panic!("{other:?}"),
    }
    let err = simulate(&Scenario::paper(), &c, &SimOptions::new(1e-4)).unwrap_err();
    assert!(err.to_string().starts_with("kd1: expected (3,)"), "{err}");
    let mut mixed = ControllerSpec::by_name("pid_smc").unwrap();
    mixed.set("kp", &[1.0, 2.0, 3.0]).unwrap();
    let err = mixed.resize_gains("kd1", 7).unwrap_err();
    assert!(err.to_string().starts_with("kp: expected 7"), "{err}");
    let err = ControllerSpec::by_name("smc")
        .unwrap()
        .resize_gains("k", 33)
        .unwrap_err();
    assert!(err.to_string().contains("1 to 32"), "{err}");
    // The JSON of a 3-joint controller is what it was with [f64; 3] gains.
    let json = serde_json::to_string(&ControllerSpec::by_name("ctc").unwrap()).unwrap();
    assert!(json.contains("\"kp\":[100.0,100.0,100.0]"), "{json}");
}

/// The admission test (eigenvalues only where the norm certificate does
/// not hold) agrees with the full bound on both sides of it, for every law
/// on the Panda and the Puma.
#[test]
fn check_step_agrees_with_the_bound() {
    for robot in ["panda", "puma560"] {
        let s = ArmScenario::standard(&library::by_name(robot).unwrap());
        for name in ["pid_smc", "ctc", "smc", "iosmc"] {
            let law =
                dynamics::arm::ArmLaw::from_spec(&ControllerSpec::by_name(name).unwrap(), s.dof()).unwrap();
            let bound = dynamics::arm::step_bound(&s, &law).max_dt;
            for dt in [1e-6, 5e-5, 1e-4, 0.999 * bound, bound, 1.001 * bound] {
                let ok = dynamics::arm::check_step(&s, &law, dt).is_ok();
                assert_eq!(ok, dt <= bound, "{robot} {name}: dt {dt}, bound {bound}");
            }
        }
    }
}

/// A perturbation that no rigid body has is refused naming the path.
#[test]
fn a_non_physical_inertia_is_refused_naming_the_path() {
    let mut s = ArmScenario::standard(&library::by_name("panda").unwrap());
    let err = s.set_params(&[("robot.inertia[3, 0]", &[-1.0])]).unwrap_err();
    assert!(err.to_string().contains("robot.inertia[3]"), "{err}");
    let err = s.set_params(&[("robot.mass[6]", &[0.0])]).unwrap_err();
    assert!(err.to_string().contains("robot.mass"), "{err}");
}

/// The four laws on every library robot through the standard test's
/// disturbance switches and the payload (3.5 s of it), at the largest step
/// `1e-4 / 2^k` within the step bound: every run finishes.
#[test]
fn the_four_laws_run_on_every_library_robot() {
    for robot in ["planar_2r", "puma560", "panda"] {
        let mut s = ArmScenario::standard(&library::by_name(robot).unwrap());
        s.t_final = 3.5;
        s.settle_time = 3.0;
        for name in ["pid_smc", "ctc", "smc", "iosmc"] {
            let c = ControllerSpec::by_name(name).unwrap();
            let law = dynamics::arm::ArmLaw::from_spec(&c, s.dof()).unwrap();
            let bound = dynamics::arm::step_bound(&s, &law).max_dt;
            let mut dt = 1e-4;
            while dt > bound {
                dt /= 2.0;
            }
            let out = simulate_arm(&s, &c, &SimOptions::new(dt)).unwrap();
            assert_eq!(out.status, Status::Ok, "{robot} {name}");
            assert!(out.iae.iter().all(|x| x.is_finite() && *x > 0.0));
        }
    }
}

/// Measured mode on a tree: the SCARA as a tree in measured mode (noise,
/// sampling, the differentiator) gives the SCARA path's measured-mode IAE
/// and ISV with the same noise (same seed and stream, the same draws):
/// CTC and PID-SMC to 1e-8 (measured: <= 4e-11 IAE, 5e-10 ISV); SMC and
/// IOSMC to 1e-3 (measured: <= 6e-4), because their sampled boundary layer
/// (`k / phi` = 600 V per rad/s) amplifies the 1e-16 gap between the folded
/// formulas and the tree's `M` on the coupled links 1-2 (link 3, decoupled,
/// agrees to 1e-13). Noise is keyed by (seed, stream).
#[test]
fn the_measured_mode_on_the_scara_tree_is_the_scara_paths() {
    let (mut sc, mut arm) = scara_pair();
    sc.t_final = 3.0;
    arm.t_final = 3.0;
    sc.set_option("measurement.mode", "measured").unwrap();
    arm.set_option("measurement.mode", "measured").unwrap();
    sc.set("measurement.noise_std", &[1e-4]).unwrap();
    arm.set("measurement.noise_std", &[1e-4]).unwrap();
    sc.set("measurement.sample_time", &[1e-4]).unwrap();
    arm.set("measurement.sample_time", &[1e-4]).unwrap();
    let mut opts = SimOptions::new(1e-4);
    opts.seed = 7;
    opts.stream = 3;
    for name in ["pid_smc", "ctc", "smc", "iosmc"] {
        let mut c = ControllerSpec::by_name(name).unwrap();
        if name == "iosmc" {
            c.set("adaptation_gain", &[0.0]).unwrap();
        }
        let a = simulate(&sc, &c, &opts).unwrap();
        let b = simulate_arm(&arm, &c, &opts).unwrap();
        assert_eq!(b.status, Status::Ok, "{name}");
        let tol = if matches!(name, "smc" | "iosmc") {
            1e-3
        } else {
            1e-8
        };
        for j in 0..3 {
            assert!(
                rel(a.metrics.iae[j], b.iae[j]) < tol,
                "{name} iae {j}: {} vs {}",
                a.metrics.iae[j],
                b.iae[j]
            );
            assert!(
                rel(a.metrics.isv[j], b.isv[j]) < tol,
                "{name} isv {j}: {} vs {}",
                a.metrics.isv[j],
                b.isv[j]
            );
        }
    }
    let c = ControllerSpec::by_name("ctc").unwrap();
    let run = |seed: u64, stream: u64| {
        let mut o = SimOptions::new(1e-4);
        o.seed = seed;
        o.stream = stream;
        simulate_arm(&arm, &c, &o).unwrap().iae
    };
    assert_eq!(run(3, 1), run(3, 1));
    assert_ne!(run(3, 1), run(3, 2));
    assert_ne!(run(3, 1), run(4, 1));
}

//! The RK4 step-size bound of the general path: the linearisation of
//! [`crate::stability`] (docs/model.md section 11) on `n` joints, the
//! `3n x 3n` Jacobian of `(q, qd, u_f)` around the reference, for every
//! plant phase, at the initial state and 17 points of the reference.

use nalgebra::DMatrix;

use super::laws::ArmLaw;
use super::scenario::ArmScenario;
use crate::error::Result;
use crate::multibody::Model;
use crate::stability::{certifies_from, dense_eigenvalues, Balance, StepBound};

/// `u ~ kp e + kv de + ka dde` of a law at `q` on the nominal model (the
/// switching terms left out), as [`crate::controllers::LinearGains`].
fn linear_gains(law: &ArmLaw, mh: &DMatrix<f64>, viscous_volts: &[f64]) -> [DMatrix<f64>; 3] {
    let n = mh.nrows();
    let diag = |v: &[f64]| DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(v));
    let zero = DMatrix::zeros(n, n);
    match law {
        ArmLaw::PidSmc { gains, .. } => [diag(&gains[0]), diag(&gains[1]), diag(&gains[2])],
        ArmLaw::Ctc {
            kp,
            kv,
            friction_compensation,
            ..
        } => {
            let mut kvm = mh * diag(kv);
            if *friction_compensation {
                kvm -= diag(viscous_volts);
            }
            [mh * diag(kp), kvm, zero]
        }
        ArmLaw::Smc {
            gains: [k, phi, c], ..
        }
        | ArmLaw::Iosmc {
            gains: [k, phi, c], ..
        } => {
            let slope: Vec<f64> = (0..n).map(|i| 1.0 + k[i] / phi[i]).collect();
            let kp: Vec<f64> = (0..n).map(|i| slope[i] * c[i]).collect();
            [diag(&kp), mh * diag(c) + diag(&slope) - diag(viscous_volts), zero]
        }
        ArmLaw::OpenLoop => [zero.clone(), zero.clone(), zero],
    }
}

/// The step bound of `law` on `sc` (both valid).
pub fn step_bound(sc: &ArmScenario, law: &ArmLaw) -> StepBound {
    let mut best = StepBound::unbounded(law.filter().is_some());
    for_each_jacobian(sc, law, |t, phase, a| {
        best.lower_by(dense_eigenvalues(a.clone()), t, phase)
    });
    best
}

/// Refuse a step beyond the bound: as [`crate::stability::check_step`], a
/// point whose Jacobian certifies `dt` needs no eigenvalues, and a refusal
/// reports the full bound.
pub fn check_step(sc: &ArmScenario, law: &ArmLaw, dt: f64) -> Result<()> {
    let mut seen = StepBound::unbounded(law.filter().is_some());
    let mut balance = Balance::default();
    for_each_jacobian(sc, law, |t, phase, a| {
        if !certifies_from(a.nrows(), a.as_slice(), a.nrows(), dt, &mut balance) {
            seen.lower_by(dense_eigenvalues(a.clone()), t, phase);
        }
    });
    if seen.admit(dt).is_ok() {
        return Ok(());
    }
    step_bound(sc, law).admit(dt).map(|_| ())
}

/// `visit(t, phase, a)` for the linearised loop at the initial state (`t`
/// NaN) and 17 points of the reference, in every plant phase.
fn for_each_jacobian(sc: &ArmScenario, law: &ArmLaw, mut visit: impl FnMut(f64, usize, &DMatrix<f64>)) {
    let n = sc.dof();
    let nominal = sc.robot.nominal();
    let phases = sc.phases();
    let j = sc.actuator.reflected_inertia();
    let tpv = sc.actuator.torque_per_volt();
    let damping = sc.actuator.reflected_damping();
    let gamma = law.filter();
    let mut ws = nominal.workspace();
    let inertia = |m: &Model, ws: &mut crate::multibody::Workspace, q: &[f64]| {
        let mut mt = DMatrix::zeros(n, n);
        m.mass_matrix(ws, q, &mut mt);
        for i in 0..n {
            mt[(i, i)] += j[i];
        }
        mt
    };
    let (mut rq, mut rqd, mut rqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let samples = 16;
    let mut points = vec![(f64::NAN, sc.initial_q.clone())];
    for i in 0..=samples {
        let t = sc.t_final * i as f64 / samples as f64;
        sc.trajectory.sample_into(t, &mut rq, &mut rqd, &mut rqdd);
        points.push((t, rq.clone()));
    }
    let nominal_vv: Vec<f64> = (0..n)
        .map(|i| (nominal.joints[i].viscous + damping[i]) / tpv[i])
        .collect();
    for (t, q) in points {
        let mut mh = inertia(&nominal, &mut ws, &q);
        for r in 0..n {
            for c in 0..n {
                mh[(r, c)] /= tpv[r];
            }
        }
        // In measured mode the law runs in discrete time with a held
        // output: RK4 integrates only the plant and the filter (as the
        // SCARA's bound, docs/model.md section 11).
        let [kp, kv, ka] = if sc.measurement.mode == crate::measurement::Mode::Measured {
            linear_gains(&ArmLaw::OpenLoop, &mh, &nominal_vv)
        } else {
            linear_gains(law, &mh, &nominal_vv)
        };
        for (phase, (_, plant)) in phases.iter().enumerate() {
            let minv = inertia(plant, &mut ws, &q)
                .try_inverse()
                .unwrap_or(DMatrix::repeat(n, n, f64::NAN));
            let b = DMatrix::from_fn(n, n, |r, c| {
                if r == c {
                    plant.joints[r].viscous + damping[r]
                } else {
                    0.0
                }
            });
            let g = DMatrix::from_fn(n, n, |r, c| if r == c { tpv[r] } else { 0.0 });
            let eye = DMatrix::<f64>::identity(n, n);
            let a = match gamma {
                Some(gm) => {
                    let gm = DMatrix::from_fn(n, n, |r, c| if r == c { gm[r] } else { 0.0 });
                    let mut a = DMatrix::zeros(3 * n, 3 * n);
                    a.view_mut((0, n), (n, n)).copy_from(&eye);
                    a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &b));
                    a.view_mut((n, 2 * n), (n, n)).copy_from(&(&minv * &g));
                    a.view_mut((2 * n, 0), (n, n)).copy_from(&(-&gm * &kp));
                    a.view_mut((2 * n, n), (n, n))
                        .copy_from(&(&gm * (&ka * &minv * &b - &kv)));
                    a.view_mut((2 * n, 2 * n), (n, n))
                        .copy_from(&(-&gm * (&ka * &minv * &g + &eye)));
                    a
                }
                None => {
                    let mut a = DMatrix::zeros(2 * n, 2 * n);
                    a.view_mut((0, n), (n, n)).copy_from(&eye);
                    a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &g * &kp));
                    a.view_mut((n, n), (n, n)).copy_from(&(-&minv * (&g * &kv + &b)));
                    a
                }
            };
            visit(t, phase, &a);
        }
    }
}

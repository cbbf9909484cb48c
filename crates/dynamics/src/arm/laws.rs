//! The four laws of Table 1 on `n` joints, built from a
//! [`ControllerSpec`]: the same formulas as [`crate::controllers`], with
//! the nominal model's `M`, `C`, `G` from the tree algorithms (CRBA, the
//! Christoffel `C`, RNEA) and, for IOSMC, the tree's inertial-parameter
//! regressor (ten parameters per body) in place of the SCARA's mass
//! columns.
//!
//! Gains: a law's gains have three entries per name (the SCARA's joints).
//! On a robot with 3 joints they are used as given; on any other they must
//! be uniform (every entry equal, as Table 1's are) and are broadcast to
//! every joint. IOSMC's adaptation gain is broadcast the same way to its
//! `12 n` parameters.

use nalgebra::DMatrix;

use crate::controllers::{ControllerSpec, JointValues, MAX_JOINTS};
use crate::error::{Error, Expected, Got, Result};
use crate::multibody::dynamics::{rnea_kernel, KernelModel};
use crate::multibody::tree::TreeWork;
use crate::multibody::{Model, Workspace};
use crate::robot::sgn;

/// The actuator terms a law needs, per joint.
#[derive(Debug, Clone)]
pub struct Motors {
    /// `N^2 Jm`.
    pub inertia: Vec<f64>,
    /// `N^2 Dm`.
    pub damping: Vec<f64>,
    /// `N Kt`.
    pub torque_per_volt: Vec<f64>,
}

/// A law on `n` joints.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmLaw {
    /// PID-SMC (eqs 25-28), behind the filter `gamma`.
    PidSmc {
        /// `kp, kd1, kd2, k, ki, a1, a2`, each (n,).
        gains: [Vec<f64>; 7],
        /// Filter bandwidth, rad/s.
        gamma: Vec<f64>,
    },
    /// Computed-torque control on the nominal model.
    Ctc {
        /// Proportional gains, 1/s^2.
        kp: Vec<f64>,
        /// Derivative gains, 1/s.
        kv: Vec<f64>,
        /// Add the nominal friction and rotor damping.
        friction_compensation: bool,
        /// Optional filter.
        gamma: Option<Vec<f64>>,
    },
    /// Sliding-mode control on the nominal model.
    Smc {
        /// `k, phi, c`, each (n,).
        gains: [Vec<f64>; 3],
        /// Optional filter.
        gamma: Option<Vec<f64>>,
    },
    /// Slotine-Li adaptive sliding mode: estimates of the ten inertial
    /// parameters per body, then viscous and Coulomb friction per joint.
    Iosmc {
        /// `k, phi, c`, each (n,).
        gains: [Vec<f64>; 3],
        /// Adaptation gain per estimate, (12 n,).
        adaptation: Vec<f64>,
        /// Optional filter.
        gamma: Option<Vec<f64>>,
    },
    /// `u = 0`.
    OpenLoop,
}

fn per_joint<const CAP: usize>(path: &str, v: &JointValues<CAP>, n: usize) -> Result<Vec<f64>> {
    let v = v.as_slice();
    if v.len() == n {
        Ok(v.to_vec())
    } else if v.iter().all(|&x| x == v[0]) {
        Ok(vec![v[0]; n])
    } else {
        Err(Error::Shape {
            path: path.into(),
            expected: Expected::PerJoint {
                joints: n,
                given: v.len(),
            },
            got: Got::Numbers(v.to_vec()),
        })
    }
}

/// Scratch matrices of the model-based laws, sized once per run.
#[derive(Debug, Clone)]
pub struct LawWork {
    ws: Workspace,
    tree: TreeWork<f64>,
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    y: DMatrix<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    g: Vec<f64>,
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    s: Vec<f64>,
}

impl LawWork {
    /// For `n` joints.
    pub fn new(n: usize, regressor: bool) -> Self {
        Self {
            ws: Workspace::new(n),
            tree: TreeWork::new(n),
            m: DMatrix::zeros(n, n),
            c: DMatrix::zeros(n, n),
            y: DMatrix::zeros(if regressor { n } else { 0 }, if regressor { 10 * n } else { 0 }),
            a: vec![0.0; n],
            b: vec![0.0; n],
            g: vec![0.0; n],
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            s: vec![0.0; n],
        }
    }
}

/// What a law sees at one RK4 stage.
pub struct ArmCtx<'a> {
    /// Joint positions and velocities.
    pub q: &'a [f64],
    /// Joint velocities.
    pub qd: &'a [f64],
    /// The true acceleration (laws behind the filter only).
    pub qdd: &'a [f64],
    /// Reference position, velocity and acceleration.
    pub r: [&'a [f64]; 3],
    /// The nominal model (pre-event).
    pub nominal: &'a Model,
    /// The nominal model in the kernel's form (built once per run).
    pub(crate) nominal_kernel: &'a KernelModel,
    /// The actuator terms.
    pub motors: &'a Motors,
}

impl ArmLaw {
    /// The law of `spec` on `n` joints.
    pub fn from_spec(spec: &ControllerSpec, n: usize) -> Result<Self> {
        let pj = per_joint;
        let filter = |lpf: bool, gamma: &JointValues<MAX_JOINTS>| -> Result<Option<Vec<f64>>> {
            Ok(if lpf { Some(pj("gamma", gamma, n)?) } else { None })
        };
        Ok(match spec {
            ControllerSpec::PidSmc(c) => ArmLaw::PidSmc {
                gains: [
                    pj("kp", &c.kp, n)?,
                    pj("kd1", &c.kd1, n)?,
                    pj("kd2", &c.kd2, n)?,
                    pj("k", &c.k, n)?,
                    pj("ki", &c.ki, n)?,
                    pj("a1", &c.a1, n)?,
                    pj("a2", &c.a2, n)?,
                ],
                gamma: pj("gamma", &c.gamma, n)?,
            },
            ControllerSpec::Ctc(c) => ArmLaw::Ctc {
                kp: pj("kp", &c.kp, n)?,
                kv: pj("kv", &c.kv, n)?,
                friction_compensation: c.friction_compensation,
                gamma: filter(c.filter.lpf, &c.filter.gamma)?,
            },
            ControllerSpec::Smc(c) => ArmLaw::Smc {
                gains: [pj("k", &c.k, n)?, pj("phi", &c.phi, n)?, pj("c", &c.c, n)?],
                gamma: filter(c.filter.lpf, &c.filter.gamma)?,
            },
            ControllerSpec::Iosmc(c) => ArmLaw::Iosmc {
                gains: [pj("k", &c.k, n)?, pj("phi", &c.phi, n)?, pj("c", &c.c, n)?],
                adaptation: per_joint("adaptation_gain", &c.adaptation_gain, 12 * n)?,
                gamma: filter(c.filter.lpf, &c.filter.gamma)?,
            },
            ControllerSpec::OpenLoop(_) => ArmLaw::OpenLoop,
        })
    }

    /// The number of controller states on `n` joints.
    pub fn states(&self, n: usize) -> usize {
        match self {
            ArmLaw::PidSmc { .. } => n,
            ArmLaw::Iosmc { .. } => 12 * n,
            _ => 0,
        }
    }

    /// The filter bandwidth, if the law sits behind the filter.
    pub fn filter(&self) -> Option<&[f64]> {
        match self {
            ArmLaw::PidSmc { gamma, .. } => Some(gamma),
            ArmLaw::Ctc { gamma, .. } | ArmLaw::Smc { gamma, .. } | ArmLaw::Iosmc { gamma, .. } => {
                gamma.as_deref()
            }
            ArmLaw::OpenLoop => None,
        }
    }

    /// Scratch space for this law on `n` joints.
    pub fn work(&self, n: usize) -> LawWork {
        LawWork::new(n, matches!(self, ArmLaw::Iosmc { .. }))
    }

    /// The initial controller states into `out`: zeros, or IOSMC's
    /// nominal parameters.
    pub fn initial_state(&self, nominal: &Model, out: &mut [f64]) {
        out.fill(0.0);
        if let ArmLaw::Iosmc { .. } = self {
            let n = nominal.dof();
            out[..10 * n].copy_from_slice(&nominal.parameters());
            for (i, j) in nominal.joints.iter().enumerate() {
                out[10 * n + i] = j.viscous;
                out[11 * n + i] = j.coulomb;
            }
        }
    }

    /// The voltage `u` and the derivative of the law's states.
    pub fn control(&self, cx: &ArmCtx, xc: &[f64], w: &mut LawWork, u: &mut [f64], dxc: &mut [f64]) {
        let n = cx.q.len();
        let [rq, rqd, rqdd] = cx.r;
        match self {
            ArmLaw::PidSmc {
                gains: [kp, kd1, kd2, k, ki, a1, a2],
                ..
            } => {
                // Every slice cut to n up front: the loop then indexes
                // without a bounds check per slice and joint.
                let (rq, rqd, rqdd, q, qd, qdd) = (
                    &rq[..n],
                    &rqd[..n],
                    &rqdd[..n],
                    &cx.q[..n],
                    &cx.qd[..n],
                    &cx.qdd[..n],
                );
                let (kp, kd1, kd2, k, ki, a1, a2) = (
                    &kp[..n],
                    &kd1[..n],
                    &kd2[..n],
                    &k[..n],
                    &ki[..n],
                    &a1[..n],
                    &a2[..n],
                );
                let (xc, u, dxc) = (&xc[..n], &mut u[..n], &mut dxc[..n]);
                for i in 0..n {
                    let e = rq[i] - q[i];
                    let de = rqd[i] - qd[i];
                    let dde = rqdd[i] - qdd[i];
                    let s = a1[i] * e + a2[i] * de + dde; // eq 25
                    u[i] = kp[i] * e + kd1[i] * de + kd2[i] * dde + ki[i] * xc[i] + k[i] * sgn(s); // eqs 27-28
                    dxc[i] = s;
                }
            }
            ArmLaw::Ctc {
                kp,
                kv,
                friction_compensation,
                ..
            } => {
                for i in 0..n {
                    w.a[i] = rqdd[i] + kv[i] * (rqd[i] - cx.qd[i]) + kp[i] * (rq[i] - cx.q[i]);
                }
                // (M + N^2 Jm) v + C qd + G in one RNEA.
                rnea_kernel(cx.nominal_kernel, &mut w.tree, cx.q, cx.qd, &w.a, &mut w.b);
                if *friction_compensation {
                    cx.nominal.friction(cx.qd, &mut w.g);
                }
                let m = cx.motors;
                for i in 0..n {
                    let mut tau = w.b[i] + m.inertia[i] * w.a[i];
                    if *friction_compensation {
                        tau += w.g[i] + m.damping[i] * cx.qd[i];
                    }
                    u[i] = tau / m.torque_per_volt[i];
                }
            }
            ArmLaw::Smc { gains, .. } => {
                sliding(cx, &gains[2], w);
                let model = cx.nominal;
                model.mass_matrix(&mut w.ws, cx.q, &mut w.m);
                model.coriolis_matrix(&mut w.ws, cx.q, cx.qd, &mut w.c);
                model.gravity_torque(&mut w.ws, cx.q, &mut w.g);
                model.friction(cx.qd, &mut w.b);
                for i in 0..n {
                    let mut tau = w.g[i] + w.b[i];
                    for j in 0..n {
                        tau += w.m[(i, j)] * w.qdd_r[j] + w.c[(i, j)] * w.qd_r[j];
                    }
                    w.a[i] = tau;
                }
                smc_voltage(cx, gains, w, u);
                dxc.fill(0.0);
            }
            ArmLaw::Iosmc {
                gains, adaptation, ..
            } => {
                sliding(cx, &gains[2], w);
                cx.nominal
                    .regressor(&mut w.ws, cx.q, cx.qd, &w.qd_r, &w.qdd_r, &mut w.y);
                let p = 10 * n;
                for i in 0..n {
                    let mut tau = xc[p + i] * cx.qd[i] + xc[p + n + i] * sgn(cx.qd[i]);
                    for c in 0..p {
                        tau += w.y[(i, c)] * xc[c];
                    }
                    w.a[i] = tau;
                }
                smc_voltage(cx, gains, w, u);
                // d(theta)/dt = Gamma Y^T s.
                for c in 0..p {
                    let mut d = 0.0;
                    for i in 0..n {
                        d += w.y[(i, c)] * w.s[i];
                    }
                    dxc[c] = adaptation[c] * d;
                }
                for i in 0..n {
                    dxc[p + i] = adaptation[p + i] * cx.qd[i] * w.s[i];
                    dxc[p + n + i] = adaptation[p + n + i] * sgn(cx.qd[i]) * w.s[i];
                }
            }
            ArmLaw::OpenLoop => u.fill(0.0),
        }
    }
}

/// `s = c e + de`, `qd_r = qd_d + c e`, `qdd_r = qdd_d + c de` into `w`.
fn sliding(cx: &ArmCtx, c: &[f64], w: &mut LawWork) {
    let [rq, rqd, rqdd] = cx.r;
    for i in 0..cx.q.len() {
        let e = rq[i] - cx.q[i];
        let de = rqd[i] - cx.qd[i];
        w.s[i] = c[i] * e + de;
        w.qd_r[i] = rqd[i] + c[i] * e;
        w.qdd_r[i] = rqdd[i] + c[i] * de;
    }
}

/// `u = (N Kt)^-1 [tau_model + N^2 Jm qdd_r + N^2 Dm qd] + k sat(s / phi) + s`
/// with `tau_model = M qdd_r + C qd_r + F + G` already in `w.a`.
fn smc_voltage(cx: &ArmCtx, [k, phi, _]: &[Vec<f64>; 3], w: &LawWork, u: &mut [f64]) {
    let m = cx.motors;
    for i in 0..cx.q.len() {
        let tau = w.a[i] + m.inertia[i] * w.qdd_r[i] + m.damping[i] * cx.qd[i];
        u[i] = tau / m.torque_per_volt[i] + k[i] * crate::real::sat(w.s[i] / phi[i]) + w.s[i];
    }
}

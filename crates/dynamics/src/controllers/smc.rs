//! Sliding-mode control on the nominal model (Table 1).

use serde::{Deserialize, Serialize};

use super::ctc::viscous_volts;
use super::{diag, parse_bool, sat, CtrlState, Ctx, Law, LinearGains, OptionalFilter};
use crate::error::{Range, Result};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::robot::{Manipulator, Scara};
use crate::{M3, V3};

/// SMC: `s = c e + de`, `qd_r = qd_d + c e`, `qdd_r = qdd_d + c de`,
/// `u = M_H0 qdd_r + C_H0 qd_r + G_H0 + F_H0(qd) + k sat(s / phi) + s`
/// (Table 1, `N0` the Coriolis matrix, `H0` the friction; NOTES 5).
/// Table 1 calls the switching gain `k2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Smc {
    /// Switching gain (Table 1 `k2` = 30), V.
    pub k: [f64; 3],
    /// Boundary-layer width `phi` (Table 1: 0.05), rad/s.
    pub phi: [f64; 3],
    /// Surface slope `c` (Table 1: 10), 1/s.
    pub c: [f64; 3],
    /// Optional low-pass filter in front.
    #[serde(flatten)]
    pub filter: OptionalFilter,
}

impl Default for Smc {
    fn default() -> Self {
        Self {
            k: [30.0; 3],
            phi: [0.05; 3],
            c: [10.0; 3],
            filter: OptionalFilter::default(),
        }
    }
}

/// The sliding variable and the reference velocity/acceleration of the
/// SMC-type laws.
pub(super) struct Sliding {
    pub s: V3,
    pub qd_r: V3,
    pub qdd_r: V3,
}

pub(super) fn sliding(ctx: &Ctx, c: &[f64; 3]) -> Sliding {
    let c = V3::from(*c);
    let e = ctx.e();
    let de = ctx.de();
    Sliding {
        s: c.component_mul(&e) + de,
        qd_r: ctx.r.qd + c.component_mul(&e),
        qdd_r: ctx.r.qdd + c.component_mul(&de),
    }
}

/// `u = (N Kt)^-1 [M(q) qdd_r + C(q, qd) qd_r + F(qd) + N^2 Jm qdd_r + N^2 Dm qd + G]
///      + k sat(s / phi) + s` with the given robot model.
pub(super) fn smc_voltage(
    robot: &Scara,
    nominal: &Plant,
    ctx: &Ctx,
    sl: &Sliding,
    k: &[f64; 3],
    phi: &[f64; 3],
) -> V3 {
    let model = Plant {
        robot: *robot,
        actuator: nominal.actuator,
    };
    let m = robot.mass_matrix(&ctx.q);
    let c_qd_r = robot.coriolis(&ctx.q, &ctx.qd) * sl.qd_r;
    let a = &nominal.actuator;
    let tau = m * sl.qdd_r
        + a.reflected_inertia().component_mul(&sl.qdd_r)
        + c_qd_r
        + robot.friction(&ctx.qd)
        + a.reflected_damping().component_mul(&ctx.qd)
        + robot.gravity(&ctx.q);
    let mut u = model.volts(&tau);
    for i in 0..3 {
        u[i] += k[i] * sat(sl.s[i] / phi[i]) + sl.s[i];
    }
    u
}

/// Linear part of the SMC-type law: `kv = M_H0 c + (1 + k/phi) - F_H0'`,
/// `kp = c (1 + k/phi)`.
pub(super) fn smc_linear_gains(
    nominal: &Plant,
    q: &V3,
    k: &[f64; 3],
    phi: &[f64; 3],
    c: &[f64; 3],
) -> LinearGains {
    let slope = V3::from_fn(|i, _| 1.0 + k[i] / phi[i]);
    let kv = nominal.mass_matrix_h(q) * diag(c) + M3::from_diagonal(&slope) - viscous_volts(nominal);
    LinearGains {
        kp: M3::from_diagonal(&slope.component_mul(&V3::from(*c))),
        kv,
        ka: M3::zeros(),
    }
}

impl Law for Smc {
    #[inline]
    fn control(&self, ctx: &Ctx, _xc: &CtrlState) -> (V3, CtrlState) {
        let sl = sliding(ctx, &self.c);
        let u = smc_voltage(&ctx.nominal.robot, ctx.nominal, ctx, &sl, &self.k, &self.phi);
        (u, CtrlState::zeros())
    }
    fn filter(&self) -> Option<V3> {
        self.filter.filter()
    }
    fn linear_gains(&self, nominal: &Plant, q: &V3) -> LinearGains {
        smc_linear_gains(nominal, q, &self.k, &self.phi, &self.c)
    }
}

pub(super) fn visit_smc(
    k: &mut [f64; 3],
    phi: &mut [f64; 3],
    c: &mut [f64; 3],
    filter: &mut OptionalFilter,
    f: &mut dyn FnMut(&str, Shape, &mut [f64]),
) {
    f("k", Shape::Vector(3), k);
    f("phi", Shape::Vector(3), phi);
    f("c", Shape::Vector(3), c);
    f("gamma", Shape::Vector(3), &mut filter.gamma);
}

pub(super) fn validate_smc(
    k: &[f64; 3],
    phi: &[f64; 3],
    c: &[f64; 3],
    filter: &OptionalFilter,
) -> Result<()> {
    Range::NonNegative.check_all("k", k)?;
    Range::Positive.check_all("phi", phi)?;
    Range::Positive.check_all("c", c)?;
    Range::Positive.check_all("gamma", &filter.gamma)
}

pub(super) fn lpf_option(filter: &mut OptionalFilter, path: &str, value: &str) -> Result<bool> {
    if path == "lpf" {
        filter.lpf = parse_bool(path, value)?;
        Ok(true)
    } else {
        Ok(false)
    }
}

impl Params for Smc {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        visit_smc(&mut self.k, &mut self.phi, &mut self.c, &mut self.filter, f);
    }
    fn options(&self) -> Vec<(String, String, &'static [&'static str])> {
        vec![("lpf".into(), self.filter.lpf.to_string(), &["true", "false"])]
    }
    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        lpf_option(&mut self.filter, path, value)
    }
    /// `k >= 0`, `phi > 0`, `c > 0` (a stable surface), `gamma > 0`.
    fn validate(&self) -> Result<()> {
        validate_smc(&self.k, &self.phi, &self.c, &self.filter)
    }
}

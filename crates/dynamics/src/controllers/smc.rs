//! Sliding-mode control on the nominal model (Table 1).

use serde::{Deserialize, Serialize};

use super::common::{lpf_option, smc_linear_gains, validate_smc, visit_smc};
use super::gains::Gains;
use super::model::{sliding_of, switching_of, NominalModel};
use super::{CtrlState, Ctx, Law, LinearGains, OptionalFilter};
use crate::error::Result;
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::real::{build, Real};
use crate::V3;

/// SMC: `s = c e + de`, `qd_r = qd_d + c e`, `qdd_r = qdd_d + c de`,
/// `u = M_H0 qdd_r + C_H0 qd_r + G_H0 + F_H0(qd) + k sat(s / phi) + s`
/// (Table 1, `N0` the Coriolis matrix, `H0` the friction; docs/model.md section 6.3).
/// Table 1 calls the switching gain `k2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Smc {
    /// Switching gain (Table 1 `k2` = 30), V.
    pub k: Gains,
    /// Boundary-layer width `phi` (Table 1: 0.05), rad/s.
    pub phi: Gains,
    /// Surface slope `c` (Table 1: 10), 1/s.
    pub c: Gains,
    /// Optional low-pass filter in front.
    #[serde(flatten)]
    pub filter: OptionalFilter,
}

impl Default for Smc {
    fn default() -> Self {
        Self {
            k: Gains::from([30.0; 3]),
            phi: Gains::from([0.05; 3]),
            c: Gains::from([10.0; 3]),
            filter: OptionalFilter::default(),
        }
    }
}

impl Smc {
    /// [`Law::control`] with the nominal model `m` of `ctx.nominal` given
    /// (the run loop builds it once per run).
    #[inline]
    pub fn control_with(&self, m: &NominalModel, ctx: &Ctx, _xc: &CtrlState) -> (V3, CtrlState) {
        let sc = ctx.sc;
        let r = ctx.r;
        let u = self.law_of(
            m,
            sc,
            ctx.e().into(),
            ctx.de().into(),
            [r.qd.into(), r.qdd.into()],
            ctx.qd.into(),
        );
        (u.into(), CtrlState::zeros())
    }

    /// The law on arrays of any [`Real`]: `u` from the nominal model `m`,
    /// `(sin q2, cos q2)`, `e`, `de`, the reference's `[qd_d, qdd_d]` and
    /// `qd`: `u = (N Kt)^-1 [M qdd_r + N^2 Jm qdd_r + C qd_r + F(qd) +
    /// N^2 Dm qd] + k sat(s / phi) + s`.
    #[inline(always)]
    pub fn law_of<T: Real>(
        &self,
        m: &NominalModel<T>,
        sc: (T, T),
        e: [T; 3],
        de: [T; 3],
        r: [[T; 3]; 2],
        qd: [T; 3],
    ) -> [T; 3] {
        let sl = sliding_of(&self.c, e, de, r[0], r[1]);
        let t = m.robot.inertial_torque(sc, qd, sl.qdd_r, sl.qd_r);
        let u = build(
            #[inline(always)]
            |i| {
                let friction = m.viscous[i] * qd[i] + m.coulomb[i] * qd[i].sgn();
                let tau = t[i] + m.rotor_inertia[i] * sl.qdd_r[i] + friction + m.rotor_damping[i] * qd[i];
                tau / m.torque_per_volt[i]
            },
        );
        switching_of(u, sl.s, &self.k, &self.phi)
    }
}

impl Law for Smc {
    #[inline]
    fn control(&self, ctx: &Ctx, xc: &CtrlState) -> (V3, CtrlState) {
        self.control_with(&NominalModel::new(ctx.nominal), ctx, xc)
    }
    fn filter(&self) -> Option<V3> {
        self.filter.filter()
    }
    fn linear_gains(&self, nominal: &Plant, q: &V3) -> LinearGains {
        smc_linear_gains(nominal, q, &self.k, &self.phi, &self.c)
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

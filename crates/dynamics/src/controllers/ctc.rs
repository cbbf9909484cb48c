//! Computed-torque control (Table 1) on the nominal actuator-side model.

use serde::{Deserialize, Serialize};

use super::common::{diag, parse_bool, viscous_volts};
use super::gains::Gains;
use super::model::NominalModel;
use super::{CtrlState, Ctx, Law, LinearGains, OptionalFilter};
use crate::error::{Range, Result};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::real::{build, Real};
use crate::{M3, V3};

/// CTC: `u = M_H0 (qdd_d + kv de + kp e) + C_H0 qd + G_H0 [+ F_H0(qd)]`.
///
/// As printed, CTC has no friction term (docs/model.md section 6.2), so it fights the Coulomb
/// torque uncompensated; `friction_compensation` adds the nominal `F_H0`
/// (link friction and rotor damping).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ctc {
    /// Position gain `kp`, 1/s^2 (Table 1: 100).
    pub kp: Gains,
    /// Velocity gain `kv`, 1/s (Table 1: 20).
    pub kv: Gains,
    /// Add the nominal friction `F_H0(qd)` (default off, as printed).
    pub friction_compensation: bool,
    /// Optional low-pass filter in front.
    #[serde(flatten)]
    pub filter: OptionalFilter,
}

impl Default for Ctc {
    fn default() -> Self {
        Self {
            kp: Gains::from([100.0; 3]),
            kv: Gains::from([20.0; 3]),
            friction_compensation: false,
            filter: OptionalFilter::default(),
        }
    }
}

impl Ctc {
    /// [`Law::control`] with the nominal model `m` of `ctx.nominal` given
    /// (the run loop builds it once per run).
    #[inline]
    pub fn control_with(&self, m: &NominalModel, ctx: &Ctx, _xc: &CtrlState) -> (V3, CtrlState) {
        let sc = ctx.sc;
        let u = self.law_of(
            m,
            sc,
            ctx.e().into(),
            ctx.de().into(),
            ctx.r.qdd.into(),
            ctx.qd.into(),
        );
        (u.into(), CtrlState::zeros())
    }

    /// The law on arrays of any [`Real`] (one run, or several samples in
    /// lanes): `u` from the nominal model `m`, `(sin q2, cos q2)`, `e`,
    /// `de`, `qdd_d` and `qd` (`G = 0`: the SCARA's axes are vertical).
    #[inline(always)]
    pub fn law_of<T: Real>(
        &self,
        m: &NominalModel<T>,
        sc: (T, T),
        e: [T; 3],
        de: [T; 3],
        r_qdd: [T; 3],
        qd: [T; 3],
    ) -> [T; 3] {
        let g = T::splat;
        let v: [T; 3] = build(|i| r_qdd[i] + g(self.kv[i]) * de[i] + g(self.kp[i]) * e[i]);
        let t = m.robot.inertial_torque(sc, qd, v, qd);
        build(
            #[inline(always)]
            |i| {
                let tau = t[i] + m.rotor_inertia[i] * v[i];
                let tau = if self.friction_compensation {
                    tau + (m.viscous[i] * qd[i] + m.coulomb[i] * qd[i].sgn()) + m.rotor_damping[i] * qd[i]
                } else {
                    tau
                };
                tau / m.torque_per_volt[i]
            },
        )
    }
}

impl Law for Ctc {
    #[inline]
    fn control(&self, ctx: &Ctx, xc: &CtrlState) -> (V3, CtrlState) {
        self.control_with(&NominalModel::new(ctx.nominal), ctx, xc)
    }

    fn filter(&self) -> Option<V3> {
        self.filter.filter()
    }

    fn linear_gains(&self, nominal: &Plant, q: &V3) -> LinearGains {
        let mh = nominal.mass_matrix_h(q);
        let mut kv = mh * diag(&self.kv);
        if self.friction_compensation {
            kv -= viscous_volts(nominal);
        }
        LinearGains {
            kp: mh * diag(&self.kp),
            kv,
            ka: M3::zeros(),
        }
    }
}

impl Params for Ctc {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        f("kp", Shape::Vector(self.kp.len()), self.kp.as_mut_slice());
        f("kv", Shape::Vector(self.kv.len()), self.kv.as_mut_slice());
        f(
            "gamma",
            Shape::Vector(self.filter.gamma.len()),
            self.filter.gamma.as_mut_slice(),
        );
    }
    fn options(&self) -> Vec<(String, String, &'static [&'static str])> {
        vec![
            (
                "friction_compensation".into(),
                self.friction_compensation.to_string(),
                &["true", "false"],
            ),
            ("lpf".into(), self.filter.lpf.to_string(), &["true", "false"]),
        ]
    }
    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        match path {
            "friction_compensation" => self.friction_compensation = parse_bool(path, value)?,
            "lpf" => self.filter.lpf = parse_bool(path, value)?,
            _ => return Ok(false),
        }
        Ok(true)
    }
    /// `kp, kv > 0` (a Hurwitz error polynomial), `gamma > 0`.
    fn validate(&self) -> Result<()> {
        Range::Positive.check_all("kp", self.kp.as_slice())?;
        Range::Positive.check_all("kv", self.kv.as_slice())?;
        Range::Positive.check_all("gamma", self.filter.gamma.as_slice())
    }
}

//! "IOSMC": the Slotine-Li adaptive sliding-mode law (the reading of docs/model.md section 6.5).

use serde::{Deserialize, Serialize};

use super::common::{lpf_option, smc_linear_gains, validate_smc, visit_smc};
use super::gains::{AdaptationGains, Gains};
use super::model::{sliding_of, switching_of, NominalModel};
use super::{CtrlState, Ctx, Law, LinearGains, OptionalFilter};
use crate::error::{Range, Result};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::real::{build, Real};
use crate::V3;

/// IOSMC, read as Slotine & Li (1987): the SMC law of Table 1 on an
/// **estimated** model, `u = M^ qdd_r + N^ qd_r + G^ + H^ + k sat(s/phi) + s`,
/// whose physical parameters `a = (m1, m2, m3, v1, v2, v3, p1, p2, p3)` are
/// adapted online by `da^/dt = Gamma Y^T s`, where
/// `Y(q, qd, qd_r, qdd_r) a = M(q) qdd_r + C(q, qd) qd_r + F(qd)` is the
/// regressor (the robot is linear in these parameters). The estimates start
/// at the nominal values; `adaptation_gain = 0` freezes them, which is SMC
/// with gain `k`. The actuator terms (`N^2 Jm`, `N^2 Dm`) and the lengths are
/// taken as known. Table 1 calls the switching gain `k1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Iosmc {
    /// Switching gain (Table 1 `k1` = 25), V.
    pub k: Gains,
    /// Boundary-layer width `phi` (Table 1: 0.05).
    pub phi: Gains,
    /// Surface slope `c` (Table 1: 10).
    pub c: Gains,
    /// Diagonal of `Gamma`, per parameter of `a`.
    pub adaptation_gain: AdaptationGains,
    /// Optional low-pass filter in front.
    #[serde(flatten)]
    pub filter: OptionalFilter,
}

impl Default for Iosmc {
    fn default() -> Self {
        Self {
            k: Gains::from([25.0; 3]),
            phi: Gains::from([0.05; 3]),
            c: Gains::from([10.0; 3]),
            adaptation_gain: AdaptationGains::from(DEFAULT_ADAPTATION_GAIN),
            filter: OptionalFilter::default(),
        }
    }
}

/// Default `Gamma = I`, the textbook unit gain (not tuned to the test; the
/// scan over 0 to 100 is in `docs/model.md`, IOSMC).
pub const DEFAULT_ADAPTATION_GAIN: [f64; 9] = [1.0; 9];

impl Iosmc {
    /// [`Law::control`] with the nominal model `m` of `ctx.nominal` given
    /// (the run loop builds it once per run).
    #[inline]
    pub fn control_with(&self, m: &NominalModel, ctx: &Ctx, a: &CtrlState) -> (V3, CtrlState) {
        let sc = ctx.sc;
        let r = ctx.r;
        let a: [f64; 9] = std::array::from_fn(|i| a[i]);
        let (u, da) = self.law_of(
            m,
            sc,
            ctx.e().into(),
            ctx.de().into(),
            [r.qd.into(), r.qdd.into()],
            ctx.qd.into(),
            &a,
        );
        (u.into(), CtrlState::from_column_slice(&da))
    }

    /// The law on arrays of any [`Real`]: `(u, da/dt)` from the nominal
    /// model `m` (its unit-mass models give the regressor's mass columns),
    /// `(sin q2, cos q2)`, `e`, `de`, the reference's `[qd_d, qdd_d]`,
    /// `qd` and the estimates `a`. The estimated `M^ qdd_r + C^ qd_r` is
    /// `sum_i a_i col_i`, the regressor's mass columns weighted by the
    /// estimated masses (`M` and `C` are linear in the masses).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn law_of<T: Real>(
        &self,
        m: &NominalModel<T>,
        sc: (T, T),
        e: [T; 3],
        de: [T; 3],
        r: [[T; 3]; 2],
        qd: [T; 3],
        a: &[T; 9],
    ) -> ([T; 3], [T; 9]) {
        let sl = sliding_of(&self.c, e, de, r[0], r[1]);
        // Written out, not `array::map`: its closure is called through a
        // wrapper that LLVM left out of line in the lane kernel (copies of
        // the arrays on every call; see `real::Lanes::from_fn`). Nor a
        // closure of our own: written out, 891 instructions per sample-step
        // against 894 (the `ci` build, measured before the closures below
        // were inlined; docs/performance.md, session 19).
        let col = [
            m.unit[0].inertial_torque(sc, qd, sl.qdd_r, sl.qd_r),
            m.unit[1].inertial_torque(sc, qd, sl.qdd_r, sl.qd_r),
            m.unit[2].inertial_torque(sc, qd, sl.qdd_r, sl.qd_r),
        ];
        let sgn_qd = [qd[0].sgn(), qd[1].sgn(), qd[2].sgn()];
        let u = build(
            #[inline(always)]
            |j| {
                let model = a[0] * col[0][j] + a[1] * col[1][j] + a[2] * col[2][j];
                let friction = a[3 + j] * qd[j] + a[6 + j] * sgn_qd[j];
                let tau = model + m.rotor_inertia[j] * sl.qdd_r[j] + friction + m.rotor_damping[j] * qd[j];
                tau / m.torque_per_volt[j]
            },
        );
        let u = switching_of(u, sl.s, &self.k, &self.phi);
        // da/dt = Gamma Y^T s.
        let s = sl.s;
        let da = build(
            #[inline(always)]
            |k| {
                let (i, g) = (k % 3, T::splat(self.adaptation_gain[k]));
                let y = match k / 3 {
                    0 => col[i][0] * s[0] + col[i][1] * s[1] + col[i][2] * s[2],
                    1 => qd[i] * s[i],
                    _ => sgn_qd[i] * s[i],
                };
                y * g
            },
        );
        (u, da)
    }
}

impl Law for Iosmc {
    #[inline]
    fn control(&self, ctx: &Ctx, a: &CtrlState) -> (V3, CtrlState) {
        self.control_with(&NominalModel::new(ctx.nominal), ctx, a)
    }

    fn initial_state(&self, nominal: &Plant) -> CtrlState {
        let r = &nominal.robot;
        CtrlState::from_column_slice(&[
            r.mass[0],
            r.mass[1],
            r.mass[2],
            r.viscous[0],
            r.viscous[1],
            r.viscous[2],
            r.coulomb[0],
            r.coulomb[1],
            r.coulomb[2],
        ])
    }

    fn filter(&self) -> Option<V3> {
        self.filter.filter()
    }

    fn linear_gains(&self, nominal: &Plant, q: &V3) -> LinearGains {
        smc_linear_gains(nominal, q, &self.k, &self.phi, &self.c)
    }
}

impl Params for Iosmc {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        visit_smc(&mut self.k, &mut self.phi, &mut self.c, &mut self.filter, f);
        f(
            "adaptation_gain",
            Shape::Vector(self.adaptation_gain.len()),
            self.adaptation_gain.as_mut_slice(),
        );
    }
    fn options(&self) -> Vec<(String, String, &'static [&'static str])> {
        vec![("lpf".into(), self.filter.lpf.to_string(), &["true", "false"])]
    }
    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        lpf_option(&mut self.filter, path, value)
    }
    /// As SMC, plus `adaptation_gain >= 0` (a positive semi-definite Gamma).
    fn validate(&self) -> Result<()> {
        validate_smc(&self.k, &self.phi, &self.c, &self.filter)?;
        Range::NonNegative.check_all("adaptation_gain", self.adaptation_gain.as_slice())
    }
}

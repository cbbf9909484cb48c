//! The proposed model-free PID-SMC (eqs 25-28, Table 1).

use serde::{Deserialize, Serialize};

use super::common::diag;
use super::gains::Gains;
use super::{CtrlState, Ctx, Law, LinearGains};
use crate::error::{Range, Result};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::real::{build, Real};
use crate::V3;

/// PID-SMC: `S = A1 e + A2 de + dde` (eq 25),
/// `u = kp e + kd1 de + kd2 dde + kI int(S) + k sgn(S)` (eqs 26-28),
/// always behind the low-pass filter of eq 13. No model term (Remark 4).
/// `dde` uses the plant's true acceleration (docs/model.md section 6.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidSmc {
    /// Proportional gain `kp` (eq 27), V/rad.
    pub kp: Gains,
    /// Derivative gain `kd1` (eq 27).
    pub kd1: Gains,
    /// Second-derivative gain `kd2` (eq 27); must be > 0 (eq 30).
    pub kd2: Gains,
    /// Switching gain `k` (eq 28).
    pub k: Gains,
    /// Integral gain `kI` (eq 28); must be > 0 (eq 29).
    pub ki: Gains,
    /// Sliding-surface weight `A1` on `e` (eq 25).
    pub a1: Gains,
    /// Sliding-surface weight `A2` on `de` (eq 25).
    pub a2: Gains,
    /// Low-pass filter bandwidth `gamma`, rad/s (eq 12; default 20, docs/model.md section 5).
    pub gamma: Gains,
}

impl Default for PidSmc {
    /// Table 1, with `gamma = 20` rad/s (docs/model.md section 5).
    fn default() -> Self {
        Self {
            kp: Gains::from([50.0; 3]),
            kd1: Gains::from([50.0; 3]),
            kd2: Gains::from([10.0; 3]),
            k: Gains::from([50.0; 3]),
            ki: Gains::from([100.0; 3]),
            a1: Gains::from([5.0; 3]),
            a2: Gains::from([5.0; 3]),
            gamma: Gains::from([20.0; 3]),
        }
    }
}

impl PidSmc {
    /// Eqs 25-28 on arrays of any [`Real`] (one run, or several samples in
    /// lanes): `(u, S)` from `e`, `de`, `dde` and `int(S)`
    /// ([`PidSmcGains::law_of`] with these gains).
    #[inline(always)]
    pub fn law_of<T: Real>(&self, e: [T; 3], de: [T; 3], dde: [T; 3], int_s: [T; 3]) -> ([T; 3], [T; 3]) {
        PidSmcGains::splat(self).law_of(e, de, dde, int_s)
    }
}

/// The seven gains of a [`PidSmc`] (eqs 25-28), each as a `G`: the
/// step kernels' per-joint values (`[T; 3]`, [`PidSmcGains`]) or a lone
/// run's one vector across the joints.
#[derive(Debug, Clone, Copy)]
pub struct PidSmcGainSet<G> {
    pub(crate) kp: G,
    pub(crate) kd1: G,
    pub(crate) kd2: G,
    pub(crate) k: G,
    pub(crate) ki: G,
    pub(crate) a1: G,
    pub(crate) a2: G,
}

impl<G> PidSmcGainSet<G> {
    /// `c`'s gains, each through `g`.
    #[inline(always)]
    pub fn of(c: &PidSmc, g: impl Fn(&Gains) -> G) -> Self {
        Self {
            kp: g(&c.kp),
            kd1: g(&c.kd1),
            kd2: g(&c.kd2),
            k: g(&c.k),
            ki: g(&c.ki),
            a1: g(&c.a1),
            a2: g(&c.a2),
        }
    }
}

/// The gains of a [`PidSmc`] as values of the step kernels' scalar `T`,
/// made once per run or lane group: a lane group's gains are then vectors
/// in memory, which the law's products read as operands, where gains
/// splatted at each stage cost one broadcast per gain and stage (holding
/// them as vectors saved 13.7 of a PID-SMC batch's 468.5 instructions per
/// sample-step; docs/performance.md, session 14).
pub type PidSmcGains<T> = PidSmcGainSet<[T; 3]>;

impl<T: Real> PidSmcGainSet<[T; 3]> {
    /// `c`'s gains in every lane.
    #[inline(always)]
    pub fn splat(c: &PidSmc) -> Self {
        Self::of(c, |v| build(|i| T::splat(v[i])))
    }

    /// Eqs 25-28: `(u, S)` from `e`, `de`, `dde` and `int(S)`.
    #[inline(always)]
    pub fn law_of(&self, e: [T; 3], de: [T; 3], dde: [T; 3], int_s: [T; 3]) -> ([T; 3], [T; 3]) {
        // Horner-like chains of fused multiply-adds (`Real::mul_add`, one
        // rounding each; docs/model.md section 17). The closures are always
        // inlined: with wider lane types LLVM left them out of line, calls
        // per lane and per stage (docs/performance.md "Session 15").
        let s: [T; 3] = build(
            #[inline(always)]
            |i| self.a1[i].mul_add(e[i], self.a2[i].mul_add(de[i], dde[i])),
        ); // eq 25
        let u = build(
            #[inline(always)]
            |i| {
                let switching = self.k[i] * s[i].sgn(); // eq 28
                let integral = self.ki[i].mul_add(int_s[i], switching);
                // eq 27
                self.kp[i].mul_add(
                    e[i],
                    self.kd1[i].mul_add(de[i], self.kd2[i].mul_add(dde[i], integral)),
                )
            },
        );
        (u, s)
    }
}

impl Law for PidSmc {
    #[inline(always)]
    fn control(&self, ctx: &Ctx, xc: &CtrlState) -> (V3, CtrlState) {
        let dde = ctx.r.qdd - ctx.qdd;
        let (u, s) = self.law_of(ctx.e().into(), ctx.de().into(), dde.into(), [xc[0], xc[1], xc[2]]);
        let mut dxc = CtrlState::zeros();
        dxc.fixed_rows_mut::<3>(0).copy_from(&V3::from(s)); // d/dt int(S)
        (u.into(), dxc)
    }

    fn filter(&self) -> Option<V3> {
        Some(V3::from(self.gamma.three()))
    }

    fn linear_gains(&self, _nominal: &Plant, _q: &V3) -> LinearGains {
        LinearGains {
            kp: diag(&self.kp),
            kv: diag(&self.kd1),
            ka: diag(&self.kd2),
        }
    }
}

impl Params for PidSmc {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        f("kp", Shape::Vector(self.kp.len()), self.kp.as_mut_slice());
        f("kd1", Shape::Vector(self.kd1.len()), self.kd1.as_mut_slice());
        f("kd2", Shape::Vector(self.kd2.len()), self.kd2.as_mut_slice());
        f("k", Shape::Vector(self.k.len()), self.k.as_mut_slice());
        f("ki", Shape::Vector(self.ki.len()), self.ki.as_mut_slice());
        f("a1", Shape::Vector(self.a1.len()), self.a1.as_mut_slice());
        f("a2", Shape::Vector(self.a2.len()), self.a2.as_mut_slice());
        f(
            "gamma",
            Shape::Vector(self.gamma.len()),
            self.gamma.as_mut_slice(),
        );
    }

    /// The sign conditions of the theorem: `kI > 0` (29), `kd2 > 0` (30),
    /// `A1, A2 > 0` (positive definite, eq 22), `k >= 0`, `gamma > 0`
    /// (eq 12), `kp, kd1` finite. The equalities (31)-(32) and the bound (33)
    /// are reported by `check_conditions`, not enforced.
    fn validate(&self) -> Result<()> {
        Range::Finite.check_all("kp", self.kp.as_slice())?;
        Range::Finite.check_all("kd1", self.kd1.as_slice())?;
        Range::Positive.check_all("kd2", self.kd2.as_slice())?;
        Range::NonNegative.check_all("k", self.k.as_slice())?;
        Range::Positive.check_all("ki", self.ki.as_slice())?;
        Range::Positive.check_all("a1", self.a1.as_slice())?;
        Range::Positive.check_all("a2", self.a2.as_slice())?;
        Range::Positive.check_all("gamma", self.gamma.as_slice())
    }
}

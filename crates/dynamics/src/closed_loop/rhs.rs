//! The closed-loop right-hand side of the general (nalgebra) path, one run
//! at a time, and [`Derivative`], the right-hand side of one RK4 stage for
//! benchmarks and tests.

use super::lanes::kernel_derivative;
use super::types::{StageOut, State};
use crate::controllers::model::NominalModel;
use crate::controllers::{ControllerSpec, CtrlState, Ctx, Law};
use crate::error::Result;
use crate::filter;
use crate::params::Params;
use crate::plant::{Plant, PlantCoefficients};
use crate::real::Real;
use crate::scenario::Scenario;
use crate::trajectory::RefSample;
use crate::V3;

/// The run mode: what the law sees and what drives the motors during a
/// step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Drive {
    /// Ideal measurement, no filter: the law runs at every stage and its
    /// output drives the motors.
    Direct,
    /// Ideal measurement behind the low-pass filter `gamma` (eq 13): the law
    /// runs at every stage and feeds the filter; the motors see the filter
    /// state `u_f`.
    Filtered {
        /// Filter bandwidth, rad/s.
        gamma: V3,
    },
    /// Measured mode, no filter: the law's output `u`, held since the last
    /// sample (zero-order hold), drives the motors.
    Held {
        /// The held output, V.
        u: V3,
    },
    /// Measured mode behind the filter: the held output feeds the filter.
    HeldFiltered {
        /// The held output, V.
        u: V3,
        /// Filter bandwidth, rad/s.
        gamma: V3,
    },
}

impl Drive {
    /// The mode of a law with the filter `gamma` (if any), in measured mode
    /// or not. A measured run holds zero until its first sample, which is
    /// taken before its first step.
    pub(super) fn new(gamma: Option<V3>, measured: bool) -> Self {
        match (measured, gamma) {
            (false, None) => Drive::Direct,
            (false, Some(gamma)) => Drive::Filtered { gamma },
            (true, None) => Drive::Held { u: V3::zeros() },
            (true, Some(gamma)) => Drive::HeldFiltered {
                u: V3::zeros(),
                gamma,
            },
        }
    }

    /// Measured mode: hold `u` until the next sample (no effect otherwise).
    #[inline]
    pub(super) fn hold(&mut self, new: V3) {
        if let Drive::Held { u } | Drive::HeldFiltered { u, .. } = self {
            *u = new;
        }
    }
}

/// Everything the right-hand side needs that is fixed during a step.
pub(super) struct Loop<'a> {
    pub(super) plant: &'a PlantCoefficients,
    pub(super) nominal: &'a Plant,
    /// `NominalModel::new(nominal)`, built once per run.
    pub(super) model: &'a NominalModel,
    pub(super) controller: &'a ControllerSpec,
    pub(super) drive: Drive,
    /// The amplifiers: the voltage the motors see ([`crate::actuator::Actuator::applied`]).
    pub(super) amplifier: &'a crate::actuator::Actuator,
}

// Always inlined, down to the plant and the laws: into
// `lockstep::GeneralSteps`, which compiles the general path for each
// instruction set (a fused multiply-add left in baseline code is a call to
// a software `fma`).
impl Loop<'_> {
    /// The derivative at `x`, with `sc = (sin q2, cos q2)` of `x.q` as
    /// the step's stages take it (`trig::StageSines`; the first stage's,
    /// or a lone evaluation's, is `Real::sin_cos(x.q[1])`).
    #[inline(always)]
    pub(super) fn rhs(
        &self,
        t: f64,
        x: &State,
        sc: (f64, f64),
        r: RefSample,
        tau_d: V3,
    ) -> (State, StageOut) {
        // One match per stage: the filter derivative (eq 13) is taken in
        // the arms behind the filter, zero in the others.
        let (u, dxc, u_app, qdd, du_f) = match self.drive {
            Drive::HeldFiltered { u, gamma } => {
                let v = self.amplifier.applied(&x.u_f);
                let qdd = self.plant.acceleration_sc(sc, &x.qd, &v, &tau_d);
                let du_f = filter::derivative(&gamma, &u, &x.u_f);
                (u, CtrlState::zeros(), v, qdd, du_f)
            }
            Drive::Held { u } => {
                let v = self.amplifier.applied(&u);
                let qdd = self.plant.acceleration_sc(sc, &x.qd, &v, &tau_d);
                (u, CtrlState::zeros(), v, qdd, V3::zeros())
            }
            Drive::Filtered { gamma } => {
                // Behind the filter the motor sees the state u_f, so the true
                // acceleration is known before the law runs (docs/model.md section 6.1).
                let v = self.amplifier.applied(&x.u_f);
                let qdd = self.plant.acceleration_sc(sc, &x.qd, &v, &tau_d);
                let (u, dxc) = self.law(t, x, sc, &r, qdd);
                let du_f = filter::derivative(&gamma, &u, &x.u_f);
                (u, dxc, v, qdd, du_f)
            }
            Drive::Direct => {
                let (u, dxc) = self.law(t, x, sc, &r, V3::zeros());
                let v = self.amplifier.applied(&u);
                let qdd = self.plant.acceleration_sc(sc, &x.qd, &v, &tau_d);
                (u, dxc, v, qdd, V3::zeros())
            }
        };
        let e = r.q - x.q;
        let d = State {
            q: x.qd,
            qd: qdd,
            u_f: du_f,
            xc: dxc,
            iae: e.abs(),
            isv: u_app.component_mul(&u_app),
        };
        (d, StageOut { r, e, u, u_app })
    }

    #[inline(always)]
    fn law(&self, t: f64, x: &State, sc: (f64, f64), r: &RefSample, qdd: V3) -> (V3, CtrlState) {
        self.law_at(t, x.q, sc, x.qd, qdd, &x.xc, r)
    }

    /// The law at `q`, `qd` (`sc`: `(sin q2, cos q2)` of `q`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn law_at(
        &self,
        t: f64,
        q: V3,
        sc: (f64, f64),
        qd: V3,
        qdd: V3,
        xc: &CtrlState,
        r: &RefSample,
    ) -> (V3, CtrlState) {
        let ctx = Ctx {
            t,
            q,
            sc,
            qd,
            r,
            qdd,
            nominal: self.nominal,
        };
        // Static dispatch so each law inlines into the loop.
        match self.controller {
            ControllerSpec::PidSmc(c) => c.control(&ctx, xc),
            ControllerSpec::Ctc(c) => c.control_with(self.model, &ctx, xc),
            ControllerSpec::Smc(c) => c.control_with(self.model, &ctx, xc),
            ControllerSpec::Iosmc(c) => c.control_with(self.model, &ctx, xc),
            ControllerSpec::OpenLoop(c) => c.control(&ctx, xc),
        }
    }
}

/// The closed-loop right-hand side at one time: what one RK4 stage of a
/// run evaluates (ideal measurement), for benchmarks and tests. The four
/// laws go through the generic step kernel (its `f64` case), the open
/// loop through the nalgebra path, as in an unrecorded run.
pub struct Derivative<'a> {
    controller: &'a ControllerSpec,
    nominal: Plant,
    model: NominalModel,
    plant: PlantCoefficients,
    scale: f64,
    t: f64,
    r: RefSample,
    tau_d: V3,
}

impl<'a> Derivative<'a> {
    /// The right-hand side of `controller` on `sc` at time `t`: the plant
    /// phase, reference and active disturbance terms of that time.
    pub fn new(sc: &Scenario, controller: &'a ControllerSpec, t: f64) -> Result<Self> {
        sc.validate()?;
        controller.validate_scara()?;
        crate::error::Range::Finite.check_all("t", &[t])?;
        let plant = sc.plant_at(t);
        let on = &sc.disturbance.t_on;
        let mut unscaled = sc.disturbance.clone();
        unscaled.scale = 1.0;
        Ok(Self {
            controller,
            nominal: sc.nominal_plant(),
            model: NominalModel::new(&sc.nominal_plant()),
            plant: plant.coefficients(),
            scale: sc.disturbance.scale,
            t,
            r: sc.trajectory.sample(t),
            tau_d: unscaled.torque(t, |k| t >= on[k]),
        })
    }

    /// `dx/dt` at `x`.
    #[inline]
    pub fn eval(&self, x: &State) -> State {
        if let Some(d) = kernel_derivative(
            &self.plant,
            &self.nominal.actuator,
            self.controller,
            &self.model,
            self.scale,
            x,
            &self.r,
            self.tau_d,
        ) {
            return d;
        }
        let lp = Loop {
            plant: &self.plant,
            nominal: &self.nominal,
            model: &self.model,
            controller: self.controller,
            drive: Drive::new(self.controller.law().filter(), false),
            amplifier: &self.nominal.actuator,
        };
        lp.rhs(self.t, x, Real::sin_cos(x.q[1]), self.r, self.tau_d * self.scale)
            .0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generic kernel's right-hand side is `Loop::rhs`'s ideal
    /// branches (filtered and direct) operation for operation, for every
    /// law it takes: bit-identical derivatives, on a perturbed nominal
    /// model and states away from the initial ones (IOSMC's estimates
    /// too).
    #[test]
    fn kernel_rhs_is_loop_rhs_bit_for_bit() {
        let mut sc = Scenario::paper();
        sc.disturbance.scale = 1.3;
        sc.robot.mass = [1.1, 0.7, 0.55];
        // And with voltage limits that bind on the states below (|u_f| up
        // to 3 V) on two joints.
        let mut limited = sc.clone();
        limited.actuator.u_max = [2.0, f64::INFINITY, 1.0];
        for (name, c) in crate::controllers::kernel_laws() {
            kernel_rhs_matches(&sc, &name, &c);
            kernel_rhs_matches(&limited, &format!("{name} limited"), &c);
        }
    }

    fn kernel_rhs_matches(sc: &Scenario, name: &str, c: &ControllerSpec) {
        let c = c.clone();
        for k in 0..50 {
            let t = 0.123 * k as f64;
            let d = Derivative::new(sc, &c, t).unwrap();
            let x0 = State::initial(sc, &c);
            let f = k as f64;
            let x = State {
                q: x0.q + V3::new(0.1 * f.sin(), -0.05 * f, 0.3 * f.cos()),
                qd: V3::new(f.cos(), 0.5 - 0.1 * f, -0.0),
                u_f: V3::new(3.0 * f.sin(), -2.0, 0.01 * f),
                xc: CtrlState::from_fn(|i, _| {
                    x0.xc[i] * (1.0 + 0.01 * f) + if i < 3 { 0.02 * f - i as f64 } else { 0.0 }
                }),
                ..x0
            };
            let lp = Loop {
                plant: &d.plant,
                nominal: &d.nominal,
                model: &d.model,
                controller: &c,
                drive: Drive::new(c.law().filter(), false),
                amplifier: &d.nominal.actuator,
            };
            let want = lp.rhs(t, &x, Real::sin_cos(x.q[1]), d.r, d.tau_d * d.scale).0;
            let got = d.eval(&x);
            let bits = |s: &State| {
                let v: Vec<u64> = [s.q, s.qd, s.u_f, s.iae, s.isv]
                    .iter()
                    .flat_map(|v| v.iter().map(|x| x.to_bits()))
                    .chain(s.xc.iter().map(|x| x.to_bits()))
                    .collect();
                v
            };
            assert_eq!(bits(&got), bits(&want), "{name} t = {t}");
        }
    }
}

//! The four controllers of Table 1 and an open-loop `u = 0` for tests.
//!
//! Each law maps the measured state to a voltage `u` and may carry its own
//! states (the PID-SMC integral of `S`, the IOSMC parameter estimates),
//! which the RK4 loop integrates with everything else. The model-based laws
//! (CTC, SMC, IOSMC) use the **nominal** plant, the parameters before any
//! event; none sees the disturbance.

mod common;
mod ctc;
pub mod gains;
mod iosmc;
pub mod model;
mod pid_smc;
mod smc;

pub use ctc::Ctc;
pub use gains::{AdaptationGains, Gains, JointValues, MAX_JOINTS};
pub use iosmc::Iosmc;
pub use pid_smc::{PidSmc, PidSmcGainSet, PidSmcGains};
pub use smc::Smc;

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Expected, Got, Result};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::trajectory::RefSample;
use crate::{M3, V3};

/// Largest number of controller states (IOSMC: 9 parameter estimates).
pub const MAX_STATES: usize = 9;
/// Controller state vector (unused entries stay zero).
pub type CtrlState = SVector<f64, MAX_STATES>;

/// What a law sees at one RK4 stage.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a> {
    /// Time, s.
    pub t: f64,
    /// Measured joint positions.
    pub q: V3,
    /// `(sin q2, cos q2)` of `q`, as the loop evaluated it for this stage
    /// (`Real::sin_cos(q[1])` at a step's first stage and at a sample,
    /// the angle sum from it at the later stages: docs/model.md section
    /// 9, *Stage sines and one division*); the model-based laws read it
    /// instead of evaluating their own.
    pub sc: (f64, f64),
    /// Measured joint velocities.
    pub qd: V3,
    /// Reference at `t`.
    pub r: &'a RefSample,
    /// The plant's true acceleration; only meaningful for laws behind the
    /// filter (it depends on `u_f`, a state, so there is no algebraic loop).
    pub qdd: V3,
    /// The nominal plant (model-based laws only).
    pub nominal: &'a Plant,
}

impl Ctx<'_> {
    /// Tracking error `e = q_d - q` (eq 23).
    #[inline]
    pub fn e(&self) -> V3 {
        self.r.q - self.q
    }
    /// `de = qd_d - qd`.
    #[inline]
    pub fn de(&self) -> V3 {
        self.r.qd - self.qd
    }
}

/// Linear part of a law around the reference, in volts:
/// `u ~ kp e + kv de + ka dde` (switching terms left out). Used only by the
/// step-size bound ([`crate::stability`]).
#[derive(Debug, Clone, Copy)]
pub struct LinearGains {
    /// Volts per rad of `e`.
    pub kp: M3,
    /// Volts per rad/s of `de`.
    pub kv: M3,
    /// Volts per rad/s^2 of `dde`.
    pub ka: M3,
}

/// A control law.
pub trait Law {
    /// Voltage `u` and the derivative of the law's own states.
    fn control(&self, ctx: &Ctx, xc: &CtrlState) -> (V3, CtrlState);
    /// Initial controller states.
    fn initial_state(&self, _nominal: &Plant) -> CtrlState {
        CtrlState::zeros()
    }
    /// Filter bandwidth `gamma` if the law sits behind the low-pass filter.
    fn filter(&self) -> Option<V3>;
    /// Linearisation for the stability bound.
    fn linear_gains(&self, nominal: &Plant, q: &V3) -> LinearGains;
}

pub use crate::real::sat;

/// Which controller, with its gains. Serialises as `{"kind": "pid_smc", ...}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
// Inline gains (up to MAX_JOINTS) keep each law `Copy`, so the lane kernel
// copies it into a group by value; a spec is made once per batch, so its
// size costs nothing per step.
#[allow(clippy::large_enum_variant)]
pub enum ControllerSpec {
    /// The proposed model-free PID-SMC (eqs 25-28).
    PidSmc(PidSmc),
    /// Computed-torque control (Table 1).
    Ctc(Ctc),
    /// Sliding-mode control on the nominal model (Table 1).
    Smc(Smc),
    /// Slotine-Li adaptive sliding mode ("IOSMC", Table 1; docs/model.md section 6.5).
    Iosmc(Iosmc),
    /// `u = 0`: the free robot, for invariance tests.
    OpenLoop(OpenLoop),
}

/// The controller names accepted by [`ControllerSpec::by_name`].
pub const NAMES: &[&str] = &["pid_smc", "ctc", "smc", "iosmc", "open_loop"];

impl ControllerSpec {
    /// A controller with Table 1's gains, by name.
    pub fn by_name(name: &str) -> Result<Self> {
        Ok(match name {
            "pid_smc" => Self::PidSmc(PidSmc::default()),
            "ctc" => Self::Ctc(Ctc::default()),
            "smc" => Self::Smc(Smc::default()),
            "iosmc" => Self::Iosmc(Iosmc::default()),
            "open_loop" => Self::OpenLoop(OpenLoop),
            _ => {
                return Err(Error::UnknownController {
                    name: name.into(),
                    known: NAMES[..4].into(),
                })
            }
        })
    }

    /// The name of this controller.
    pub fn name(&self) -> &'static str {
        match self {
            Self::PidSmc(_) => "pid_smc",
            Self::Ctc(_) => "ctc",
            Self::Smc(_) => "smc",
            Self::Iosmc(_) => "iosmc",
            Self::OpenLoop(_) => "open_loop",
        }
    }

    /// [`Params::validate`] and the SCARA's gain counts: three per gain
    /// name (one per joint) and IOSMC's nine adaptation gains (its nine
    /// estimated parameters, docs/model.md section 6.5). A controller made
    /// for another robot (`PidSmc(kd1=[...7 values])`) is refused naming
    /// the gain; any robot's general path broadcasts uniform gains instead
    /// ([`crate::arm::ArmLaw::from_spec`]).
    pub fn validate_scara(&self) -> Result<()> {
        self.validate()?;
        let want = |path: &str| if path == "adaptation_gain" { MAX_STATES } else { 3 };
        let wrong: Vec<_> = self
            .param_list()
            .into_iter()
            .filter(|(path, shape, _)| shape.len() != want(path))
            .collect();
        // Name a gain the user gave per joint before one broadcast from a
        // default.
        let uniform = |v: &[f64]| v.iter().all(|&x| x == v[0]);
        let first = wrong.iter().position(|(_, _, v)| !uniform(v)).unwrap_or(0);
        match wrong.into_iter().nth(first) {
            Some((path, _, values)) => Err(Error::Shape {
                expected: Expected::Dims(vec![want(&path)]),
                path,
                got: Got::Numbers(values),
            }),
            None => Ok(()),
        }
    }

    /// Every per-joint gain, by name (IOSMC's adaptation gains, one per
    /// estimated parameter, are not per joint).
    fn joint_gains_mut(&mut self) -> Vec<(&'static str, &mut Gains)> {
        match self {
            Self::PidSmc(c) => vec![
                ("kp", &mut c.kp),
                ("kd1", &mut c.kd1),
                ("kd2", &mut c.kd2),
                ("k", &mut c.k),
                ("ki", &mut c.ki),
                ("a1", &mut c.a1),
                ("a2", &mut c.a2),
                ("gamma", &mut c.gamma),
            ],
            Self::Ctc(c) => vec![
                ("kp", &mut c.kp),
                ("kv", &mut c.kv),
                ("gamma", &mut c.filter.gamma),
            ],
            Self::Smc(c) => vec![
                ("k", &mut c.k),
                ("phi", &mut c.phi),
                ("c", &mut c.c),
                ("gamma", &mut c.filter.gamma),
            ],
            Self::Iosmc(c) => vec![
                ("k", &mut c.k),
                ("phi", &mut c.phi),
                ("c", &mut c.c),
                ("gamma", &mut c.filter.gamma),
            ],
            Self::OpenLoop(_) => Vec::new(),
        }
    }

    /// Make room for `len` values of the gain `path`, so gains for a robot
    /// of `len` joints can then be written (`PidSmc(kd1=[...7 values])`):
    /// every per-joint gain gets `len` entries, the others keeping their
    /// value where they are uniform (Table 1's are) and refused, naming
    /// them, where they are not; IOSMC's `adaptation_gain` is resized
    /// alone (`12 n` on an `n`-joint tree). `path` itself is overwritten
    /// next, so its old entries do not matter. Unknown paths are left to
    /// the write that follows, which names them.
    pub fn resize_gains(&mut self, path: &str, len: usize) -> Result<()> {
        let path = path.trim();
        let max = if path == "adaptation_gain" {
            12 * MAX_JOINTS
        } else {
            MAX_JOINTS
        };
        if len == 0 || len > max {
            return Err(Error::Shape {
                path: path.into(),
                expected: Expected::UpTo(max),
                got: Got::Values(len),
            });
        }
        if let Self::Iosmc(c) = self {
            if path == "adaptation_gain" {
                c.adaptation_gain = AdaptationGains::new(path, &vec![c.adaptation_gain[0]; len])?;
                return Ok(());
            }
        }
        let mut gains = self.joint_gains_mut();
        let Some(at) = gains.iter().position(|(name, _)| *name == path) else {
            return Ok(());
        };
        let first = gains[at].1[0];
        *gains[at].1 = Gains::new(path, &vec![first; len])?;
        for (name, g) in gains {
            let had = *g;
            *g = had.broadcast(len).ok_or_else(|| Error::Shape {
                path: name.into(),
                expected: Expected::PerJoint {
                    joints: len,
                    given: had.len(),
                },
                got: Got::Numbers(had.as_slice().to_vec()),
            })?;
        }
        Ok(())
    }

    /// The law as a trait object (for set-up code; the run loop matches).
    pub fn law(&self) -> &dyn Law {
        match self {
            Self::PidSmc(c) => c,
            Self::Ctc(c) => c,
            Self::Smc(c) => c,
            Self::Iosmc(c) => c,
            Self::OpenLoop(c) => c,
        }
    }
}

impl Params for ControllerSpec {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        match self {
            Self::PidSmc(c) => c.visit_mut(f),
            Self::Ctc(c) => c.visit_mut(f),
            Self::Smc(c) => c.visit_mut(f),
            Self::Iosmc(c) => c.visit_mut(f),
            Self::OpenLoop(_) => {}
        }
    }
    fn options(&self) -> Vec<(String, String, &'static [&'static str])> {
        match self {
            Self::Ctc(c) => c.options(),
            Self::Smc(c) => c.options(),
            Self::Iosmc(c) => c.options(),
            _ => Vec::new(),
        }
    }
    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        match self {
            Self::Ctc(c) => c.set_option(path, value),
            Self::Smc(c) => c.set_option(path, value),
            Self::Iosmc(c) => c.set_option(path, value),
            _ => Ok(false),
        }
    }
    fn validate(&self) -> Result<()> {
        match self {
            Self::PidSmc(c) => c.validate(),
            Self::Ctc(c) => c.validate(),
            Self::Smc(c) => c.validate(),
            Self::Iosmc(c) => c.validate(),
            Self::OpenLoop(_) => Ok(()),
        }
    }
}

/// Every law the step kernel takes, in each drive and option that
/// changes its code path: the four laws with Table 1's gains, CTC, SMC
/// and IOSMC behind the filter too (`lpf`), CTC with friction
/// compensation. For the tests that the kernel and the general path agree.
#[cfg(test)]
pub(crate) fn kernel_laws() -> Vec<(String, ControllerSpec)> {
    let mut out = Vec::new();
    for name in ["pid_smc", "ctc", "smc", "iosmc"] {
        out.push((name.to_string(), ControllerSpec::by_name(name).unwrap()));
        if name != "pid_smc" {
            let mut c = ControllerSpec::by_name(name).unwrap();
            assert!(c.set_option("lpf", "true").unwrap());
            out.push((format!("{name}+lpf"), c));
        }
    }
    let mut c = ControllerSpec::by_name("ctc").unwrap();
    assert!(c.set_option("friction_compensation", "true").unwrap());
    out.push(("ctc+friction".to_string(), c));
    out
}

/// `u = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OpenLoop;

impl Law for OpenLoop {
    fn control(&self, _ctx: &Ctx, _xc: &CtrlState) -> (V3, CtrlState) {
        (V3::zeros(), CtrlState::zeros())
    }
    fn filter(&self) -> Option<V3> {
        None
    }
    fn linear_gains(&self, _nominal: &Plant, _q: &V3) -> LinearGains {
        LinearGains {
            kp: M3::zeros(),
            kv: M3::zeros(),
            ka: M3::zeros(),
        }
    }
}

/// Optional low-pass filter in front of a comparison law (docs/model.md section 6.6: off by
/// default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionalFilter {
    /// Put the filter of eq 13 in front of the law.
    pub lpf: bool,
    /// Its bandwidth, rad/s (used only when `lpf`).
    pub gamma: Gains,
}

impl Default for OptionalFilter {
    fn default() -> Self {
        Self {
            lpf: false,
            gamma: Gains::from([20.0; 3]),
        }
    }
}

impl OptionalFilter {
    pub(crate) fn filter(&self) -> Option<V3> {
        self.lpf.then(|| V3::from(self.gamma.three()))
    }
}

//! Pure Rust core of `pidsmc`: the closed loop of the PID-SMC paper.
//!
//! One module per block of the paper's Fig. 1:
//!
//! | module | block | paper |
//! |---|---|---|
//! | [`robot`] | 3-link SCARA manipulator `M, C, G, F` | eqs 1, 52-58 |
//! | [`actuator`] | DC motors behind gears | eqs 2-5 |
//! | [`plant`] | robot + actuators, voltage in, acceleration out | eq 5 |
//! | [`filter`] | first-order low-pass filter on the control | eqs 12-13 |
//! | [`trajectory`] | reference `q_d(t)` | eqs 59-61 |
//! | [`disturbance`] | switched sinusoidal joint-torque disturbance | "Simulation tests" |
//! | [`controllers`] | PID-SMC, CTC, SMC, IOSMC | eqs 25-28, Table 1 |
//! | [`scenario`] | the standard test: all of the above plus events | "Simulation tests" |
//! | [`integrator`] | classic fixed-step RK4 | - |
//! | [`closed_loop`] | the closed-loop right-hand side and the run loop | Fig. 1 |
//! | [`measurement`] | noisy sampled measurement, differentiator, ZOH | Remark 3 |
//! | [`metrics`] | IAE, ISV, max error, chattering | eqs 62-63 |
//! | [`stability`] | the RK4 step-size bound of the stiffest mode | docs/model.md section 11 |
//! | [`sweep`] | parallel batches of parameter samples | - |
//! | [`arm`] | the closed loop and the four laws on any manipulator | Fig. 1, eqs 2-5, 25-28 |
//! | [`multibody`] | any fixed-base tree: URDF, DH, model library, RNEA/CRBA/ABA, `C`, regressor | eq 1, eq 7 |
//! | [`real`] | the scalar of the step kernels: `f64` or several samples in SIMD lanes | - |
//! | [`simd`] | the instruction set of the lane kernel, chosen at run time | - |
//! | [`trig`] | `sin_cos` of the kernels, generic over [`real::Real`], libm-independent | - |
//!
//! Vocabulary: `q`, `qd`, `qdd` joint position, velocity, acceleration;
//! `e = q_d - q` the tracking error (eq 23), `de`, `dde` its derivatives;
//! `u` the controller's voltage, `u_f` the filtered voltage (eq 13);
//! `s` a sliding variable; gains are named as in Table 1.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod actuator;
pub mod arm;
pub mod closed_loop;
pub mod controllers;
pub mod disturbance;
pub mod error;
pub mod filter;
pub mod integrator;
pub mod measurement;
pub mod metrics;
pub mod multibody;
pub mod params;
pub mod plant;
pub mod real;
pub mod robot;
pub mod scenario;
pub mod signals;
pub mod simd;
pub mod stability;
pub mod sweep;
pub mod trajectory;
pub mod trig;

pub use closed_loop::{simulate, Recording, SimOptions, SimOutput, Status};
pub use controllers::ControllerSpec;
pub use error::{Error, Result};
pub use scenario::Scenario;

/// 3-vector of joint quantities.
pub type V3 = nalgebra::Vector3<f64>;
/// 3x3 joint-space matrix.
pub type M3 = nalgebra::Matrix3<f64>;

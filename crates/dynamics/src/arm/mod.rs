//! The closed loop of Fig. 1 on any manipulator: a fixed-base kinematic
//! tree of [`crate::multibody`] with `n` joints, a DC motor behind a gear on
//! every joint (eqs 2-5), the low-pass filter of eqs 12-13, and the four
//! laws of Table 1 on `n` joints, integrated by classic RK4.
//!
//! The paper's SCARA keeps its own folded, SIMD-laned path
//! ([`crate::closed_loop`]); this one is general and is checked against it
//! (the SCARA as a tree, same reference and disturbance: the same IAE and
//! ISV, `tests/arm.rs`).
//!
//! | file | job |
//! |---|---|
//! | `scenario.rs` | [`ArmScenario`]: robot parameters per body and joint, actuators, reference, disturbance, events, parameter paths |
//! | `standard.rs` | [`ArmScenario::standard`]: the paper's standard test scaled to a robot (docs/model.md section 17) |
//! | `laws.rs` | the four laws on `n` joints, built from a [`crate::ControllerSpec`] |
//! | `stability.rs` | the RK4 step-size bound on `n` joints (docs/model.md section 11) |
//! | `batch.rs` | batches of samples in parallel ([`run_arm_batch`]) |
//! | `lanes.rs` | PID-SMC batches stepped in SIMD lanes across samples, bit for bit the lone runs |
//! | `wire.rs` | the scenario as exact JSON |
//! | `run.rs` | [`simulate_arm`]: set-up checks, the RK4 loop, metrics, divergence |

// Joint-indexed arrays side by side (gains, states, reference rows) read
// best as `for i in 0..n`.
#![allow(clippy::needless_range_loop)]

mod batch;
mod lanes;
mod laws;
mod run;
mod scenario;
mod stability;
mod standard;
mod wire;

pub use batch::{run_arm_batch, validate_arm_batch, ArmRow};
pub use laws::ArmLaw;
pub use run::{simulate_arm, ArmOutput, ArmRecording};
pub use scenario::{
    ArmActuators, ArmDisturbance, ArmEvents, ArmMeasurement, ArmReference, ArmRobot, ArmScenario,
};
pub use stability::{check_step, step_bound};
pub use standard::{StandardRule, TORQUE_FACTOR, TORQUE_FLOOR, VOLTAGE_SCALE};

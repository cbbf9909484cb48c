//! The closed loop of Fig. 1 and its run loop.
//!
//! State: `q, qd` (robot), `u_f` (filter, eq 13), the controller's own
//! states, and the IAE/ISV integrals (eqs 62-63), all advanced together by
//! RK4 with the controller evaluated at every stage.
//!
//! Two step codes, chosen per run by what it needs ([`Kernel`]):
//!
//! - PID-SMC, CTC, SMC and IOSMC with ideal measurement and no recording
//!   (what sweeps run most) go through the generic kernel of
//!   `closed_loop/lanes.rs`: the physics and the laws generic over
//!   [`crate::real::Real`], `f64` for a lone run and four samples per SIMD
//!   lane group in a batch, bit-identical either way;
//! - every other run (the open loop, the measured mode, a recorded run)
//!   goes through `Loop::rhs` (one run at a time; its laws call the same
//!   generic `law_of`).
//!
//! The choice never changes a result (tested bit for bit).
//!
//! Both read the time signals from one [`crate::signals::Signals`] per lockstep group
//! (`run_lockstep`), so a batch evaluates the reference and the
//! disturbance once per step for all its samples.
//!
//! | file | job |
//! |---|---|
//! | `types.rs` | the state, the options, the status, the output |
//! | `rhs.rs` | the general right-hand side and [`Derivative`] |
//! | `phases.rs` | the plant of each phase, by step |
//! | `run.rs` | one run: set-up checks, the general step, closing |
//! | `lockstep.rs` | a group of runs stepped together; which step code runs ([`Kernel`]) |
//! | `lanes.rs` | the generic step kernel (the four laws, ideal), SIMD lanes |

mod joints;
mod lanes;
mod lockstep;
mod phases;
mod rhs;
mod run;
mod types;

pub use rhs::Derivative;
pub use run::MAX_RECORDING_BYTES;
pub(crate) use types::exceeds;
pub use types::{Recording, SimOptions, SimOutput, StageOut, State, Status, RUNAWAY_Q, RUNAWAY_QD};

pub(crate) use lockstep::run_lockstep;
pub use lockstep::Kernel;
pub(crate) use run::{checked_steps, Run};

use crate::controllers::ControllerSpec;
use crate::error::Result;
use crate::params::Params;
use crate::scenario::Scenario;

/// Validate, check the step against the stability bound, and run the
/// scenario under the controller with classic RK4.
///
/// Events (disturbance switches, parameter jumps) take effect at the step
/// boundary at their time, so no RK4 step straddles a discontinuity.
pub fn simulate(sc: &Scenario, controller: &ControllerSpec, opts: &SimOptions) -> Result<SimOutput> {
    sc.validate()?;
    controller.validate_scara()?;
    let n_steps = checked_steps(sc, controller, opts)?;
    let mut run = Run::new(sc, controller, opts, n_steps)?;
    let mut signals = run.signals(sc);
    run_lockstep(std::slice::from_mut(&mut run), &mut signals, opts.interrupt)?;
    Ok(run.output())
}

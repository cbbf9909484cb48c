//! The paper's standard test ("Simulation tests" section): robot, actuators,
//! reference, disturbance schedule, the parameter jump at 3 s, the initial
//! state and the horizon, all as dotted parameters.

use serde::{Deserialize, Serialize};

use crate::actuator::Actuator;
use crate::disturbance::Disturbance;
use crate::error::{Allowed, Error, Expected, Got, Range, Result};
use crate::measurement::{Measurement, Mode};
use crate::params::{Params, Shape};
use crate::plant::Plant;
use crate::robot::{ModelVariant, Scara};
use crate::trajectory::{RefSample, Trajectory};
use crate::V3;

/// Plant parameter changes at given times (the 3 s mass and friction jump).
///
/// Event `i` fires at `time[i]`: every link mass grows by `mass_delta[i, j]`
/// and the friction coefficients become `viscous[i, j]` and `coulomb[i, j]`.
/// Events are cumulative in time order. Only the plant changes: the
/// controllers keep the nominal (pre-event) model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Events {
    /// Event times, s, shape (E,); must lie on the step grid.
    pub time: Vec<f64>,
    /// Mass increments, kg, shape (E, 3).
    pub mass_delta: Vec<f64>,
    /// Viscous friction after the event, N m s/rad, shape (E, 3).
    pub viscous: Vec<f64>,
    /// Coulomb friction after the event, N m, shape (E, 3).
    pub coulomb: Vec<f64>,
}

impl Default for Events {
    /// docs/model.md section 8: at 3 s, masses + 0.5 kg, "dynamic 1.3, static 0.4" read as
    /// Coulomb `p = 1.3` and viscous `v = 0.4`.
    fn default() -> Self {
        Self {
            time: vec![3.0],
            mass_delta: vec![0.5; 3],
            viscous: vec![0.4; 3],
            coulomb: vec![1.3; 3],
        }
    }
}

/// Initial state of the robot (the filter and controller states start at
/// zero; IOSMC estimates start at the nominal parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// Joint positions, rad (paper: 0).
    pub q: [f64; 3],
    /// Joint velocities, rad/s (paper: 0).
    pub qd: [f64; 3],
}

/// One complete simulation set-up, controller aside.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The manipulator, nominal (pre-event) parameters.
    pub robot: Scara,
    /// The motors.
    pub actuator: Actuator,
    /// The reference `q_d(t)`.
    pub trajectory: Trajectory,
    /// The external torque disturbance.
    pub disturbance: Disturbance,
    /// Plant parameter jumps.
    pub events: Events,
    /// Initial robot state.
    pub initial: Initial,
    /// Final time `t_f`, s (not given in the paper; docs/model.md section 8: 10 s).
    pub t_final: f64,
    /// Start of the window for `max |e|`, s (5 s, as issue 3 reports).
    pub settle_time: f64,
    /// Ideal (default) or measured mode.
    #[serde(default)]
    pub measurement: Measurement,
}

impl Default for Scenario {
    fn default() -> Self {
        Self::paper()
    }
}

impl Scenario {
    /// The paper's standard test with the defaults of docs/model.md section 2.
    pub fn paper() -> Self {
        Self {
            robot: Scara::default(),
            actuator: Actuator::default(),
            trajectory: Trajectory::default(),
            disturbance: Disturbance::default(),
            events: Events::default(),
            initial: Initial::default(),
            t_final: 10.0,
            settle_time: 5.0,
            measurement: Measurement::default(),
        }
    }

    /// The nominal plant: the parameters before any event, which is what
    /// the model-based controllers know.
    pub fn nominal_plant(&self) -> Plant {
        Plant {
            robot: self.robot,
            actuator: self.actuator,
        }
    }

    /// Number of events E.
    pub fn n_events(&self) -> usize {
        self.events.time.len()
    }

    /// The plant in force from each event on, in time order:
    /// `(time, plant)`, starting with `(0, nominal)`.
    pub fn plant_phases(&self) -> Vec<(f64, Plant)> {
        let mut order: Vec<usize> = (0..self.n_events()).collect();
        order.sort_by(|&a, &b| self.events.time[a].total_cmp(&self.events.time[b]));
        let mut phases = vec![(0.0, self.nominal_plant())];
        let mut plant = self.nominal_plant();
        for i in order {
            for j in 0..3 {
                plant.robot.mass[j] += self.events.mass_delta[3 * i + j];
                plant.robot.viscous[j] = self.events.viscous[3 * i + j];
                plant.robot.coulomb[j] = self.events.coulomb[3 * i + j];
            }
            phases.push((self.events.time[i], plant));
        }
        phases
    }

    /// [`Scenario::check_grid`] after refusing a run of more than
    /// `max_steps` RK4 steps (`t_final / dt`), before any work: a
    /// `dt = 1e-12` would otherwise run for hours. Returns the number of steps.
    pub fn check_steps(&self, dt: f64, max_steps: usize) -> Result<usize> {
        Range::Positive.check(|| "dt".into(), dt)?;
        let steps = self.t_final / dt;
        if steps > max_steps as f64 {
            return Err(Error::TooLarge {
                path: "dt".into(),
                value: dt,
                limit: max_steps as f64,
                what: format!(
                    "t_final / dt = {} s / {} s = {} RK4 steps",
                    crate::error::num(self.t_final),
                    crate::error::num(dt),
                    crate::error::num(steps.round())
                ),
                hint: "use a larger dt, or pass max_steps= to allow the run".into(),
            });
        }
        self.check_grid(dt)
    }

    /// The plant phases in time order, covering `[0, inf)`: the nominal
    /// plant from 0, then the plant after each event, events cumulative in
    /// time order (docs/model.md section 8). Two events at one time give a
    /// phase of zero length. The run switches at the step boundary of each
    /// event time, so on the step grid the plant of step `n` is
    /// [`Scenario::plant_at`]`(n dt)`.
    pub fn phases(&self) -> Vec<PlantPhase> {
        let list = self.plant_phases();
        let ends: Vec<f64> = list.iter().skip(1).map(|p| p.0).chain([f64::INFINITY]).collect();
        list.into_iter()
            .zip(ends)
            .map(|((start, plant), end)| PlantPhase { start, end, plant })
            .collect()
    }

    /// The plant in force at time `t`: the last phase with `start <= t`
    /// (the nominal plant before the first event).
    pub fn plant_at(&self, t: f64) -> Plant {
        let phases = self.plant_phases();
        phases
            .iter()
            .rev()
            .find(|(t0, _)| *t0 <= t)
            .map_or(phases[0].1, |p| p.1)
    }

    /// The reference of eqs 59-61 at `t` (docs/model.md section 7): `q_d`,
    /// `qd_d`, `qdd_d`. The third derivative is
    /// [`crate::trajectory::Trajectory::jerk`].
    pub fn reference_at(&self, t: f64) -> RefSample {
        self.trajectory.sample(t)
    }

    /// The disturbance torque at `t`, N m, `disturbance.scale` applied,
    /// with the terms switched on at or before `t` (a term switches on at
    /// the step that starts at its `t_on`):
    /// `scale * sum_k [t >= t_on,k] a_k sin(w_k t + phi_k)`.
    pub fn disturbance_at(&self, t: f64) -> V3 {
        let on = &self.disturbance.t_on;
        self.disturbance.torque(t, |k| t >= on[k])
    }

    /// The time derivative of [`Scenario::disturbance_at`] between
    /// switch-on times, N m/s (the jumps at the switch-ons left out).
    pub fn disturbance_rate_at(&self, t: f64) -> V3 {
        let on = &self.disturbance.t_on;
        self.disturbance.rate(t, |k| t >= on[k])
    }

    /// Every time that must lie on the step grid, with its path:
    /// `t_final`, each event time, each disturbance switch-on time and, in
    /// measured mode, the sample time.
    pub fn grid_times(&self) -> Vec<(String, f64)> {
        let mut out = vec![("t_final".to_string(), self.t_final)];
        out.extend(
            self.events
                .time
                .iter()
                .enumerate()
                .map(|(i, &t)| (format!("events.time[{i}]"), t)),
        );
        out.extend(
            self.disturbance
                .t_on
                .iter()
                .enumerate()
                .map(|(i, &t)| (format!("disturbance.t_on[{i}]"), t)),
        );
        if self.measurement.mode == Mode::Measured {
            out.push(("measurement.sample_time".into(), self.measurement.sample_time));
        }
        out
    }

    /// Resize the events to `n`: drop the last ones, or append neutral
    /// events (at the latest event time, or 0 if there is none, with no
    /// mass change and the friction then in force), which change no result
    /// until their values are set.
    pub fn resize_events(&mut self, n: usize) {
        let e = &mut self.events;
        e.time.truncate(n);
        for v in [&mut e.mass_delta, &mut e.viscous, &mut e.coulomb] {
            v.truncate(3 * n);
        }
        while self.events.len() < n {
            let e = &self.events;
            let time = e.time.iter().copied().fold(0.0, f64::max);
            // (Shapes already inconsistent: left for `validate` to report.)
            let consistent = [&e.mass_delta, &e.viscous, &e.coulomb]
                .iter()
                .all(|v| v.len() == 3 * e.len());
            let last = if consistent {
                self.plant_phases().last().map_or(self.nominal_plant(), |p| p.1)
            } else {
                self.nominal_plant()
            };
            self.events
                .push(time, [0.0; 3], last.robot.viscous, last.robot.coulomb);
        }
    }

    /// Write several parameter paths, then validate once (what the
    /// binding's `with_params` does), where the path `events.count` (one
    /// integer in `[0, MAX_EVENTS]`) resizes the events first
    /// ([`Scenario::resize_events`]), wherever it stands in `updates`, so
    /// the `events.*` paths take the new shapes. This is how events are
    /// added (`count` + 1, then the new row), removed (`count` - 1 after
    /// moving rows) or replaced wholesale.
    pub fn set_params(&mut self, updates: &[(&str, &[f64])]) -> Result<()> {
        set_params_resizing(self, updates, Self::resize_events)
    }

    /// Check the times that must fall on the step grid of `dt`, and that
    /// `t_final >= dt`. Returns the number of steps.
    pub fn check_grid(&self, dt: f64) -> Result<usize> {
        Range::Positive.check(|| "dt".into(), dt)?;
        if self.t_final < dt {
            return Err(Error::InvalidValue {
                path: "t_final".into(),
                value: self.t_final,
                allowed: Allowed::AtLeastDt(dt),
            });
        }
        let n = on_grid("t_final", self.t_final, dt)?;
        for (i, &t) in self.events.time.iter().enumerate() {
            on_grid(format_args!("events.time[{i}]"), t, dt)?;
        }
        for (i, &t) in self.disturbance.t_on.iter().enumerate() {
            on_grid(format_args!("disturbance.t_on[{i}]"), t, dt)?;
        }
        if self.measurement.mode == Mode::Measured {
            if self.measurement.sample_time < dt {
                return Err(Error::InvalidValue {
                    path: "measurement.sample_time".into(),
                    value: self.measurement.sample_time,
                    allowed: Allowed::AtLeastDt(dt),
                });
            }
            on_grid("measurement.sample_time", self.measurement.sample_time, dt)?;
        }
        Ok(n)
    }
}

/// Most RK4 steps of one run accepted by default (`t_final / dt`): 1e8
/// steps, the paper's 10 s horizon at `dt = 1e-7` s, some minutes of one
/// core; [`Scenario::check_steps`] refuses more unless its caller passes a
/// larger limit (`max_steps=` in Python).
pub const MAX_STEPS: usize = 100_000_000;

/// How far from a multiple of `dt` a time may be and still count as on the
/// step grid, in steps: `|t/dt - round(t/dt)| <= GRID_TOLERANCE` (the
/// rounding of decimal times such as `3.0 / 1e-4`).
pub const GRID_TOLERANCE: f64 = 1e-6;

/// The step grid rule, the one place it is written: the index `n` of the
/// step boundary `t = n dt` (within [`GRID_TOLERANCE`] steps), or `None` if
/// `t` is off the grid of `dt`. A negative `t` on the grid maps to 0.
#[inline]
pub fn grid_step(t: f64, dt: f64) -> Option<usize> {
    let n = (t / dt).round();
    if (t / dt - n).abs() > GRID_TOLERANCE || n > usize::MAX as f64 {
        None
    } else {
        Some(n as usize)
    }
}

/// Step index of `t` on the grid of `dt` ([`grid_step`]), or an error
/// naming `path` with the nearest time on the grid (`path` is written out
/// only then: pass `format_args!`, as [`crate::error::Range::check_all`]).
pub fn on_grid(path: impl std::fmt::Display, t: f64, dt: f64) -> Result<usize> {
    grid_step(t, dt).ok_or_else(|| Error::OffGrid {
        path: path.to_string(),
        time: t,
        dt,
        nearest: (t / dt).round() * dt,
    })
}

/// One phase of the plant: the parameters in force from `start`
/// (inclusive) to `end` (exclusive), s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantPhase {
    /// First time of the phase, s (0 for the nominal phase).
    pub start: f64,
    /// First time of the next phase, s (`f64::INFINITY` for the last).
    pub end: f64,
    /// The robot and actuators of the phase.
    pub plant: Plant,
}

/// Most events [`Scenario::resize_events`] accepts through
/// [`Scenario::set_params`] (a bound on memory, far above any test).
pub const MAX_EVENTS: usize = 10_000;

/// [`Scenario::set_params`] for any parameter set with events: the path
/// `events.count` (one integer in `[0, MAX_EVENTS]`) resizes the events by
/// `resize` first, wherever it stands in `updates`, then every other path is
/// written and the whole validated once.
pub(crate) fn set_params_resizing<P: Params>(
    target: &mut P,
    updates: &[(&str, &[f64])],
    mut resize: impl FnMut(&mut P, usize),
) -> Result<()> {
    for (path, values) in updates.iter().filter(|(p, _)| p.trim() == "events.count") {
        let n = match values {
            [v] if v.fract() == 0.0 && (0.0..=MAX_EVENTS as f64).contains(v) => *v as usize,
            _ => {
                return Err(Error::InvalidValue {
                    path: path.trim().into(),
                    value: values.first().copied().unwrap_or(f64::NAN),
                    allowed: format!("one integer in [0, {MAX_EVENTS}]").into(),
                })
            }
        };
        resize(target, n);
    }
    for (path, values) in updates.iter().filter(|(p, _)| p.trim() != "events.count") {
        let r = target.resolve(path)?;
        target.apply(&r, values)?;
    }
    target.validate()
}

impl Events {
    /// Number of events E.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// True if there is no event.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Add an event: at `time` every link mass grows by `mass_delta` and
    /// the friction coefficients become `viscous` and `coulomb`.
    pub fn push(&mut self, time: f64, mass_delta: [f64; 3], viscous: [f64; 3], coulomb: [f64; 3]) {
        self.time.push(time);
        self.mass_delta.extend_from_slice(&mass_delta);
        self.viscous.extend_from_slice(&viscous);
        self.coulomb.extend_from_slice(&coulomb);
    }

    /// Remove event `i` (an error naming `events` if there is none).
    pub fn remove(&mut self, i: usize) -> Result<()> {
        let n = self.len();
        if i >= n
            || self.mass_delta.len() != 3 * n
            || self.viscous.len() != 3 * n
            || self.coulomb.len() != 3 * n
        {
            return Err(Error::Shape {
                path: "events".into(),
                expected: Expected::EventIndex(n),
                got: Got::Count(i),
            });
        }
        self.time.remove(i);
        for v in [&mut self.mass_delta, &mut self.viscous, &mut self.coulomb] {
            v.drain(3 * i..3 * i + 3);
        }
        Ok(())
    }
}

fn shape3(n: usize) -> Shape {
    Shape::Vector(n)
}

impl Params for Scenario {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        let r = &mut self.robot;
        f("robot.mass", shape3(3), &mut r.mass);
        f("robot.length", shape3(3), &mut r.length);
        f(
            "robot.d33_coeff",
            Shape::Scalar,
            std::slice::from_mut(&mut r.d33_coeff),
        );
        f("robot.viscous", shape3(3), &mut r.viscous);
        f("robot.coulomb", shape3(3), &mut r.coulomb);
        let a = &mut self.actuator;
        f("actuator.jm", shape3(3), &mut a.jm);
        f("actuator.dm", shape3(3), &mut a.dm);
        f("actuator.gear", shape3(3), &mut a.gear);
        f("actuator.kt", shape3(3), &mut a.kt);
        f("actuator.u_max", shape3(3), &mut a.u_max);
        let tr = &mut self.trajectory;
        let k = tr.amplitude.len() / 3;
        f("trajectory.offset", shape3(3), &mut tr.offset);
        f("trajectory.amplitude", Shape::Matrix(3, k), &mut tr.amplitude);
        f("trajectory.omega", Shape::Matrix(3, k), &mut tr.omega);
        f("trajectory.phase", Shape::Matrix(3, k), &mut tr.phase);
        let d = &mut self.disturbance;
        let k = d.t_on.len();
        f(
            "disturbance.scale",
            Shape::Scalar,
            std::slice::from_mut(&mut d.scale),
        );
        f("disturbance.t_on", Shape::Vector(k), &mut d.t_on);
        f("disturbance.amplitude", Shape::Matrix(k, 3), &mut d.amplitude);
        f("disturbance.omega", Shape::Vector(k), &mut d.omega);
        f("disturbance.phase", Shape::Vector(k), &mut d.phase);
        let e = &mut self.events;
        let n = e.time.len();
        f("events.time", Shape::Vector(n), &mut e.time);
        f("events.mass_delta", Shape::Matrix(n, 3), &mut e.mass_delta);
        f("events.viscous", Shape::Matrix(n, 3), &mut e.viscous);
        f("events.coulomb", Shape::Matrix(n, 3), &mut e.coulomb);
        f("initial.q", shape3(3), &mut self.initial.q);
        f("initial.qd", shape3(3), &mut self.initial.qd);
        f("t_final", Shape::Scalar, std::slice::from_mut(&mut self.t_final));
        f(
            "metrics.settle_time",
            Shape::Scalar,
            std::slice::from_mut(&mut self.settle_time),
        );
        let m = &mut self.measurement;
        f("measurement.noise_std", shape3(3), &mut m.noise_std);
        f(
            "measurement.sample_time",
            Shape::Scalar,
            std::slice::from_mut(&mut m.sample_time),
        );
        f(
            "measurement.bandwidth",
            Shape::Scalar,
            std::slice::from_mut(&mut m.bandwidth),
        );
    }

    fn options(&self) -> Vec<(String, String, &'static [&'static str])> {
        vec![
            (
                "robot.variant".into(),
                self.robot.variant.name().into(),
                ModelVariant::NAMES,
            ),
            (
                "measurement.mode".into(),
                self.measurement.mode.name().into(),
                Mode::NAMES,
            ),
        ]
    }

    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        let bad = |allowed: &[&str]| Error::InvalidOption {
            path: path.into(),
            value: value.into(),
            allowed: allowed.into(),
        };
        match path {
            "robot.variant" => {
                self.robot.variant = ModelVariant::parse(value).ok_or_else(|| bad(ModelVariant::NAMES))?
            }
            "measurement.mode" => {
                self.measurement.mode = Mode::parse(value).ok_or_else(|| bad(Mode::NAMES))?
            }
            _ => return Ok(false),
        }
        Ok(true)
    }

    fn validate(&self) -> Result<()> {
        self.robot.validate("robot")?;
        self.actuator.validate("actuator")?;
        self.trajectory.validate("trajectory")?;
        self.disturbance.validate("disturbance")?;
        let e = &self.events;
        crate::error::check_terms(
            "events",
            &[
                ("time", e.time.len(), 1, "(K,)"),
                ("mass_delta", e.mass_delta.len(), 3, "(K, 3)"),
                ("viscous", e.viscous.len(), 3, "(K, 3)"),
                ("coulomb", e.coulomb.len(), 3, "(K, 3)"),
            ],
        )?;
        Range::NonNegative.check_all("events.time", &e.time)?;
        Range::Finite.check_all("events.mass_delta", &e.mass_delta)?;
        Range::NonNegative.check_all("events.viscous", &e.viscous)?;
        Range::NonNegative.check_all("events.coulomb", &e.coulomb)?;
        // Masses must stay positive after every event.
        for (i, (_, plant)) in self.plant_phases().iter().enumerate().skip(1) {
            for j in 0..3 {
                if plant.robot.mass[j] <= 0.0 {
                    return Err(Error::InvalidValue {
                        path: format!("events.mass_delta[{}, {j}]", i - 1),
                        value: self.events.mass_delta[3 * (i - 1) + j],
                        allowed: format!(
                            "such that robot.mass[{j}] stays > 0 after the event (it becomes {})",
                            plant.robot.mass[j]
                        )
                        .into(),
                    });
                }
            }
        }
        Range::Finite.check_all("initial.q", &self.initial.q)?;
        Range::Finite.check_all("initial.qd", &self.initial.qd)?;
        Range::Positive.check_all("t_final", &[self.t_final])?;
        Range::NonNegative.check_all("metrics.settle_time", &[self.settle_time])?;
        self.measurement.validate("measurement")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_roundtrip() {
        let mut sc = Scenario::paper();
        sc.set("robot.mass[2]", &[0.7]).unwrap();
        assert_eq!(sc.robot.mass, [1.0, 0.8, 0.7]);
        sc.set("disturbance.amplitude[1, 2]", &[9.0]).unwrap();
        assert_eq!(sc.disturbance.amplitude[5], 9.0);
        sc.set("robot.length", &[0.5]).unwrap();
        assert_eq!(sc.robot.length, [0.5; 3]);
        assert!(matches!(
            sc.set("robot.mas", &[1.0]),
            Err(Error::UnknownParameter { .. })
        ));
        assert!(matches!(
            sc.set("robot.mass", &[1.0, 2.0]),
            Err(Error::Shape { .. })
        ));
        let err = sc.set("robot.mass[1]", &[-1.0]).unwrap_err();
        assert_eq!(err.path(), Some("robot.mass[1]"));
        assert_eq!(sc.get("robot.mass[1]").unwrap(), vec![-1.0]);
    }

    #[test]
    fn event_phases() {
        let sc = Scenario::paper();
        let ph = sc.plant_phases();
        assert_eq!(ph.len(), 2);
        assert_eq!(ph[1].0, 3.0);
        assert_eq!(ph[1].1.robot.mass, [1.5, 1.3, 1.0]);
        assert_eq!(ph[1].1.robot.coulomb, [1.3; 3]);
        assert_eq!(ph[1].1.robot.viscous, [0.4; 3]);
    }

    #[test]
    fn grid() {
        let sc = Scenario::paper();
        assert_eq!(sc.check_grid(1e-4).unwrap(), 100_000);
        let err = sc.check_grid(0.7e-3).unwrap_err();
        assert!(matches!(err, Error::OffGrid { .. }), "{err}");
    }

    /// The tolerance of the grid rule, at its edge (in steps), and
    /// [`Scenario::grid_times`] as the list `check_grid` checks: a step is
    /// accepted exactly when every listed time is on its grid.
    #[test]
    fn grid_rule_and_grid_times() {
        let dt = 1e-3;
        assert_eq!(grid_step(3.0, 1e-4), Some(30_000));
        assert_eq!(grid_step((7.0 + 0.9e-6) * dt, dt), Some(7));
        assert_eq!(grid_step((7.0 - 0.9e-6) * dt, dt), Some(7));
        assert_eq!(grid_step((7.0 + 1.1e-6) * dt, dt), None);
        assert_eq!(grid_step(0.5 * dt, dt), None);
        let mut measured = Scenario::paper();
        measured.measurement.mode = Mode::Measured;
        measured.measurement.sample_time = 1e-3;
        for sc in [Scenario::paper(), measured] {
            let times = sc.grid_times();
            assert_eq!(
                times.len(),
                1 + 1 + 3 + usize::from(sc.measurement.mode == Mode::Measured)
            );
            for dt in [1e-3, 7e-4, 5e-4, 4e-4, 3e-4, 2.5e-4, 2e-4, 1e-4, 3e-5] {
                let all_on = times.iter().all(|(_, t)| grid_step(*t, dt).is_some());
                assert_eq!(sc.check_grid(dt).is_ok(), all_on, "dt = {dt}");
                if let Err(Error::OffGrid { path, .. }) = sc.check_grid(dt) {
                    let first_off = times.iter().find(|(_, t)| grid_step(*t, dt).is_none()).unwrap();
                    assert_eq!(path, first_off.0);
                }
            }
        }
    }

    /// Events added, removed and resized through `events.count` and the
    /// `events.*` paths give the scenario that the JSON form gives (the
    /// route the Python package takes today), and neutral appended events
    /// change no result (bit for bit, through the 3 s event).
    #[test]
    fn event_editing_through_paths() {
        let base = Scenario::paper();
        // Prepend an event at 0 (what `scenarios.py` builds through JSON).
        let mut edited = base.clone();
        edited
            .set_params(&[
                ("events.time", &[0.0, 3.0]),
                ("events.mass_delta", &[0.1, 0.08, 0.05, 0.5, 0.5, 0.5]),
                ("events.viscous", &[0.24, 0.24, 0.24, 0.4, 0.4, 0.4]),
                ("events.count", &[2.0]),
                ("events.coulomb", &[14.0, 14.0, 14.0, 1.3, 1.3, 1.3]),
            ])
            .unwrap();
        let mut doc: serde_json::Value = serde_json::to_value(&base).unwrap();
        doc["events"] = serde_json::json!({
            "time": [0.0, 3.0],
            "mass_delta": [0.1, 0.08, 0.05, 0.5, 0.5, 0.5],
            "viscous": [0.24, 0.24, 0.24, 0.4, 0.4, 0.4],
            "coulomb": [14.0, 14.0, 14.0, 1.3, 1.3, 1.3],
        });
        let from_json: Scenario = serde_json::from_value(doc).unwrap();
        assert_eq!(edited, from_json);
        // Remove the first event again.
        let mut removed = edited.clone();
        removed.events.remove(0).unwrap();
        assert_eq!(removed, base);
        let mut none = base.clone();
        none.set_params(&[("events.count", &[0.0])]).unwrap();
        assert_eq!(none.phases().len(), 1);
        // Neutral events: the same plants, the same run.
        let mut short = base.clone();
        short.t_final = 3.2;
        let mut padded = short.clone();
        padded.set_params(&[("events.count", &[3.0])]).unwrap();
        assert_eq!(padded.n_events(), 3);
        let plants = |sc: &Scenario| sc.phases().iter().map(|p| p.plant).collect::<Vec<_>>();
        assert!(plants(&padded).iter().skip(1).all(|p| *p == plants(&short)[1]));
        let c = crate::ControllerSpec::by_name("pid_smc").unwrap();
        let opts = crate::SimOptions::new(1e-4);
        let a = crate::simulate(&short, &c, &opts).unwrap();
        let b = crate::simulate(&padded, &c, &opts).unwrap();
        assert_eq!(format!("{:?}", a.metrics), format!("{:?}", b.metrics));
        assert_eq!(a.state, b.state);
        // Bad counts and indices are named.
        for bad in [&[-1.0][..], &[1.5], &[f64::NAN], &[1.0, 2.0], &[1e9]] {
            let err = base.clone().set_params(&[("events.count", bad)]).unwrap_err();
            assert_eq!(err.path(), Some("events.count"), "{bad:?}");
        }
        assert_eq!(base.clone().events.remove(1).unwrap_err().path(), Some("events"));
        // A count without the new rows' values leaves a valid scenario;
        // rows of the wrong length are refused by name.
        let err = base
            .clone()
            .set_params(&[("events.count", &[2.0]), ("events.time", &[0.0, 1.0, 2.0])])
            .unwrap_err();
        assert_eq!(err.path(), Some("events.time"));
    }
}

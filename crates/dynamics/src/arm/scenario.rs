//! [`ArmScenario`]: the standard test's blocks on a robot with `n` joints,
//! every number a dotted parameter path (as for the SCARA's
//! [`crate::Scenario`]), so `with_params`, the samplers and sweeps treat
//! both alike.

use nalgebra::{Matrix3, Vector3};

use crate::error::{check_terms, Allowed, Error, Expected, Got, Range, Result};
use crate::measurement::Mode;
use crate::multibody::model::check_physical;
use crate::multibody::spatial::Inertia;
use crate::multibody::Model;
use crate::params::{Params, Shape};
use crate::real::{Lanes, LANES};
use crate::scenario::on_grid;
use crate::simd::Arch;
use crate::trig::sin_cos;

/// The rigid-body parameters of a robot a user can perturb, per body and
/// per joint, over its kinematics (`model`: joint placements, axes, limits,
/// gravity, names). Body `i` hangs on joint `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmRobot {
    /// Kinematics; its inertias and friction are replaced by the fields
    /// below when a run is set up ([`ArmRobot::model_with`]).
    pub model: Model,
    /// Body masses, kg, shape (n,).
    pub mass: Vec<f64>,
    /// Centres of mass in the body frames, m, shape (n, 3).
    pub com: Vec<f64>,
    /// Inertia tensors about the centres of mass, kg m^2, shape (n, 6):
    /// `ixx, ixy, ixz, iyy, iyz, izz` (URDF's order).
    pub inertia: Vec<f64>,
    /// Joint viscous friction, N m s/rad (N s/m), shape (n,).
    pub viscous: Vec<f64>,
    /// Joint Coulomb friction, N m (N), shape (n,).
    pub coulomb: Vec<f64>,
}

fn tensor(i: &[f64]) -> Matrix3<f64> {
    Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5])
}

impl ArmRobot {
    /// The parameters of a model as they are.
    pub fn from_model(model: &Model) -> Self {
        let mut r = Self {
            model: model.clone(),
            mass: Vec::new(),
            com: Vec::new(),
            inertia: Vec::new(),
            viscous: model.joints.iter().map(|j| j.viscous).collect(),
            coulomb: model.joints.iter().map(|j| j.coulomb).collect(),
        };
        for b in &model.bodies {
            let c = b.inertia.com();
            let i = b.inertia.inertia_at_com();
            r.mass.push(b.inertia.mass);
            r.com.extend(c.iter());
            r.inertia
                .extend([i[(0, 0)], i[(0, 1)], i[(0, 2)], i[(1, 1)], i[(1, 2)], i[(2, 2)]]);
        }
        r
    }

    /// The number of joints.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    /// The model with these parameters, each body's mass grown by
    /// `mass_delta[i]` (a point mass at its centre of mass, so the inertia
    /// about the centre of mass is unchanged) and the joint friction given.
    pub fn model_with(&self, mass_delta: &[f64], viscous: &[f64], coulomb: &[f64]) -> Model {
        let mut m = self.model.clone();
        for (i, b) in m.bodies.iter_mut().enumerate() {
            let c = Vector3::new(self.com[3 * i], self.com[3 * i + 1], self.com[3 * i + 2]);
            b.inertia = Inertia::from_com(
                self.mass[i] + mass_delta[i],
                c,
                tensor(&self.inertia[6 * i..6 * i + 6]),
            );
        }
        for (i, j) in m.joints.iter_mut().enumerate() {
            j.viscous = viscous[i];
            j.coulomb = coulomb[i];
        }
        m
    }

    /// The nominal model (no mass change, the robot's friction).
    pub fn nominal(&self) -> Model {
        self.model_with(&vec![0.0; self.dof()], &self.viscous, &self.coulomb)
    }

    fn validate(&self) -> Result<()> {
        let n = self.dof();
        for (name, v, per) in [
            ("robot.mass", &self.mass, 1),
            ("robot.com", &self.com, 3),
            ("robot.inertia", &self.inertia, 6),
            ("robot.viscous", &self.viscous, 1),
            ("robot.coulomb", &self.coulomb, 1),
        ] {
            if v.len() != n * per {
                return Err(shape_error(name, n, per, v.len()));
            }
        }
        Range::Positive.check_all("robot.mass", &self.mass)?;
        Range::Finite.check_all("robot.com", &self.com)?;
        Range::Finite.check_all("robot.inertia", &self.inertia)?;
        Range::NonNegative.check_all("robot.viscous", &self.viscous)?;
        Range::NonNegative.check_all("robot.coulomb", &self.coulomb)?;
        for (i, b) in self.model.bodies.iter().enumerate() {
            let c = Vector3::new(self.com[3 * i], self.com[3 * i + 1], self.com[3 * i + 2]);
            let t = tensor(&self.inertia[6 * i..6 * i + 6]);
            // The triangle inequalities hold where the source's data obey them
            // (the Puma's link 3 of Corke's set does not).
            let triangle = check_physical(
                &b.name,
                b.inertia.mass,
                &b.inertia.com(),
                &b.inertia.inertia_at_com(),
                true,
            )
            .is_ok();
            check_physical(&b.name, self.mass[i], &c, &t, triangle).map_err(|e| Error::InvalidValue {
                path: format!("robot.inertia[{i}]"),
                value: t[(0, 0)],
                allowed: Allowed::Text(format!("a physical inertia ({e})")),
            })?;
        }
        Ok(())
    }
}

fn shape_error(path: &str, n: usize, per: usize, got: usize) -> Error {
    Error::Shape {
        path: path.into(),
        expected: Expected::Dims(if per == 1 { vec![n] } else { vec![n, per] }),
        got: Got::Values(got),
    }
}

/// A DC motor behind a gear on every joint (eqs 2-4), per joint, and an
/// optional voltage limit of the amplifier.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmActuators {
    /// Rotor inertia `Jm`, kg m^2 (0: the rotor is not modelled).
    pub jm: Vec<f64>,
    /// Rotor damping `Dm`, N m s/rad.
    pub dm: Vec<f64>,
    /// Gear ratio `N = q_m / q` (eq 4).
    pub gear: Vec<f64>,
    /// Torque constant `Kt`, N m/V.
    pub kt: Vec<f64>,
    /// Largest voltage magnitude the amplifier gives, V (infinite: no
    /// limit, the default, as in the paper). The motor sees
    /// `clamp(u, -u_max, u_max)`.
    pub u_max: Vec<f64>,
}

impl ArmActuators {
    /// `N^2 Jm`, the rotor inertia seen at the joint.
    pub fn reflected_inertia(&self) -> Vec<f64> {
        self.gear.iter().zip(&self.jm).map(|(g, j)| g * g * j).collect()
    }
    /// `N^2 Dm`.
    pub fn reflected_damping(&self) -> Vec<f64> {
        self.gear.iter().zip(&self.dm).map(|(g, d)| g * g * d).collect()
    }
    /// `N Kt`, joint torque per volt.
    pub fn torque_per_volt(&self) -> Vec<f64> {
        self.gear.iter().zip(&self.kt).map(|(g, k)| g * k).collect()
    }

    fn validate(&self, n: usize) -> Result<()> {
        for (name, v) in [
            ("actuator.jm", &self.jm),
            ("actuator.dm", &self.dm),
            ("actuator.gear", &self.gear),
            ("actuator.kt", &self.kt),
            ("actuator.u_max", &self.u_max),
        ] {
            if v.len() != n {
                return Err(shape_error(name, n, 1, v.len()));
            }
        }
        Range::NonNegative.check_all("actuator.jm", &self.jm)?;
        Range::NonNegative.check_all("actuator.dm", &self.dm)?;
        Range::Positive.check_all("actuator.gear", &self.gear)?;
        Range::Positive.check_all("actuator.kt", &self.kt)?;
        for (i, &u) in self.u_max.iter().enumerate() {
            if u.is_nan() || u <= 0.0 {
                return Err(Error::InvalidValue {
                    path: format!("actuator.u_max[{i}]"),
                    value: u,
                    allowed: Allowed::Text("> 0 (inf: no limit)".into()),
                });
            }
        }
        Ok(())
    }
}

/// The reference: per joint `q_d,j(t) = offset_j + sum_k a_jk sin(w_jk t +
/// phi_jk)` (the form of eqs 59-61), row-major (joint, term).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmReference {
    /// Offsets, shape (n,).
    pub offset: Vec<f64>,
    /// Amplitudes, shape (n, K).
    pub amplitude: Vec<f64>,
    /// Angular frequencies, rad/s, shape (n, K).
    pub omega: Vec<f64>,
    /// Phases, rad, shape (n, K).
    pub phase: Vec<f64>,
}

impl ArmReference {
    /// Terms per joint, K.
    pub fn terms(&self) -> usize {
        self.amplitude.len() / self.offset.len().max(1)
    }

    /// `q_d`, `qd_d`, `qdd_d` at `t` into the three slices. The sines and
    /// cosines are the core's [`crate::trig::sin_cos`] (docs/model.md
    /// section 17, "The signals' sines"), [`LANES`] terms at a time on the
    /// best instruction set (the same bits on every one): the platform's
    /// `sin_cos`, one call per term, had been a twentieth of a Panda batch
    /// step. Each joint sums its terms in their order.
    #[inline]
    pub fn sample_into(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        Arch::active().dispatch(Sample {
            reference: self,
            t,
            q,
            qd,
            qdd,
        });
    }

    fn validate(&self, n: usize) -> Result<()> {
        if self.offset.len() != n {
            return Err(shape_error("trajectory.offset", n, 1, self.offset.len()));
        }
        let shape = format!("({n}, K)");
        check_terms(
            "trajectory",
            &[
                ("amplitude", self.amplitude.len(), n, &shape),
                ("omega", self.omega.len(), n, &shape),
                ("phase", self.phase.len(), n, &shape),
            ],
        )?;
        for (name, v) in [
            ("trajectory.offset", &self.offset),
            ("trajectory.amplitude", &self.amplitude),
            ("trajectory.omega", &self.omega),
            ("trajectory.phase", &self.phase),
        ] {
            Range::Finite.check_all(name, v)?;
        }
        Ok(())
    }
}

/// [`ArmReference::sample_into`] as an operation for [`Arch::dispatch`].
struct Sample<'a> {
    reference: &'a ArmReference,
    t: f64,
    q: &'a mut [f64],
    qd: &'a mut [f64],
    qdd: &'a mut [f64],
}

impl pulp::WithSimd for Sample<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Sample {
            reference: r,
            t,
            q,
            qd,
            qdd,
        } = self;
        let k = r.terms();
        let n = r.offset.len();
        if k == 0 {
            q[..n].copy_from_slice(&r.offset);
            qd[..n].fill(0.0);
            qdd[..n].fill(0.0);
            return;
        }
        let (amplitude, omega, phase) = (&r.amplitude[..n * k], &r.omega[..n * k], &r.phase[..n * k]);
        let (mut p, mut v, mut a) = (0.0, 0.0, 0.0);
        for start in (0..n * k).step_by(LANES) {
            let m = (n * k - start).min(LANES);
            // The last chunk's unused lanes repeat its last term.
            let x = Lanes::from_fn(|l| {
                let i = (start + l).min(n * k - 1);
                omega[i] * t + phase[i]
            });
            let (s, c) = sin_cos(x);
            for l in 0..m {
                let i = start + l;
                let j = i / k;
                if i % k == 0 {
                    (p, v, a) = (r.offset[j], 0.0, 0.0);
                }
                let (amp, w, s, c) = (amplitude[i], omega[i], s.0[l], c.0[l]);
                p += amp * s;
                v += amp * w * c;
                a -= amp * w * w * s;
                if i % k == k - 1 {
                    (q[j], qd[j], qdd[j]) = (p, v, a);
                }
            }
        }
    }
}

/// The disturbance: `tau_d,j(t) = scale * sum_k [t >= t_on,k] a_kj sin(w_k
/// t + phi_k)` ("Simulation tests"), per-joint amplitudes (K, n).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmDisturbance {
    /// Common factor.
    pub scale: f64,
    /// Switch-on times, s, shape (K,); on the step grid.
    pub t_on: Vec<f64>,
    /// Amplitudes, N m (N), shape (K, n).
    pub amplitude: Vec<f64>,
    /// Angular frequencies, rad/s, shape (K,).
    pub omega: Vec<f64>,
    /// Phases, rad, shape (K,).
    pub phase: Vec<f64>,
}

impl ArmDisturbance {
    /// The torque at `t` of the terms `active(k)` says are on, into `out`.
    #[inline]
    pub fn torque_into(&self, t: f64, active: impl Fn(usize) -> bool, out: &mut [f64]) {
        let n = out.len();
        out.fill(0.0);
        for k in 0..self.t_on.len() {
            if active(k) {
                let s = self.scale * sin_cos(self.omega[k] * t + self.phase[k]).0;
                for (o, a) in out.iter_mut().zip(&self.amplitude[k * n..(k + 1) * n]) {
                    *o += a * s;
                }
            }
        }
    }

    fn validate(&self, n: usize) -> Result<()> {
        let shape = format!("(K, {n})");
        check_terms(
            "disturbance",
            &[
                ("t_on", self.t_on.len(), 1, "(K,)"),
                ("amplitude", self.amplitude.len(), n, &shape),
                ("omega", self.omega.len(), 1, "(K,)"),
                ("phase", self.phase.len(), 1, "(K,)"),
            ],
        )?;
        Range::Finite.check_all("disturbance.scale", &[self.scale])?;
        Range::NonNegative.check_all("disturbance.t_on", &self.t_on)?;
        Range::Finite.check_all("disturbance.amplitude", &self.amplitude)?;
        Range::Finite.check_all("disturbance.omega", &self.omega)?;
        Range::Finite.check_all("disturbance.phase", &self.phase)
    }
}

/// Plant changes at given times (the 3 s payload of the standard test):
/// event `e` adds `mass_delta[e, i]` to body `i` (at its centre of mass)
/// and sets the joint friction to `viscous[e]`, `coulomb[e]`; cumulative in
/// time order. The controllers keep the nominal model.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmEvents {
    /// Times, s, shape (E,); on the step grid.
    pub time: Vec<f64>,
    /// Mass added per body, kg, shape (E, n).
    pub mass_delta: Vec<f64>,
    /// Viscous friction after the event, shape (E, n).
    pub viscous: Vec<f64>,
    /// Coulomb friction after the event, shape (E, n).
    pub coulomb: Vec<f64>,
}

/// One complete set-up on a robot with `n` joints, controller aside.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmScenario {
    /// The robot, nominal parameters.
    pub robot: ArmRobot,
    /// The motors.
    pub actuator: ArmActuators,
    /// The reference.
    pub trajectory: ArmReference,
    /// The disturbance.
    pub disturbance: ArmDisturbance,
    /// Plant changes.
    pub events: ArmEvents,
    /// Initial joint positions, shape (n,).
    pub initial_q: Vec<f64>,
    /// Initial joint velocities, shape (n,).
    pub initial_qd: Vec<f64>,
    /// Horizon, s.
    pub t_final: f64,
    /// Start of the window of `max |e|`, s.
    pub settle_time: f64,
    /// Ideal (default) or measured mode.
    pub measurement: ArmMeasurement,
}

/// The measured mode on `n` joints (as [`crate::measurement::Measurement`]:
/// noisy positions sampled every `sample_time`, a filtered differentiator
/// of bandwidth `bandwidth`, the law's output held between samples).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmMeasurement {
    /// Ideal or measured.
    pub mode: Mode,
    /// Position noise per joint, rad (m), shape (n,).
    pub noise_std: Vec<f64>,
    /// Controller sample period, s; on the step grid.
    pub sample_time: f64,
    /// Differentiator bandwidth, rad/s.
    pub bandwidth: f64,
}

impl ArmMeasurement {
    /// Ideal mode on `n` joints; if switched to measured, the SCARA's
    /// defaults (no noise, 10 kHz, 2000 rad/s).
    pub fn ideal(n: usize) -> Self {
        let d = crate::measurement::Measurement::default();
        Self {
            mode: Mode::Ideal,
            noise_std: vec![0.0; n],
            sample_time: d.sample_time,
            bandwidth: d.bandwidth,
        }
    }
}

impl ArmScenario {
    /// The number of joints.
    pub fn dof(&self) -> usize {
        self.robot.dof()
    }

    /// The number of events.
    pub fn n_events(&self) -> usize {
        self.events.time.len()
    }

    /// The plant of each phase, `(start time, model)`, in time order: the
    /// nominal model from 0, then one per event (stable order for equal
    /// times).
    pub fn phases(&self) -> Vec<(f64, Model)> {
        let n = self.dof();
        let mut order: Vec<usize> = (0..self.n_events()).collect();
        order.sort_by(|&a, &b| self.events.time[a].total_cmp(&self.events.time[b]));
        let mut delta = vec![0.0; n];
        let mut out = vec![(0.0, self.robot.nominal())];
        for e in order {
            for (d, x) in delta.iter_mut().zip(&self.events.mass_delta[e * n..(e + 1) * n]) {
                *d += x;
            }
            let ev = &self.events;
            let m = self.robot.model_with(
                &delta,
                &ev.viscous[e * n..(e + 1) * n],
                &ev.coulomb[e * n..(e + 1) * n],
            );
            out.push((ev.time[e], m));
        }
        out
    }

    /// Resize the events to `count`: drop the last, or append neutral ones
    /// (at the latest event time, no mass, the friction then in force).
    pub fn resize_events(&mut self, count: usize) {
        let n = self.dof();
        let e = &mut self.events;
        e.time.truncate(count);
        for v in [&mut e.mass_delta, &mut e.viscous, &mut e.coulomb] {
            v.truncate(n * count);
        }
        while self.events.time.len() < count {
            let e = &mut self.events;
            let k = e.time.len();
            let time = e.time.iter().copied().fold(0.0, f64::max);
            let (v, c) = if k == 0 || e.viscous.len() != n * k || e.coulomb.len() != n * k {
                (self.robot.viscous.clone(), self.robot.coulomb.clone())
            } else {
                let last = (0..k)
                    .max_by(|&a, &b| e.time[a].total_cmp(&e.time[b]))
                    .unwrap_or(0);
                (
                    e.viscous[last * n..(last + 1) * n].to_vec(),
                    e.coulomb[last * n..(last + 1) * n].to_vec(),
                )
            };
            e.time.push(time);
            e.mass_delta.extend(std::iter::repeat_n(0.0, n));
            e.viscous.extend(v);
            e.coulomb.extend(c);
        }
    }

    /// Write several paths then validate once; `events.count` resizes the
    /// events first (as [`crate::Scenario::set_params`]).
    pub fn set_params(&mut self, updates: &[(&str, &[f64])]) -> Result<()> {
        crate::scenario::set_params_resizing(self, updates, Self::resize_events)
    }

    /// Check the times that must be on the step grid of `dt`; the number
    /// of steps.
    pub fn check_grid(&self, dt: f64) -> Result<usize> {
        Range::Positive.check(|| "dt".into(), dt)?;
        if self.t_final < dt {
            return Err(Error::InvalidValue {
                path: "t_final".into(),
                value: self.t_final,
                allowed: Allowed::AtLeastDt(dt),
            });
        }
        for &t in &self.events.time {
            on_grid("events.time", t, dt)?;
        }
        for &t in &self.disturbance.t_on {
            on_grid("disturbance.t_on", t, dt)?;
        }
        if self.measurement.mode == Mode::Measured {
            on_grid("measurement.sample_time", self.measurement.sample_time, dt)?;
        }
        on_grid("t_final", self.t_final, dt)
    }
}

impl Params for ArmScenario {
    fn visit_mut(&mut self, f: &mut dyn FnMut(&str, Shape, &mut [f64])) {
        let n = self.dof();
        let v = Shape::Vector(n);
        let r = &mut self.robot;
        f("robot.mass", v, &mut r.mass);
        f("robot.com", Shape::Matrix(n, 3), &mut r.com);
        f("robot.inertia", Shape::Matrix(n, 6), &mut r.inertia);
        f("robot.viscous", v, &mut r.viscous);
        f("robot.coulomb", v, &mut r.coulomb);
        let a = &mut self.actuator;
        f("actuator.jm", v, &mut a.jm);
        f("actuator.dm", v, &mut a.dm);
        f("actuator.gear", v, &mut a.gear);
        f("actuator.kt", v, &mut a.kt);
        f("actuator.u_max", v, &mut a.u_max);
        let tr = &mut self.trajectory;
        let k = tr.terms();
        f("trajectory.offset", v, &mut tr.offset);
        f("trajectory.amplitude", Shape::Matrix(n, k), &mut tr.amplitude);
        f("trajectory.omega", Shape::Matrix(n, k), &mut tr.omega);
        f("trajectory.phase", Shape::Matrix(n, k), &mut tr.phase);
        let d = &mut self.disturbance;
        let kd = d.t_on.len();
        f(
            "disturbance.scale",
            Shape::Scalar,
            std::slice::from_mut(&mut d.scale),
        );
        f("disturbance.t_on", Shape::Vector(kd), &mut d.t_on);
        f("disturbance.amplitude", Shape::Matrix(kd, n), &mut d.amplitude);
        f("disturbance.omega", Shape::Vector(kd), &mut d.omega);
        f("disturbance.phase", Shape::Vector(kd), &mut d.phase);
        let e = &mut self.events;
        let ne = e.time.len();
        f("events.time", Shape::Vector(ne), &mut e.time);
        f("events.mass_delta", Shape::Matrix(ne, n), &mut e.mass_delta);
        f("events.viscous", Shape::Matrix(ne, n), &mut e.viscous);
        f("events.coulomb", Shape::Matrix(ne, n), &mut e.coulomb);
        f("initial.q", v, &mut self.initial_q);
        f("initial.qd", v, &mut self.initial_qd);
        f("t_final", Shape::Scalar, std::slice::from_mut(&mut self.t_final));
        f(
            "settle_time",
            Shape::Scalar,
            std::slice::from_mut(&mut self.settle_time),
        );
        let m = &mut self.measurement;
        f("measurement.noise_std", v, &mut m.noise_std);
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
        vec![(
            "measurement.mode".into(),
            self.measurement.mode.name().into(),
            Mode::NAMES,
        )]
    }

    fn set_option(&mut self, path: &str, value: &str) -> Result<bool> {
        if path != "measurement.mode" {
            return Ok(false);
        }
        self.measurement.mode = Mode::parse(value).ok_or_else(|| Error::InvalidOption {
            path: path.into(),
            value: value.into(),
            allowed: Mode::NAMES.into(),
        })?;
        Ok(true)
    }

    fn validate(&self) -> Result<()> {
        let n = self.dof();
        self.robot.validate()?;
        self.actuator.validate(n)?;
        self.trajectory.validate(n)?;
        self.disturbance.validate(n)?;
        let e = &self.events;
        let ne = e.time.len();
        for (name, v) in [
            ("events.mass_delta", &e.mass_delta),
            ("events.viscous", &e.viscous),
            ("events.coulomb", &e.coulomb),
        ] {
            if v.len() != ne * n {
                return Err(Error::Shape {
                    path: name.into(),
                    expected: Expected::Dims(vec![ne, n]),
                    got: Got::Values(v.len()),
                });
            }
        }
        Range::NonNegative.check_all("events.time", &e.time)?;
        Range::Finite.check_all("events.mass_delta", &e.mass_delta)?;
        Range::NonNegative.check_all("events.viscous", &e.viscous)?;
        Range::NonNegative.check_all("events.coulomb", &e.coulomb)?;
        // Every phase's masses stay > 0.
        let mut delta = vec![0.0; n];
        for k in 0..ne {
            for i in 0..n {
                delta[i] += e.mass_delta[k * n + i];
                let m = self.robot.mass[i] + delta[i];
                if m.is_nan() || m <= 0.0 {
                    return Err(Error::InvalidValue {
                        path: format!("events.mass_delta[{k}, {i}]"),
                        value: e.mass_delta[k * n + i],
                        allowed: Allowed::Text(format!(
                            "> {} (body {i}'s mass stays > 0)",
                            -self.robot.mass[i] - delta[i] + e.mass_delta[k * n + i]
                        )),
                    });
                }
            }
        }
        for (name, v) in [("initial.q", &self.initial_q), ("initial.qd", &self.initial_qd)] {
            if v.len() != n {
                return Err(shape_error(name, n, 1, v.len()));
            }
            Range::Finite.check_all(name, v)?;
        }
        Range::Positive.check_all("t_final", &[self.t_final])?;
        Range::NonNegative.check_all("settle_time", &[self.settle_time])?;
        let m = &self.measurement;
        if m.noise_std.len() != n {
            return Err(shape_error("measurement.noise_std", n, 1, m.noise_std.len()));
        }
        Range::NonNegative.check_all("measurement.noise_std", &m.noise_std)?;
        Range::Positive.check_all("measurement.sample_time", &[m.sample_time])?;
        Range::Positive.check_all("measurement.bandwidth", &[m.bandwidth])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sample_into` (the core's `sin_cos`, four terms at a time, the
    /// chunks crossing joints) against the formula term by term with the
    /// platform's `sin_cos`: the two sines are each within an ulp of the
    /// exact value, so the sums agree to a few ulps of their terms.
    #[test]
    fn sample_into_is_the_sum_of_its_sinusoids() {
        for (n, k) in [(7, 3), (2, 1), (3, 2), (5, 0), (1, 5)] {
            let e = |i: usize, a: f64| a * ((i * 7 + 3) % 11) as f64 / 11.0;
            let r = ArmReference {
                offset: (0..n).map(|j| e(j, 1.0) - 0.5).collect(),
                amplitude: (0..n * k).map(|i| e(i, 0.4) + 0.1).collect(),
                omega: (0..n * k).map(|i| e(i + 1, 9.0) + 0.5).collect(),
                phase: (0..n * k).map(|i| e(i + 2, 6.0) - 3.0).collect(),
            };
            let (mut q, mut qd, mut qdd) = (vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]);
            for t in [0.0, 0.37, 2.5, 9.999, 1234.5] {
                r.sample_into(t, &mut q, &mut qd, &mut qdd);
                for j in 0..n {
                    let (mut p, mut v, mut a, mut scale) = (r.offset[j], 0.0, 0.0, 1.0f64);
                    for i in j * k..(j + 1) * k {
                        let (amp, w) = (r.amplitude[i], r.omega[i]);
                        let (s, c) = (w * t + r.phase[i]).sin_cos();
                        p += amp * s;
                        v += amp * w * c;
                        a -= amp * w * w * s;
                        scale = scale.max(amp * w * w);
                    }
                    let tol = 8.0 * f64::EPSILON * scale;
                    assert!(
                        (q[j] - p).abs() <= tol,
                        "q n={n} k={k} t={t} j={j}: {} vs {p}",
                        q[j]
                    );
                    assert!((qd[j] - v).abs() <= tol, "qd n={n} k={k} t={t} j={j}");
                    assert!((qdd[j] - a).abs() <= tol, "qdd n={n} k={k} t={t} j={j}");
                    if k == 0 {
                        assert_eq!((q[j], qd[j], qdd[j]), (r.offset[j], 0.0, 0.0));
                    }
                }
            }
        }
    }
}

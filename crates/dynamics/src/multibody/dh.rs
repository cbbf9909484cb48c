//! Denavit-Hartenberg tables, standard (Denavit and Hartenberg 1955, as in
//! Spong et al. and Corke's `DHRobot`) and modified (Craig 1986, Corke's
//! `mDH`), with link masses, centres of mass and inertia tensors.
//!
//! Standard: `T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`; link `i`'s
//! mass properties are given in frame `i` (the frame at its distal end).
//! Modified: `T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`,
//! the row `i` holding `a_{i-1}, alpha_{i-1}, d_i, theta_i`; link `i`'s mass
//! properties are in frame `i` (on its own joint axis). A revolute joint adds
//! `q_i` to `theta_i`, a prismatic one to `d_i`.

use nalgebra::{Matrix3, Vector3};

use super::build::{Inertial, JointSpec, JointType, LinkSpec, TreeSpec};
use super::model::{Limits, Model, ModelResult, Motor};
use super::spatial::{placement_sin_cos, Pose};

/// The convention of a DH table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convention {
    /// Denavit-Hartenberg's original (distal) convention.
    Standard,
    /// Craig's modified (proximal) convention.
    Modified,
}

/// One row of a DH table with the link's mass properties.
#[derive(Debug, Clone, PartialEq)]
pub struct DhLink {
    /// `true` for a prismatic joint (`q` adds to `d`).
    pub prismatic: bool,
    /// `d`, m (the constant part for a prismatic joint).
    pub d: f64,
    /// `a`, m.
    pub a: f64,
    /// `alpha`, rad.
    pub alpha: f64,
    /// `theta` offset, rad (the constant part for a revolute joint).
    pub theta: f64,
    /// Link mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass in the link frame's axes,
    /// kg m^2.
    pub inertia: Matrix3<f64>,
    /// Joint limits.
    pub limits: Limits,
    /// Viscous joint friction.
    pub viscous: f64,
    /// Coulomb joint friction.
    pub coulomb: f64,
    /// Actuator data, if known.
    pub motor: Option<Motor>,
}

/// The constant rotations of a DH row (quarter turns exact:
/// [`placement_sin_cos`]).
fn rz(t: f64) -> Pose {
    let (s, c) = placement_sin_cos(t);
    Pose::rotation(Pose::axis_rotation(&Vector3::z(), s, c))
}
fn rx(t: f64) -> Pose {
    let (s, c) = placement_sin_cos(t);
    Pose::rotation(Pose::axis_rotation(&Vector3::x(), s, c))
}

/// A [`Model`] from a DH table; joints `joint1..n`, links `link1..n` on a
/// base `link0`.
pub fn from_dh(name: &str, convention: Convention, links: &[DhLink]) -> ModelResult<Model> {
    dh_spec(name, convention, links).build(&[])
}

/// The [`TreeSpec`] of a DH table (see [`from_dh`]).
pub fn dh_spec(name: &str, convention: Convention, links: &[DhLink]) -> TreeSpec {
    let mut spec = TreeSpec::new(name);
    spec.links.push(LinkSpec {
        name: "link0".into(),
        inertial: None,
    });
    // Standard: body i's frame is frame i-1 turned by q_i, and
    // T_c(i) = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) places frame i in it.
    let tail = |l: &DhLink| {
        rz(l.theta)
            .compose(&Pose::translation(Vector3::new(0.0, 0.0, l.d)))
            .compose(&Pose::translation(Vector3::new(l.a, 0.0, 0.0)))
            .compose(&rx(l.alpha))
    };
    let mut previous_tail = Pose::identity();
    for (i, l) in links.iter().enumerate() {
        let (origin, to_body) = match convention {
            Convention::Standard => (previous_tail, tail(l)),
            Convention::Modified => (
                rx(l.alpha)
                    .compose(&Pose::translation(Vector3::new(l.a, 0.0, 0.0)))
                    .compose(&rz(l.theta))
                    .compose(&Pose::translation(Vector3::new(0.0, 0.0, l.d))),
                Pose::identity(),
            ),
        };
        previous_tail = tail(l);
        let r = to_body.rot;
        spec.links.push(LinkSpec {
            name: format!("link{}", i + 1),
            inertial: Some(Inertial {
                mass: l.mass,
                com: to_body.point(&Vector3::from(l.com)),
                inertia: r * l.inertia * r.transpose(),
            }),
        });
        spec.joints.push(JointSpec {
            name: format!("joint{}", i + 1),
            kind: if l.prismatic {
                JointType::Prismatic
            } else {
                JointType::Revolute
            },
            parent: format!("link{i}"),
            child: format!("link{}", i + 1),
            origin,
            axis: Vector3::z(),
            limits: l.limits,
            viscous: l.viscous,
            coulomb: l.coulomb,
            motor: l.motor,
        });
    }
    spec
}

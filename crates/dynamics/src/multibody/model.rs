//! The kinematic tree: bodies, joints, the physical checks of an inertia,
//! and the preallocated [`Workspace`] every algorithm runs in.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use thiserror::Error;

use super::spatial::{join, Inertia, Pose};

/// Everything that can be wrong with a robot description. Each message
/// names the element (link, joint, file) at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The file could not be read or parsed.
    #[error("{source_name}: {message}")]
    Parse {
        /// The file or string being read.
        source_name: String,
        /// What the parser said.
        message: String,
    },
    /// A moving link has no mass (no `<inertial>`).
    #[error("link '{link}': missing inertial (a link moved by a joint needs a mass > 0)")]
    MissingInertial {
        /// The link.
        link: String,
    },
    /// A mass or inertia tensor that no rigid body has.
    #[error("link '{link}': non-physical inertia: {reason}")]
    NonPhysicalInertia {
        /// The link.
        link: String,
        /// Which condition fails.
        reason: String,
    },
    /// A joint type outside revolute / continuous / prismatic / fixed.
    #[error("joint '{joint}': joint type '{kind}' is not supported ({why})")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
        /// Why it is refused.
        why: String,
    },
    /// A structural problem: missing link, closed loop, several roots, a
    /// locked joint that does not exist, a zero axis.
    #[error("{element}: {message}")]
    Structure {
        /// The element (`joint 'x'`, `link 'y'`, `lock`).
        element: String,
        /// What is wrong.
        message: String,
    },
}

/// A result with a [`ModelError`].
pub type ModelResult<T> = std::result::Result<T, ModelError>;

/// Check that `mass` and the inertia tensor about the centre of mass,
/// `i_com`, belong to a rigid body: mass finite and > 0, the tensor
/// symmetric and positive definite, and its principal moments obey the
/// triangle inequalities `I1 <= I2 + I3` (Traversaro et al. 2016, "Identifiable
/// and physically consistent inertial parameters"), unless `triangle` is
/// false.
pub fn check_physical(
    link: &str,
    mass: f64,
    com: &Vector3<f64>,
    i_com: &Matrix3<f64>,
    triangle: bool,
) -> ModelResult<()> {
    let bad = |reason: String| ModelError::NonPhysicalInertia {
        link: link.to_string(),
        reason,
    };
    if !(mass.is_finite() && mass > 0.0) {
        return Err(bad(format!("mass = {mass}: must be finite and > 0")));
    }
    if !com.iter().all(|x| x.is_finite()) {
        return Err(bad(format!("centre of mass {com:?} is not finite")));
    }
    if !i_com.iter().all(|x| x.is_finite()) {
        return Err(bad("inertia tensor is not finite".into()));
    }
    let scale = i_com.abs().max().max(f64::MIN_POSITIVE);
    if (i_com - i_com.transpose()).abs().max() > 1e-12 * scale {
        return Err(bad("inertia tensor is not symmetric".into()));
    }
    let eig = i_com.symmetric_eigenvalues();
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a.min(b).min(c) <= 0.0 {
        return Err(bad(format!(
            "principal moments ({a:.6e}, {b:.6e}, {c:.6e}) must all be > 0 (positive definite)"
        )));
    }
    let tol = 1e-12 * scale;
    if !triangle {
        return Ok(());
    }
    for (x, y, z) in [(a, b, c), (b, c, a), (c, a, b)] {
        if x > y + z + tol {
            return Err(bad(format!(
                "principal moments ({a:.6e}, {b:.6e}, {c:.6e}) break the triangle inequality \
                 {x:.6e} <= {y:.6e} + {z:.6e}"
            )));
        }
    }
    Ok(())
}

/// The motion of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, radians (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis, metres.
    Prismatic,
}

/// Joint limits (URDF `<limit>`); an absent limit is infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Largest speed magnitude (rad/s or m/s).
    pub velocity: f64,
    /// Largest torque or force magnitude (N m or N).
    pub effort: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            effort: f64::INFINITY,
        }
    }
}

/// Motor and gear data of a joint's actuator, kept for the actuator model
/// (paper eqs 2-5): rotor inertia, gear ratio, motor-side friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Rotor (armature) inertia `Jm`, kg m^2, motor side.
    pub jm: f64,
    /// Gear ratio `G` (motor turns per joint turn; the sign gives the
    /// direction).
    pub gear: f64,
    /// Viscous friction `B`, N m s/rad, motor side.
    pub viscous: f64,
    /// Coulomb friction `Tc` for negative and positive motor speed, N m,
    /// motor side.
    pub coulomb: [f64; 2],
}

/// One moving joint of the tree and the body it carries (body `i` hangs on
/// joint `i`).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Index of the parent joint (`None`: the fixed base). Always `< i`.
    pub parent: Option<usize>,
    /// Placement of the joint frame in the parent body's frame at `q = 0`.
    pub origin: Pose,
    /// Unit axis in the joint (= child body) frame.
    pub axis: Vector3<f64>,
    /// Position, speed and effort limits.
    pub limits: Limits,
    /// Viscous friction coefficient, N m s/rad or N s/m (URDF `damping`).
    pub viscous: f64,
    /// Coulomb friction, N m or N (URDF `friction`).
    pub coulomb: f64,
    /// The actuator's data when the source gives them.
    pub motor: Option<Motor>,
}

impl Joint {
    /// The motion subspace `S` in the body frame.
    #[inline]
    pub fn subspace(&self) -> Vector6<f64> {
        let z = Vector3::zeros();
        match self.kind {
            JointKind::Revolute => join(&self.axis, &z),
            JointKind::Prismatic => join(&z, &self.axis),
        }
    }

    /// Placement of the body in its parent body at position `q`.
    #[inline]
    pub fn pose(&self, q: f64) -> Pose {
        let j = match self.kind {
            JointKind::Revolute => Pose::rotation(Pose::axis_angle(&self.axis, q)),
            JointKind::Prismatic => Pose::translation(self.axis * q),
        };
        self.origin.compose(&j)
    }
}

/// The body carried by a joint, with every fixed-joint child merged in.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The link's name (the first link of the merged group).
    pub name: String,
    /// Spatial inertia in the body (joint) frame.
    pub inertia: Inertia,
}

/// A fixed-base kinematic tree with `n` one-degree-of-freedom joints.
///
/// Joint `i` carries body `i`; parents precede children. All algorithms
/// take a [`Workspace`] from [`Model::workspace`] and allocate nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The robot's name.
    pub name: String,
    /// The moving joints, parents first.
    pub joints: Vec<Joint>,
    /// The bodies, `bodies[i]` carried by `joints[i]`.
    pub bodies: Vec<Body>,
    /// Gravity acceleration in the base frame, m/s^2 (default `(0, 0, -9.81)`).
    pub gravity: Vector3<f64>,
}

/// Standard gravity of the library models, m/s^2.
pub const STANDARD_GRAVITY: f64 = 9.81;

impl Model {
    /// The number of joints (degrees of freedom).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The joint names in order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// A workspace sized for this model.
    pub fn workspace(&self) -> Workspace {
        Workspace::new(self.dof())
    }

    /// The ten inertial parameters of every body, body after body, in the
    /// order of [`Inertia::to_parameters`]: `theta` with `Y theta = tau`.
    pub fn parameters(&self) -> Vec<f64> {
        self.bodies
            .iter()
            .flat_map(|b| b.inertia.to_parameters())
            .collect()
    }

    /// Joint friction `F_i(qd) = viscous_i qd_i + coulomb_i sgn(qd_i)`
    /// (the form of paper eq 52), into `out`.
    pub fn friction(&self, qd: &[f64], out: &mut [f64]) {
        for ((j, o), &v) in self.joints.iter().zip(out.iter_mut()).zip(qd) {
            *o = j.viscous * v + j.coulomb * crate::robot::sgn(v);
        }
    }

    /// The check every input state goes through: the length of each slice.
    pub(crate) fn check_len(&self, xs: &[&[f64]]) {
        let n = self.dof();
        for x in xs {
            assert_eq!(x.len(), n, "state length {} != dof {n}", x.len());
        }
    }

    /// The spatial base acceleration that stands for gravity, `-g`.
    #[inline]
    pub(crate) fn base_acceleration(&self) -> Vector6<f64> {
        join(&Vector3::zeros(), &(-self.gravity))
    }
}

/// Preallocated buffers of the algorithms (one per model size; reuse it).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) pose: Vec<Pose>,
    pub(crate) world: Vec<Pose>,
    pub(crate) v: Vec<Vector6<f64>>,
    pub(crate) w: Vec<Vector6<f64>>,
    pub(crate) a: Vec<Vector6<f64>>,
    pub(crate) f: Vec<Vector6<f64>>,
    pub(crate) s: Vec<Vector6<f64>>,
    pub(crate) sdot: Vec<Vector6<f64>>,
    pub(crate) ic: Vec<Inertia>,
    pub(crate) m6: Vec<Matrix6<f64>>,
    pub(crate) b6: Vec<Matrix6<f64>>,
    pub(crate) kernel: super::dynamics::KernelModel,
    pub(crate) tree: super::tree::TreeWork<f64>,
}

impl Workspace {
    /// Buffers for `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            pose: vec![Pose::identity(); n],
            world: vec![Pose::identity(); n],
            v: vec![Vector6::zeros(); n],
            w: vec![Vector6::zeros(); n],
            a: vec![Vector6::zeros(); n],
            f: vec![Vector6::zeros(); n],
            s: vec![Vector6::zeros(); n],
            sdot: vec![Vector6::zeros(); n],
            ic: vec![Inertia::zero(); n],
            m6: vec![Matrix6::zeros(); n],
            b6: vec![Matrix6::zeros(); n],
            kernel: super::dynamics::KernelModel::with_capacity(n),
            tree: super::tree::TreeWork::new(n),
        }
    }

    /// The number of joints this workspace is sized for.
    pub fn dof(&self) -> usize {
        self.pose.len()
    }
}

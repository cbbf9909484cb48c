//! Featherstone's recursive algorithms on a [`Model`]: RNEA (inverse
//! dynamics), CRBA (the mass matrix), ABA (forward dynamics) and the
//! gravity vector of eq 1, `M(q) qdd + C(q, qd) qd + G(q) = tau` (rigid body
//! only: friction is [`Model::friction`]). RBDA chapters 5-7.

use nalgebra::{DMatrix, Vector6};

use super::model::{Model, Workspace};
use super::tree::{Kinematics, RigidInertia, TreeWork};

impl Model {
    /// Forward pass shared by the algorithms: body placements, velocities
    /// and the velocity-product accelerations `c_i = v_i × S_i qd_i`.
    #[inline]
    fn kinematics(&self, ws: &mut Workspace, q: &[f64], qd: Option<&[f64]>) {
        for (i, j) in self.joints.iter().enumerate() {
            ws.pose[i] = j.pose(q[i]);
            ws.s[i] = j.subspace();
            let vj = ws.s[i] * qd.map_or(0.0, |x| x[i]);
            let vp = match j.parent {
                Some(p) => ws.pose[i].motion_to_child(&ws.v[p]),
                None => Vector6::zeros(),
            };
            ws.v[i] = vp + vj;
        }
    }

    /// Inverse dynamics by RNEA: `tau = M(q) qdd + C(q, qd) qd + G(q)` into
    /// `tau` (RBDA table 5.1; gravity as a base acceleration `-g`).
    ///
    /// # Panics
    /// If a slice's length is not [`Model::dof`] or `ws` is for another size.
    pub fn rnea(&self, ws: &mut Workspace, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
        self.check_len(&[q, qd, qdd, tau]);
        self.kinematics(ws, q, Some(qd));
        let a0 = self.base_acceleration();
        for (i, j) in self.joints.iter().enumerate() {
            let ap = match j.parent {
                Some(p) => ws.pose[i].motion_to_child(&ws.a[p]),
                None => ws.pose[i].motion_to_child(&a0),
            };
            let vj = ws.s[i] * qd[i];
            ws.a[i] = ap + ws.s[i] * qdd[i] + super::spatial::cross_motion(&ws.v[i], &vj);
            let ib = &self.bodies[i].inertia;
            ws.f[i] =
                ib.mul_motion(&ws.a[i]) + super::spatial::cross_force(&ws.v[i], &ib.mul_motion(&ws.v[i]));
        }
        for i in (0..self.dof()).rev() {
            tau[i] = ws.s[i].dot(&ws.f[i]);
            if let Some(p) = self.joints[i].parent {
                let fp = ws.pose[i].force_to_parent(&ws.f[i]);
                ws.f[p] += fp;
            }
        }
    }

    /// The gravity torque `G(q)` (RNEA with `qd = qdd = 0`) into `out`.
    pub fn gravity_torque(&self, ws: &mut Workspace, q: &[f64], out: &mut [f64]) {
        self.check_len(&[q, out]);
        // RNEA with zero rates, written out so no zero vectors are needed.
        for (i, j) in self.joints.iter().enumerate() {
            ws.pose[i] = j.pose(q[i]);
            ws.s[i] = j.subspace();
            let ap = match j.parent {
                Some(p) => ws.a[p],
                None => self.base_acceleration(),
            };
            ws.a[i] = ws.pose[i].motion_to_child(&ap);
            ws.f[i] = self.bodies[i].inertia.mul_motion(&ws.a[i]);
        }
        for i in (0..self.dof()).rev() {
            out[i] = ws.s[i].dot(&ws.f[i]);
            if let Some(p) = self.joints[i].parent {
                let fp = ws.pose[i].force_to_parent(&ws.f[i]);
                ws.f[p] += fp;
            }
        }
    }

    /// The mass matrix `M(q)` by the composite-rigid-body algorithm
    /// (RBDA table 6.2) into `m` (`dof x dof`, symmetric positive definite).
    ///
    /// # Panics
    /// If `m` is not `dof x dof`.
    pub fn mass_matrix(&self, ws: &mut Workspace, q: &[f64], m: &mut DMatrix<f64>) {
        self.check_len(&[q]);
        let n = self.dof();
        assert_eq!(m.shape(), (n, n), "mass matrix must be {n} x {n}");
        m.fill(0.0);
        for (i, j) in self.joints.iter().enumerate() {
            ws.pose[i] = j.pose(q[i]);
            ws.s[i] = j.subspace();
            ws.ic[i] = self.bodies[i].inertia;
        }
        for i in (0..n).rev() {
            if let Some(p) = self.joints[i].parent {
                let add = ws.ic[i].to_parent(&ws.pose[i]);
                ws.ic[p] = ws.ic[p].add(&add);
            }
        }
        for i in 0..n {
            let mut f = ws.ic[i].mul_motion(&ws.s[i]);
            m[(i, i)] = ws.s[i].dot(&f);
            let mut k = i;
            while let Some(p) = self.joints[k].parent {
                f = ws.pose[k].force_to_parent(&f);
                k = p;
                let mij = ws.s[k].dot(&f);
                m[(i, k)] = mij;
                m[(k, i)] = mij;
            }
        }
    }

    /// Forward dynamics by the articulated-body algorithm (RBDA table 7.1):
    /// `qdd = M^-1 (tau - C qd - G)` into `qdd`.
    pub fn aba(&self, ws: &mut Workspace, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) {
        self.aba_impl(ws, q, qd, tau, None, qdd);
    }

    /// [`Model::aba`] with a rotor inertia `armature[i]` on each joint (the
    /// actuators' `N^2 Jm`, eq 5): `qdd = (M + diag(armature))^-1 (tau - C
    /// qd - G)`, the armature added to each joint's `D = S^T U` (as
    /// Pinocchio's `armature`).
    pub fn aba_with_armature(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        armature: &[f64],
        qdd: &mut [f64],
    ) {
        self.check_len(&[armature]);
        self.aba_impl(ws, q, qd, tau, Some(armature), qdd);
    }

    fn aba_impl(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        armature: Option<&[f64]>,
        qdd: &mut [f64],
    ) {
        // The kernel's form of the model, into the workspace (its buffers
        // keep their capacity: nothing allocated after the first call).
        // A caller that steps one model many times builds it once instead
        // (`KernelModel::of`, `aba_kernel`: the same bits).
        ws.kernel.refill(self);
        aba_kernel(&ws.kernel, &mut ws.tree, q, qd, tau, armature, qdd);
    }
}

/// A model in the kernel's form (`multibody/tree.rs`): its joints'
/// constant parts, gravity and bodies as [`aba_kernel`] reads them. Built
/// from the model's fields on every [`Model::aba`] call (they are public
/// and may change between calls); a loop that steps one model many times,
/// as a run does between plant phases, builds it once (the rebuild was
/// 13 % of a lone Panda step's instructions: docs/performance.md,
/// session 20).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct KernelModel {
    kin: Kinematics,
    bodies: Vec<RigidInertia<f64>>,
}

impl KernelModel {
    /// `model`'s.
    pub(crate) fn of(model: &Model) -> Self {
        let mut k = Self::with_capacity(model.dof());
        k.refill(model);
        k
    }

    /// Empty, with room for `n` joints.
    pub(crate) fn with_capacity(n: usize) -> Self {
        Self {
            kin: Kinematics::with_capacity(n),
            bodies: Vec::with_capacity(n),
        }
    }

    /// Overwrite with `model`'s (no allocation once the capacity is there).
    pub(crate) fn refill(&mut self, model: &Model) {
        self.kin.refill(model);
        self.bodies.clear();
        self.bodies
            .extend(model.bodies.iter().map(|b| RigidInertia::of(&b.inertia)));
    }

    /// The number of joints.
    pub(crate) fn dof(&self) -> usize {
        self.kin.dof()
    }

    /// The kernels' check of their inputs: every slice of `xs` and
    /// `tree` sized for this model.
    fn check_sizes<'x>(&self, tree: &TreeWork<f64>, xs: impl IntoIterator<Item = &'x [f64]>) {
        let n = self.dof();
        for x in xs {
            assert_eq!(x.len(), n, "state length {} != dof {n}", x.len());
        }
        assert_eq!(
            tree.dof(),
            n,
            "workspace for {} joints, model has {n}",
            tree.dof()
        );
    }
}

/// [`Model::aba_with_armature`] (`armature` `None`: [`Model::aba`]) on a
/// model already in the kernel's form, `tree` its scratch.
///
/// # Panics
/// If a slice's length or `tree`'s size is not the model's.
pub(crate) fn aba_kernel(
    model: &KernelModel,
    tree: &mut TreeWork<f64>,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    armature: Option<&[f64]>,
    qdd: &mut [f64],
) {
    let states = [q, qd, tau, &*qdd];
    model.check_sizes(tree, states.into_iter().chain(armature));
    // On the best instruction set, as the lanes: the kernel's fused
    // multiply-adds are one instruction there, a libm call on the
    // baseline (the same bits either way).
    crate::simd::Arch::active().dispatch(super::tree::Aba {
        kin: &model.kin,
        bodies: &model.bodies,
        ws: tree,
        q,
        qd,
        tau,
        armature,
        qdd,
    });
}

/// [`Model::rnea`] on a model already in the kernel's form, `tree` its
/// scratch: `tau = M(q) qdd + C(q, qd) qd + G(q)` with the sparse axes of
/// the kernel (equal to [`Model::rnea`] up to rounding).
///
/// # Panics
/// If a slice's length or `tree`'s size is not the model's.
pub(crate) fn rnea_kernel(
    model: &KernelModel,
    tree: &mut TreeWork<f64>,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &mut [f64],
) {
    model.check_sizes(tree, [q, qd, qdd, &*tau]);
    crate::simd::Arch::active().dispatch(super::tree::Rnea {
        kin: &model.kin,
        bodies: &model.bodies,
        ws: tree,
        q,
        qd,
        qdd,
        tau,
    });
}

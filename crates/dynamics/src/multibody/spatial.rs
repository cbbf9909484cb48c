//! Spatial (6D) algebra over nalgebra, after Featherstone, *Rigid Body
//! Dynamics Algorithms* (2008), chapter 2.
//!
//! Motion vectors (velocities, accelerations, joint axes) are
//! [`Vector6`]s `[angular; linear]`; force vectors (wrenches, momenta) are
//! [`Vector6`]s `[moment; force]`, both expressed in one frame and taken
//! about that frame's origin. A [`Pose`] `(R, p)` places a child frame in its
//! parent: a point `x` of the child is `p + R x` in the parent.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// The angular part of a spatial vector.
#[inline]
pub fn ang(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// The linear part of a spatial vector.
#[inline]
pub fn lin(v: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// A spatial vector from its angular and linear parts.
#[inline]
pub fn join(a: &Vector3<f64>, l: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a[0], a[1], a[2], l[0], l[1], l[2])
}

/// `(sin a, cos a)` of a constant placement angle (a URDF origin's `rpy`,
/// a DH table's `alpha` and `theta`), a multiple of a quarter turn taken
/// exactly (`docs/model.md`, "Exact quarter turns"): `rpy="1.5707963267948966
/// 0 0"` and `alpha = pi/2` mean a quarter turn, but the double nearest
/// `pi/2` is not it and its cosine is `6.1e-17`, not 0. Within `1e-15` rad
/// of a multiple of `pi/2` the sine and cosine are the exact `0` and `+-1`,
/// so the placement is a signed permutation that the dynamics kernel
/// applies without arithmetic; any other angle's are `f64::sin_cos`'s.
pub fn placement_sin_cos(angle: f64) -> (f64, f64) {
    const QUARTER_TOL: f64 = 1e-15;
    let (s, c) = angle.sin_cos();
    if s.abs() < QUARTER_TOL {
        (0.0, c.signum())
    } else if c.abs() < QUARTER_TOL {
        (s.signum(), 0.0)
    } else {
        (s, c)
    }
}

/// The skew matrix `[x]` with `[x] y = x × y`.
#[inline]
pub fn skew(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x[2], x[1], x[2], 0.0, -x[0], -x[1], x[0], 0.0)
}

/// Motion cross product `v × m` (RBDA eq 2.31).
#[inline]
pub fn cross_motion(v: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (mw, ml) = (ang(m), lin(m));
    join(&w.cross(&mw), &(w.cross(&ml) + vl.cross(&mw)))
}

/// Force cross product `v ×* f` (RBDA eq 2.32).
#[inline]
pub fn cross_force(v: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, vl) = (ang(v), lin(v));
    let (n, fl) = (ang(f), lin(f));
    join(&(w.cross(&n) + vl.cross(&fl)), &w.cross(&fl))
}

/// The 6x6 matrix of `m -> v × m`.
pub fn cross_motion_matrix(v: &Vector6<f64>) -> Matrix6<f64> {
    let (w, vl) = (skew(&ang(v)), skew(&lin(v)));
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&vl);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    x
}

/// The 6x6 matrix of `f -> v ×* f` (`= -(v ×)^T`).
pub fn cross_force_matrix(v: &Vector6<f64>) -> Matrix6<f64> {
    -cross_motion_matrix(v).transpose()
}

/// The 6x6 matrix of `m -> m ×* f` (Echeandia and Wensing 2021, the
/// operator written `f ×̄`).
pub fn cross_force_bar(f: &Vector6<f64>) -> Matrix6<f64> {
    let (n, fl) = (skew(&ang(f)), skew(&lin(f)));
    // m ×* f = (mw × n + ml × fl, mw × fl) = (-[n] mw - [fl] ml, -[fl] mw)
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-n));
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
    x
}

/// A rigid placement of a child frame in its parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation: the child's axes in parent coordinates.
    pub rot: Matrix3<f64>,
    /// The child origin in parent coordinates.
    pub trans: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity placement.
    pub fn identity() -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: Vector3::zeros(),
        }
    }

    /// A pure translation.
    pub fn translation(p: Vector3<f64>) -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: p,
        }
    }

    /// A pure rotation.
    pub fn rotation(rot: Matrix3<f64>) -> Self {
        Self {
            rot,
            trans: Vector3::zeros(),
        }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (nalgebra's
    /// `Rotation3::from_euler_angles` formula), each angle's sine and cosine
    /// by [`placement_sin_cos`] (quarter turns exact).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let (sr, cr) = placement_sin_cos(rpy[0]);
        let (sp, cp) = placement_sin_cos(rpy[1]);
        let (sy, cy) = placement_sin_cos(rpy[2]);
        #[rustfmt::skip]
        let rot = Matrix3::new(
            cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr,
        );
        Self {
            rot,
            trans: Vector3::from(xyz),
        }
    }

    /// The rotation by `angle` about the unit `axis`.
    pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
        let (s, c) = angle.sin_cos();
        Self::axis_rotation(axis, s, c)
    }

    /// The rotation about the unit `axis` by the angle of sine `s` and
    /// cosine `c`.
    pub fn axis_rotation(axis: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
        // Rodrigues: R = I + sin a [k] + (1 - cos a) [k]^2
        let k = skew(axis);
        Matrix3::identity() + k * s + k * k * (1.0 - c)
    }

    /// `self * other`: `other` is placed in `self`'s child frame.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            trans: self.trans + self.rot * other.trans,
        }
    }

    /// The parent placed in the child.
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// A point of the child frame in parent coordinates.
    #[inline]
    pub fn point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.trans + self.rot * x
    }

    /// A motion vector in parent coordinates to child coordinates.
    #[inline]
    pub fn motion_to_child(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let rt = self.rot.transpose();
        let w = ang(m);
        join(&(rt * w), &(rt * (lin(m) - self.trans.cross(&w))))
    }

    /// A motion vector in child coordinates to parent coordinates.
    #[inline]
    pub fn motion_to_parent(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let w = self.rot * ang(m);
        join(&w, &(self.rot * lin(m) + self.trans.cross(&w)))
    }

    /// A force vector in child coordinates to parent coordinates.
    #[inline]
    pub fn force_to_parent(&self, f: &Vector6<f64>) -> Vector6<f64> {
        let fl = self.rot * lin(f);
        join(&(self.rot * ang(f) + self.trans.cross(&fl)), &fl)
    }

    /// A (symmetric) articulated-body inertia given in the child frame,
    /// expressed in the parent frame: `X^T I X` with `X` =
    /// [`Pose::motion_to_child_matrix`], by 3x3 blocks. With `I = [A B;
    /// B^T C]`, the rotated blocks `A' = R A R^T` (likewise `B'`, `C'`) and
    /// `P = [p]x`: `[A' - B' P + P B'^T - P C' P,  B' + P C';  ., C']`
    /// (about a third of the two 6x6 products).
    #[inline]
    pub fn articulated_to_parent(&self, i: &Matrix6<f64>) -> Matrix6<f64> {
        let r = &self.rot;
        let rt = r.transpose();
        let a = r * i.fixed_view::<3, 3>(0, 0) * rt;
        let b = r * i.fixed_view::<3, 3>(0, 3) * rt;
        let c = r * i.fixed_view::<3, 3>(3, 3) * rt;
        let px = skew(&self.trans);
        let pc = px * c;
        let bb = b + pc;
        let aa = a - b * px + px * b.transpose() - pc * px;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&aa);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&bb);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&bb.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&c);
        out
    }

    /// The 6x6 matrix of [`Pose::motion_to_child`] (Featherstone's `X`);
    /// its transpose maps forces from child to parent.
    pub fn motion_to_child_matrix(&self) -> Matrix6<f64> {
        let rt = self.rot.transpose();
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-(rt * skew(&self.trans))));
        x
    }
}

/// The spatial inertia of a rigid body about a frame's origin: mass `m`,
/// first moment `h = m c` (`c` the centre of mass) and the rotational
/// inertia `ibar` about the origin (RBDA eq 2.63). Linear in the ten
/// inertial parameters, which is what the regressor uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass, kg.
    pub mass: f64,
    /// First moment of mass `m c`, kg m.
    pub h: Vector3<f64>,
    /// Rotational inertia about the frame origin, kg m^2.
    pub ibar: Matrix3<f64>,
}

impl Inertia {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            h: Vector3::zeros(),
            ibar: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass and the inertia tensor about the centre of
    /// mass (axes of the frame): `ibar = I_c - m [c]^2` (parallel axes).
    pub fn from_com(mass: f64, com: Vector3<f64>, i_com: Matrix3<f64>) -> Self {
        let s = skew(&com);
        Self {
            mass,
            h: com * mass,
            ibar: i_com - s * s * mass,
        }
    }

    /// The centre of mass (the origin for a massless inertia).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.h / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// The inertia tensor about the centre of mass.
    pub fn inertia_at_com(&self) -> Matrix3<f64> {
        let c = self.com();
        let s = skew(&c);
        self.ibar + s * s * self.mass
    }

    /// The ten inertial parameters in Pinocchio's order:
    /// `[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` (inertia about the
    /// frame origin).
    pub fn to_parameters(&self) -> [f64; 10] {
        let i = &self.ibar;
        [
            self.mass,
            self.h[0],
            self.h[1],
            self.h[2],
            i[(0, 0)],
            i[(0, 1)],
            i[(1, 1)],
            i[(0, 2)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// The inverse of [`Inertia::to_parameters`].
    pub fn from_parameters(p: &[f64; 10]) -> Self {
        Self {
            mass: p[0],
            h: Vector3::new(p[1], p[2], p[3]),
            ibar: Matrix3::new(p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9]),
        }
    }

    /// The force `I m` for a motion `m` (RBDA eq 2.63).
    #[inline]
    pub fn mul_motion(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let (w, v) = (ang(m), lin(m));
        join(
            &(self.ibar * w + self.h.cross(&v)),
            &(v * self.mass - self.h.cross(&w)),
        )
    }

    /// The 6x6 matrix of this inertia.
    pub fn matrix(&self) -> Matrix6<f64> {
        let hs = skew(&self.h);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ibar);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&hs);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-hs));
        x.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        x
    }

    /// This inertia (given in the child frame of `pose`) expressed in the
    /// parent frame, `X^T I X` (RBDA eq 2.66).
    #[inline]
    pub fn to_parent(&self, pose: &Pose) -> Inertia {
        let r = &pose.rot;
        let p = &pose.trans;
        let hr = r * self.h;
        let rp = skew(p);
        let hs = skew(&hr);
        Inertia {
            mass: self.mass,
            h: hr + p * self.mass,
            ibar: r * self.ibar * r.transpose() - rp * hs - hs * rp - rp * rp * self.mass,
        }
    }

    /// The sum of two inertias in one frame.
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The block transform of an articulated inertia is `X^T I X` (to
    /// rounding), for a random pose and a random symmetric `I`.
    #[test]
    fn articulated_to_parent_is_xt_i_x() {
        let pose = Pose {
            rot: Pose::axis_angle(&Vector3::new(0.3, -0.5, 0.8).normalize(), 1.1),
            trans: Vector3::new(0.2, -0.7, 0.4),
        };
        let m = Matrix6::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 0.1 - 0.4);
        let i = m * m.transpose() + Matrix6::identity();
        let x = pose.motion_to_child_matrix();
        let want = x.transpose() * i * x;
        let got = pose.articulated_to_parent(&i);
        assert!((want - got).abs().max() < 1e-13, "{}", (want - got).abs().max());
    }

    /// Placement angles within `1e-15` of a multiple of `pi/2` give the
    /// exact sine and cosine; others are `f64::sin_cos`'s bits.
    #[test]
    fn placement_quarter_turns_are_exact() {
        use std::f64::consts::{FRAC_PI_2, PI};
        for (a, want) in [
            (0.0, (0.0, 1.0)),
            (FRAC_PI_2, (1.0, 0.0)),
            (-FRAC_PI_2, (-1.0, 0.0)),
            (PI, (0.0, -1.0)),
            (-PI, (0.0, -1.0)),
            (3.0 * FRAC_PI_2, (-1.0, 0.0)),
            (FRAC_PI_2 * (1.0 + f64::EPSILON), (1.0, 0.0)),
        ] {
            assert_eq!(placement_sin_cos(a), want, "angle {a}");
        }
        for a in [0.3, -1.0, FRAC_PI_2 + 1e-9, 1e-12, PI - 1e-10] {
            assert_eq!(placement_sin_cos(a), a.sin_cos(), "angle {a}");
        }
        // URDF rpy of a quarter turn: an exact signed permutation.
        let r = Pose::from_xyz_rpy([0.0; 3], [FRAC_PI_2, 0.0, 0.0]).rot;
        let want = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        assert_eq!(r, want);
    }

    fn pose() -> Pose {
        Pose {
            rot: Pose::axis_angle(&Vector3::new(1.0, 2.0, -0.5).normalize(), 0.7),
            trans: Vector3::new(0.3, -0.2, 0.9),
        }
    }

    #[test]
    fn transforms_agree_with_their_matrices_and_invert() {
        let x = pose();
        let m = Vector6::new(0.1, -0.4, 0.2, 1.0, 0.5, -0.3);
        let xm = x.motion_to_child_matrix();
        assert!((xm * m - x.motion_to_child(&m)).norm() < 1e-14);
        assert!((x.motion_to_parent(&x.motion_to_child(&m)) - m).norm() < 1e-14);
        // forces: child -> parent is X^T
        assert!((xm.transpose() * m - x.force_to_parent(&m)).norm() < 1e-14);
        let i = Inertia::from_com(
            2.0,
            Vector3::new(0.1, 0.2, -0.1),
            Matrix3::new(0.3, 0.01, 0.0, 0.01, 0.2, 0.02, 0.0, 0.02, 0.25),
        );
        let ip = i.to_parent(&x).matrix();
        assert!((ip - xm.transpose() * i.matrix() * xm).abs().max() < 1e-14);
        assert!((i.matrix() * m - i.mul_motion(&m)).norm() < 1e-14);
        let p = Inertia::from_parameters(&i.to_parameters());
        assert_eq!(p, i);
        assert!(
            (cross_motion_matrix(&m) * x.trans.push(1.0).push(0.0).push(0.0)
                - cross_motion(&m, &x.trans.push(1.0).push(0.0).push(0.0)))
            .norm()
                < 1e-14
        );
        let f = Vector6::new(0.3, 0.1, -0.2, 0.5, 0.4, 0.1);
        assert!((cross_force_matrix(&m) * f - cross_force(&m, &f)).norm() < 1e-14);
        assert!((cross_force_bar(&f) * m - cross_force(&m, &f)).norm() < 1e-14);
    }
}

//! The nominal model of the model-based laws (CTC, SMC, IOSMC) in the form
//! the step kernels evaluate: the SCARA's `M(q2)` and `C(q2, qd)` in
//! coefficient form and the actuator terms, generic over [`Real`] so that
//! the laws are written once for a lone run (`f64`, the general path too)
//! and for samples in SIMD lanes, with the same operations in the same
//! order (bit-identical results).

use super::gains::Gains;
use crate::plant::Plant;
use crate::real::{build, Lane, Real};
use crate::robot::{coriolis_entries, ScaraCoefficients};

/// `M(q)` and `C(q, qd)` of a SCARA in coefficient form
/// ([`ScaraCoefficients`]), for any [`Real`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaraTerms<T = f64> {
    /// `D11 = d11[0] + d11[1] cos q2`.
    pub d11: [T; 2],
    /// `D12 = d12[0] + d12[1] cos q2`.
    pub d12: [T; 2],
    /// `D22`.
    pub d22: T,
    /// `D33`.
    pub d33: T,
    /// `[c11, c12[0], c12[1], c21]` of [`ScaraCoefficients`].
    pub c: [T; 4],
}

impl ScaraTerms {
    /// The terms of `k`.
    pub fn new(k: &ScaraCoefficients) -> Self {
        Self {
            d11: k.d11,
            d12: k.d12,
            d22: k.d22,
            d33: k.d33,
            c: [k.c11, k.c12[0], k.c12[1], k.c21],
        }
    }

    fn flat(&self) -> [f64; 10] {
        let [a, b] = self.d11;
        let [c, d] = self.d12;
        let [e, f, g, h] = self.c;
        [a, b, c, d, self.d22, self.d33, e, f, g, h]
    }
}

impl<T: Real> ScaraTerms<T> {
    fn from_flat(v: &[T]) -> Self {
        Self {
            d11: [v[0], v[1]],
            d12: [v[2], v[3]],
            d22: v[4],
            d33: v[5],
            c: [v[6], v[7], v[8], v[9]],
        }
    }

    /// `M(q) v` given `cos q2` (the structural zeros of `M` left out).
    #[inline(always)]
    pub fn mass_times(&self, c2: T, v: [T; 3]) -> [T; 3] {
        let d11 = self.d11[0] + self.d11[1] * c2;
        let d12 = self.d12[0] + self.d12[1] * c2;
        [
            d11 * v[0] + d12 * v[1],
            d12 * v[0] + self.d22 * v[1],
            self.d33 * v[2],
        ]
    }

    /// The first two entries of `C(q, qd) v` given `sin q2` (its third row
    /// is zero).
    #[inline(always)]
    pub fn coriolis_times(&self, s2: T, qd: [T; 3], v: [T; 3]) -> [T; 2] {
        let (c11, c12, c21) = coriolis_entries(self.c, s2, qd[0], qd[1]);
        [c11 * v[0] + c12 * v[1], c21 * v[0]]
    }

    /// `M(q) a + C(q, qd) b` given `(sin q2, cos q2)`.
    #[inline(always)]
    pub fn inertial_torque(&self, (s2, c2): (T, T), qd: [T; 3], a: [T; 3], b: [T; 3]) -> [T; 3] {
        let m = self.mass_times(c2, a);
        let c = self.coriolis_times(s2, qd, b);
        [m[0] + c[0], m[1] + c[1], m[2]]
    }
}

/// What the model-based laws know of the plant: the nominal robot's
/// `M`, `C` and friction, the same model per unit mass of each link
/// (IOSMC's regressor: `M` and `C` are linear in the masses), and the
/// nominal actuator's `N^2 Jm`, `N^2 Dm` and `N Kt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModel<T = f64> {
    /// The nominal robot.
    pub robot: ScaraTerms<T>,
    /// The robot with mass 1 on link `i` and 0 on the others.
    pub unit: [ScaraTerms<T>; 3],
    /// Viscous friction `v`.
    pub viscous: [T; 3],
    /// Coulomb friction `p`.
    pub coulomb: [T; 3],
    /// `N^2 Jm`.
    pub rotor_inertia: [T; 3],
    /// `N^2 Dm`.
    pub rotor_damping: [T; 3],
    /// `N Kt`.
    pub torque_per_volt: [T; 3],
}

const FLAT: usize = 40 + 15;

impl NominalModel {
    /// The model of the nominal plant `p`.
    pub fn new(p: &Plant) -> Self {
        let r = &p.robot;
        let unit = |i: usize| {
            let mut m = [0.0; 3];
            m[i] = 1.0;
            ScaraTerms::new(&r.with_mass(m).coefficients())
        };
        let a = &p.actuator;
        Self {
            robot: ScaraTerms::new(&r.coefficients()),
            unit: [unit(0), unit(1), unit(2)],
            viscous: r.viscous,
            coulomb: r.coulomb,
            rotor_inertia: a.reflected_inertia().into(),
            rotor_damping: a.reflected_damping().into(),
            torque_per_volt: a.torque_per_volt().into(),
        }
    }

    fn flat(&self) -> [f64; FLAT] {
        let mut v = [0.0; FLAT];
        let parts = [self.robot, self.unit[0], self.unit[1], self.unit[2]];
        for (k, p) in parts.iter().enumerate() {
            v[10 * k..10 * k + 10].copy_from_slice(&p.flat());
        }
        for (k, a) in [
            self.viscous,
            self.coulomb,
            self.rotor_inertia,
            self.rotor_damping,
            self.torque_per_volt,
        ]
        .iter()
        .enumerate()
        {
            v[40 + 3 * k..43 + 3 * k].copy_from_slice(a);
        }
        v
    }
}

impl<T: Lane> NominalModel<T> {
    /// One lane per model (`models.len() == T::WIDTH`).
    pub fn gather(models: &[NominalModel]) -> Self {
        let flat: Vec<[f64; FLAT]> = models.iter().map(NominalModel::flat).collect();
        let v: [T; FLAT] = std::array::from_fn(|j| T::from_lanes(|i| flat[i][j]));
        let a = |k: usize| [v[40 + 3 * k], v[41 + 3 * k], v[42 + 3 * k]];
        Self {
            robot: ScaraTerms::from_flat(&v[0..10]),
            unit: [
                ScaraTerms::from_flat(&v[10..20]),
                ScaraTerms::from_flat(&v[20..30]),
                ScaraTerms::from_flat(&v[30..40]),
            ],
            viscous: a(0),
            coulomb: a(1),
            rotor_inertia: a(2),
            rotor_damping: a(3),
            torque_per_volt: a(4),
        }
    }
}

/// The sliding variable and the reference velocity/acceleration of the
/// SMC-type laws: `s = c e + de`, `qd_r = qd_d + c e`, `qdd_r = qdd_d + c de`.
#[derive(Debug, Clone, Copy)]
pub struct SlidingOf<T> {
    /// `s`.
    pub s: [T; 3],
    /// `qd_r`.
    pub qd_r: [T; 3],
    /// `qdd_r`.
    pub qdd_r: [T; 3],
}

/// [`SlidingOf`] from `e`, `de` and the reference's `qd_d`, `qdd_d`.
#[inline(always)]
pub fn sliding_of<T: Real>(c: &Gains, e: [T; 3], de: [T; 3], r_qd: [T; 3], r_qdd: [T; 3]) -> SlidingOf<T> {
    let c = c.three();
    let c = [T::splat(c[0]), T::splat(c[1]), T::splat(c[2])];
    SlidingOf {
        s: build(|i| c[i] * e[i] + de[i]),
        qd_r: build(|i| r_qd[i] + c[i] * e[i]),
        qdd_r: build(|i| r_qdd[i] + c[i] * de[i]),
    }
}

/// The boundary-layer switching term of SMC and IOSMC added to the
/// model voltage: `u + k sat(s / phi) + s`.
#[inline(always)]
pub fn switching_of<T: Real>(u: [T; 3], s: [T; 3], k: &Gains, phi: &Gains) -> [T; 3] {
    build(|i| u[i] + (T::splat(k[i]) * (s[i] / T::splat(phi[i])).sat() + s[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{Manipulator, ModelVariant, Scara};
    use crate::{M3, V3};

    /// The structured products equal `M(q) v` and `C(q, qd) v` of the
    /// matrices (both readings), and the unit-mass models add up to the
    /// robot (linearity in the masses), to rounding.
    #[test]
    fn terms_are_the_matrices() {
        for variant in [ModelVariant::Consistent, ModelVariant::AsPrinted] {
            let r = Scara {
                variant,
                mass: [1.3, 0.7, 0.45],
                length: [0.9, 1.1, 0.6],
                ..Scara::default()
            };
            let p = Plant {
                robot: r,
                actuator: Default::default(),
            };
            let m = NominalModel::new(&p);
            for k in 0..20 {
                let x = k as f64;
                let q = V3::new(0.1, 0.37 * x - 2.0, 0.2);
                let qd = V3::new((0.3 * x).cos(), -0.4 + 0.1 * x, 0.7);
                let v = V3::new(0.5 - 0.1 * x, 1.5, -0.3 * x);
                let sc = Real::sin_cos(q[1]);
                let want: M3 = r.mass_matrix(&q);
                let close =
                    |a: [f64; 3], b: V3| (V3::from(a) - b).abs().max() <= 1e-13 * (1.0 + b.abs().max());
                assert!(close(m.robot.mass_times(sc.1, v.into()), want * v));
                let c = r.coriolis(&q, &qd) * v;
                let got = m.robot.coriolis_times(sc.0, qd.into(), v.into());
                assert!(close([got[0], got[1], 0.0], c));
                assert_eq!(c[2], 0.0);
                let sum: [f64; 3] = std::array::from_fn(|j| {
                    (0..3)
                        .map(|i| r.mass[i] * m.unit[i].inertial_torque(sc, qd.into(), v.into(), qd.into())[j])
                        .sum()
                });
                assert!(close(sum, want * v + r.coriolis(&q, &qd) * qd), "{variant:?}");
            }
        }
    }
}

//! Robot plus actuators: eq 5, `M_H qdd + C_H qd + F_H + G_H = u_f`.
//!
//! `M_H` is not symmetric (docs/model.md section 4), so the acceleration is solved in
//! torque units, multiplying eq 5 by `N Kt`:
//!
//! ```text
//! (M + N^2 Jm) qdd = N Kt u_f - C qd - F(qd) - N^2 Dm qd - G - tau_d
//! ```
//!
//! whose matrix is symmetric positive definite.

use serde::{Deserialize, Serialize};

use crate::actuator::Actuator;
use crate::real::{build, lanes_map, sgn_v, Lane, Lanes, Real};
use crate::robot::{coriolis_entries, Manipulator, Scara, ScaraCoefficients};
use crate::{M3, V3};

/// Robot and actuators, voltage in, joint acceleration out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    /// The manipulator (eqs 52-58).
    pub robot: Scara,
    /// The motors and gears (eqs 2-4).
    pub actuator: Actuator,
}

/// The terms of eq 5 in torque units at one state.
#[derive(Debug, Clone, Copy)]
pub struct TorqueTerms {
    /// `M(q) + N^2 Jm`.
    pub inertia: M3,
    /// `C qd + F(qd) + N^2 Dm qd + G(q)`.
    pub bias: V3,
}

impl Plant {
    /// `M(q) + N^2 Jm`, the symmetric joint-side inertia including rotors.
    #[inline(always)]
    pub fn inertia(&self, q: &V3) -> M3 {
        self.robot.mass_matrix(q) + M3::from_diagonal(&self.actuator.reflected_inertia())
    }

    /// Inertia and bias torque at `(q, qd)`.
    #[inline]
    pub fn torque_terms(&self, q: &V3, qd: &V3) -> TorqueTerms {
        let (m, cqd) = self.robot.mass_and_coriolis_torque(q, qd);
        let inertia = m + M3::from_diagonal(&self.actuator.reflected_inertia());
        let bias = cqd
            + self.robot.friction(qd)
            + self.actuator.reflected_damping().component_mul(qd)
            + self.robot.gravity(q);
        TorqueTerms { inertia, bias }
    }

    /// Joint acceleration for voltage `u_f` and disturbance torque `tau_d`
    /// (eq 5 solved for `qdd`).
    #[inline]
    pub fn acceleration(&self, q: &V3, qd: &V3, u_f: &V3, tau_d: &V3) -> V3 {
        self.coefficients().acceleration(q, qd, u_f, tau_d)
    }

    /// Eq 5 in torque units with every constant folded: what the run loop
    /// evaluates at each RK4 stage (computed once per plant phase).
    pub fn coefficients(&self) -> PlantCoefficients {
        PlantCoefficients::new(
            &self.robot.coefficients(),
            self.actuator.reflected_inertia(),
            V3::from(self.robot.viscous) + self.actuator.reflected_damping(),
            V3::from(self.robot.coulomb),
            self.actuator.torque_per_volt(),
        )
    }

    /// `M_H = Kt^-1 (N^-1 M + N Jm)` (eq 5).
    pub fn mass_matrix_h(&self, q: &V3) -> M3 {
        self.voltage_rows(self.inertia(q))
    }

    /// `C_H = Kt^-1 N^-1 C` (eq 5).
    pub fn coriolis_h(&self, q: &V3, qd: &V3) -> M3 {
        self.voltage_rows(self.robot.coriolis(q, qd))
    }

    /// `F_H = Kt^-1 (N^-1 F + N Dm qd)` (eq 5).
    pub fn friction_h(&self, qd: &V3) -> V3 {
        let f = self.robot.friction(qd) + self.actuator.reflected_damping().component_mul(qd);
        f.component_div(&self.actuator.torque_per_volt())
    }

    /// `G_H = Kt^-1 N^-1 G` (eq 5).
    pub fn gravity_h(&self, q: &V3) -> V3 {
        self.robot
            .gravity(q)
            .component_div(&self.actuator.torque_per_volt())
    }

    /// Voltage that produces the joint torque `tau`: `(N Kt)^-1 tau`.
    #[inline]
    pub fn volts(&self, tau: &V3) -> V3 {
        tau.component_div(&self.actuator.torque_per_volt())
    }

    fn voltage_rows(&self, m: M3) -> M3 {
        let g = self.actuator.torque_per_volt();
        M3::from_fn(|i, j| m[(i, j)] / g[i])
    }
}

/// Eq 5 of a SCARA plant with its constants folded ([`Plant::coefficients`]):
///
/// ```text
/// (M(q2) + N^2 Jm) qdd = N Kt u_f - C(q2, qd) qd - (v + N^2 Dm) qd - p sgn(qd) - tau_d
/// ```
///
/// with the inertia's 2x2 + 1 block structure solved in closed form
/// (gravity is zero: the SCARA's joint axes are vertical). About 40 flops
/// and one `sin_cos` per evaluation.
///
/// Generic over the scalar ([`Real`]): `f64` for one run,
/// [`crate::real::Lanes`] for several samples at once, with the same
/// operations in the same order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantCoefficients<T = f64> {
    /// `D11 + N1^2 Jm1`, `D12`, `D22 + N2^2 Jm2` at `cos q2 = 0`.
    inertia_const: [T; 3],
    /// `1 / (D33 + N3^2 Jm3)`: joint 3's inertia is constant, so its
    /// acceleration is a product (docs/model.md section 9, *Stage
    /// sines and one division*).
    inv_inertia_33: T,
    /// The `cos q2` parts of `D11` and `D12`.
    inertia_cos: [T; 2],
    /// `c11`, `c12[0]`, `c12[1]`, `c21` of [`ScaraCoefficients`].
    coriolis: [T; 4],
    /// Viscous friction plus reflected rotor damping, `v + N^2 Dm`.
    damping: [T; 3],
    /// Coulomb friction `p`.
    coulomb: [T; 3],
    /// `N Kt`.
    torque_per_volt: [T; 3],
}

impl PlantCoefficients {
    fn new(k: &ScaraCoefficients, rotor: V3, damping: V3, coulomb: V3, torque_per_volt: V3) -> Self {
        Self {
            inertia_const: [k.d11[0] + rotor[0], k.d12[0], k.d22 + rotor[1]],
            inv_inertia_33: 1.0 / (k.d33 + rotor[2]),
            inertia_cos: [k.d11[1], k.d12[1]],
            coriolis: [k.c11, k.c12[0], k.c12[1], k.c21],
            damping: damping.into(),
            coulomb: coulomb.into(),
            torque_per_volt: torque_per_volt.into(),
        }
    }

    /// Joint acceleration for voltage `u_f` and disturbance torque `tau_d`.
    #[inline(always)]
    pub fn acceleration(&self, q: &V3, qd: &V3, u_f: &V3, tau_d: &V3) -> V3 {
        self.acceleration_of((*q).into(), (*qd).into(), (*u_f).into(), (*tau_d).into())
            .into()
    }

    /// [`PlantCoefficients::acceleration`] given `(sin q2, cos q2)`, as a
    /// run's stages take it ([`PlantCoefficients::acceleration_at`]).
    #[inline(always)]
    pub fn acceleration_sc(&self, sc: (f64, f64), qd: &V3, u_f: &V3, tau_d: &V3) -> V3 {
        self.acceleration_at(sc, (*qd).into(), (*u_f).into(), (*tau_d).into())
            .into()
    }
}

impl<T: Lane> PlantCoefficients<T> {
    /// One lane per plant (`plants.len() == T::WIDTH`).
    pub fn gather(plants: &[PlantCoefficients]) -> Self {
        fn lanes<T: Lane, const N: usize>(f: impl Fn(usize, usize) -> f64) -> [T; N] {
            std::array::from_fn(|j| T::from_lanes(|i| f(i, j)))
        }
        Self {
            inertia_const: lanes(|i, j| plants[i].inertia_const[j]),
            inv_inertia_33: T::from_lanes(|i| plants[i].inv_inertia_33),
            inertia_cos: lanes(|i, j| plants[i].inertia_cos[j]),
            coriolis: lanes(|i, j| plants[i].coriolis[j]),
            damping: lanes(|i, j| plants[i].damping[j]),
            coulomb: lanes(|i, j| plants[i].coulomb[j]),
            torque_per_volt: lanes(|i, j| plants[i].torque_per_volt[j]),
        }
    }
}

impl<T: Real> PlantCoefficients<T> {
    /// [`PlantCoefficients::acceleration`] on arrays of any [`Real`].
    #[inline(always)]
    pub fn acceleration_of(&self, q: [T; 3], qd: [T; 3], u_f: [T; 3], tau_d: [T; 3]) -> [T; 3] {
        self.acceleration_at(q[1].sin_cos(), qd, u_f, tau_d)
    }

    /// [`PlantCoefficients::acceleration_of`] given `(sin q2, cos q2)`
    /// (the only use of `q`), so that a kernel whose law needs them too
    /// evaluates one `sin_cos` per stage.
    #[inline(always)]
    pub fn acceleration_at(&self, (s2, c2): (T, T), qd: [T; 3], u_f: [T; 3], tau_d: [T; 3]) -> [T; 3] {
        let [a11, a12, a22] = self.inertia_const;
        let a11 = a11 + self.inertia_cos[0] * c2;
        let a12 = a12 + self.inertia_cos[1] * c2;
        let (c11, c12, c21) = coriolis_entries(self.coriolis, s2, qd[0], qd[1]);
        let c_qd = [c11 * qd[0] + c12 * qd[1], c21 * qd[0], T::splat(0.0)];
        // Always inlined, as `PidSmcGains::law_of`'s closures (wider lanes).
        let b: [T; 3] = build(
            #[inline(always)]
            |i| {
                let friction = self.damping[i] * qd[i] + self.coulomb[i] * qd[i].sgn();
                self.torque_per_volt[i] * u_f[i] - c_qd[i] - friction - tau_d[i]
            },
        );
        // Cramer on the 2x2 block; M + N^2 Jm is positive definite for
        // valid parameters, so det > 0 (a NaN state propagates as NaN).
        // One division, not two: the reciprocal of det, then products
        // (docs/model.md section 9, *Stage sines and one division*).
        let det = a11 * a22 - a12 * a12;
        let inv_det = T::splat(1.0) / det;
        [
            (a22 * b[0] - a12 * b[1]) * inv_det,
            (a11 * b[1] - a12 * b[0]) * inv_det,
            b[2] * self.inv_inertia_33,
        ]
    }
}

/// [`PlantCoefficients`] for the kernel that holds a value per joint in
/// the lanes of one vector (a lone PID-SMC run, `closed_loop::joints`):
/// the 2x2 block's coefficients as scalars, the joint-wise ones as
/// [`Lanes`] (joints 0-2, lane 3 zero).
#[derive(Debug, Clone, Copy)]
pub(crate) struct JointPlant {
    k: PlantCoefficients,
    damping: Lanes,
    coulomb: Lanes,
    torque_per_volt: Lanes,
}

impl JointPlant {
    pub(crate) fn of(k: &PlantCoefficients) -> Self {
        let joints = |v: [f64; 3]| Lanes([v[0], v[1], v[2], 0.0]);
        Self {
            k: *k,
            damping: joints(k.damping),
            coulomb: joints(k.coulomb),
            torque_per_volt: joints(k.torque_per_volt),
        }
    }

    /// [`PlantCoefficients::acceleration_at`] (eq 5) with `qd`, `u_f` and
    /// `tau_d` a value per joint: the right-hand side `b` and Cramer's
    /// numerators on `simd`'s vectors, the 2x2 block's entries, its
    /// determinant and the Coriolis entries in scalars; the same
    /// operations entry by entry, so the same bits (lane 3 is `0`).
    #[inline(always)]
    pub(crate) fn acceleration_at<S: pulp::Simd>(
        &self,
        simd: S,
        (s2, c2): (f64, f64),
        qd: &Lanes,
        u_f: &Lanes,
        tau_d: &Lanes,
    ) -> Lanes {
        let k = &self.k;
        let [a11, a12, a22] = k.inertia_const;
        let a11 = a11 + k.inertia_cos[0] * c2;
        let a12 = a12 + k.inertia_cos[1] * c2;
        let (qd1, qd2) = (qd.0[0], qd.0[1]);
        let (c11, c12, c21) = coriolis_entries(k.coriolis, s2, qd1, qd2);
        let c_qd = Lanes([c11 * qd1 + c12 * qd2, c21 * qd1, 0.0, 0.0]);
        let ins = [
            qd,
            u_f,
            &c_qd,
            tau_d,
            &self.damping,
            &self.coulomb,
            &self.torque_per_volt,
        ];
        let [b] = lanes_map(
            simd,
            ins,
            #[inline(always)]
            |[qd, u_f, c_qd, tau_d, d, c, t]| {
                let friction = simd.add_f64s(simd.mul_f64s(d, qd), simd.mul_f64s(c, sgn_v(simd, qd)));
                let driven = simd.sub_f64s(simd.mul_f64s(t, u_f), c_qd);
                [simd.sub_f64s(simd.sub_f64s(driven, friction), tau_d)]
            },
        );
        let det = a11 * a22 - a12 * a12;
        let inv_det = 1.0 / det;
        // Cramer's two numerators four-wide (`a22 b0 - a12 b1`,
        // `a11 b1 - a12 b0`), then joint 3's `b2` in their place, then one
        // product with `(1/det, 1/det, 1/D33, 0)`: the scalar kernel's
        // operations, with `b` read back from a vector twice, not five times.
        let diag = Lanes([a22, a11, 0.0, 0.0]);
        let off = Lanes([a12, a12, 0.0, 0.0]);
        let swapped = Lanes([b.0[1], b.0[0], 0.0, 0.0]);
        let [cramer] = lanes_map(simd, [&diag, &b, &off, &swapped], |[d, b, o, sw]| {
            [simd.sub_f64s(simd.mul_f64s(d, b), simd.mul_f64s(o, sw))]
        });
        let num = Lanes([cramer.0[0], cramer.0[1], b.0[2], 0.0]);
        let inv = Lanes([inv_det, inv_det, k.inv_inertia_33, 0.0]);
        lanes_map(simd, [&num, &inv], |[n, i]| [simd.mul_f64s(n, i)])[0]
    }
}

/// Solve `A x = b` for a symmetric positive definite 3x3 `A` by Cholesky,
/// LU if that fails (a singular `A` gives NaN). The run loop does not use
/// it (its SCARA inertia is solved in closed form by
/// [`PlantCoefficients`]); it is the general solve of the matrix form of
/// eq 5, and the reference the folded form is tested against.
pub fn solve_spd(a: &M3, b: &V3) -> V3 {
    match a.cholesky() {
        Some(ch) => ch.solve(b),
        None => a.lu().solve(b).unwrap_or(V3::repeat(f64::NAN)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The acceleration solves eq 5 on the voltage side written
    /// independently: `M_H`, `C_H`, `F_H` and the disturbance term built
    /// entry by entry from docs/model.md section 4 (`M_H = Kt^-1 (N^-1 M +
    /// N Jm)`, `C_H = Kt^-1 N^-1 C`, `F_H = Kt^-1 (N^-1 F + N Dm qd)`,
    /// `Kt^-1 N^-1 tau_d`) on the robot's reference matrices
    /// ([`crate::robot::reference`]), with none of `Plant`'s, `Actuator`'s
    /// or `Scara::coefficients`' code; the voltage-side accessors must equal
    /// the same matrices.
    #[test]
    fn acceleration_solves_eq5_written_independently() {
        use crate::robot::{reference, ModelVariant};
        let changed = Plant {
            robot: Scara {
                mass: [1.4, 0.5, 0.8],
                length: [0.7, 1.2, 0.5],
                d33_coeff: 0.6,
                viscous: [0.3, 0.1, 0.5],
                coulomb: [4.0, 7.0, 2.0],
                variant: ModelVariant::Consistent,
            },
            actuator: Actuator {
                jm: [1e-4, 2e-4, 3e-4],
                dm: [0.3, 0.1, 0.2],
                gear: [5.0, 12.0, 2.0],
                kt: [0.3, 0.6, 0.2],
                ..Actuator::default()
            },
        };
        let paper = Plant {
            robot: Scara::default(),
            actuator: Actuator::default(),
        };
        for base in [paper, changed] {
            for variant in [ModelVariant::Consistent, ModelVariant::AsPrinted] {
                let p = Plant {
                    robot: Scara {
                        variant,
                        ..base.robot
                    },
                    ..base
                };
                let (r, a) = (&p.robot, &p.actuator);
                for k in 0..20 {
                    let x = k as f64;
                    let q = V3::new(0.2 * x, 0.5 - 0.3 * x, -0.4);
                    let qd = V3::new(0.3 + 0.1 * x, -0.7, 1.1 - 0.02 * x);
                    let uf = V3::new(2.0, -1.0 + 0.2 * x, 0.5);
                    let td = V3::new(0.4, -0.3, 0.2 * x);
                    let m = reference::mass_matrix(r, q[1]);
                    let c = reference::coriolis(r, q[1], &qd);
                    // qd has no zero entry, so signum is sgn.
                    let f = V3::from_fn(|i, _| r.viscous[i] * qd[i] + r.coulomb[i] * qd[i].signum());
                    let rotor = |i: usize, j: usize| if i == j { a.gear[i] * a.jm[i] } else { 0.0 };
                    let mh = M3::from_fn(|i, j| (m[(i, j)] / a.gear[i] + rotor(i, j)) / a.kt[i]);
                    let ch = M3::from_fn(|i, j| c[(i, j)] / a.gear[i] / a.kt[i]);
                    let fh = V3::from_fn(|i, _| (f[i] / a.gear[i] + a.gear[i] * a.dm[i] * qd[i]) / a.kt[i]);
                    let dh = V3::from_fn(|i, _| td[i] / a.gear[i] / a.kt[i]);
                    let qdd = p.acceleration(&q, &qd, &uf, &td);
                    let res = mh * qdd + ch * qd + fh + dh - uf;
                    let size = (mh * qdd).abs().max() + fh.abs().max() + uf.abs().max();
                    assert!(res.abs().max() < 1e-13 * size, "{variant:?} k {k}: {res}");
                    let close = |a: M3, b: M3| (a - b).abs().max() <= 1e-14 * (1.0 + b.abs().max());
                    assert!(close(p.mass_matrix_h(&q), mh), "{variant:?}");
                    assert!(close(p.coriolis_h(&q, &qd), ch), "{variant:?}");
                    assert!((p.friction_h(&qd) - fh).abs().max() <= 1e-14 * (1.0 + fh.abs().max()));
                    assert_eq!(p.gravity_h(&q), V3::zeros());
                    if k == 0 {
                        // M_H is not symmetric (docs/model.md section 4).
                        assert!((mh - mh.transpose()).abs().max() > 0.01, "{mh}");
                    }
                }
            }
        }
    }

    /// The folded fast path agrees with the matrices of eq 5 solved by
    /// Cholesky, both readings of the model.
    #[test]
    fn coefficient_form_agrees_with_matrix_form() {
        use crate::robot::ModelVariant;
        for variant in [ModelVariant::Consistent, ModelVariant::AsPrinted] {
            let p = Plant {
                robot: Scara {
                    variant,
                    mass: [1.3, 0.7, 0.45],
                    ..Scara::default()
                },
                actuator: Actuator::default(),
            };
            for k in 0..30 {
                let x = k as f64;
                let q = V3::new(0.3 * x, (0.7 * x).sin() * 2.0, -0.1 * x);
                let qd = V3::new((1.3 * x).cos(), -(0.4 * x).sin() * 2.0, 0.5 - 0.05 * x);
                let uf = V3::new(3.0 - 0.2 * x, 1.0, -2.0);
                let td = V3::new(0.5, -0.25, 1.0);
                let t = p.torque_terms(&q, &qd);
                let want = solve_spd(
                    &t.inertia,
                    &(p.actuator.torque_per_volt().component_mul(&uf) - t.bias - td),
                );
                let got = p.acceleration(&q, &qd, &uf, &td);
                assert!(
                    (got - want).abs().max() <= 1e-12 * (1.0 + want.abs().max()),
                    "{got} vs {want}"
                );
            }
        }
    }
}

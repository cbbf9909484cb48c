//! The manipulator: eq 1, `M(q) qdd + C(q, qd) qd + G(q) + F(qd) = tau`,
//! and the 3-link SCARA of eqs 52-58.

use serde::{Deserialize, Serialize};

use crate::error::{Range, Result};
use crate::real::Real;
use crate::{M3, V3};

/// Rigid manipulator dynamics of eq 1 (torque side, joint coordinates).
pub trait Manipulator {
    /// Inertia matrix `M(q)`, symmetric positive definite (Property 1).
    fn mass_matrix(&self, q: &V3) -> M3;
    /// Centrifugal/Coriolis matrix `C(q, qd)` such that the torque is `C qd`.
    fn coriolis(&self, q: &V3, qd: &V3) -> M3;
    /// Gravity torque `G(q)`.
    fn gravity(&self, q: &V3) -> V3;
    /// Friction torque `F(qd)`.
    fn friction(&self, qd: &V3) -> V3;
}

/// Which reading of eqs 53-58 to use (docs/model.md section 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModelVariant {
    /// `cos(q2)` restored in the `m3` terms of D11 and D12, and `C` derived
    /// from `M` by Christoffel symbols, so `dM/dt - 2C` is skew-symmetric
    /// (Property 2 holds exactly).
    #[default]
    Consistent,
    /// D11, D12 and C11, C12, C21 exactly as printed. This **violates
    /// Property 2** (eq 7) and is offered only to mimic the authors' model.
    AsPrinted,
}

impl ModelVariant {
    /// Names accepted by [`ModelVariant::parse`].
    pub const NAMES: &'static [&'static str] = &["consistent", "as_printed"];

    /// Parse `consistent` / `as_printed`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "consistent" => Some(Self::Consistent),
            "as_printed" => Some(Self::AsPrinted),
            _ => None,
        }
    }

    /// The name of this variant.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Consistent => "consistent",
            Self::AsPrinted => "as_printed",
        }
    }
}

/// Parameters of the SCARA of eqs 52-58 (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scara {
    /// Link masses `m1, m2, m3` in kg (paper: 1, 0.8, 0.5).
    pub mass: [f64; 3],
    /// Link lengths `l1, l2, l3` in m (not given; docs/model.md section 3: 1 m each).
    pub length: [f64; 3],
    /// `D33 = d33_coeff * m3 * l3^2` (not given; docs/model.md section 3: 1/3, a uniform rod
    /// about its joint axis).
    pub d33_coeff: f64,
    /// Viscous friction `v_i`, N m s/rad (paper: 0.2).
    pub viscous: [f64; 3],
    /// Coulomb ("dynamic") friction `p_i`, N m (paper: 12).
    pub coulomb: [f64; 3],
    /// Reading of the printed matrices.
    #[serde(default)]
    pub variant: ModelVariant,
}

impl Default for Scara {
    /// The paper's robot (Wai et al., 2004) with the defaults of docs/model.md section 3.
    fn default() -> Self {
        Self {
            mass: [1.0, 0.8, 0.5],
            length: [1.0, 1.0, 1.0],
            d33_coeff: 1.0 / 3.0,
            viscous: [0.2; 3],
            coulomb: [12.0; 3],
            variant: ModelVariant::Consistent,
        }
    }
}

pub use crate::real::sgn;

impl Scara {
    /// Check every parameter is in range: masses, lengths, `d33_coeff` > 0;
    /// friction >= 0.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Range::Positive.check_all(format_args!("{prefix}.mass"), &self.mass)?;
        Range::Positive.check_all(format_args!("{prefix}.length"), &self.length)?;
        Range::Positive.check_all(format_args!("{prefix}.d33_coeff"), &[self.d33_coeff])?;
        Range::NonNegative.check_all(format_args!("{prefix}.viscous"), &self.viscous)?;
        Range::NonNegative.check_all(format_args!("{prefix}.coulomb"), &self.coulomb)?;
        Ok(())
    }

    /// The same robot with other masses (used to build the IOSMC regressor,
    /// since `M` and `C` are linear in the masses).
    pub fn with_mass(&self, mass: [f64; 3]) -> Self {
        Self { mass, ..*self }
    }

    /// `M(q)` and `C(q, qd) qd` together, sharing `sin(q2)` and `cos(q2)`.
    #[inline]
    pub fn mass_and_coriolis_torque(&self, q: &V3, qd: &V3) -> (M3, V3) {
        let (s2, c2) = Real::sin_cos(q[1]);
        let k = self.coefficients();
        (k.mass_matrix(c2), k.coriolis(s2, qd) * qd)
    }

    /// Eqs 53-58 in coefficient form (the one place they are written).
    ///
    /// `M` depends on `q2` only and `C` on `q2, qd1, qd2` only:
    ///
    /// ```text
    /// D11 = d11[0] + d11[1] cos q2     D12 = d12[0] + d12[1] cos q2
    /// D22 = d22                        D33 = d33
    /// C11 = c11 sin q2 qd2             C12 = sin q2 (c12[0] qd1 + c12[1] qd2)
    /// C21 = c21 sin q2 qd1             every other entry 0
    /// ```
    pub fn coefficients(&self) -> ScaraCoefficients {
        let [m1, m2, m3] = self.mass;
        let [l1, l2, l3] = self.length;
        let (l11, l12, l22) = (l1 * l1, l1 * l2, l2 * l2);
        let d22 = l22 * m2 / 3.0 + l22 * m3; // eq 55
        let d33 = self.d33_coeff * m3 * l3 * l3;
        match self.variant {
            ModelVariant::Consistent => {
                // cos(q2) restored in the m3 terms of eqs 53-54 (docs/model.md section 3), and
                // C the Christoffel symbols of the first kind of M: with
                // dD11/dq2 = h, dD12/dq2 = -h/2, dD22/dq2 = 0 and
                // h = -(m2 + 2 m3) l1 l2 sin(q2),
                //   C11 = h/2 qd2, C12 = h/2 (qd1 - qd2), C21 = -h/2 qd1, C22 = 0,
                // so dM/dt - 2C is skew-symmetric.
                let half_h = -0.5 * (m2 + 2.0 * m3) * l12;
                ScaraCoefficients {
                    d11: [
                        l11 * m1 / 3.0 + (l11 + l22 / 3.0) * m2 + (l11 + l22) * m3,
                        l12 * m2 + 2.0 * l12 * m3,
                    ],
                    d12: [-(l22 / 3.0) * m2 - l22 * m3, -0.5 * l12 * m2 - l12 * m3],
                    d22,
                    d33,
                    c11: half_h,
                    c12: [half_h, -half_h],
                    c21: -half_h,
                }
            }
            ModelVariant::AsPrinted => ScaraCoefficients {
                // eq 53-54 with the m3 terms' cos(q2) missing, as printed
                d11: [
                    l11 * m1 / 3.0 + (l11 + l22 / 3.0) * m2 + (l11 + 2.0 * l12 + l22) * m3,
                    l12 * m2,
                ],
                d12: [-(l22 / 3.0) * m2 - (l12 + l22) * m3, -0.5 * l12 * m2],
                d22,
                d33,
                c11: -(m2 + 2.0 * m3) * l12,        // eq 56
                c12: [0.0, -(0.5 * m2 + m3) * l12], // eq 57
                c21: -(0.5 * m2 + m3) * l12,        // eq 58
            },
        }
    }
}

/// The coefficients of [`Scara::coefficients`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaraCoefficients {
    /// `D11 = d11[0] + d11[1] cos q2` (eq 53).
    pub d11: [f64; 2],
    /// `D12 = D21 = d12[0] + d12[1] cos q2` (eq 54).
    pub d12: [f64; 2],
    /// `D22` (eq 55).
    pub d22: f64,
    /// `D33`.
    pub d33: f64,
    /// `C11 = c11 sin q2 qd2` (eq 56).
    pub c11: f64,
    /// `C12 = sin q2 (c12[0] qd1 + c12[1] qd2)` (eq 57).
    pub c12: [f64; 2],
    /// `C21 = c21 sin q2 qd1` (eq 58).
    pub c21: f64,
}

impl ScaraCoefficients {
    /// `M(q)` given `cos q2`.
    #[inline]
    pub fn mass_matrix(&self, c2: f64) -> M3 {
        let d11 = self.d11[0] + self.d11[1] * c2;
        let d12 = self.d12[0] + self.d12[1] * c2;
        M3::new(d11, d12, 0.0, d12, self.d22, 0.0, 0.0, 0.0, self.d33)
    }

    /// `C(q, qd)` given `sin q2`.
    #[inline]
    pub fn coriolis(&self, s2: f64, qd: &V3) -> M3 {
        let (c11, c12, c21) = self.coriolis_entries(s2, qd);
        M3::new(c11, c12, 0.0, c21, 0.0, 0.0, 0.0, 0.0, 0.0)
    }

    /// `C11, C12, C21`, the only non-zero entries of `C`.
    #[inline]
    pub fn coriolis_entries(&self, s2: f64, qd: &V3) -> (f64, f64, f64) {
        coriolis_entries([self.c11, self.c12[0], self.c12[1], self.c21], s2, qd[0], qd[1])
    }
}

/// `C11, C12, C21` from the coefficients `[c11, c12[0], c12[1], c21]` of
/// [`ScaraCoefficients`], for any [`Real`] (the step kernel's form).
#[inline(always)]
pub fn coriolis_entries<T: Real>(k: [T; 4], s2: T, qd1: T, qd2: T) -> (T, T, T) {
    let [c11, c12a, c12b, c21] = k;
    (c11 * s2 * qd2, s2 * (c12a * qd1 + c12b * qd2), c21 * s2 * qd1)
}

impl Manipulator for Scara {
    /// Eqs 53-55 (with the reading of docs/model.md section 3 for the `consistent` variant).
    #[inline(always)]
    fn mass_matrix(&self, q: &V3) -> M3 {
        self.coefficients().mass_matrix(Real::sin_cos(q[1]).1)
    }

    /// Eqs 56-58 as printed, or the Christoffel matrix of `M` (consistent).
    fn coriolis(&self, q: &V3, qd: &V3) -> M3 {
        self.coefficients().coriolis(Real::sin_cos(q[1]).0, qd)
    }

    /// SCARA joint axes are vertical: `G = 0` (docs/model.md section 3).
    fn gravity(&self, _q: &V3) -> V3 {
        V3::zeros()
    }

    /// `v_i qd_i + p_i sgn(qd_i)` per joint (eq 52).
    fn friction(&self, qd: &V3) -> V3 {
        V3::from_fn(|i, _| self.viscous[i] * qd[i] + self.coulomb[i] * sgn(qd[i]))
    }
}

/// The SCARA model written a second time, entry by entry, from the
/// formulas of docs/model.md section 3 (eqs 53-58 and their consistent
/// reading), sharing no code with [`Scara::coefficients`]: the reference
/// the unit tests of `robot` and `plant` compare with.
#[cfg(test)]
pub(crate) mod reference {
    use super::{ModelVariant, Scara};
    use crate::{M3, V3};

    /// `M(q)`, every entry from its own formula (`D21` written out, not
    /// copied from `D12`).
    pub(crate) fn mass_matrix(r: &Scara, q2: f64) -> M3 {
        let [m1, m2, m3] = r.mass;
        let [l1, l2, l3] = r.length;
        let c = q2.cos();
        // The m3 terms' cos q2: restored (consistent) or 1 (as printed).
        let c3 = match r.variant {
            ModelVariant::Consistent => c,
            ModelVariant::AsPrinted => 1.0,
        };
        let d11 = l1 * l1 * m1 / 3.0
            + (l1 * l1 + l1 * l2 * c + l2 * l2 / 3.0) * m2
            + (l1 * l1 + 2.0 * l1 * l2 * c3 + l2 * l2) * m3;
        let d12 = -(l1 * l2 * c / 2.0 + l2 * l2 / 3.0) * m2 - (l1 * l2 * c3 + l2 * l2) * m3;
        let d21 = -(l1 * l2 * c / 2.0 + l2 * l2 / 3.0) * m2 - (l1 * l2 * c3 + l2 * l2) * m3;
        let d22 = l2 * l2 * m2 / 3.0 + l2 * l2 * m3;
        let d33 = r.d33_coeff * m3 * l3 * l3;
        let mut m = M3::zeros();
        m[(0, 0)] = d11;
        m[(0, 1)] = d12;
        m[(1, 0)] = d21;
        m[(1, 1)] = d22;
        m[(2, 2)] = d33;
        m
    }

    /// `C(q, qd)` in terms of `h = -(m2 + 2 m3) l1 l2 sin q2`: the
    /// Christoffel matrix (consistent) or eqs 56-58 (as printed).
    pub(crate) fn coriolis(r: &Scara, q2: f64, qd: &V3) -> M3 {
        let [_, m2, m3] = r.mass;
        let [l1, l2, _] = r.length;
        let h = -(m2 + 2.0 * m3) * l1 * l2 * q2.sin();
        let mut c = M3::zeros();
        match r.variant {
            ModelVariant::Consistent => {
                c[(0, 0)] = h / 2.0 * qd[1];
                c[(0, 1)] = h / 2.0 * (qd[0] - qd[1]);
                c[(1, 0)] = -h / 2.0 * qd[0];
            }
            ModelVariant::AsPrinted => {
                c[(0, 0)] = h * qd[1];
                c[(0, 1)] = h / 2.0 * qd[1];
                c[(1, 0)] = h / 2.0 * qd[0];
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dm_dt(robot: &Scara, q: &V3, qd: &V3) -> M3 {
        // Central difference of M along qd.
        let h = 1e-6;
        (robot.mass_matrix(&(q + qd * h)) - robot.mass_matrix(&(q - qd * h))) / (2.0 * h)
    }

    #[test]
    fn skew_symmetry_consistent_and_not_as_printed() {
        let consistent = Scara::default();
        let printed = Scara {
            variant: ModelVariant::AsPrinted,
            ..Scara::default()
        };
        let mut worst_printed: f64 = 0.0;
        for k in 0..50 {
            let x = k as f64;
            let q = V3::new((0.3 * x).sin(), 1.7 * (0.7 * x).cos(), 0.2 * x);
            let qd = V3::new((1.1 * x).cos() * 2.0, (0.4 * x).sin() * 3.0, 0.5);
            let n = dm_dt(&consistent, &q, &qd) - 2.0 * consistent.coriolis(&q, &qd);
            assert!(
                (n + n.transpose()).abs().max() < 1e-8,
                "N + N^T = {}",
                n + n.transpose()
            );
            let np = dm_dt(&printed, &q, &qd) - 2.0 * printed.coriolis(&q, &qd);
            worst_printed = worst_printed.max((np + np.transpose()).abs().max());
        }
        assert!(worst_printed > 0.1, "as-printed C should violate Property 2");
    }

    /// `M` and `C` equal the formulas of docs/model.md section 3 written
    /// entry by entry ([`reference`], no shared code), at parameters away
    /// from the defaults; `M` is then symmetric because the reference's
    /// `D12` and `D21` are (a wrong entry written twice by `M3::new` cannot
    /// pass), and positive definite (Cholesky) for `q2` in [0, 6.3].
    #[test]
    fn mass_and_coriolis_match_the_formulas_symmetric_positive_definite() {
        for variant in [ModelVariant::Consistent, ModelVariant::AsPrinted] {
            for r in [
                Scara {
                    variant,
                    ..Scara::default()
                },
                Scara {
                    variant,
                    mass: [1.7, 0.6, 0.9],
                    length: [0.8, 1.3, 0.4],
                    d33_coeff: 0.7,
                    ..Scara::default()
                },
            ] {
                for k in 0..64 {
                    let q = V3::new(0.3, k as f64 * 0.1, -0.2);
                    let qd = V3::new(0.5 - 0.02 * k as f64, 1.1, -0.7);
                    let m = r.mass_matrix(&q);
                    let want = reference::mass_matrix(&r, q[1]);
                    assert!(
                        (m - want).abs().max() <= 1e-14 * want.abs().max(),
                        "{variant:?}\n{m}{want}"
                    );
                    assert!((want - want.transpose()).abs().max() <= 1e-15 * want.abs().max());
                    assert!(m.cholesky().is_some(), "{variant:?} q2 = {}", q[1]);
                    let c = r.coriolis(&q, &qd);
                    let want = reference::coriolis(&r, q[1], &qd);
                    assert!(
                        (c - want).abs().max() <= 1e-14 * (1.0 + want.abs().max()),
                        "{variant:?}\n{c}{want}"
                    );
                }
            }
        }
    }

    #[test]
    fn linear_in_masses() {
        let r = Scara::default();
        let q = V3::new(0.1, 0.7, -0.3);
        let qd = V3::new(0.4, -1.2, 0.9);
        let mut m_sum = M3::zeros();
        let mut c_sum = M3::zeros();
        for i in 0..3 {
            let mut unit = [0.0; 3];
            unit[i] = r.mass[i];
            m_sum += r.with_mass(unit).mass_matrix(&q);
            c_sum += r.with_mass(unit).coriolis(&q, &qd);
        }
        assert!((m_sum - r.mass_matrix(&q)).abs().max() < 1e-14);
        assert!((c_sum - r.coriolis(&q, &qd)).abs().max() < 1e-14);
    }
}

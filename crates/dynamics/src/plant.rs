//! Robot plus actuators: eq 5, `M_H qdd + C_H qd + F_H + G_H = u_f`.
//!
//! `M_H` is not symmetric (NOTES 2), so the acceleration is solved in
//! torque units, multiplying eq 5 by `N Kt`:
//!
//! ```text
//! (M + N^2 Jm) qdd = N Kt u_f - C qd - F(qd) - N^2 Dm qd - G - tau_d
//! ```
//!
//! whose matrix is symmetric positive definite.

use serde::{Deserialize, Serialize};

use crate::actuator::Actuator;
use crate::robot::{Manipulator, Scara};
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
        let t = self.torque_terms(q, qd);
        let rhs = self.actuator.torque_per_volt().component_mul(u_f) - t.bias - tau_d;
        solve_spd(&t.inertia, &rhs)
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

/// Solve `A x = b` for a symmetric positive definite 3x3 `A`; falls back to
/// LU if Cholesky fails (then a singular `A` gives non-finite `x`, which the
/// run loop reports as divergence).
#[inline]
pub fn solve_spd(a: &M3, b: &V3) -> V3 {
    match a.cholesky() {
        Some(ch) => ch.solve(b),
        None => a.lu().solve(b).unwrap_or(V3::repeat(f64::NAN)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voltage_side_matches_torque_side() {
        let p = Plant {
            robot: Scara::default(),
            actuator: Actuator::default(),
        };
        let q = V3::new(0.2, 0.5, -0.4);
        let qd = V3::new(0.3, -0.7, 1.1);
        let uf = V3::new(2.0, -1.0, 0.5);
        let qdd = p.acceleration(&q, &qd, &uf, &V3::zeros());
        // Eq 5 residual with the voltage-side matrices.
        let r =
            p.mass_matrix_h(&q) * qdd + p.coriolis_h(&q, &qd) * qd + p.friction_h(&qd) + p.gravity_h(&q) - uf;
        assert!(r.abs().max() < 1e-12, "{r}");
        // M_H is not symmetric (NOTES 2).
        let mh = p.mass_matrix_h(&q);
        assert!((mh - mh.transpose()).abs().max() > 0.1);
    }
}

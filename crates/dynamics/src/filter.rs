//! First-order low-pass filter on the control (eqs 12-13):
//! `G(s) = gamma / (s + gamma)`, i.e. `du_f/dt = gamma (u - u_f)` per joint.

use crate::V3;

/// Right-hand side of eq 13: `du_f/dt = gamma (u - u_f)`.
#[inline]
pub fn derivative(gamma: &V3, u: &V3, u_f: &V3) -> V3 {
    gamma.component_mul(&(u - u_f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_state_and_rate() {
        let g = V3::new(20.0, 20.0, 50.0);
        let u = V3::new(1.0, -2.0, 3.0);
        assert_eq!(derivative(&g, &u, &u), V3::zeros());
        assert_eq!(derivative(&g, &u, &V3::zeros()), V3::new(20.0, -40.0, 150.0));
    }
}

//! Classic fixed-step fourth-order Runge-Kutta.
//!
//! ```text
//! k1 = f(t, x)
//! k2 = f(t + h/2, x + h/2 k1)
//! k3 = f(t + h/2, x + h/2 k2)
//! k4 = f(t + h, x + h k3)
//! x' = x + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```
//!
//! Global error O(h^4) on smooth problems; on the negative real axis the
//! method is stable for `h |lambda| <= 2.785` ([`REAL_AXIS_LIMIT`]).

/// A state RK4 can advance: copyable and closed under `x + h * dx`.
pub trait RkState: Copy {
    /// `self + h * d`.
    fn add_scaled(&self, h: f64, d: &Self) -> Self;
}

impl<const N: usize> RkState for nalgebra::SVector<f64, N> {
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        self + d * h
    }
}

impl RkState for f64 {
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        self + h * d
    }
}

/// Where `|1 + z + z^2/2 + z^3/6 + z^4/24| = 1` meets the negative real axis.
pub const REAL_AXIS_LIMIT: f64 = 2.785_293_563_405_282;

/// One RK4 step of `dx/dt = f(t, x)` from `(t, x)` with step `h`.
///
/// `f` also returns an output `A` of the stage; the output of the first
/// stage (at `(t, x)` itself) is returned, so the caller gets the signals at
/// the step boundary without an extra evaluation.
#[inline]
pub fn rk4_step<S: RkState, A>(mut f: impl FnMut(f64, &S) -> (S, A), t: f64, x: &S, h: f64) -> (S, A) {
    rk4_step_nodes(|node, x| f(t + 0.5 * h * node as f64, x), x, h)
}

/// [`rk4_step`] with the stage time given as a node index: 0 for `t`,
/// 1 for `t + h/2` (stages 2 and 3), 2 for `t + h`, so that inputs that
/// depend on time only can be evaluated once per node.
#[inline]
pub fn rk4_step_nodes<S: RkState, A>(mut f: impl FnMut(usize, &S) -> (S, A), x: &S, h: f64) -> (S, A) {
    rk4_step_stages(&mut f, x, h)
}

/// The right-hand side of [`rk4_step_stages`]: the derivative (and an
/// output) at a node index and a state. Every `FnMut(usize, &S) -> (S, A)`
/// is one; a type of its own can mark [`Stages::at`]
/// `#[inline(always)]`, which a closure cannot (the lane kernel needs
/// that: a call out of it would run baseline code, see `crate::simd`).
pub trait Stages<S, A> {
    /// `(dx/dt, output)` at node `node` and state `x`.
    fn at(&mut self, node: usize, x: &S) -> (S, A);
}

impl<S, A, F: FnMut(usize, &S) -> (S, A)> Stages<S, A> for F {
    #[inline(always)]
    fn at(&mut self, node: usize, x: &S) -> (S, A) {
        self(node, x)
    }
}

/// [`rk4_step_nodes`] over a [`Stages`] (the same operations).
// Always inlined, so that the stages of the lane kernel are compiled for
// each instruction set of `crate::simd`.
#[inline(always)]
pub fn rk4_step_stages<S: RkState, A>(f: &mut impl Stages<S, A>, x: &S, h: f64) -> (S, A) {
    let (k1, out) = f.at(0, x);
    let (k2, _) = f.at(1, &x.add_scaled(0.5 * h, &k1));
    let (k3, _) = f.at(1, &x.add_scaled(0.5 * h, &k2));
    let (k4, _) = f.at(2, &x.add_scaled(h, &k3));
    let sum = k1.add_scaled(2.0, &k2).add_scaled(2.0, &k3).add_scaled(1.0, &k4);
    (x.add_scaled(h / 6.0, &sum), out)
}

/// RK4's stages as `(node, c, weight)`: stage `s` is evaluated at node
/// `node` (0: `t`, 1: `t + h/2`, 2: `t + h`) and state `x + c h k_{s-1}`
/// (stage 0 at `x` itself) and enters the sum as `sum + weight k_s` (stage
/// 0: `sum = k_1`), so the sum is `((k1 + 2 k2) + 2 k3) + 1 k4`, the
/// order of [`rk4_step_stages`] (`1 k4` is `k4` and `1 h` is `h`
/// exactly). Every looped form of RK4 in the crate steps through this
/// table.
pub(crate) const STAGES: [(usize, f64, f64); 4] =
    [(0, 0.0, 1.0), (1, 0.5, 2.0), (1, 0.5, 2.0), (2, 1.0, 1.0)];

/// [`rk4_step_stages`] with its last three stages in a loop: one inlined
/// copy of the right-hand side for them instead of three. The operations,
/// and so the bits, are the same. The lane kernel is compiled for every
/// law, amplifier and instruction set; the unrolled form of all of them
/// doubled the crate's build time, and for some laws the loop is also
/// faster (`closed_loop::lanes::KernelLaw::UNROLL_RK4` says which).
#[inline(always)]
pub fn rk4_step_looped<S: RkState, A>(f: &mut impl Stages<S, A>, x: &S, h: f64) -> (S, A) {
    let (k1, out) = f.at(0, x);
    let mut k = k1;
    let mut sum = k1;
    for &(node, c, w) in &STAGES[1..] {
        let (ks, _) = f.at(node, &x.add_scaled(c * h, &k));
        sum = sum.add_scaled(w, &ks);
        k = ks;
    }
    (x.add_scaled(h / 6.0, &sum), out)
}

/// The stability function of RK4, `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`,
/// for complex `z = h lambda` given as `(re, im)`; returns `|R(z)|`.
pub fn stability_modulus(re: f64, im: f64) -> f64 {
    let z = nalgebra::Complex::new(re, im);
    let r = 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
    r.norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// `x'' = -x` (as a first-order system) has `x = cos t`; RK4's global
    /// error at t = 2 must fall by 2^4 when h halves.
    #[test]
    fn fourth_order_on_harmonic_oscillator() {
        let err = |n: usize| {
            let h = 2.0 / n as f64;
            let mut x = Vector2::new(1.0, 0.0);
            for i in 0..n {
                (x, _) = rk4_step(
                    |_, y: &Vector2<f64>| (Vector2::new(y[1], -y[0]), ()),
                    i as f64 * h,
                    &x,
                    h,
                );
            }
            (x[0] - 2.0_f64.cos()).abs()
        };
        let ratios: Vec<f64> = [10, 20, 40, 80]
            .windows(2)
            .map(|w| err(w[0]) / err(w[1]))
            .collect();
        for r in &ratios {
            assert!(
                (r.log2() - 4.0).abs() < 0.1,
                "observed order {} ({ratios:?})",
                r.log2()
            );
        }
    }

    /// A non-autonomous problem: `x' = -x + sin t`, `x(0) = 1`, exact
    /// `x = 1.5 e^-t + (sin t - cos t) / 2`.
    #[test]
    fn fourth_order_non_autonomous() {
        let exact = |t: f64| 1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos());
        let err = |n: usize| {
            let h = 3.0 / n as f64;
            let mut x = 1.0;
            for i in 0..n {
                (x, _) = rk4_step(|t, y: &f64| (-y + t.sin(), ()), i as f64 * h, &x, h);
            }
            (x - exact(3.0)).abs()
        };
        let order = (err(16) / err(32)).log2();
        assert!((order - 4.0).abs() < 0.15, "observed order {order}");
    }

    /// The looped form is the unrolled one operation for operation: the
    /// same bits on a nonlinear, non-autonomous problem over many steps.
    #[test]
    fn looped_stages_give_the_unrolled_bits() {
        let f = |node: usize, y: &Vector2<f64>| {
            let t = 0.05 * node as f64;
            (Vector2::new(y[1], -y[0].sin() + t.cos() * y[1]), y[0])
        };
        let (mut a, mut b) = (Vector2::new(1.0, 0.3), Vector2::new(1.0, 0.3));
        for _ in 0..1000 {
            let (xa, oa) = rk4_step_stages(&mut { f }, &a, 0.1);
            let (xb, ob) = rk4_step_looped(&mut { f }, &b, 0.1);
            assert_eq!(oa.to_bits(), ob.to_bits());
            (a, b) = (xa, xb);
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
        }
    }

    #[test]
    fn real_axis_limit() {
        assert!((stability_modulus(-REAL_AXIS_LIMIT, 0.0) - 1.0).abs() < 1e-12);
        assert!(stability_modulus(-2.7, 0.0) < 1.0);
        assert!(stability_modulus(-2.9, 0.0) > 1.0);
    }
}

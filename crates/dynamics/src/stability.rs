//! RK4 step-size bound of the stiffest closed-loop mode (docs/model.md section 11).
//!
//! Around the reference, with the switching terms left out and `C` frozen,
//! the law is `u ~ kp e + kv de + ka dde` (see [`LinearGains`]) and the
//! plant `M_t qdd = N Kt u_app - B qd` with `M_t = M + N^2 Jm`,
//! `B = diag(v + N^2 Dm)`. For the deviations `x = (q, qd, u_f)`:
//!
//! ```text
//! unfiltered:  qdd = -M_t^-1 N Kt kp q - M_t^-1 (N Kt kv + B) qd
//! filtered:    qdd = M_t^-1 (N Kt u_f - B qd)
//!              du_f/dt = gamma (-kp q + (ka M_t^-1 B - kv) qd - (ka M_t^-1 N Kt + I) u_f)
//! ```
//!
//! For PID-SMC the filter mode is `-gamma (I + kd2 M_H^-1)`, about
//! `240 gamma` for the paper's robot at `q2 = 0`. The 9x9 Jacobian is
//! evaluated at the initial state and along the reference (17 times over
//! `[0, t_f]`) for every plant phase (before and after each event); for each
//! eigenvalue `lambda` the largest `h` with `|R(h lambda)| <= 1` (RK4's
//! stability function) is found, and the smallest over all is the bound.

use nalgebra::{Complex, SMatrix};

use crate::controllers::{ControllerSpec, LinearGains};
use crate::error::{Error, Result};
use crate::integrator::stability_modulus;
use crate::plant::Plant;
use crate::scenario::Scenario;
use crate::simd::Arch;
use crate::{M3, V3};

type M9 = SMatrix<f64, 9, 9>;

/// The bound and where it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepBound {
    /// Largest stable step, s (infinite if no mode limits it).
    pub max_dt: f64,
    /// The limiting eigenvalue, 1/s.
    pub eigenvalue: Complex<f64>,
    /// Time on the reference where it was found, s (NaN: initial state).
    pub t: f64,
    /// Plant phase (0 before any event, i after event i).
    pub phase: usize,
    /// True if the controller sits behind the filter.
    pub filtered: bool,
}

impl std::fmt::Display for StepBound {
    /// [`StepBound::mode`].
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.mode())
    }
}

impl StepBound {
    /// No mode seen yet: an infinite bound.
    pub(crate) fn unbounded(filtered: bool) -> Self {
        StepBound {
            max_dt: f64::INFINITY,
            eigenvalue: Complex::new(0.0, 0.0),
            t: f64::NAN,
            phase: 0,
            filtered,
        }
    }

    /// Lower the bound to the modes `lambdas` of the loop at `t` (NaN: the
    /// initial state) in plant phase `phase`, where one needs a smaller step.
    pub(crate) fn lower_by(&mut self, lambdas: impl IntoIterator<Item = Complex<f64>>, t: f64, phase: usize) {
        for lambda in lambdas {
            // max_step_for(lambda) <= 3 / |lambda|: a mode that slow
            // cannot lower the bound, so its ray is not scanned.
            if 3.0 / lambda.norm() >= self.max_dt {
                continue;
            }
            let h = max_step_for(lambda);
            if h < self.max_dt {
                *self = StepBound {
                    max_dt: h,
                    eigenvalue: lambda,
                    t,
                    phase,
                    filtered: self.filtered,
                };
            }
        }
    }

    /// `Ok(self)` if `dt` is within the bound, else the refusal naming the mode.
    pub(crate) fn admit(self, dt: f64) -> Result<StepBound> {
        if dt > self.max_dt || self.max_dt.is_nan() {
            return Err(Error::StepTooLarge {
                dt,
                max_dt: self.max_dt,
                rate: self.eigenvalue.norm(),
                mode: self,
            });
        }
        Ok(self)
    }

    /// A description of the limiting mode for error messages.
    pub fn mode(&self) -> String {
        let at = if self.t.is_nan() {
            "the initial state".to_string()
        } else {
            format!("q_d(t = {:.3} s)", self.t)
        };
        format!(
            "eigenvalue {:.4e}{:+.4e}i of the linearised {} loop at {at}, plant phase {}",
            self.eigenvalue.re,
            self.eigenvalue.im,
            if self.filtered { "filtered" } else { "unfiltered" },
            self.phase
        )
    }
}

/// The Jacobian of the linearised closed loop (see the module docs).
///
/// `B`, `G` and `Gamma` are diagonal, so their products scale columns
/// (`X B`) or rows (`Gamma X`): the one nonzero term of each entry of the
/// full product, the same value (a full product adds `+-0` terms to it,
/// which can change only the sign of a zero entry), for about a third of
/// the arithmetic.
#[inline(always)]
pub fn jacobian(plant: &Plant, gains: &LinearGains, gamma: Option<V3>, q: &V3) -> M9 {
    let minv = plant.inertia(q).try_inverse().unwrap_or(M3::repeat(f64::NAN));
    let b = V3::from(plant.robot.viscous) + plant.actuator.reflected_damping();
    let g = plant.actuator.torque_per_volt();
    // `X diag(v)` and `diag(v) X`.
    let scale_columns = |x: &M3, v: &V3| M3::from_fn(|i, j| x[(i, j)] * v[j]);
    let scale_rows = |v: &V3, x: &M3| M3::from_fn(|i, j| v[i] * x[(i, j)]);
    let mut a = M9::zeros();
    a.fixed_view_mut::<3, 3>(0, 3).copy_from(&M3::identity());
    match gamma {
        Some(gamma) => {
            // `Ka M^-1` first, as `Ka * M^-1 * B` associates.
            let ka_minv = gains.ka * minv;
            a.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&-scale_columns(&minv, &b));
            a.fixed_view_mut::<3, 3>(3, 6)
                .copy_from(&scale_columns(&minv, &g));
            a.fixed_view_mut::<3, 3>(6, 0)
                .copy_from(&-scale_rows(&gamma, &gains.kp));
            a.fixed_view_mut::<3, 3>(6, 3)
                .copy_from(&scale_rows(&gamma, &(scale_columns(&ka_minv, &b) - gains.kv)));
            a.fixed_view_mut::<3, 3>(6, 6).copy_from(&-scale_rows(
                &gamma,
                &(scale_columns(&ka_minv, &g) + M3::identity()),
            ));
        }
        None => {
            a.fixed_view_mut::<3, 3>(3, 0)
                .copy_from(&-(scale_columns(&minv, &g) * gains.kp));
            a.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&-(minv * (scale_rows(&g, &gains.kv) + M3::from_diagonal(&b))));
        }
    }
    a
}

/// Largest `h` with `|R(h lambda)| <= 1` for a decaying eigenvalue
/// (infinite for a non-decaying one, which no step size makes stable).
pub fn max_step_for(lambda: Complex<f64>) -> f64 {
    let r = lambda.norm();
    // NaN, growing or undamped modes: no step makes them decay.
    if lambda.re.is_nan() || lambda.re >= -1e-9 * r || r == 0.0 {
        return f64::INFINITY;
    }
    // |h lambda| <= 3 covers the whole stability region; scan then bisect.
    let (z_re, z_im) = (lambda.re / r, lambda.im / r);
    let stable = |s: f64| stability_modulus(s * z_re, s * z_im) <= 1.0;
    let n = 600;
    let mut lo = 0.0;
    let mut hi = f64::NAN;
    for i in 1..=n {
        let s = 3.0 * i as f64 / n as f64;
        if stable(s) {
            lo = s;
        } else {
            hi = s;
            break;
        }
    }
    if hi.is_nan() {
        return 3.0 / r;
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo / r
}

/// Eigenvalues of the Jacobian: the full 9x9 behind the filter, the 6x6
/// mechanical block without it (the filter rows are then zero). nalgebra's
/// `complex_eigenvalues` iterates without limit, so the Schur form is asked
/// for with an iteration cap; if it fails, the Gershgorin bound `||A||_inf`
/// stands in as a conservative real eigenvalue.
fn eigenvalues(a: &M9, filtered: bool) -> Vec<Complex<f64>> {
    let n = if filtered { 9 } else { 6 };
    dense_eigenvalues(nalgebra::DMatrix::from_fn(n, n, |i, j| a[(i, j)]))
}

/// Eigenvalues of a square matrix with the iteration cap and the
/// Gershgorin fallback of [`eigenvalues`] (shared with the general path's
/// bound, `crate::arm`).
pub(crate) fn dense_eigenvalues(m: nalgebra::DMatrix<f64>) -> Vec<Complex<f64>> {
    let m = balanced(m);
    // Entries span ~1 to ~1e5, so a too-strict tolerance may not converge.
    for eps in [1e-12, 1e-10, 1e-8] {
        if let Some(schur) = nalgebra::linalg::Schur::try_new(m.clone(), eps, 10_000) {
            return schur.complex_eigenvalues().iter().copied().collect();
        }
    }
    let norm = m.row_iter().map(|r| r.abs().sum()).fold(0.0, f64::max);
    vec![Complex::new(-norm, 0.0)]
}

/// `D^-1 A D` balanced as LAPACK's `gebal` does before its eigenvalues
/// (Parlett and Reinsch: `D` of powers of two, each row's off-diagonal
/// norm brought near its column's), which has `A`'s eigenvalues. The QR
/// iteration of an unbalanced matrix can be far off: with gears of
/// 1e-300 the Jacobian's entries span 1e-300 to 1e303, and nalgebra's
/// Schur form gave eigenvalues of 1e294 (and NaN) to a loop whose
/// balanced norm is ~1e3. `A` itself if a scaling overflowed an entry.
fn balanced(a: nalgebra::DMatrix<f64>) -> nalgebra::DMatrix<f64> {
    let n = a.nrows();
    let mut m = a.clone();
    for _sweep in 0..40 {
        if balance_sweep(n, m.as_mut_slice(), |_, _| {}) {
            break;
        }
    }
    if m.iter().all(|y| y.is_finite()) {
        m
    } else {
        a
    }
}

/// One sweep of Parlett and Reinsch's balancing of the column-major
/// `n x n` matrix `m` (`m_ij = m[j * n + i]`), in place: for each `i`,
/// `d_i` scaled by the power of two `f` that brings row `i`'s off-diagonal
/// norm near column `i`'s, when that shrinks their sum by 5 % (LAPACK's
/// `gebal`; `D^-1 M D`: row `i` / `f`, column `i` * `f`), and
/// `on_scale(i, f)` told. Returns whether nothing changed.
#[inline(always)]
fn balance_sweep(n: usize, m: &mut [f64], mut on_scale: impl FnMut(usize, f64)) -> bool {
    let mut done = true;
    for i in 0..n {
        let (mut c, mut r) = (0.0, 0.0);
        for j in (0..n).filter(|&j| j != i) {
            c += m[i * n + j].abs();
            r += m[j * n + i].abs();
        }
        if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
            continue;
        }
        let total = c + r;
        let mut f = 1.0;
        while c < r / 2.0 {
            f *= 2.0;
            c *= 4.0;
        }
        while c >= r * 2.0 {
            f /= 2.0;
            c /= 4.0;
        }
        if (c + r) / f < 0.95 * total {
            done = false;
            on_scale(i, f);
            for j in 0..n {
                m[j * n + i] /= f;
                m[i * n + j] *= f;
            }
        }
    }
    done
}

/// The shortest reach of RK4's stability region along a ray into the left
/// half-plane: for every decaying `lambda`, [`max_step_for`] is at least
/// `MIN_RAY_REACH / |lambda|`. The region's boundary comes nearest the
/// origin at about 122.7 degrees, radius 2.6156 (2.785 on the real axis,
/// `2 sqrt 2` on the imaginary one); tested in
/// `the_region_reaches_min_ray_reach_along_every_ray`.
pub const MIN_RAY_REACH: f64 = 2.6;

/// [`certifies_from`] from `D = I` (the tests; the checks carry a
/// [`Balance`] from one Jacobian to the next).
#[cfg(test)]
pub(crate) fn certifies(n: usize, a: &[f64], ld: usize, dt: f64) -> bool {
    certifies_from(n, a, ld, dt, &mut Balance::default())
}

/// The balancing `D` of the last Jacobian [`certifies_from`] looked at
/// (powers of two, `d_i`), to start the next one from: the Jacobians
/// along a trajectory are alike, so their balancings are too, and a warm
/// start saves sweeps. Any `D` gives a valid bound, so the
/// start never changes what a certificate means, only how soon it is
/// found. The default is `D = I`, of the size of the first matrix. It
/// also holds the certificate's buffers, so a check allocates them once.
#[derive(Default)]
pub(crate) struct Balance {
    /// `d_i`.
    d: Vec<f64>,
    /// `1 / d_i`.
    inv: Vec<f64>,
    /// `D^-1 |A| D`, column-major.
    m: Vec<f64>,
    /// Its row sums.
    sums: Vec<f64>,
}

impl Balance {
    /// A start from the given `d_i` (powers of two).
    #[cfg(test)]
    fn from_d(d: Vec<f64>) -> Self {
        Self { d, ..Self::default() }
    }
}

/// A sufficient condition, without eigenvalues, for `dt` to be within the
/// bound of every mode of the `n x n` matrix `A` (column-major in `a`
/// with leading dimension `ld`: `a_ij = a[j * ld + i]`, as nalgebra
/// stores it, so a leading block is read in place): every eigenvalue
/// has a modulus at most `||D^-1 A D||_inf` for any diagonal `D`, so if
/// `dt` times that norm is at most [`MIN_RAY_REACH`] no decaying mode
/// limits `dt`. `D` balances the row and column norms (Parlett and
/// Reinsch, as LAPACK's `gebal`, by powers of two, so the scaled entries
/// are exact); the Jacobians' entries span ~1 to ~1e5 and balancing brings
/// the norm within a small factor of the spectral radius. False (not
/// certified, not refused) for NaN entries or a norm too large; the caller
/// then computes the eigenvalues. The balancing starts from `d` and is
/// left there for the next matrix.
#[inline(always)]
pub(crate) fn certifies_from(n: usize, a: &[f64], ld: usize, dt: f64, balance: &mut Balance) -> bool {
    let Balance { d, inv, m, sums } = balance;
    if d.len() != n {
        // A first matrix, or one of another size: D = I.
        *d = vec![1.0; n];
    }
    inv.resize(n, 0.0);
    m.resize(n * n, 0.0);
    sums.resize(n, 0.0);
    certify_in(n, a, ld, dt, d, inv, m, sums)
}

/// [`certifies_from`] for a size known when compiling (the SCARA's 6 and
/// 9: its loop without and with the filter), its scratch in arrays: the
/// loops over the entries then unroll and run on vectors, for the same
/// arithmetic and so the same answers (a sample's validation 117.8k ->
/// 73.5k instructions with [`check_step`]'s closure inlined;
/// docs/performance.md, session 19).
pub(crate) struct SizedBalance<const N: usize> {
    /// `d_i`, carried from one matrix to the next as [`Balance`]'s.
    d: [f64; N],
    /// [`Balance`]'s buffers, kept so that a matrix does not clear them.
    inv: [f64; N],
    m: [[f64; N]; N],
    sums: [f64; N],
}

impl<const N: usize> SizedBalance<N> {
    /// `D = I`.
    pub(crate) fn new() -> Self {
        Self {
            d: [1.0; N],
            inv: [0.0; N],
            m: [[0.0; N]; N],
            sums: [0.0; N],
        }
    }

    /// [`certifies_from`] on the leading `N x N` block of `a`.
    #[inline(always)]
    pub(crate) fn certifies(&mut self, a: &[f64], ld: usize, dt: f64) -> bool {
        let Self { d, inv, m, sums } = self;
        certify_in(N, a, ld, dt, d, inv, m.as_flattened_mut(), sums)
    }
}

/// The certificate of [`certifies_from`] with its buffers: `d` (`n`, the
/// start, left at the balancing reached), `inv` (`n`), `m` (`n * n`)
/// and `sums` (`n`), whose contents on entry do not matter.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn certify_in(
    n: usize,
    a: &[f64],
    ld: usize,
    dt: f64,
    d: &mut [f64],
    inv: &mut [f64],
    m: &mut [f64],
    sums: &mut [f64],
) -> bool {
    debug_assert!(
        n <= ld && a.len() >= n.saturating_sub(1) * ld + n,
        "a holds an n x n block"
    );
    // Slices of the lengths the loops take, so they run without bounds
    // checks (and unrolled where `n` is a constant).
    let (d, inv, m, sums) = (&mut d[..n], &mut inv[..n], &mut m[..n * n], &mut sums[..n]);
    // D^-1 |A| D: entry (i, j) times d_j / d_i, exact (powers of two).
    if !scaled(n, a, ld, d, inv, m) {
        // A start that overflowed (or NaN entries): from D = I once more.
        d.fill(1.0);
        if !scaled(n, a, ld, d, inv, m) {
            return false;
        }
    }
    // The sums round; a relative margin far above their error keeps the
    // condition sufficient. Row sums column by column: each row's terms
    // in the order j = 0, 1, ... as a row's own sum would take them.
    let mut holds = |m: &[f64]| {
        sums.fill(0.0);
        for column in m.chunks_exact(n) {
            for (s, &x) in sums.iter_mut().zip(column) {
                *s += x;
            }
        }
        let norm = sums.iter().copied().fold(0.0, f64::max);
        norm * (1.0 + 1e-9) * dt <= MIN_RAY_REACH
    };
    for _sweep in 0..20 {
        if holds(m) {
            return true;
        }
        if balance_sweep(n, m, |i, f| d[i] *= f) {
            break;
        }
    }
    holds(m)
}

/// `D^-1 |A| D` of [`certifies_from`] into `m`, column-major: entry
/// `(i, j)` is `|a_ij| d_j / d_i`. The `d` are powers of two, so the
/// quotient is an exact scaling, and so is the product with `1 / d_i`
/// when every such reciprocal is exact: the same correctly rounded value,
/// for a multiplication in place of a division per entry (divisions
/// when some `1 / d_i` is not exact, at an extreme `d_i`). Returns
/// whether every entry is finite.
#[inline(always)]
fn scaled(n: usize, a: &[f64], ld: usize, d: &[f64], inv: &mut [f64], m: &mut [f64]) -> bool {
    let (d, inv, m) = (&d[..n], &mut inv[..n], &mut m[..n * n]);
    for (r, &di) in inv.iter_mut().zip(d) {
        *r = 1.0 / di;
    }
    // Without an early exit, so the test runs a vector at a time.
    let exact = d
        .iter()
        .zip(inv.iter())
        .fold(true, |all, (&di, &r)| all & (r.is_finite() & (r * di == 1.0)));
    // Every entry is written: no clearing.
    let inv = &*inv;
    for (j, &dj) in d.iter().enumerate() {
        let column = &a[j * ld..j * ld + n];
        let out = &mut m[j * n..(j + 1) * n];
        if exact {
            for i in 0..n {
                out[i] = column[i].abs() * dj * inv[i];
            }
        } else {
            for i in 0..n {
                out[i] = column[i].abs() * dj / d[i];
            }
        }
    }
    // Without an early exit, so the test runs a vector at a time.
    m.iter().fold(true, |all, x| all & x.is_finite())
}

/// The linearised loop of `controller` on `sc` at every point the bound
/// looks at: `visit(t, phase, a)` with `t` NaN for the initial state.
#[inline(always)]
fn for_each_jacobian(sc: &Scenario, controller: &ControllerSpec, mut visit: impl FnMut(f64, usize, &M9)) {
    let law = controller.law();
    let nominal = sc.nominal_plant();
    let gamma = law.filter();
    let samples = 16;
    let phases = sc.plant_phases();
    // In measured mode the law runs in discrete time with a held output:
    // RK4 then only integrates the plant and the filter, so only their
    // own modes bound the step (the sampled loop's stability is physics).
    let measured = sc.measurement.mode == crate::measurement::Mode::Measured;
    // Point 0 the initial state, then the reference at i t_f / samples (a
    // loop, not an iterator chain: the chain's `or_else` was left out of
    // line, so the reference's sines ran on the baseline under `Arch`).
    for point in 0..samples + 2 {
        let (t, q) = match point {
            0 => (f64::NAN, V3::from(sc.initial.q)),
            i => {
                let t = sc.t_final * (i - 1) as f64 / samples as f64;
                (t, sc.trajectory.sample(t).q)
            }
        };
        let gains = if measured {
            LinearGains {
                kp: M3::zeros(),
                kv: M3::zeros(),
                ka: M3::zeros(),
            }
        } else {
            law.linear_gains(&nominal, &q)
        };
        for (phase, (_, plant)) in phases.iter().enumerate() {
            visit(t, phase, &jacobian(plant, &gains, gamma, &q));
        }
    }
}

/// The step bound of `controller` on `sc` (assumes both are valid).
pub fn step_bound(sc: &Scenario, controller: &ControllerSpec) -> StepBound {
    let filtered = controller.law().filter().is_some();
    let mut best = StepBound::unbounded(filtered);
    for_each_jacobian(sc, controller, |t, phase, a| {
        best.lower_by(eigenvalues(a, filtered), t, phase)
    });
    best
}

/// Refuse a step beyond the bound. A point whose Jacobian [`certifies`]
/// `dt` needs no eigenvalues; the others are solved as in [`step_bound`],
/// and a refusal reports the full bound, so the answer and the message
/// are [`step_bound`]'s, only cheaper when `dt` is well inside.
///
/// The certificates run on the best instruction set ([`Arch`]): the
/// reference's sines are [`crate::trig::sin_cos`], whose fused
/// multiply-adds are calls into compiler-builtins on the baseline, and the
/// scaled matrices' loops run four entries at a time. A boolean per
/// point, so the answer is the same on every set.
pub fn check_step(sc: &Scenario, controller: &ControllerSpec, dt: f64) -> Result<()> {
    let seen = Arch::active().dispatch(Certify { sc, controller, dt });
    if seen.admit(dt).is_ok() {
        return Ok(());
    }
    step_bound(sc, controller).admit(dt).map(|_| ())
}

/// [`check_step`]'s pass over the Jacobians: the bound of the points no
/// certificate admitted `dt` at (unbounded if all were).
struct Certify<'a> {
    sc: &'a Scenario,
    controller: &'a ControllerSpec,
    dt: f64,
}

impl pulp::WithSimd for Certify<'_> {
    type Output = StepBound;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> StepBound {
        let Self { sc, controller, dt } = self;
        if controller.law().filter().is_some() {
            certify_points(sc, controller, dt, SizedBalance::<9>::new())
        } else {
            certify_points(sc, controller, dt, SizedBalance::<6>::new())
        }
    }
}

/// [`Certify`]'s pass with the certificate of the loop's size, `N` (9
/// with the filter's states, 6 without).
#[inline(always)]
fn certify_points<const N: usize>(
    sc: &Scenario,
    controller: &ControllerSpec,
    dt: f64,
    mut balance: SizedBalance<N>,
) -> StepBound {
    // The loop's states: q, qd (6), and u_f behind the filter (9).
    let filtered = N == 9;
    let mut seen = StepBound::unbounded(filtered);
    // Inlined, so that it runs on the caller's instruction set (a closure
    // left out of line is compiled for the baseline).
    for_each_jacobian(
        sc,
        controller,
        #[inline(always)]
        |t, phase, a| {
            if !balance.certifies(a.as_slice(), 9, dt) {
                seen.lower_by(eigenvalues(a, filtered), t, phase);
            }
        },
    );
    seen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controllers::PidSmc;

    /// `scaled` gives the quotient `|a_ij| d_j / d_i` bit for bit, for
    /// powers of two `d_i` from the smallest subnormal (whose reciprocal
    /// overflows, so it divides) to the largest, and for infinite and zero
    /// `d_i`, on entries from the smallest subnormal to the largest finite.
    #[test]
    fn scaled_is_the_quotient_bit_for_bit() {
        let mut ds: Vec<f64> = (-1074..=1023).step_by(7).map(|e| 2f64.powi(e)).collect();
        ds.extend([f64::INFINITY, 0.0, 1.0, 2f64.powi(-1074), 2f64.powi(1023)]);
        let entries = [5e-324, -1e-300, 0.3, -7.0, 1e5, -1e300, f64::MAX];
        for w in ds.windows(3) {
            let a = |i: usize, j: usize| entries[(3 * i + j) % entries.len()];
            // Column-major, as certifies_from reads it.
            let stored: Vec<f64> = (0..9).map(|k| a(k % 3, k / 3)).collect();
            let (mut inv, mut m) = ([0.0; 3], [0.0; 9]);
            let finite = scaled(3, &stored, 3, w, &mut inv, &mut m);
            assert_eq!(finite, m.iter().all(|x| x.is_finite()), "d = {w:?}");
            for i in 0..3 {
                for j in 0..3 {
                    let want = a(i, j).abs() * w[j] / w[i];
                    assert_eq!(
                        m[3 * j + i].to_bits(),
                        want.to_bits(),
                        "d = {w:?}, entry ({i}, {j})"
                    );
                }
            }
        }
    }

    /// [`MIN_RAY_REACH`] is below the region's reach along every ray into
    /// the left half-plane (4000 angles from just left of the imaginary
    /// axis to the negative real axis, three magnitudes).
    #[test]
    fn the_region_reaches_min_ray_reach_along_every_ray() {
        let mut least = f64::INFINITY;
        for k in 0..=4000 {
            let theta = std::f64::consts::FRAC_PI_2 * (1.0 + 1e-6 + (1.0 - 1e-6) * k as f64 / 4000.0);
            for r in [1.0, 3.7e3, 1e6] {
                let lambda = Complex::from_polar(r, theta);
                least = least.min(max_step_for(lambda) * r);
            }
        }
        assert!(least >= MIN_RAY_REACH, "{least}");
        assert!(least < 2.62, "{least}"); // the margin is small: 2.6156
    }

    /// Gears near the smallest doubles make Jacobian entries at both ends
    /// of the range (1e-300 to 1e303). Unbalanced, nalgebra's Schur form
    /// gave eigenvalues of 1e294 and NaN, a bound of ~3e-295 s, while the
    /// (balanced) certificate admitted 1e-3 s: `simulate` ran a step that
    /// `max_stable_dt` refused (found by
    /// tests/test_hypothesis.py::test_simulate_outcomes). With the matrix
    /// balanced first ([`balanced`]), check_step and step_bound agree for
    /// every law, at every step.
    #[test]
    fn extreme_gears_bound_agrees_with_the_certificate() {
        let mut sc = Scenario::paper();
        sc.set_params(&[
            ("actuator.gear", &[9e-300, 8e-300, 1e-300]),
            ("actuator.dm", &[0.0, 0.0, 0.0]),
            ("disturbance.scale", &[1e6]),
            ("t_final", &[0.01]),
        ])
        .unwrap();
        for (name, c) in crate::controllers::kernel_laws() {
            let bound = step_bound(&sc, &c).max_dt;
            assert!(bound.is_finite() && bound > 0.0, "{name}: {bound}");
            for dt in [1e-3, 1e-4, 1e-6, 2.0 * bound, 0.5 * bound] {
                let admitted = check_step(&sc, &c, dt).is_ok();
                assert_eq!(admitted, dt <= bound, "{name}: dt {dt}, bound {bound}");
            }
        }
    }

    /// The certificate is sufficient (never admits a step the eigenvalues
    /// refuse) and useful (admits the paper's dt = 1e-4 for every law
    /// without eigenvalues), and check_step agrees with step_bound around
    /// each law's bound.
    #[test]
    fn the_certificate_admits_only_what_the_eigenvalues_admit() {
        let sc = Scenario::paper();
        for (name, c) in crate::controllers::kernel_laws() {
            let bound = step_bound(&sc, &c).max_dt;
            let filtered = c.law().filter().is_some();
            let n = if filtered { 9 } else { 6 };
            let mut certified_all = true;
            // Warm starts as check_step carries them, and one far off
            // (ratios of 2^60 between the d_i): any start stays sufficient.
            let mut warm = Balance::default();
            // check_step's own certificate (the size a constant, the
            // scratch on the stack) from the same start as `warm`: the
            // same answers, matrix by matrix.
            let (mut sized6, mut sized9) = (SizedBalance::<6>::new(), SizedBalance::<9>::new());
            let skewed = || Balance::from_d((0..n).map(|i| 2f64.powi(30 * (i as i32 % 3 - 1))).collect());
            for_each_jacobian(&sc, &c, |_, _, a| {
                let exact = StepBound::unbounded(filtered);
                let mut exact = exact;
                exact.lower_by(eigenvalues(a, filtered), f64::NAN, 0);
                for dt in [1e-6, 1e-5, 1e-4, 1e-3, 1e-2] {
                    let cold = certifies(n, a.as_slice(), 9, dt);
                    let warmed = certifies_from(n, a.as_slice(), 9, dt, &mut warm);
                    let sized = if filtered {
                        sized9.certifies(a.as_slice(), 9, dt)
                    } else {
                        sized6.certifies(a.as_slice(), 9, dt)
                    };
                    assert_eq!(sized, warmed, "{name}: the sized certificate at dt {dt}");
                    // And the same balancing carried to the next matrix.
                    let sized_d: &[f64] = if filtered { &sized9.d } else { &sized6.d };
                    assert_eq!(
                        sized_d,
                        warm.d.as_slice(),
                        "{name}: the sized balancing at dt {dt}"
                    );
                    let far = certifies_from(n, a.as_slice(), 9, dt, &mut skewed());
                    for (start, ok) in [("cold", cold), ("warm", warmed), ("skewed", far)] {
                        assert!(
                            !ok || dt <= exact.max_dt,
                            "{name}: certified {dt} beyond {} from a {start} start",
                            exact.max_dt
                        );
                    }
                }
                certified_all &= certifies(n, a.as_slice(), 9, 1e-4);
                certified_all &= certifies_from(n, a.as_slice(), 9, 1e-4, &mut warm);
            });
            assert!(certified_all, "{name}: dt = 1e-4 not certified (bound {bound})");
            for dt in [0.5 * bound, 0.999 * bound, bound, 1.001 * bound, 2.0 * bound] {
                assert_eq!(
                    check_step(&sc, &c, dt).is_ok(),
                    dt <= bound,
                    "{name} {dt} {bound}"
                );
            }
        }
        assert!(!certifies(3, &[f64::NAN; 9], 3, 1e-9));
    }

    /// The certificates run on the best SIMD level ([`Certify`]); each
    /// level gives the same answers: for every law, steps around its bound
    /// and the paper's, on the paper's robot and on the extreme gears of
    /// `extreme_gears_bound_agrees_with_the_certificate`, the same
    /// admitted steps and (for a refusal) the same message.
    #[test]
    fn every_simd_level_admits_the_same_steps() {
        use crate::simd::{self, Level};
        let _forcing = simd::tests::FORCING.lock().unwrap_or_else(|e| e.into_inner());
        let before = simd::active();
        let mut extreme = Scenario::paper();
        extreme
            .set_params(&[
                ("actuator.gear", &[9e-300, 8e-300, 1e-300]),
                ("actuator.dm", &[0.0, 0.0, 0.0]),
                ("t_final", &[0.01]),
            ])
            .unwrap();
        let answers = |level: Level| -> Vec<std::result::Result<(), String>> {
            simd::force(level).unwrap();
            let mut out = Vec::new();
            for sc in [Scenario::paper(), extreme.clone()] {
                for (_, c) in crate::controllers::kernel_laws() {
                    let bound = step_bound(&sc, &c).max_dt;
                    for dt in [
                        1e-4,
                        0.5 * bound,
                        0.999 * bound,
                        bound,
                        1.001 * bound,
                        2.0 * bound,
                    ] {
                        out.push(check_step(&sc, &c, dt).map_err(|e| e.to_string()));
                    }
                }
            }
            out
        };
        let base = answers(Level::Baseline);
        assert!(base.iter().any(|a| a.is_ok()) && base.iter().any(|a| a.is_err()));
        for level in [Level::V3].into_iter().filter(|l| l.available()) {
            assert_eq!(answers(level), base, "{level}");
        }
        simd::force(before).unwrap();
    }

    /// `jacobian`'s column and row scalings against the full products
    /// with the diagonal matrices (the module docs' formula as written),
    /// entry by entry (`==`: a zero's sign may differ), and the eigenvalue
    /// bound of each bit for bit, for every law, with
    /// and without the filter, at the initial state and along the
    /// reference, on the paper's robot and a heavier one.
    #[test]
    fn jacobian_scalings_equal_the_full_products() {
        let full = |plant: &Plant, gains: &LinearGains, gamma: Option<V3>, q: &V3| -> M9 {
            let minv = plant.inertia(q).try_inverse().unwrap();
            let b = M3::from_diagonal(&(V3::from(plant.robot.viscous) + plant.actuator.reflected_damping()));
            let g = M3::from_diagonal(&plant.actuator.torque_per_volt());
            let mut a = M9::zeros();
            a.fixed_view_mut::<3, 3>(0, 3).copy_from(&M3::identity());
            match gamma {
                Some(gamma) => {
                    let gm = M3::from_diagonal(&gamma);
                    a.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-minv * b));
                    a.fixed_view_mut::<3, 3>(3, 6).copy_from(&(minv * g));
                    a.fixed_view_mut::<3, 3>(6, 0).copy_from(&(-gm * gains.kp));
                    a.fixed_view_mut::<3, 3>(6, 3)
                        .copy_from(&(gm * (gains.ka * minv * b - gains.kv)));
                    a.fixed_view_mut::<3, 3>(6, 6)
                        .copy_from(&(-gm * (gains.ka * minv * g + M3::identity())));
                }
                None => {
                    a.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-minv * g * gains.kp));
                    a.fixed_view_mut::<3, 3>(3, 3)
                        .copy_from(&(-minv * (g * gains.kv + b)));
                }
            }
            a
        };
        let mut heavy = Scenario::paper();
        heavy
            .set_params(&[
                ("robot.mass", &[3.0, 2.5, 1.5]),
                ("actuator.gear", &[50.0, 30.0, 10.0]),
            ])
            .unwrap();
        let mut compared = 0;
        for sc in [Scenario::paper(), heavy] {
            let nominal = sc.nominal_plant();
            for (name, c) in crate::controllers::kernel_laws() {
                let law = c.law();
                for gamma in [law.filter(), None] {
                    for t in [f64::NAN, 0.0, 0.37, 1.9] {
                        let q = if t.is_nan() {
                            V3::from(sc.initial.q)
                        } else {
                            sc.trajectory.sample(t).q
                        };
                        let gains = law.linear_gains(&nominal, &q);
                        let (got, want) = (
                            jacobian(&nominal, &gains, gamma, &q),
                            full(&nominal, &gains, gamma, &q),
                        );
                        for (k, (x, y)) in got.iter().zip(want.iter()).enumerate() {
                            assert!(
                                x == y,
                                "{name}, gamma {gamma:?}, t {t}: entry {k}: {x:e} against {y:e}"
                            );
                        }
                        // And the same bound from their eigenvalues, bit for bit.
                        let filtered = gamma.is_some();
                        let bound = |a: &M9| {
                            let mut b = StepBound::unbounded(filtered);
                            b.lower_by(eigenvalues(a, filtered), t, 0);
                            b.max_dt
                        };
                        assert_eq!(bound(&got).to_bits(), bound(&want).to_bits(), "{name}, t {t}");
                        compared += 1;
                    }
                }
            }
        }
        assert_eq!(compared, 2 * crate::controllers::kernel_laws().len() * 2 * 4);
    }

    #[test]
    fn real_eigenvalue_matches_real_axis_limit() {
        let h = max_step_for(Complex::new(-1000.0, 0.0));
        assert!((h * 1000.0 - crate::integrator::REAL_AXIS_LIMIT).abs() < 1e-6);
        assert!(max_step_for(Complex::new(1.0, 0.0)).is_infinite());
    }

    #[test]
    fn pid_smc_filter_mode_is_about_240_gamma() {
        // docs/model.md section 11: rate about 240 gamma at q2 = 0, i.e. dt < 0.0116 / gamma.
        let sc = Scenario::paper();
        for gamma in [20.0, 200.0] {
            let c = ControllerSpec::PidSmc(PidSmc {
                gamma: [gamma; 3].into(),
                ..PidSmc::default()
            });
            let b = step_bound(&sc, &c);
            let rate = b.eigenvalue.norm() / gamma;
            assert!((200.0..300.0).contains(&rate), "rate/gamma = {rate}");
            assert!((b.max_dt * gamma - 0.0116).abs() < 0.002, "{}", b.max_dt);
        }
    }
}

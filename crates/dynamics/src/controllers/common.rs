//! Pieces shared by several controllers: matrix and option helpers, the
//! linear part of the nominal friction, and the gains and options of SMC
//! and IOSMC (Table 1); their law is in [`super::model`] and the laws'
//! files.

use super::gains::Gains;
use super::{LinearGains, OptionalFilter};
use crate::error::{Error, Range, Result};
use crate::params::Shape;
use crate::plant::Plant;
use crate::{M3, V3};

/// Parse a boolean option value.
pub(crate) fn parse_bool(path: &str, value: &str) -> Result<bool> {
    match value {
        "true" | "True" | "1" => Ok(true),
        "false" | "False" | "0" => Ok(false),
        _ => Err(Error::InvalidOption {
            path: path.into(),
            value: value.into(),
            allowed: "true, false".into(),
        }),
    }
}

/// `diag(v)` as a matrix.
#[inline]
pub(crate) fn diag(v: &Gains) -> M3 {
    M3::from_diagonal(&V3::from(v.three()))
}

/// `(N Kt)^-1 (v + N^2 Dm)` as a diagonal matrix: the linear part of `F_H0`.
pub(crate) fn viscous_volts(p: &Plant) -> M3 {
    let b = V3::from(p.robot.viscous) + p.actuator.reflected_damping();
    M3::from_diagonal(&b.component_div(&p.actuator.torque_per_volt()))
}

/// Linear part of the SMC-type law: `kv = M_H0 c + (1 + k/phi) - F_H0'`,
/// `kp = c (1 + k/phi)`.
pub(super) fn smc_linear_gains(nominal: &Plant, q: &V3, k: &Gains, phi: &Gains, c: &Gains) -> LinearGains {
    let slope = V3::from_fn(|i, _| 1.0 + k[i] / phi[i]);
    let kv = nominal.mass_matrix_h(q) * diag(c) + M3::from_diagonal(&slope) - viscous_volts(nominal);
    LinearGains {
        kp: M3::from_diagonal(&slope.component_mul(&V3::from(c.three()))),
        kv,
        ka: M3::zeros(),
    }
}

pub(super) fn visit_smc(
    k: &mut Gains,
    phi: &mut Gains,
    c: &mut Gains,
    filter: &mut OptionalFilter,
    f: &mut dyn FnMut(&str, Shape, &mut [f64]),
) {
    f("k", Shape::Vector(k.len()), k.as_mut_slice());
    f("phi", Shape::Vector(phi.len()), phi.as_mut_slice());
    f("c", Shape::Vector(c.len()), c.as_mut_slice());
    f(
        "gamma",
        Shape::Vector(filter.gamma.len()),
        filter.gamma.as_mut_slice(),
    );
}

pub(super) fn validate_smc(k: &Gains, phi: &Gains, c: &Gains, filter: &OptionalFilter) -> Result<()> {
    Range::NonNegative.check_all("k", k.as_slice())?;
    Range::Positive.check_all("phi", phi.as_slice())?;
    Range::Positive.check_all("c", c.as_slice())?;
    Range::Positive.check_all("gamma", filter.gamma.as_slice())
}

pub(super) fn lpf_option(filter: &mut OptionalFilter, path: &str, value: &str) -> Result<bool> {
    if path == "lpf" {
        filter.lpf = parse_bool(path, value)?;
        Ok(true)
    } else {
        Ok(false)
    }
}

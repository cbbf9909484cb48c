//! Armature-controlled DC motors behind gears (eqs 2-4).
//!
//! Each joint `i` has a motor of rotor inertia `Jm_i`, damping `Dm_i`,
//! torque constant `Kt_i` and gear ratio `N_i`, with `q_m = N q` and
//! `tau_l = N^-1 tau` (eq 4). Reflected to the joint, the motor adds
//! inertia `N^2 Jm` and damping `N^2 Dm`, and turns the voltage `u_f` into
//! the joint torque `N Kt u_f` (eq 3 through the gear).

use serde::{Deserialize, Serialize};

use crate::error::{Range, Result};
use crate::V3;

/// Motor and gear parameters per joint (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// Rotor inertia `Jm`, kg m^2.
    pub jm: [f64; 3],
    /// Rotor damping `Dm`, N m s/rad.
    pub dm: [f64; 3],
    /// Gear ratio `N = q_m / q` (eq 4).
    pub gear: [f64; 3],
    /// Torque constant `Kt`, N m/V (eq 3, voltage-driven reading).
    pub kt: [f64; 3],
    /// Largest voltage magnitude the amplifier gives, V: the motors see
    /// `clamp(u, -u_max, u_max)`. Infinite (no limit, the paper's test) by
    /// default; written to JSON only when one is finite (`null` for an
    /// infinite entry), so scenarios without a limit keep their JSON.
    #[serde(default = "no_limit", skip_serializing_if = "unlimited", with = "limit_json")]
    pub u_max: [f64; 3],
}

fn no_limit() -> [f64; 3] {
    [f64::INFINITY; 3]
}

fn unlimited(u: &[f64; 3]) -> bool {
    u.iter().all(|x| *x == f64::INFINITY)
}

/// `u_max` in JSON: a number per joint, `null` for no limit.
mod limit_json {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(u: &[f64; 3], s: S) -> Result<S::Ok, S::Error> {
        u.map(|x| x.is_finite().then_some(x)).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        Ok(<[Option<f64>; 3]>::deserialize(d)?.map(|x| x.unwrap_or(f64::INFINITY)))
    }
}

impl Default for Actuator {
    /// The paper's values ("Simulation tests").
    fn default() -> Self {
        Self {
            jm: [0.67e-4, 0.42e-4, 0.67e-4],
            dm: [0.21, 0.15, 0.21],
            gear: [9.0, 8.0, 1.0],
            kt: [19.0 / 40.0, 19.0 / 80.0, 19.0 / 80.0],
            u_max: no_limit(),
        }
    }
}

impl Actuator {
    /// Check every parameter: `Jm`, `N`, `Kt` > 0 and `Dm` >= 0.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Range::Positive.check_all(format_args!("{prefix}.jm"), &self.jm)?;
        Range::NonNegative.check_all(format_args!("{prefix}.dm"), &self.dm)?;
        Range::Positive.check_all(format_args!("{prefix}.gear"), &self.gear)?;
        Range::Positive.check_all(format_args!("{prefix}.kt"), &self.kt)?;
        for (i, &u) in self.u_max.iter().enumerate() {
            if u.is_nan() || u <= 0.0 {
                return Err(crate::error::Error::InvalidValue {
                    path: format!("{prefix}.u_max[{i}]"),
                    value: u,
                    allowed: "> 0 (inf: no limit)".to_string().into(),
                });
            }
        }
        Ok(())
    }

    /// The voltage the motors see for a command `u`: `u` clamped to
    /// `[-u_max, u_max]` (bit for bit `u` without a limit).
    #[inline]
    pub fn applied(&self, u: &V3) -> V3 {
        V3::from_fn(|i, _| u[i].clamp(-self.u_max[i], self.u_max[i]))
    }

    /// True if some joint has a voltage limit.
    pub fn limited(&self) -> bool {
        !unlimited(&self.u_max)
    }

    /// Rotor inertia reflected to the joint, `N^2 Jm`.
    pub fn reflected_inertia(&self) -> V3 {
        V3::from_fn(|i, _| self.gear[i] * self.gear[i] * self.jm[i])
    }

    /// Rotor damping reflected to the joint, `N^2 Dm`.
    pub fn reflected_damping(&self) -> V3 {
        V3::from_fn(|i, _| self.gear[i] * self.gear[i] * self.dm[i])
    }

    /// Joint torque per volt, `N Kt`: eq 5 times `N Kt` is eq 1 plus the
    /// rotor terms.
    pub fn torque_per_volt(&self) -> V3 {
        V3::from_fn(|i, _| self.gear[i] * self.kt[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_of_paper_values() {
        let a = Actuator::default();
        // N^2 Jm = (81 * 0.67e-4, 64 * 0.42e-4, 0.67e-4), N Kt = (9*19/40, 8*19/80, 19/80).
        let ji = a.reflected_inertia();
        assert!((ji[0] - 81.0 * 0.67e-4).abs() < 1e-15);
        assert!((ji[1] - 64.0 * 0.42e-4).abs() < 1e-15);
        let g = a.torque_per_volt();
        assert!((g[0] - 4.275).abs() < 1e-14 && (g[1] - 1.9).abs() < 1e-14);
        assert!((g[2] - 0.2375).abs() < 1e-15);
        assert!((a.reflected_damping()[0] - 17.01).abs() < 1e-12);
    }
}

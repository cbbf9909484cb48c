//! Per-joint gains of any length, stored inline.
//!
//! A controller's gains have one entry per joint: three on the paper's
//! SCARA, `n` on any other robot. [`JointValues`] holds up to `CAP` numbers
//! inline (no heap, `Copy`), so the SCARA's step kernels index them exactly
//! as they indexed `[f64; 3]` and a law is still copied into a lane group
//! by value. A length that is not the robot's joint count is refused when
//! the controller meets the robot ([`super::ControllerSpec::check_joints`]);
//! uniform gains (every entry equal, Table 1's) are broadcast to any robot.
//! It serialises as a plain list, so a 3-joint controller's JSON is the
//! same as when the gains were `[f64; 3]`.

use std::fmt;
use std::ops::Index;

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::{Error, Expected, Got, Result};

/// Most joints a controller can hold distinct gains for. A larger robot
/// still runs with uniform gains, which are broadcast.
pub const MAX_JOINTS: usize = 32;

/// Per-joint gains: one `f64` per joint.
pub type Gains = JointValues<MAX_JOINTS>;

/// IOSMC's adaptation gains: one per estimated parameter (9 on the SCARA,
/// `12 n` on an `n`-joint tree).
pub type AdaptationGains = JointValues<{ 12 * MAX_JOINTS }>;

/// Up to `CAP` numbers inline; entries past [`Self::len`] are zero.
#[derive(Clone, Copy, PartialEq)]
pub struct JointValues<const CAP: usize> {
    len: usize,
    values: [f64; CAP],
}

impl<const CAP: usize> JointValues<CAP> {
    /// `values`, refused (naming `path`) when empty or longer than `CAP`.
    pub fn new(path: &str, values: &[f64]) -> Result<Self> {
        if values.is_empty() || values.len() > CAP {
            return Err(Error::Shape {
                path: path.into(),
                expected: Expected::UpTo(CAP),
                got: Got::Numbers(values.to_vec()),
            });
        }
        let mut out = Self {
            len: values.len(),
            values: [0.0; CAP],
        };
        out.values[..values.len()].copy_from_slice(values);
        Ok(out)
    }

    /// `n` copies of `x`.
    pub fn splat(x: f64, n: usize) -> Self {
        assert!((1..=CAP).contains(&n), "1 to {CAP} values");
        let mut values = [0.0; CAP];
        values[..n].fill(x);
        Self { len: n, values }
    }

    /// The number of entries.
    #[allow(clippy::len_without_is_empty)] // never empty
    pub fn len(&self) -> usize {
        self.len
    }

    /// The entries.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// The entries, mutably (their number is fixed).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.values[..self.len]
    }

    /// Every entry equal (Table 1's gains are), so they can be broadcast.
    pub fn is_uniform(&self) -> bool {
        self.as_slice().iter().all(|&x| x == self.values[0])
    }

    /// The same gains on `n` entries: unchanged when there are `n`,
    /// broadcast when uniform, `None` otherwise.
    pub fn broadcast(&self, n: usize) -> Option<Self> {
        if self.len == n {
            Some(*self)
        } else if self.is_uniform() && (1..=CAP).contains(&n) {
            Some(Self::splat(self.values[0], n))
        } else {
            None
        }
    }

    /// The first three entries (the SCARA's joints; the length has been
    /// checked by [`super::ControllerSpec::check_joints`]).
    #[inline(always)]
    pub fn three(&self) -> [f64; 3] {
        [self.values[0], self.values[1], self.values[2]]
    }
}

impl<const CAP: usize, const N: usize> From<[f64; N]> for JointValues<CAP> {
    fn from(v: [f64; N]) -> Self {
        const { assert!(N >= 1 && N <= CAP) };
        let mut values = [0.0; CAP];
        values[..N].copy_from_slice(&v);
        Self { len: N, values }
    }
}

impl<const CAP: usize> Index<usize> for JointValues<CAP> {
    type Output = f64;
    /// Entry `i`; bounds-checked against `CAP` only, so the SCARA kernels'
    /// constant indices cost nothing.
    #[inline(always)]
    fn index(&self, i: usize) -> &f64 {
        &self.values[i]
    }
}

impl<const CAP: usize> fmt::Debug for JointValues<CAP> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.as_slice().fmt(f)
    }
}

impl<const CAP: usize> Serialize for JointValues<CAP> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.as_slice().serialize(s)
    }
}

impl<'de, const CAP: usize> Deserialize<'de> for JointValues<CAP> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        Self::new("gains", &v).map_err(D::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_of_three_serialises_as_the_array_did() {
        let g = Gains::from([50.0, 40.0, 30.0]);
        assert_eq!(serde_json::to_string(&g).unwrap(), "[50.0,40.0,30.0]");
        let back: Gains = serde_json::from_str("[50.0,40.0,30.0]").unwrap();
        assert_eq!(back, g);
        assert_eq!(back.three(), [50.0, 40.0, 30.0]);
    }

    #[test]
    fn lengths_outside_one_to_cap_are_refused() {
        assert!(serde_json::from_str::<Gains>("[]").is_err());
        let long = vec![1.0; MAX_JOINTS + 1];
        let err = Gains::new("kp", &long).unwrap_err().to_string();
        assert!(
            err.contains("kp") && err.contains(&MAX_JOINTS.to_string()),
            "{err}"
        );
        assert_eq!(Gains::new("kp", &[1.0; MAX_JOINTS]).unwrap().len(), MAX_JOINTS);
    }

    #[test]
    fn only_uniform_gains_are_broadcast() {
        let u = Gains::from([5.0; 3]);
        assert_eq!(u.broadcast(7).unwrap().as_slice(), &[5.0; 7]);
        let d = Gains::from([1.0, 2.0, 3.0]);
        assert!(d.broadcast(7).is_none());
        assert_eq!(d.broadcast(3), Some(d));
    }
}

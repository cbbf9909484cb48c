//! Typed errors of the core. Every variant carries the offending parameter,
//! so the binding can name it in the exception it raises.

use std::fmt;

use thiserror::Error;

use crate::stability::StepBound;

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong before or during a run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A parameter value is outside its allowed range (or not finite).
    #[error("{path} = {}: must be {allowed}", num(*.value))]
    InvalidValue {
        /// Dotted parameter path, e.g. `robot.mass[1]`.
        path: String,
        /// The rejected value.
        value: f64,
        /// The allowed range, e.g. [`Allowed::Positive`] (`finite and > 0`).
        allowed: Allowed,
    },
    /// No parameter with this path exists.
    #[error("unknown parameter '{path}'; known parameters: {known}")]
    UnknownParameter {
        /// The path as given.
        path: String,
        /// The valid paths (or, for a malformed path, the accepted forms).
        known: Choices,
    },
    /// A value of the wrong shape was given for a parameter.
    #[error("{path}: expected {expected} value(s), got {got}")]
    Shape {
        /// Dotted parameter path.
        path: String,
        /// What was expected (a shape, a count, an index range...).
        expected: Expected,
        /// What was given.
        got: Got,
    },
    /// An option (non-numeric parameter) got an unknown value.
    #[error("{path} = '{value}': must be one of {allowed}")]
    InvalidOption {
        /// Dotted parameter path.
        path: String,
        /// The rejected value.
        value: String,
        /// The allowed values.
        allowed: Choices,
    },
    /// An event or switching time does not fall on an RK4 step boundary.
    #[error(
        "{path} = {} s is not a multiple of dt = {} s; use a multiple of dt (e.g. {} s)",
        num(*.time),
        num(*.dt),
        num(*.nearest)
    )]
    OffGrid {
        /// Dotted parameter path.
        path: String,
        /// The time given.
        time: f64,
        /// The step size.
        dt: f64,
        /// The nearest time that is on the step grid.
        nearest: f64,
    },
    /// The step is beyond the RK4 stability bound of the stiffest mode.
    #[error(
        "dt = {} s is beyond the RK4 stability bound: the stiffest mode ({mode}) has rate \
         {rate:.4e} 1/s, so the largest stable step is {max_dt:.4e} s; use dt <= {max_dt:.4e} s \
         (or lower the gains / filter bandwidth)",
        num(*.dt)
    )]
    StepTooLarge {
        /// Requested step size.
        dt: f64,
        /// Largest step inside the stability region.
        max_dt: f64,
        /// Modulus of the stiffest eigenvalue, 1/s.
        rate: f64,
        /// Which mode limits the step (its eigenvalue, where it was found).
        mode: StepBound,
    },
    /// An unknown controller name.
    #[error("controller: unknown controller '{name}'; known controllers: {known}")]
    UnknownController {
        /// The name given.
        name: String,
        /// Valid names.
        known: Choices,
    },
    /// Two parameter paths of one batch write the same element (say
    /// `robot.mass` and `robot.mass[0]`): the last would silently win.
    #[error("{path} and {other} set the same parameter element(s); give each element once")]
    Overlap {
        /// The later path.
        path: String,
        /// The earlier path it overlaps.
        other: String,
    },
    /// A size beyond a stated limit (grid rows, RK4 steps of one run,
    /// threads), refused before any work.
    #[error("{path} = {}: {what} exceeds the limit of {}; {hint}", num(*.value), num(*.limit))]
    TooLarge {
        /// The parameter whose value makes it too large.
        path: String,
        /// The size asked for (steps, threads...).
        value: f64,
        /// The limit.
        limit: f64,
        /// What is counted, e.g. `t_final / dt = 5e10 RK4 steps`.
        what: String,
        /// How to go beyond it (the override argument) or stay inside it.
        hint: String,
    },
    /// The run was interrupted by the caller (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

/// Check that arrays sized by one number of terms `K` agree, and return `K`.
///
/// `fields` are `(name, length, values per term, shape with K)`, e.g.
/// `("amplitude", 9, 3, "(3, K)")`. The odd one out is the field whose `K`
/// differs from most of the others (not simply from the first), and the
/// message lists every field's length, so a list one value short is named
/// with the shape the others imply.
pub(crate) fn check_terms(prefix: &str, fields: &[(&str, usize, usize, &str)]) -> Result<usize> {
    let terms = |&(_, len, per, _): &(&str, usize, usize, &str)| (len % per == 0).then_some(len / per);
    let ks: Vec<Option<usize>> = fields.iter().map(terms).collect();
    let votes = |k: Option<usize>| ks.iter().filter(|&&x| x == k).count();
    let majority = ks
        .iter()
        .copied()
        .flatten()
        .max_by_key(|&k| (votes(Some(k)), std::cmp::Reverse(k)))
        .unwrap_or(0);
    let Some(bad) = ks.iter().position(|&k| k != Some(majority)) else {
        return Ok(majority);
    };
    let (name, len, _, shape) = fields[bad];
    Err(Error::Shape {
        path: format!("{prefix}.{name}"),
        expected: Expected::Terms {
            dims: term_dims(shape, majority),
            k: majority,
            fields: fields
                .iter()
                .map(|&(n, l, _, sh)| (format!("{prefix}.{n}"), sh.to_string(), l))
                .collect(),
        },
        got: Got::Count(len),
    })
}

/// `"(3, K)"` with `K = k` as dimensions: `[3, k]`.
fn term_dims(shape: &str, k: usize) -> Vec<usize> {
    shape
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| if d == "K" { k } else { d.parse().unwrap_or(0) })
        .collect()
}

/// What a shape check expected ([`Error::Shape`]). `Display` is the
/// wording of the message; [`Expected::dims`] and [`Expected::broadcast`]
/// are the typed shape the binding hands to Python.
#[derive(Debug, Clone, PartialEq)]
pub enum Expected {
    /// Exactly this shape, e.g. `(3,)` or `(7, 3, 3)`.
    Dims(Vec<usize>),
    /// The values of a parameter slot of this shape, or one value that is
    /// broadcast to every element (`1` for a single-element slot).
    Values(Vec<usize>),
    /// An array of this shape or a scalar (broadcast).
    ArrayOrScalar(Vec<usize>),
    /// One row of `n` values, `(n,)`, or a batch of rows, `(k, n)`.
    Rows(usize),
    /// A scalar or a vector of any length, `(n,)`.
    ScalarOrVector,
    /// A vector of at least one value, `(n,)` with `n >= 1`.
    NonEmpty,
    /// The shape `dims` of another argument, named `other`.
    Like {
        /// The argument whose shape this one must have.
        other: String,
        /// Its shape.
        dims: Vec<usize>,
    },
    /// One column per parameter path.
    Columns(usize),
    /// As many samples as the first column.
    Samples(usize),
    /// `samples x per` values: `per` values for each sample.
    SampleValues {
        /// Number of samples.
        samples: usize,
        /// Values per sample (elements the path writes).
        per: usize,
    },
    /// An event index below this count.
    EventIndex(usize),
    /// An index inside this shape.
    IndexIn(Vec<usize>),
    /// `dims` (with the term count `K = k` of the other fields); `fields`
    /// lists every field as (path, shape with `K`, length given).
    Terms {
        /// The expected shape, `K` filled in.
        dims: Vec<usize>,
        /// The term count most fields agree on.
        k: usize,
        /// Every field: path, shape with `K` (e.g. `(3, K)`), length.
        fields: Vec<(String, String, usize)>,
    },
    /// One gain per joint of a `joints`-joint robot, or `given` equal
    /// ones (broadcast).
    PerJoint {
        /// Number of joints.
        joints: usize,
        /// Number of gains given.
        given: usize,
    },
    /// One value per joint, 1 to this many.
    UpTo(usize),
}

impl Expected {
    /// The expected shape, row-major; `None` is a dimension of any size.
    pub fn dims(&self) -> Vec<Option<usize>> {
        let fixed = |d: &[usize]| d.iter().map(|&x| Some(x)).collect();
        match self {
            Expected::Dims(d)
            | Expected::Values(d)
            | Expected::ArrayOrScalar(d)
            | Expected::IndexIn(d)
            | Expected::Like { dims: d, .. }
            | Expected::Terms { dims: d, .. } => fixed(d),
            Expected::Rows(n) => vec![None, Some(*n)],
            Expected::ScalarOrVector | Expected::NonEmpty => vec![None],
            Expected::Columns(n) | Expected::Samples(n) | Expected::EventIndex(n) => vec![Some(*n)],
            Expected::SampleValues { samples, per } => vec![Some(samples * per)],
            Expected::PerJoint { joints, .. } => vec![Some(*joints)],
            Expected::UpTo(_) => vec![None],
        }
    }

    /// Whether a single value, broadcast to every element, is accepted too.
    pub fn broadcast(&self) -> bool {
        matches!(
            self,
            Expected::Values(_)
                | Expected::ArrayOrScalar(_)
                | Expected::ScalarOrVector
                | Expected::PerJoint { .. }
        )
    }
}

/// `(3,)`, `(2, 7)` or `()`.
fn dims_text(d: &[usize]) -> String {
    match d {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            d.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ")
        ),
    }
}

impl fmt::Display for Expected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expected::Dims(d) => f.write_str(&dims_text(d)),
            Expected::Values(d) => match d.iter().product::<usize>() {
                1 => f.write_str("1"),
                n => write!(f, "{n} (shape {}) or 1", dims_text(d)),
            },
            Expected::ArrayOrScalar(d) => match d.iter().product::<usize>() {
                1 => f.write_str("a scalar"),
                _ => write!(f, "shape {} or a scalar", dims_text(d)),
            },
            Expected::Rows(n) => write!(f, "({n},) or (k, {n})"),
            Expected::ScalarOrVector => f.write_str("a scalar or shape (n,)"),
            Expected::NonEmpty => f.write_str("(n,) with n >= 1"),
            Expected::Like { other, dims } => write!(f, "{} like {other}", dims_text(dims)),
            Expected::Columns(n) => write!(f, "{n} column(s), one per path"),
            Expected::Samples(n) => write!(f, "{n} samples like the first column"),
            Expected::SampleValues { samples, per } => {
                write!(f, "{} value(s) ({samples} samples x {per})", samples * per)
            }
            Expected::EventIndex(n) => write!(f, "an event index < {n}"),
            Expected::IndexIn(d) => write!(f, "an index inside shape {}", dims_text(d)),
            Expected::Terms { dims, k, fields } => {
                let all: Vec<String> = fields
                    .iter()
                    .map(|(p, sh, l)| format!("{p} {sh} has {l}"))
                    .collect();
                write!(
                    f,
                    "{} (K = {k} terms like the others; {})",
                    dims_text(dims),
                    all.join(", ")
                )
            }
            Expected::PerJoint { joints, given } => write!(
                f,
                "{joints} (one per joint of this {joints}-joint robot) or {given} equal (broadcast)"
            ),
            Expected::UpTo(n) => write!(f, "1 to {n} (one per joint)"),
        }
    }
}

/// What a shape check was given ([`Error::Shape`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Got {
    /// A count (of values, columns, samples) or a single index.
    Count(usize),
    /// A number of values, worded `"5 values"`.
    Values(usize),
    /// An array of this shape.
    Shape(Vec<usize>),
    /// A multi-dimensional index.
    Index(Vec<usize>),
    /// The values themselves.
    Numbers(Vec<f64>),
}

impl Got {
    /// The shape of what was given (the index itself for an index).
    pub fn dims(&self) -> Vec<usize> {
        match self {
            Got::Count(n) | Got::Values(n) => vec![*n],
            Got::Shape(d) | Got::Index(d) => d.clone(),
            Got::Numbers(v) => vec![v.len()],
        }
    }
}

impl fmt::Display for Got {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Got::Count(n) => write!(f, "{n}"),
            Got::Values(n) => write!(f, "{n} values"),
            Got::Shape(d) => write!(f, "shape {d:?}"),
            Got::Index(i) => write!(f, "{i:?}"),
            Got::Numbers(v) => write!(f, "{v:?}"),
        }
    }
}

/// A number for a message: plain decimals in the usual range, the
/// exponent form beyond it (so `1e300` is not printed with 300 digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-7..1e16).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Error {
    /// The dotted path of the parameter at fault, if any.
    pub fn path(&self) -> Option<&str> {
        match self {
            Error::InvalidValue { path, .. }
            | Error::UnknownParameter { path, .. }
            | Error::Shape { path, .. }
            | Error::InvalidOption { path, .. }
            | Error::OffGrid { path, .. }
            | Error::Overlap { path, .. }
            | Error::TooLarge { path, .. } => Some(path),
            Error::StepTooLarge { .. } => Some("dt"),
            Error::UnknownController { .. } => Some("controller"),
            Error::Interrupted => None,
        }
    }
}

/// The allowed range of a refused value ([`Error::InvalidValue`]); its
/// `Display` is the text of the message.
#[derive(Debug, Clone, PartialEq)]
pub enum Allowed {
    /// `finite and > 0`.
    Positive,
    /// `finite and >= 0`.
    NonNegative,
    /// `finite`.
    Finite,
    /// `>= dt = {dt}`: a time that must hold at least one step of `dt`.
    AtLeastDt(f64),
    /// Any other rule, in words.
    Text(String),
}

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Allowed::Positive => f.write_str("finite and > 0"),
            Allowed::NonNegative => f.write_str("finite and >= 0"),
            Allowed::Finite => f.write_str("finite"),
            Allowed::AtLeastDt(dt) => write!(f, ">= dt = {dt}"),
            Allowed::Text(s) => f.write_str(s),
        }
    }
}

impl From<String> for Allowed {
    fn from(s: String) -> Self {
        Allowed::Text(s)
    }
}

impl From<&str> for Allowed {
    fn from(s: &str) -> Self {
        Allowed::Text(s.into())
    }
}

/// A list of accepted values (option values, parameter paths, controller
/// names); `Display` joins them with `", "`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Choices(pub Vec<String>);

impl fmt::Display for Choices {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0.join(", "))
    }
}

impl From<&[&str]> for Choices {
    fn from(v: &[&str]) -> Self {
        Choices(v.iter().map(|s| s.to_string()).collect())
    }
}

impl From<Vec<String>> for Choices {
    fn from(v: Vec<String>) -> Self {
        Choices(v)
    }
}

/// One choice described in words.
impl From<&str> for Choices {
    fn from(s: &str) -> Self {
        Choices(vec![s.into()])
    }
}

/// Allowed range of a numeric parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Range {
    /// Finite and `> 0`.
    Positive,
    /// Finite and `>= 0`.
    NonNegative,
    /// Finite.
    Finite,
}

impl Range {
    fn allowed(self) -> Allowed {
        match self {
            Range::Positive => Allowed::Positive,
            Range::NonNegative => Allowed::NonNegative,
            Range::Finite => Allowed::Finite,
        }
    }

    /// Check one value; the path is only built when the check fails.
    pub(crate) fn check(self, path: impl FnOnce() -> String, value: f64) -> Result<()> {
        let ok = value.is_finite()
            && match self {
                Range::Positive => value > 0.0,
                Range::NonNegative => value >= 0.0,
                Range::Finite => true,
            };
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidValue {
                path: path(),
                value,
                allowed: self.allowed(),
            })
        }
    }

    /// Check every element of `data`, naming a failure `name[i]` (or `name`
    /// for a single value). The name is only written out on a failure, so
    /// a caller passes `format_args!(...)`, not a `String`: a sample's
    /// validation had spent a sixth of its time formatting the names of
    /// values that were fine.
    pub(crate) fn check_all(self, name: impl std::fmt::Display, data: &[f64]) -> Result<()> {
        for (i, &v) in data.iter().enumerate() {
            self.check(
                || {
                    if data.len() == 1 {
                        name.to_string()
                    } else {
                        format!("{name}[{i}]")
                    }
                },
                v,
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The field out of step is blamed, with the shape the others imply,
    /// even when it is the first one (the old check derived K from it).
    #[test]
    fn odd_term_count_is_named() {
        let f = |a, o, p| {
            check_terms(
                "trajectory",
                &[
                    ("amplitude", a, 3, "(3, K)"),
                    ("omega", o, 3, "(3, K)"),
                    ("phase", p, 3, "(3, K)"),
                ],
            )
        };
        assert_eq!(f(9, 9, 9), Ok(3));
        for (lens, bad) in [
            ((8, 9, 9), "trajectory.amplitude"),
            ((9, 12, 9), "trajectory.omega"),
        ] {
            match f(lens.0, lens.1, lens.2) {
                Err(Error::Shape { path, expected, .. }) => {
                    assert_eq!(path, bad);
                    assert_eq!(expected.dims(), [Some(3), Some(3)]);
                    let text = expected.to_string();
                    assert!(text.starts_with("(3, 3) (K = 3"), "{text}");
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn numbers_in_messages() {
        assert_eq!(num(-1e300), "-1e300");
        assert_eq!(num(1e-4), "0.0001");
        assert_eq!(num(2.5), "2.5");
        assert_eq!(num(f64::INFINITY), "inf");
        let e = Error::InvalidValue {
            path: "robot.mass[0]".into(),
            value: 1e300,
            allowed: "finite and > 0".into(),
        };
        assert!(e.to_string().len() < 60, "{e}");
    }

    use crate::params::Params;
    use crate::{ControllerSpec, Scenario};

    /// The typed fields write the message texts the Python package shows
    /// (and `tests/` checks): the expected strings are written out here.
    #[test]
    fn messages_from_typed_fields() {
        let mut sc = Scenario::paper();
        let msg = |e: Error| e.to_string();
        assert_eq!(
            msg(sc.set("robot.mass[1]", &[-1.0]).unwrap_err()),
            "robot.mass[1] = -1: must be finite and > 0"
        );
        let mut sc2 = Scenario::paper();
        sc2.t_final = 5e-5;
        assert_eq!(
            msg(sc2.check_grid(1e-4).unwrap_err()),
            "t_final = 0.00005: must be >= dt = 0.0001"
        );
        assert_eq!(
            msg(sc.set_option("robot.variant", "x").unwrap_err()),
            "robot.variant = 'x': must be one of consistent, as_printed"
        );
        assert_eq!(
            msg(ControllerSpec::by_name("pid").unwrap_err()),
            "controller: unknown controller 'pid'; known controllers: pid_smc, ctc, smc, iosmc"
        );
        let err = sc.resolve("robot.mas").unwrap_err();
        assert!(msg(err)
            .starts_with("unknown parameter 'robot.mas'; known parameters: robot.mass, robot.length, "));
        // Shape errors: typed fields, the message texts of the strings
        // they replaced.
        let err = sc.set("robot.mass", &[1.0, 2.0]).unwrap_err();
        assert_eq!(
            msg(err.clone()),
            "robot.mass: expected 3 (shape (3,)) or 1 value(s), got 2"
        );
        let Error::Shape { expected, got, .. } = err else {
            panic!("{err:?}")
        };
        assert_eq!(
            (expected.dims(), expected.broadcast(), got.dims()),
            (vec![Some(3)], true, vec![2])
        );
        assert_eq!(
            msg(sc.resolve("robot.mass[3]").unwrap_err()),
            "robot.mass[3]: expected an index inside shape (3,) value(s), got [3]"
        );
        assert_eq!(
            msg(sc.events.remove(7).unwrap_err()),
            "events: expected an event index < 1 value(s), got 7"
        );
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let Err(Error::StepTooLarge { mode, .. }) =
            crate::stability::check_step(&Scenario::paper(), &c, 1e-3)
        else {
            panic!("1e-3 is beyond the PID-SMC bound");
        };
        assert_eq!(
            mode.to_string(),
            "eigenvalue -4.9107e3+0.0000e0i of the linearised filtered loop at the initial state, plant phase 0"
        );
        assert!(mode.filtered && mode.phase == 0 && mode.t.is_nan());
    }
}

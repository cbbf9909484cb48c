//! Runtime choice of the instruction set the lane kernel runs on.
//!
//! The core is compiled for the baseline of its target (SSE2 on x86-64, so
//! that one wheel runs everywhere), where a [`crate::real::Lanes`]
//! operation is two SSE2 instructions. The lane kernel
//! (`closed_loop/lanes.rs`) is compiled a second time for x86-64-v3 (AVX2,
//! FMA, BMI) and the best level the CPU has is chosen once, at first use;
//! one dispatch covers a lane group's whole block of steps. The `unsafe`
//! of enabling target features lives in the `pulp` crate (its tokens exist
//! only when the CPU has the features), so the core keeps
//! `#![forbid(unsafe_code)]`.
//!
//! The level never changes a result: every [`crate::real::Real`] operation
//! is an IEEE operation lane by lane, and Rust never fuses a multiply and
//! an add unless `mul_add` is written (where the kernels write it,
//! [`crate::real::Real::mul_add`], it is correctly rounded on every level:
//! one instruction on x86-64-v3, compiler-builtins' `fma` on the
//! baseline), so every level gives the same bits (tested: each level,
//! every law).
//!
//! The level can be forced, for tests and benchmarks: [`force`], or the
//! environment variable `PIDSMC_SIMD` (`baseline`, `v3` or `auto`, read
//! once, at the first use; an unknown or unavailable value is ignored).

use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level of the lane kernel (more may come: AVX-512).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Level {
    /// The best level the CPU has (a request only: [`active`] never
    /// returns it).
    Auto,
    /// The target's baseline (SSE2 on x86-64; the portable code on other
    /// architectures).
    Baseline,
    /// x86-64-v3: AVX2 with FMA, BMI1/2, LZCNT, MOVBE (x86 only).
    V3,
}

impl Level {
    /// Every level, `Auto` first.
    pub const ALL: [Level; 3] = [Level::Auto, Level::Baseline, Level::V3];

    /// The level's name: `auto`, `baseline`, `v3`.
    pub fn as_str(self) -> &'static str {
        match self {
            Level::Auto => "auto",
            Level::Baseline => "baseline",
            Level::V3 => "v3",
        }
    }

    /// The level named `name` (as [`Level::as_str`], any case).
    pub fn parse(name: &str) -> Option<Level> {
        Self::ALL
            .into_iter()
            .find(|l| l.as_str().eq_ignore_ascii_case(name.trim()))
    }

    /// Whether this CPU can run the level (`Auto` and `Baseline` always).
    pub fn available(self) -> bool {
        match self {
            Level::Auto | Level::Baseline => true,
            Level::V3 => v3_available(),
        }
    }

    /// `Auto` resolved to the best level this CPU has; any other level
    /// as it is.
    fn resolve(self) -> Level {
        match self {
            Level::Auto => best(),
            l => l,
        }
    }

    fn code(self) -> u8 {
        match self {
            Level::Auto => 0,
            Level::Baseline => 1,
            Level::V3 => 2,
        }
    }

    fn from_code(code: u8) -> Level {
        match code {
            1 => Level::Baseline,
            2 => Level::V3,
            _ => Level::Auto,
        }
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A level this CPU lacks was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "SIMD level '{level}' is not available on this CPU (available: {})",
    available_names()
)]
pub struct Unavailable {
    /// The level asked for.
    pub level: Level,
}

fn available_names() -> String {
    Level::ALL
        .iter()
        .filter(|l| l.available())
        .map(|l| l.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
fn v3_available() -> bool {
    pulp::x86::V3::is_available()
}

#[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
fn v3_available() -> bool {
    false
}

/// The best level this CPU has.
pub fn best() -> Level {
    if Level::V3.available() {
        Level::V3
    } else {
        Level::Baseline
    }
}

/// The process-wide level ([`Level::code`]; 0: not chosen yet).
static CHOSEN: AtomicU8 = AtomicU8::new(0);

/// The level of the first use: `PIDSMC_SIMD` if it names an available
/// level, else the best.
fn from_env() -> Level {
    std::env::var("PIDSMC_SIMD")
        .ok()
        .and_then(|v| Level::parse(&v))
        .filter(|l| l.available())
        .unwrap_or(Level::Auto)
        .resolve()
}

/// The level the lane kernel runs on (never `Auto`): the one [`force`]d
/// last, else the one chosen at the first use (`PIDSMC_SIMD` or the best).
pub fn active() -> Level {
    match Level::from_code(CHOSEN.load(Ordering::Relaxed)) {
        Level::Auto => {
            let l = from_env();
            // A concurrent first use chooses the same level; a `force` in
            // between wins.
            let _ = CHOSEN.compare_exchange(0, l.code(), Ordering::Relaxed, Ordering::Relaxed);
            Level::from_code(CHOSEN.load(Ordering::Relaxed))
        }
        l => l,
    }
}

/// Run the lane kernel on `level` from now on, process-wide (`Auto`: the
/// best); returns the level now active. Lane groups already made keep
/// theirs. A level the CPU lacks is refused and the active level kept.
///
/// # Errors
///
/// [`Unavailable`] if the CPU lacks `level`.
pub fn force(level: Level) -> Result<Level, Unavailable> {
    if !level.available() {
        return Err(Unavailable { level });
    }
    let l = level.resolve();
    CHOSEN.store(l.code(), Ordering::Relaxed);
    Ok(l)
}

/// The proof that the CPU runs a level, taken when a lane group is made
/// and used at each dispatch (no detection then).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Arch {
    Baseline,
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    V3(pulp::x86::V3),
}

impl Arch {
    /// The token of the [`active`] level.
    pub(crate) fn active() -> Self {
        Self::of(active()).unwrap_or(Arch::Baseline)
    }

    /// The token of `level` (`Auto`: the best), or `None` if the CPU
    /// lacks it.
    pub(crate) fn of(level: Level) -> Option<Self> {
        match level.resolve() {
            Level::Auto | Level::Baseline => Some(Arch::Baseline),
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            Level::V3 => pulp::x86::V3::try_new().map(Arch::V3),
            #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
            Level::V3 => None,
        }
    }

    /// Whether a four-wide `f64` value is one register on this level
    /// (x86-64-v3's AVX2): where the kernel that holds a lone run's state
    /// across the joints pays off (`closed_loop::joints`).
    pub(crate) fn four_wide(self) -> bool {
        match self {
            Arch::Baseline => false,
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            Arch::V3(_) => true,
        }
    }

    /// The level of the token.
    #[cfg(test)]
    pub(crate) fn level(self) -> Level {
        match self {
            Arch::Baseline => Level::Baseline,
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            Arch::V3(_) => Level::V3,
        }
    }

    /// Run `op` compiled for the token's level: `op.with_simd` must be
    /// `#[inline(always)]` and everything it calls inlined, or the calls
    /// run baseline code.
    #[inline(always)]
    pub(crate) fn dispatch<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
        match self {
            Arch::Baseline => op.with_simd(pulp::Scalar::new()),
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            Arch::V3(simd) => pulp::Simd::vectorize(simd, op),
        }
    }
}

/// `op` on `simd`'s instruction set in a function of its own, not inlined
/// into its caller.
///
/// Code compiled for an instruction set must be inlined into a function
/// that has its target features (a call out of it runs baseline code), so
/// a dispatched kernel inlines everything it calls. A large kernel (the
/// tree's forward dynamics inside an RK4 stage) then makes one function so
/// large that LLVM's loop passes, whose cost grows with the function's
/// size, took most of the crate's build time. This cuts it: for
/// x86-64-v3 the body lands in pulp's target-feature function, which this
/// baseline wrapper cannot inline, and for the baseline in the wrapper
/// itself. Either way it is a separate function on the caller's level.
#[inline(never)]
pub(crate) fn outlined<S: pulp::Simd, Op: pulp::WithSimd>(simd: S, op: Op) -> Op::Output {
    simd.vectorize(op)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Tests that force a level hold this (the level is process-wide; the
    /// other tests do not care: every level gives the same bits).
    pub(crate) static FORCING: Mutex<()> = Mutex::new(());

    #[test]
    fn names_round_trip() {
        for l in Level::ALL {
            assert_eq!(Level::parse(l.as_str()), Some(l));
            assert_eq!(Level::parse(&l.as_str().to_uppercase()), Some(l));
        }
        assert_eq!(Level::parse("avx9"), None);
    }

    #[test]
    fn force_takes_available_levels_and_refuses_the_others() {
        let _g = FORCING.lock().unwrap_or_else(|e| e.into_inner());
        let before = active();
        assert_ne!(before, Level::Auto);
        for l in Level::ALL {
            match force(l) {
                Ok(now) => {
                    assert!(l.available(), "{l}");
                    assert_eq!(now, l.resolve());
                    assert_eq!(active(), now);
                    assert_eq!(Arch::active().level(), now);
                    assert_eq!(Arch::of(l).map(Arch::level), Some(now));
                }
                Err(e) => {
                    assert!(!l.available(), "{l}");
                    assert_eq!(e.level, l);
                    assert!(Arch::of(l).is_none());
                    assert!(e.to_string().contains("not available"), "{e}");
                }
            }
        }
        assert_eq!(force(Level::Auto), Ok(best()));
        // Refusing keeps the level that was active.
        force(Level::Baseline).unwrap();
        if !Level::V3.available() {
            assert!(force(Level::V3).is_err());
            assert_eq!(active(), Level::Baseline);
        }
        force(before).unwrap();
    }

    #[test]
    fn detection_agrees_with_std() {
        #[cfg(target_arch = "x86_64")]
        {
            let std_v3 = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("bmi2");
            // pulp asks for more (lzcnt, movbe, f16c...) but never less.
            assert!(!Level::V3.available() || std_v3);
        }
        assert!(Level::Baseline.available() && Level::Auto.available());
    }
}

//! Rigid-body dynamics of fixed-base kinematic trees (issue 11, first
//! step): any manipulator with revolute, continuous, prismatic and fixed
//! joints, loaded from URDF or DH tables or taken from the model library,
//! with Featherstone's algorithms for the terms of eq 1,
//! `M(q) qdd + C(q, qd) qd + G(q) + F(qd) = tau`.
//!
//! | module | job |
//! |---|---|
//! | [`spatial`] | 6D motion/force vectors, placements, spatial inertia |
//! | [`model`] | bodies, joints, physical checks, the preallocated [`Workspace`] |
//! | [`build`] | a description of links and joints checked, ordered and merged |
//! | [`dynamics`] | RNEA, CRBA, ABA, gravity |
//! | `tree` | ABA written once over [`crate::real::Real`] (one run and SIMD lanes), and RNEA, with sparse joint axes |
//! | [`coriolis`] | the Christoffel-consistent `C(q, qd)` (Property 2) |
//! | [`regressor`] | `Y(q, qd, qd_r, qdd_r) theta` (Slotine-Li) |
//! | [`urdf`] | URDF loading (`urdf-rs`) with `lock` |
//! | [`dh`] | standard and modified DH tables |
//! | [`library`] | `scara`, `planar_2r`, `puma560`, `panda` |
//! | [`export`] | a model written back as URDF |
//!
//! Every algorithm takes a [`Workspace`] and writes into caller-owned
//! outputs: no heap allocation per call.

pub mod build;
pub mod coriolis;
pub mod dh;
pub mod dynamics;
pub mod export;
pub mod library;
pub mod model;
pub mod regressor;
pub mod spatial;
pub(crate) mod tree;
pub mod urdf;

pub use model::{Model, ModelError, Workspace};

#[cfg(test)]
mod tests;

//! Tests of the tree dynamics against independent computations: the SCARA
//! formulas of `robot.rs`, finite differences of `M(q)` (Christoffel
//! symbols, Property 2), energy conservation, CRBA/RNEA against ABA, and the
//! regressor against RNEA. Pinocchio is the oracle in tests/test_multibody.py.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::build::{Inertial, JointSpec, JointType, LinkSpec, TreeSpec};
use super::library;
use super::model::{Limits, Model, ModelError};
use super::spatial::Pose;
use super::urdf::from_urdf_str;
use crate::robot::{Manipulator, Scara};
use crate::V3;

/// splitmix64: a deterministic stream of uniforms in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn vec(&mut self, n: usize, s: f64) -> Vec<f64> {
        (0..n).map(|_| self.range(-s, s)).collect()
    }
    fn unit(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            if v.norm() > 0.2 && v.norm() < 1.0 {
                return v.normalize();
            }
        }
    }
    fn rotation(&mut self) -> Matrix3<f64> {
        Pose::axis_angle(&self.unit(), self.range(-3.0, 3.0))
    }
    /// A physical inertia: principal moments obeying the triangle inequality.
    fn inertial(&mut self) -> Inertial {
        let a = self.range(0.01, 0.1);
        let b = self.range(0.01, 0.1);
        let c = self.range((a - b).abs() + 0.001, a + b - 0.001);
        let r = self.rotation();
        Inertial {
            mass: self.range(0.5, 3.0),
            com: Vector3::new(
                self.range(-0.2, 0.2),
                self.range(-0.2, 0.2),
                self.range(-0.2, 0.2),
            ),
            inertia: r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * r.transpose(),
        }
    }
}

/// A random tree of `n` links with revolute, prismatic and fixed joints and
/// branches (each link's parent drawn among the earlier ones).
fn random_tree(rng: &mut Rng, n: usize) -> TreeSpec {
    let mut spec = TreeSpec::new("random");
    spec.gravity = rng.unit() * 9.81;
    spec.links.push(LinkSpec {
        name: "base".into(),
        inertial: None,
    });
    for i in 1..=n {
        spec.links.push(LinkSpec {
            name: format!("l{i}"),
            inertial: Some(rng.inertial()),
        });
        let parent = (rng.next() * i as f64) as usize;
        let u = rng.next();
        let kind = if u < 0.55 {
            JointType::Revolute
        } else if u < 0.8 {
            JointType::Prismatic
        } else {
            JointType::Fixed
        };
        spec.joints.push(JointSpec {
            name: format!("j{i}"),
            kind,
            parent: spec.links[parent].name.clone(),
            child: format!("l{i}"),
            origin: Pose {
                rot: rng.rotation(),
                trans: Vector3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)),
            },
            axis: rng.unit(),
            limits: Limits::default(),
            viscous: 0.0,
            coulomb: 0.0,
            motor: None,
        });
    }
    spec
}

fn mass(m: &Model, q: &[f64]) -> DMatrix<f64> {
    let mut ws = m.workspace();
    let mut out = DMatrix::zeros(m.dof(), m.dof());
    m.mass_matrix(&mut ws, q, &mut out);
    out
}

fn coriolis(m: &Model, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    let mut ws = m.workspace();
    let mut out = DMatrix::zeros(m.dof(), m.dof());
    m.coriolis_matrix(&mut ws, q, qd, &mut out);
    out
}

fn rnea(m: &Model, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    let mut ws = m.workspace();
    let mut out = vec![0.0; m.dof()];
    m.rnea(&mut ws, q, qd, qdd, &mut out);
    DVector::from_vec(out)
}

fn gravity(m: &Model, q: &[f64]) -> DVector<f64> {
    let mut ws = m.workspace();
    let mut out = vec![0.0; m.dof()];
    m.gravity_torque(&mut ws, q, &mut out);
    DVector::from_vec(out)
}

/// dM/dq_k by a central difference.
fn dm_dq(m: &Model, q: &[f64], k: usize) -> DMatrix<f64> {
    let h = 1e-6;
    let mut qp = q.to_vec();
    let mut qm = q.to_vec();
    qp[k] += h;
    qm[k] -= h;
    (mass(m, &qp) - mass(m, &qm)) / (2.0 * h)
}

fn models(rng: &mut Rng) -> Vec<Model> {
    let mut out = vec![
        library::panda().unwrap(),
        library::puma560().unwrap(),
        library::planar_2r().unwrap(),
    ];
    // (The 14-link tree has a body with two moving children: the backward
    // pass's general function for a later child, `branch_flags_...`.)
    for n in [1, 4, 9, 14] {
        out.push(random_tree(rng, n).build(&[]).unwrap());
    }
    out
}

#[test]
fn scara_tree_equals_robot_rs_formulas() {
    let scara = Scara::default();
    let tree = library::scara(&scara).unwrap();
    assert_eq!(tree.dof(), 3);
    let mut rng = Rng(1);
    for _ in 0..50 {
        let q = rng.vec(3, 3.0);
        let qd = rng.vec(3, 4.0);
        let v = V3::from_column_slice(&q);
        let vd = V3::from_column_slice(&qd);
        let m_ref = scara.mass_matrix(&v);
        let c_ref = scara.coriolis(&v, &vd);
        let (m, c, g) = (mass(&tree, &q), coriolis(&tree, &q, &qd), gravity(&tree, &q));
        for i in 0..3 {
            for j in 0..3 {
                assert!(
                    (m[(i, j)] - m_ref[(i, j)]).abs() < 1e-12,
                    "M[{i},{j}] {} vs {}",
                    m[(i, j)],
                    m_ref[(i, j)]
                );
                assert!(
                    (c[(i, j)] - c_ref[(i, j)]).abs() < 1e-12,
                    "C[{i},{j}] {} vs {}",
                    c[(i, j)],
                    c_ref[(i, j)]
                );
            }
            assert!(g[i].abs() < 1e-12, "G = {g}");
        }
        let mut f = [0.0; 3];
        tree.friction(&qd, &mut f);
        let f_ref = scara.friction(&vd);
        for i in 0..3 {
            assert_eq!(f[i], f_ref[i]);
        }
    }
    let printed = Scara {
        variant: crate::robot::ModelVariant::AsPrinted,
        ..scara
    };
    assert!(library::scara(&printed).is_err());
}

#[test]
fn coriolis_is_christoffel_and_property_2_holds() {
    let mut rng = Rng(2);
    for model in models(&mut rng) {
        let n = model.dof();
        for _ in 0..5 {
            let q = rng.vec(n, 2.0);
            let qd = rng.vec(n, 2.0);
            let dm: Vec<DMatrix<f64>> = (0..n).map(|k| dm_dq(&model, &q, k)).collect();
            let c = coriolis(&model, &q, &qd);
            let mut mdot = DMatrix::zeros(n, n);
            for k in 0..n {
                mdot += &dm[k] * qd[k];
            }
            let scale = 1.0 + mdot.abs().max();
            for i in 0..n {
                for j in 0..n {
                    // Christoffel symbols of the first kind from finite differences
                    let mut cij = 0.0;
                    for k in 0..n {
                        cij += 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k];
                    }
                    assert!(
                        (c[(i, j)] - cij).abs() < 1e-6 * scale,
                        "{}: C[{i},{j}] {} vs {cij}",
                        model.name,
                        c[(i, j)]
                    );
                }
            }
            let nmat = &mdot - &c * 2.0;
            assert!(
                (&nmat + nmat.transpose()).abs().max() < 1e-6 * scale,
                "{}: N + N^T",
                model.name
            );
            // and C qd is the velocity term of RNEA
            let zero = vec![0.0; n];
            let h = rnea(&model, &q, &qd, &zero) - gravity(&model, &q);
            let cq = &c * DVector::from_column_slice(&qd);
            assert!((h - cq).abs().max() < 1e-11 * scale, "{}: C qd", model.name);
        }
    }
}

/// The backward pass's flags against their definitions: a leaf is no
/// joint's parent; a first child has no later sibling (the first child the
/// backward pass reaches, which starts its parent's `I^A`). The random
/// trees hold later siblings, so `aba_equals_crba_solve_of_rnea` runs both
/// kinds of backward step.
#[test]
fn branch_flags_follow_their_definitions() {
    let mut rng = Rng(3);
    let mut later_siblings = 0;
    for model in models(&mut rng) {
        let parents: Vec<Option<usize>> = model.joints.iter().map(|j| j.parent).collect();
        let flags = super::tree::Kinematics::of(&model).branch_flags();
        for (i, &(leaf, first)) in flags.iter().enumerate() {
            assert_eq!(
                leaf,
                !parents.contains(&Some(i)),
                "{}: joint {i} leaf",
                model.name
            );
            let later = parents[i].is_some_and(|p| parents[i + 1..].contains(&Some(p)));
            assert_eq!(
                first,
                parents[i].is_some() && !later,
                "{}: joint {i} first child",
                model.name
            );
            later_siblings += usize::from(later);
        }
    }
    assert!(later_siblings > 0, "no random tree has a later sibling");
}

#[test]
fn aba_equals_crba_solve_of_rnea() {
    let mut rng = Rng(3);
    for model in models(&mut rng) {
        let n = model.dof();
        let mut ws = model.workspace();
        for _ in 0..10 {
            let (q, qd, tau) = (rng.vec(n, 2.0), rng.vec(n, 2.0), rng.vec(n, 5.0));
            let zero = vec![0.0; n];
            let bias = rnea(&model, &q, &qd, &zero);
            let m = mass(&model, &q);
            assert!((&m - m.transpose()).abs().max() < 1e-13);
            let expect = m
                .clone()
                .cholesky()
                .expect("M positive definite")
                .solve(&(DVector::from_column_slice(&tau) - bias));
            let mut qdd = vec![0.0; n];
            model.aba(&mut ws, &q, &qd, &tau, &mut qdd);
            let scale = 1.0 + expect.abs().max();
            for i in 0..n {
                assert!(
                    (qdd[i] - expect[i]).abs() < 1e-10 * scale,
                    "{}: qdd[{i}] {} vs {}",
                    model.name,
                    qdd[i],
                    expect[i]
                );
            }
            // and RNEA of the ABA acceleration gives tau back
            let back = rnea(&model, &q, &qd, &qdd);
            for i in 0..n {
                assert!((back[i] - tau[i]).abs() < 1e-9, "{}", model.name);
            }
        }
    }
}

/// The kernel's RNEA (`tree::Rnea`: sparse axes and placements, fused
/// products) equals `Model::rnea` (the 6x6 spatial form, checked against
/// Pinocchio in tests/test_multibody.py) to rounding, on the library
/// robots and random trees (general axes, prismatic joints, a branch),
/// with the workspace reused across states.
#[test]
fn kernel_rnea_equals_model_rnea() {
    use super::dynamics::{rnea_kernel, KernelModel};
    let mut rng = Rng(11);
    let mut all = models(&mut rng);
    all.push(library::scara(&Scara::default()).unwrap());
    for model in all {
        let n = model.dof();
        let km = KernelModel::of(&model);
        let mut tree = super::tree::TreeWork::new(n);
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let (q, qd, qdd) = (rng.vec(n, 3.0), rng.vec(n, 3.0), rng.vec(n, 10.0));
            let want = rnea(&model, &q, &qd, &qdd);
            let mut got = vec![0.0; n];
            rnea_kernel(&km, &mut tree, &q, &qd, &qdd, &mut got);
            let scale = 1.0 + want.abs().max();
            for i in 0..n {
                worst = worst.max((got[i] - want[i]).abs() / scale);
            }
        }
        assert!(
            worst < 1e-12,
            "{}: worst relative deviation {worst:e}",
            model.name
        );
    }
}

#[test]
fn regressor_times_parameters_is_the_dynamics() {
    let mut rng = Rng(4);
    for model in models(&mut rng) {
        let n = model.dof();
        let theta = DVector::from_vec(model.parameters());
        let mut ws = model.workspace();
        let mut y = DMatrix::zeros(n, 10 * n);
        for _ in 0..5 {
            let (q, qd, qdr, qddr) = (rng.vec(n, 2.0), rng.vec(n, 2.0), rng.vec(n, 2.0), rng.vec(n, 2.0));
            model.regressor(&mut ws, &q, &qd, &qd, &qddr, &mut y);
            let direct = rnea(&model, &q, &qd, &qddr);
            let scale = 1.0 + direct.abs().max();
            assert!(
                (&y * &theta - &direct).abs().max() < 1e-11 * scale,
                "{}: RNEA regressor",
                model.name
            );
            // Slotine-Li: M qdd_r + C(q, qd) qd_r + G
            model.regressor(&mut ws, &q, &qd, &qdr, &qddr, &mut y);
            let direct = mass(&model, &q) * DVector::from_column_slice(&qddr)
                + coriolis(&model, &q, &qd) * DVector::from_column_slice(&qdr)
                + gravity(&model, &q);
            let scale = 1.0 + direct.abs().max();
            assert!(
                (&y * &theta - &direct).abs().max() < 1e-11 * scale,
                "{}: Slotine-Li regressor",
                model.name
            );
        }
    }
}

/// Kinetic plus potential energy: `1/2 qd^T M qd - sum m_i g . c_i`.
fn energy(model: &Model, q: &[f64], qd: &[f64]) -> f64 {
    let m = mass(model, q);
    let v = DVector::from_column_slice(qd);
    let kinetic = 0.5 * v.dot(&(&m * &v));
    let mut world: Vec<Pose> = Vec::new();
    let mut potential = 0.0;
    for (i, j) in model.joints.iter().enumerate() {
        let local = j.pose(q[i]);
        let w = match j.parent {
            Some(p) => world[p].compose(&local),
            None => local,
        };
        let b = &model.bodies[i].inertia;
        potential -= b.mass * model.gravity.dot(&w.point(&b.com()));
        world.push(w);
    }
    kinetic + potential
}

#[test]
fn panda_conserves_energy_without_friction_and_input() {
    let model = library::panda().unwrap();
    let n = model.dof();
    let mut ws = model.workspace();
    let tau = vec![0.0; n];
    let mut q = vec![0.3, -0.5, 0.2, -1.8, 0.4, 1.2, -0.6];
    let mut qd = vec![0.5, -0.3, 0.8, 0.2, -0.6, 0.4, 1.0];
    let (q0, qd0) = (q.clone(), qd.clone());
    // Energy drift after 2 s, at two step sizes: it must be small and fall
    // like dt^4 (RK4's order), which a wrong ABA term would not give.
    let mut drift = |dt: f64| {
        q.copy_from_slice(&q0);
        qd.copy_from_slice(&qd0);
        let e0 = energy(&model, &q, &qd);
        let steps = (2.0 / dt).round() as usize;
        let mut f = |q: &[f64], qd: &[f64]| {
            let mut a = vec![0.0; n];
            model.aba(&mut ws, q, qd, &tau, &mut a);
            a
        };
        for _ in 0..steps {
            let k1a = f(&q, &qd);
            let k1v = qd.clone();
            let q2: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * k1v[i]).collect();
            let v2: Vec<f64> = (0..n).map(|i| qd[i] + 0.5 * dt * k1a[i]).collect();
            let k2a = f(&q2, &v2);
            let q3: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * v2[i]).collect();
            let v3: Vec<f64> = (0..n).map(|i| qd[i] + 0.5 * dt * k2a[i]).collect();
            let k3a = f(&q3, &v3);
            let q4: Vec<f64> = (0..n).map(|i| q[i] + dt * v3[i]).collect();
            let v4: Vec<f64> = (0..n).map(|i| qd[i] + dt * k3a[i]).collect();
            let k4a = f(&q4, &v4);
            for i in 0..n {
                q[i] += dt / 6.0 * (k1v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                qd[i] += dt / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
            }
        }
        let moved: f64 = q.iter().zip(&q0).map(|(a, b)| (a - b).abs()).sum();
        assert!(moved > 0.5, "the arm should have moved (it falls under gravity)");
        ((energy(&model, &q, &qd) - e0) / e0).abs()
    };
    let coarse = drift(1e-3);
    let fine = drift(2.5e-4);
    assert!(fine < 1e-8, "relative energy drift {fine:e} at dt = 2.5e-4");
    assert!(
        coarse / fine > 64.0,
        "drift {coarse:e} -> {fine:e} does not fall like dt^4"
    );
}

#[test]
fn dh_panda_equals_urdf_panda() {
    let urdf = library::panda().unwrap();
    let dh = library::panda_dh().unwrap();
    assert_eq!(urdf.dof(), 7);
    assert_eq!(dh.dof(), 7);
    let mut rng = Rng(5);
    for _ in 0..20 {
        let (q, qd) = (rng.vec(7, 2.5), rng.vec(7, 2.0));
        assert!((mass(&urdf, &q) - mass(&dh, &q)).abs().max() < 1e-12);
        assert!((coriolis(&urdf, &q, &qd) - coriolis(&dh, &q, &qd)).abs().max() < 1e-12);
        assert!((gravity(&urdf, &q) - gravity(&dh, &q)).abs().max() < 1e-12);
    }
    for (a, b) in urdf.joints.iter().zip(&dh.joints) {
        assert_eq!(a.limits, b.limits);
    }
}

#[test]
fn puma_matches_robotics_toolbox_gravity_structure() {
    // Independent by hand: at q = 0 (arm horizontal along x, standard DH),
    // joint 1's axis is vertical so G1 = 0, and the wrist joint 6 carries a
    // centre of mass on its own axis so G6 = 0.
    let p = library::puma560().unwrap();
    let g = gravity(&p, &[0.0; 6]);
    assert!(g[0].abs() < 1e-12 && g[5].abs() < 1e-12, "{g}");
    assert_eq!(p.joints[1].motor.unwrap().gear, 107.815);
    // Joint 2 holds links 2-6: G2 = g * sum m_i x_i of the horizontal arm,
    // with the centres of mass from the toolbox table (x from the shoulder):
    // link 2 at a2 - 0.3638, link 3 at a2 + a3 - 0.0203 (r_x of frame 3 is
    // along x at q = 0), link 4 at a2 + a3, links 5-6 at a2 + a3.
    let (a2, a3) = (0.4318, 0.0203);
    let x = 17.4 * (a2 - 0.3638) + 4.8 * (a2 + a3 - 0.0203) + (0.82 + 0.34 + 0.09) * (a2 + a3);
    assert!((g[1] - 9.81 * x).abs() < 1e-9, "G2 {} vs {}", g[1], 9.81 * x);
}

fn urdf_two_links(joint_type: &str, extra: &str) -> String {
    format!(
        r#"<robot name="t">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="b"><inertial><mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/><dynamics damping="0.5" friction="0.25"/></joint>
  <joint name="j2" type="{joint_type}"><origin xyz="0.3 0 0" rpy="0.1 0.2 0.3"/><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>{extra}</joint>
</robot>"#
    )
}

#[test]
fn urdf_reads_limits_friction_and_merges_fixed() {
    let m = from_urdf_str(&urdf_two_links("continuous", ""), "t.urdf", &[]).unwrap();
    assert_eq!(m.joint_names(), ["j1", "j2"]);
    let j = &m.joints[0];
    assert_eq!(
        (j.limits.lower, j.limits.upper, j.limits.effort, j.limits.velocity),
        (-1.0, 1.0, 10.0, 2.0)
    );
    assert_eq!((j.viscous, j.coulomb), (0.5, 0.25));
    assert_eq!(m.joints[1].limits.upper, f64::INFINITY);
    // fixed: one body with both masses; lock: the same
    let fixed = from_urdf_str(&urdf_two_links("fixed", ""), "t.urdf", &[]).unwrap();
    let locked = from_urdf_str(&urdf_two_links("continuous", ""), "t.urdf", &["j2".into()]).unwrap();
    assert_eq!(fixed.dof(), 1);
    assert_eq!(locked.dof(), 1);
    assert!((fixed.bodies[0].inertia.mass - 3.0).abs() < 1e-15);
    assert_eq!(fixed.bodies[0].inertia, locked.bodies[0].inertia);
    // the merged body equals the two-joint model held at q2 = 0
    let q2 = [0.4, 0.0];
    let full_m = mass(&m, &q2);
    let merged = mass(&fixed, &[0.4]);
    assert!((full_m[(0, 0)] - merged[(0, 0)]).abs() < 1e-14);
    let g_full = gravity(&m, &q2);
    assert!((g_full[0] - gravity(&fixed, &[0.4])[0]).abs() < 1e-14);
}

fn err(text: &str, lock: &[&str]) -> ModelError {
    let lock: Vec<String> = lock.iter().map(|s| s.to_string()).collect();
    from_urdf_str(text, "bad.urdf", &lock).expect_err("must be refused")
}

#[test]
fn bad_urdfs_are_refused_naming_the_element() {
    let good = urdf_two_links(
        "revolute",
        r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#,
    );
    assert!(from_urdf_str(&good, "t", &[]).is_ok());
    // missing inertial on a moving link
    let missing = good.replace(
        r#"<link name="b"><inertial><mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>"#,
        r#"<link name="b"/>"#,
    );
    let e = err(&missing, &[]).to_string();
    assert!(e.contains("link 'b'") && e.contains("missing inertial"), "{e}");
    // triangle inequality: 0.1 > 0.02 + 0.03
    let e = err(&good.replace(r#"izz="0.04""#, r#"izz="0.1""#), &[]).to_string();
    assert!(e.contains("link 'b'") && e.contains("triangle"), "{e}");
    // not positive definite
    let e = err(&good.replace(r#"ixx="0.02""#, r#"ixx="-0.02""#), &[]).to_string();
    assert!(e.contains("link 'b'") && e.contains("positive definite"), "{e}");
    // negative mass
    let e = err(
        &good.replace(r#"<mass value="2"/>"#, r#"<mass value="-2"/>"#),
        &[],
    )
    .to_string();
    assert!(e.contains("link 'b'") && e.contains("mass"), "{e}");
    for (kind, word) in [
        ("floating", "floating"),
        ("planar", "planar"),
        ("spherical", "spherical"),
        ("ball", "ball"),
    ] {
        let e = err(&urdf_two_links(kind, ""), &[]).to_string();
        assert!(e.contains("joint 'j2'") && e.contains(word), "{kind}: {e}");
    }
    let e = err(
        &urdf_two_links("continuous", r#"<mimic joint="j1" multiplier="2"/>"#),
        &[],
    )
    .to_string();
    assert!(e.contains("joint 'j2'") && e.contains("mimic"), "{e}");
    // closed loop: b is the child of two joints
    let looped = good.replace(
        "</robot>",
        r#"<joint name="j3" type="fixed"><parent link="base"/><child link="b"/></joint></robot>"#,
    );
    let e = err(&looped, &[]).to_string();
    assert!(e.contains("joint 'j3'") && e.contains("closed"), "{e}");
    let e = err(&good, &["nope"]).to_string();
    assert!(e.contains("lock") && e.contains("'nope'"), "{e}");
    let e = err(
        &good.replace(r#"<parent link="a"/>"#, r#"<parent link="zz"/>"#),
        &[],
    )
    .to_string();
    assert!(e.contains("joint 'j2'") && e.contains("'zz'"), "{e}");
    let e = err("<robot name=\"x\"><link", &[]).to_string();
    assert!(e.contains("bad.urdf"), "{e}");
}

#[test]
fn export_round_trips_through_urdf() {
    let mut rng = Rng(6);
    let mut all = models(&mut rng);
    all.push(library::scara(&Scara::default()).unwrap());
    for model in all {
        // the Puma's published link 3 breaks the triangle inequality (see
        // library::puma560): exempt as the library does
        let mut spec = super::urdf::spec_from_urdf_str(&model.to_urdf(), "export").unwrap();
        spec.triangle_exempt = model.bodies.iter().map(|b| b.name.clone()).collect();
        let back = spec.build(&[]).unwrap();
        let n = model.dof();
        assert_eq!(back.dof(), n);
        let (q, qd) = (rng.vec(n, 2.0), rng.vec(n, 2.0));
        assert!(
            (mass(&model, &q) - mass(&back, &q)).abs().max() < 1e-12,
            "{}",
            model.name
        );
        assert!(
            (coriolis(&model, &q, &qd) - coriolis(&back, &q, &qd)).abs().max() < 1e-12,
            "{}",
            model.name
        );
        let g = gravity(&model, &q);
        let gb = gravity(&back, &q);
        // the export writes gravity nowhere: URDF has no gravity, so only
        // models with the standard -z gravity compare here
        if model.gravity == Vector3::new(0.0, 0.0, -9.81) {
            assert!((g - gb).abs().max() < 1e-11, "{}", model.name);
        }
    }
}

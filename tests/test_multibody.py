"""Tree dynamics (pidsmc.robots) against Pinocchio, the independent oracle.

Each library robot and a set of random trees (revolute, prismatic and fixed
joints, branches, rotated inertials) is loaded from the same URDF into both
libraries; M (crba), the RNEA torque, ABA, the nonlinear effects, the
Coriolis matrix (computeCoriolisMatrix), gravity and the joint-torque
regressor (computeJointTorqueRegressor) must agree to 1e-10. Pinocchio's
dynamic parameters are ``[m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` with the
inertia about the joint frame origin (``Inertia.toDynamicParameters``), the
order pidsmc uses, so the regressors compare column by column.

Run ``pytest -q tests/test_multibody.py -s -k agreement`` to print the
worst error per robot and quantity.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import pidsmc
from pidsmc import robots
from pidsmc.errors import ParameterError, ParameterTypeError, ShapeError

TOL = 1e-10
RNG = np.random.default_rng(20261216)


def _f(x: Any) -> str:
    return repr(float(x))


def _random_inertial(rng: np.random.Generator) -> str:
    a, b = rng.uniform(0.01, 0.1, size=2)
    c = rng.uniform(abs(a - b) + 1e-3, a + b - 1e-3)
    rot = pin.rpy.rpyToMatrix(*rng.uniform(-math.pi, math.pi, size=3))
    i = rot @ np.diag([a, b, c]) @ rot.T
    xyz = " ".join(repr(float(x)) for x in rng.uniform(-0.2, 0.2, size=3))
    rpy = " ".join(repr(float(x)) for x in rng.uniform(-math.pi, math.pi, size=3))
    # the tensor is given in a rotated inertial frame: rotate it back
    rr = pin.rpy.rpyToMatrix(*[float(x) for x in rpy.split()])
    il = rr.T @ i @ rr
    return (
        f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{_f(rng.uniform(0.5, 3.0))}"/>'
        f'<inertia ixx="{_f(il[0, 0])}" ixy="{_f(il[0, 1])}" ixz="{_f(il[0, 2])}" '
        f'iyy="{_f(il[1, 1])}" iyz="{_f(il[1, 2])}" izz="{_f(il[2, 2])}"/></inertial>'
    )


def random_tree_urdf(rng: np.random.Generator, n: int) -> str:
    """A random tree of n links: each link's parent drawn among the earlier
    ones (branches), joints revolute, prismatic or fixed about random axes."""
    parts = ['<robot name="random">', '<link name="base"/>']
    for i in range(1, n + 1):
        parts.append(f'<link name="l{i}">{_random_inertial(rng)}</link>')
        parent = "base" if i == 1 else f"l{int(rng.integers(0, i))}".replace("l0", "base")
        kind = rng.choice(["revolute", "revolute", "prismatic", "fixed"])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        xyz = " ".join(repr(float(x)) for x in rng.uniform(-0.5, 0.5, size=3))
        rpy = " ".join(repr(float(x)) for x in rng.uniform(-math.pi, math.pi, size=3))
        ax = " ".join(repr(float(x)) for x in axis)
        parts.append(
            f'<joint name="j{i}" type="{kind}"><origin xyz="{xyz}" rpy="{rpy}"/>'
            f'<parent link="{parent}"/><child link="l{i}"/><axis xyz="{ax}"/>'
            '<limit lower="-3" upper="3" effort="100" velocity="10"/></joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


class Pair:
    """One robot in pidsmc and in Pinocchio, with the joint maps between them."""

    def __init__(self, ours: robots.RobotModel, urdf: str, gravity: Any = None) -> None:
        self.ours = ours
        self.model = pin.buildModelFromXML(urdf)
        if gravity is not None:
            self.model.gravity.linear = np.asarray(gravity)
        self.data = self.model.createData()
        names = list(self.model.names)[1:]
        assert sorted(names) == sorted(ours.joint_names)
        self.jid = [self.model.getJointId(n) for n in ours.joint_names]
        self.iv = [self.model.joints[j].idx_v for j in self.jid]
        assert self.model.nv == ours.dof

    def q(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        for k, j in enumerate(self.jid):
            jm = self.model.joints[j]
            if jm.nq == 2:  # continuous joint: (cos, sin)
                out[jm.idx_q : jm.idx_q + 2] = [math.cos(q[k]), math.sin(q[k])]
            else:
                out[jm.idx_q] = q[k]
        return out

    def v(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.iv] = x
        return out

    def back(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[self.iv]

    def mat(self, m: np.ndarray) -> np.ndarray:
        # Annotated: some numpy stubs type an `ix_` index's result as Any.
        out: np.ndarray = np.asarray(m)[np.ix_(self.iv, self.iv)]
        return out

    def errors(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict[str, float]:
        m, d, r = self.model, self.data, self.ours
        pq, pv, pa = self.q(q), self.v(qd), self.v(qdd)
        full = pin.crba(m, d, pq)
        full = np.triu(full) + np.triu(full, 1).T
        err = {"crba": np.abs(r.mass_matrix(q) - self.mat(full)).max()}
        tau = self.back(pin.rnea(m, d, pq, pv, pa))
        err["rnea"] = np.abs(r.inverse_dynamics(q, qd, qdd) - tau).max()
        err["aba"] = np.abs(r.forward_dynamics(q, qd, tau) - qdd).max() / (1 + np.abs(qdd).max())
        nle = self.back(pin.nonLinearEffects(m, d, pq, pv))
        ours_nle = r.coriolis(q, qd) @ qd + r.gravity(q)
        err["nonLinearEffects"] = np.abs(ours_nle - nle).max()
        c = self.mat(pin.computeCoriolisMatrix(m, d, pq, pv))
        err["computeCoriolisMatrix"] = np.abs(r.coriolis(q, qd) - c).max()
        g = self.back(pin.computeGeneralizedGravity(m, d, pq))
        err["gravity"] = np.abs(r.gravity(q) - g).max()
        y = np.atleast_2d(pin.computeJointTorqueRegressor(m, d, pq, pv, pa))
        cols = np.concatenate([np.arange(10 * (j - 1), 10 * j) for j in self.jid])
        ours_y = r.regressor(q, qd, qd, qdd)
        err["regressor"] = np.abs(ours_y - self.mat_rows(y)[:, cols]).max()
        theta = np.concatenate([m.inertias[j].toDynamicParameters() for j in self.jid])
        err["parameters"] = np.abs(r.parameters() - theta).max()
        return {k: float(v) for k, v in err.items()}

    def mat_rows(self, y: np.ndarray) -> np.ndarray:
        return y[self.iv, :]


DATA = Path(__file__).resolve().parents[1] / "crates" / "dynamics" / "data"


def library_pairs() -> dict[str, Pair]:
    out = {}
    for name in robots.names():
        r = robots.get(name)
        if name == "panda":
            # the shipped URDF file itself, read by Pinocchio's own parser
            urdf = (DATA / "panda.urdf").read_text()
        else:
            # built in code or from a DH table: its merged bodies as URDF
            urdf = r.to_urdf()
        out[name] = Pair(r, urdf, r.gravity_vector)
    return out


def tree_pairs() -> dict[str, Pair]:
    rng = np.random.default_rng(7)
    out = {}
    for k, n in enumerate([1, 3, 6, 10, 14]):
        urdf = random_tree_urdf(rng, n)
        r = robots.from_urdf_string(urdf)
        if r.dof == 0:
            continue
        out[f"tree{k}_{r.dof}dof"] = Pair(r, urdf)
    return out


PAIRS = {**library_pairs(), **tree_pairs()}


def worst(pair: Pair, states: int = 20) -> dict[str, float]:
    rng = np.random.default_rng(11)
    agg: dict[str, float] = {}
    for _ in range(states):
        n = pair.ours.dof
        q, qd, qdd = (rng.uniform(-2, 2, size=n) for _ in range(3))
        for k, v in pair.errors(q, qd, qdd).items():
            agg[k] = max(agg.get(k, 0.0), v)
    return agg


@pytest.mark.parametrize("name", list(PAIRS))
def test_agreement_with_pinocchio(name: str) -> None:
    err = worst(PAIRS[name])
    print(f"\n{name}: " + ", ".join(f"{k} {v:.1e}" for k, v in err.items()))
    bad = {k: v for k, v in err.items() if not v < TOL}
    assert not bad, f"{name}: {bad}"


def test_random_trees_cover_every_joint_type_and_branches() -> None:
    # the random URDFs hold revolute, prismatic and fixed joints and branches
    rng = np.random.default_rng(7)
    texts = [random_tree_urdf(rng, n) for n in [1, 3, 6, 10, 14]]
    joined = "\n".join(texts)
    for kind in ("revolute", "prismatic", "fixed"):
        assert f'type="{kind}"' in joined
    big = robots.from_urdf_string(texts[-1])
    model = pin.buildModelFromXML(texts[-1])
    parents = [model.parents[j] for j in range(1, model.njoints)]
    assert len(set(parents)) < len(parents), "no branch in the largest tree"
    assert big.dof == model.nv


def test_batches_equal_rows() -> None:
    r = robots.get("panda")
    q = RNG.uniform(-1, 1, size=(4, 7))
    qd = RNG.uniform(-1, 1, size=(4, 7))
    m = r.mass_matrix(q)
    c = r.coriolis(q, qd)
    assert m.shape == (4, 7, 7) and c.shape == (4, 7, 7)
    tau = r.inverse_dynamics(q, qd, qd)
    assert tau.shape == (4, 7)
    for i in range(4):
        assert np.array_equal(m[i], r.mass_matrix(q[i]))
        assert np.array_equal(c[i], r.coriolis(q[i], qd[i]))
        assert np.array_equal(tau[i], r.inverse_dynamics(q[i], qd[i], qd[i]))
        assert np.array_equal(
            r.forward_dynamics(q, qd, tau)[i], r.forward_dynamics(q[i], qd[i], tau[i])
        )
    assert r.regressor(q, qd, qd, qd).shape == (4, 7, 70)
    # an empty batch is a batch
    assert r.mass_matrix(np.zeros((0, 7))).shape == (0, 7, 7)
    assert r.gravity(np.zeros((0, 7))).shape == (0, 7)


def test_scara_tree_equals_the_paper_robot() -> None:
    tree = robots.get("scara")
    paper = pidsmc.paper_scenario().robot
    q = RNG.uniform(-3, 3, size=(10, 3))
    qd = RNG.uniform(-3, 3, size=(10, 3))
    assert np.abs(tree.mass_matrix(q) - paper.mass_matrix(q)).max() < 1e-12
    assert np.abs(tree.coriolis(q, qd) - paper.coriolis(q, qd)).max() < 1e-12
    assert np.abs(tree.friction(qd) - paper.friction(qd)).max() < 1e-12
    assert np.abs(tree.gravity(q)).max() < 1e-12


def test_library_metadata() -> None:
    assert set(robots.names()) >= {"scara", "planar_2r", "puma560", "panda"}
    puma = robots.get("puma560")
    motors = puma.motors()
    assert motors[1] is not None and motors[1]["gear"] == 107.815  # Robotics Toolbox's G2
    lim = robots.get("panda").limits()
    assert lim["upper"][3] == -0.0698 and lim["effort"][0] == 87.0  # franka_description
    assert robots.get("panda").dof == 7 and puma.dof == 6


def test_dh_equals_urdf_for_the_panda() -> None:
    """from_dh with the modified DH table and Gaz et al.'s parameters gives
    the robot of the shipped URDF."""
    h = math.pi / 2
    gaz_i = [
        [7.0337e-01, -1.3900e-04, 6.7720e-03, 7.0661e-01, 1.9169e-02, 9.1170e-03],
        [7.9620e-03, -3.9250e-03, 1.0254e-02, 2.8110e-02, 7.0400e-04, 2.5995e-02],
        [3.7242e-02, -4.7610e-03, -1.1396e-02, 3.6155e-02, -1.2805e-02, 1.0830e-02],
        [2.5853e-02, 7.7960e-03, -1.3320e-03, 1.9552e-02, 8.6410e-03, 2.8323e-02],
        [3.5549e-02, -2.1170e-03, -4.0370e-03, 2.9474e-02, 2.2900e-04, 8.6270e-03],
        [1.9640e-03, 1.0900e-04, -1.1580e-03, 4.3540e-03, 3.4100e-04, 5.4330e-03],
        [1.2516e-02, -4.2800e-04, -1.1960e-03, 1.0027e-02, -7.4100e-04, 4.8150e-03],
    ]
    inertia = np.array([[[a, b, c], [b, d, e], [c, e, f]] for a, b, c, d, e, f in gaz_i])
    mass = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 7.35522e-01]
    com = [
        [3.875e-03, 2.081e-03, 0],
        [-3.141e-03, -2.872e-02, 3.495e-03],
        [2.7518e-02, 3.9252e-02, -6.6502e-02],
        [-5.317e-02, 1.04419e-01, 2.7454e-02],
        [-1.1953e-02, 4.1065e-02, -3.8437e-02],
        [6.0149e-02, -1.4117e-02, -1.0517e-02],
        [1.0517e-02, -4.252e-03, 6.1597e-02],
    ]
    dh = robots.from_dh(
        d=[0.333, 0, 0.316, 0, 0.384, 0, 0],
        a=[0, 0, 0, 0.0825, -0.0825, 0, 0.088],
        alpha=[0, -h, h, h, -h, h, h],
        mass=mass,
        com=com,
        inertia=inertia,
        convention="modified",
    )
    urdf = robots.get("panda")
    q = RNG.uniform(-2, 2, size=(10, 7))
    qd = RNG.uniform(-2, 2, size=(10, 7))
    assert np.abs(dh.mass_matrix(q) - urdf.mass_matrix(q)).max() < 1e-12
    assert np.abs(dh.coriolis(q, qd) - urdf.coriolis(q, qd)).max() < 1e-12
    assert np.abs(dh.gravity(q) - urdf.gravity(q)).max() < 1e-12


INERTIA_B = 'ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"'
LINK_B = f'<link name="b"><inertial><mass value="2"/><inertia {INERTIA_B}/></inertial></link>'
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def two_links(kind: str = "revolute", extra: str = "", link_b: str = LINK_B) -> str:
    inertia_a = 'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"'
    return f"""<robot name="t"><link name="base"/>
<link name="a"><inertial><mass value="1"/><inertia {inertia_a}/></inertial></link>
{link_b}
<joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
{LIMIT}<dynamics damping="0.3" friction="0.1"/></joint>
<joint name="j2" type="{kind}"><origin xyz="0.3 0 0"/><parent link="a"/><child link="b"/>
<axis xyz="0 1 0"/>{LIMIT}{extra}</joint>
</robot>"""


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (two_links(link_b='<link name="b"/>'), ["link 'b'", "missing inertial"]),
        (two_links(link_b=LINK_B.replace('izz="0.04"', 'izz="0.1"')), ["link 'b'", "triangle"]),
        (two_links("floating"), ["joint 'j2'", "floating"]),
        (two_links("planar"), ["joint 'j2'", "planar"]),
        (two_links("screw"), ["joint 'j2'", "screw"]),
        (two_links(extra='<mimic joint="j1"/>'), ["joint 'j2'", "mimic"]),
    ],
)
def test_bad_urdf_names_the_element(text: str, words: list[str]) -> None:
    with pytest.raises(ParameterError) as e:
        robots.from_urdf_string(text)
    for w in words:
        assert w in str(e.value)


def test_urdf_file_lock_and_friction(tmp_path: Path) -> None:
    path = tmp_path / "two.urdf"
    path.write_text(two_links("continuous"))
    r = robots.from_urdf(path)
    assert r.dof == 2 and r.joint_names == ["j1", "j2"]
    assert np.array_equal(r.friction([2.0, 0.0]), [0.3 * 2.0 + 0.1, 0.0])
    locked = robots.from_urdf(path, lock=["j2"])
    assert locked.dof == 1
    # the locked model is the full one held at q2 = 0
    assert abs(locked.mass_matrix([0.5])[0, 0] - r.mass_matrix([0.5, 0.0])[0, 0]) < 1e-14
    with pytest.raises(ParameterError, match="nope") as e:
        robots.from_urdf(path, lock=["nope"])
    assert e.value.parameter == "lock"
    with pytest.raises(ParameterTypeError):
        robots.from_urdf(path, lock="j2")
    with pytest.raises(ParameterError, match=r"missing\.urdf"):
        robots.from_urdf(tmp_path / "missing.urdf")


def test_bad_states_are_refused_naming_the_parameter() -> None:
    r = robots.get("panda")
    with pytest.raises(ShapeError) as e:
        r.mass_matrix(np.zeros(3))
    assert e.value.parameter == "q"
    with pytest.raises(ShapeError) as e:
        r.coriolis(np.zeros(7), np.zeros((2, 7)))
    assert e.value.parameter == "qd"
    with pytest.raises(ParameterError) as pe:
        r.forward_dynamics(np.zeros(7), np.zeros(7), [0, 0, math.nan, 0, 0, 0, 0])
    assert pe.value.parameter == "tau[2]"
    with pytest.raises(ParameterTypeError):
        r.gravity("zero")
    with pytest.raises(ParameterError, match="known robots") as pe:
        robots.get("ur5")
    assert pe.value.parameter == "name"
    with pytest.raises(ParameterError) as pe:
        robots.from_dh([0.1], [0.2], [0.0], [1.0], [[0, 0, 0]], [np.diag([0.1, 0.1, 0.5])])
    assert pe.value.parameter == "inertia" and "triangle" in str(pe.value)
    with pytest.raises(ShapeError) as e:
        robots.from_dh([0.1], [0.2], [0.0], [1.0], [[0, 0, 0]], [np.eye(3)[:2]])
    assert e.value.parameter == "inertia"

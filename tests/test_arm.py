"""``ArmScenario`` from Python: the standard test on any robot
(``pidsmc.scenarios.standard(robot=...)``), its parameter paths,
``with_params``, refusals, the step-size bound, the voltage limit, the
shapes of a run's result, and the closed loop's plant against Pinocchio.

The core's own tests (crates/dynamics/tests/arm.rs) check the general path
against the SCARA's; here the oracle is Pinocchio's ABA, called from
Python in an RK4 loop written in numpy, on the same plant.
"""

from __future__ import annotations

import math
import pickle
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import pidsmc
from pidsmc import robots, scenarios
from pidsmc._core import ArmScenario
from pidsmc.errors import ParameterError, ShapeError, StepSizeError

ARMS = ("planar_2r", "puma560", "panda")


def _arm(robot: str, **params: Any) -> ArmScenario:
    sc = scenarios.standard(robot=robot)
    assert isinstance(sc, ArmScenario)
    return sc.with_params(params) if params else sc


@pytest.mark.parametrize("robot", ARMS)
def test_params_paths_and_shapes(robot: str) -> None:
    sc = _arm(robot)
    n = robots.get(robot).dof
    assert sc.dof == n and sc.joint_names == robots.get(robot).joint_names
    p = sc.params()
    shapes = {
        "robot.mass": (n,),
        "robot.com": (n, 3),
        "robot.inertia": (n, 6),
        "robot.viscous": (n,),
        "robot.coulomb": (n,),
        "trajectory.offset": (n,),
        "trajectory.amplitude": (n, 3),
        "disturbance.amplitude": (3, n),
        "disturbance.t_on": (3,),
        "events.time": (1,),
        "events.mass_delta": (1, n),
        "events.viscous": (1, n),
        "events.coulomb": (1, n),
        "initial.q": (n,),
        "initial.qd": (n,),
    }
    for path in ("jm", "dm", "gear", "kt", "u_max"):
        shapes[f"actuator.{path}"] = (n,)
    for path, shape in shapes.items():
        assert np.shape(p[path]) == shape, path
        # get gives one event's row as a scalar or 1-D array (as on the SCARA)
        assert np.array_equal(np.reshape(sc.get(path), shape), np.asarray(p[path])), path
    assert sc.t_final == 10.0 and float(p["settle_time"]) == 5.0
    # the payload: 10 % of the robot's mass on the last body (docs/model.md section 17)
    delta = np.asarray(p["events.mass_delta"])[0]
    assert np.allclose(delta[:-1], 0.0)
    assert math.isclose(delta[-1], 0.1 * float(np.sum(p["robot.mass"])), rel_tol=1e-12)
    assert np.all(np.isinf(p["actuator.u_max"]))  # off by default


def test_with_params_broadcasts_a_scalar_and_resizes_events() -> None:
    sc = _arm("panda", **{"actuator.u_max": 12.0, "robot.viscous": 0.5})
    assert np.array_equal(sc.get("actuator.u_max"), np.full(7, 12.0))
    assert np.array_equal(sc.get("robot.viscous"), np.full(7, 0.5))
    two = sc.with_params({"events.count": 2})
    assert np.shape(two.params()["events.time"]) == (2,)
    assert np.shape(two.params()["events.mass_delta"]) == (2, 7)
    none = sc.with_params({"events.count": 0})
    assert np.size(none.params()["events.time"]) == 0
    assert np.shape(sc.params()["events.time"]) == (1,)  # with_params copies
    assert sc.with_params({}) == sc


def test_a_non_physical_inertia_is_refused_naming_the_path() -> None:
    sc = _arm("puma560")
    inertia = np.array(sc.get("robot.inertia"), dtype=float)
    inertia[2, 0] = -1.0  # Ixx < 0 on body 3
    with pytest.raises(ParameterError, match=r"robot\.inertia\[2\]"):
        pidsmc.simulate(sc.with_params({"robot.inertia": inertia, "t_final": 0.01}), "ctc")


def test_non_uniform_three_joint_gains_are_refused_on_the_panda() -> None:
    sc = _arm("panda", t_final=0.01)
    with pytest.raises(ParameterError, match="kd1") as exc:
        pidsmc.simulate(sc, pidsmc.PidSmc(kd1=[40.0, 50.0, 60.0]), dt=5e-5)
    assert "7" in str(exc.value)
    # uniform gains (three equal ones, or a scalar) are broadcast to the 7 joints
    assert pidsmc.simulate(sc, pidsmc.PidSmc(kd1=[40.0] * 3), dt=5e-5).status == "ok"
    assert pidsmc.simulate(sc, pidsmc.PidSmc(kd1=45.0), dt=5e-5).status == "ok"


def test_a_step_beyond_the_bound_is_refused() -> None:
    sc = _arm("panda", t_final=0.01)
    bound = pidsmc.max_stable_dt(sc, "smc")
    assert 1e-5 < bound < 1e-4
    with pytest.raises(StepSizeError) as exc:
        pidsmc.simulate(sc, "smc", dt=1e-4)  # on the grid, beyond SMC's bound
    assert math.isclose(getattr(exc.value, "max_dt", math.nan), bound, rel_tol=1e-9)
    assert pidsmc.simulate(sc, "smc", dt=5e-5).status == "ok"


def test_the_voltage_limit_holds_in_a_recorded_run() -> None:
    free = pidsmc.simulate(_arm("planar_2r", t_final=0.3), "smc", dt=1e-4, record_every=1)
    u_max = 0.5 * float(np.abs(free.u).max())  # active: the free run asks for more
    sc = _arm("planar_2r", t_final=0.3, **{"actuator.u_max": u_max})
    r = pidsmc.simulate(sc, "smc", dt=1e-4, record_every=1)
    assert r.status == "ok"
    assert float(np.abs(r.u).max()) <= u_max
    assert float(np.abs(r.u_cmd).max()) > u_max  # the law asked for more than it got


@pytest.mark.parametrize("robot", ARMS)
def test_sim_result_arrays_have_one_column_per_joint(robot: str) -> None:
    sc = _arm(robot, t_final=0.01)
    n = sc.dof
    r = pidsmc.simulate(sc, "pid_smc", dt=5e-5, record_every=10)
    rows = 0.01 / 5e-5 / 10 + 1
    for name in ("q", "qd", "q_des", "e", "u", "u_cmd"):
        assert getattr(r, name).shape == (rows, n), name
    assert r.t.shape == (rows,)
    for name in ("iae", "isv", "max_error", "chattering"):
        assert getattr(r, name).shape == (n,), name


# --------------------------------------------------------------------------- Pinocchio


class PinPlant:
    """The plant of an ArmScenario (before its first event) in Pinocchio.

    ``(M + N^2 Jm) qdd = N Kt u - C qd - G - F(qd) - N^2 Dm qd - tau_d``
    (docs/model.md section 4) by ``pin.aba`` with ``model.armature = N^2
    Jm``, the rigid body from ``RobotModel.to_urdf()`` (continuous joints
    read as revolute: the same dynamics, one coordinate).
    """

    def __init__(self, sc: ArmScenario) -> None:
        urdf = sc.robot.to_urdf().replace('type="continuous"', 'type="revolute"')
        self.model = pin.buildModelFromXML(urdf)
        self.model.gravity.linear = np.asarray(sc.robot.gravity_vector)
        assert self.model.nq == self.model.nv == sc.dof
        ids = [self.model.getJointId(n) for n in sc.joint_names]
        self.iv = np.array([self.model.joints[j].idx_v for j in ids])
        gear = np.asarray(sc.get("actuator.gear"), dtype=float)
        self.armature = gear**2 * np.asarray(sc.get("actuator.jm"), dtype=float)
        self.damping = gear**2 * np.asarray(sc.get("actuator.dm"), dtype=float)
        self.per_volt = gear * np.asarray(sc.get("actuator.kt"), dtype=float)
        arm = np.zeros(sc.dof)
        arm[self.iv] = self.armature
        self.model.armature = arm
        self.data = self.model.createData()
        self.viscous = np.asarray(sc.get("robot.viscous"), dtype=float)
        self.coulomb = np.asarray(sc.get("robot.coulomb"), dtype=float)
        self.d_amp = np.asarray(sc.get("disturbance.amplitude"), dtype=float)
        self.d_omega = np.asarray(sc.get("disturbance.omega"), dtype=float)
        self.d_phase = np.asarray(sc.get("disturbance.phase"), dtype=float)
        self.d_on = np.asarray(sc.get("disturbance.t_on"), dtype=float)
        self.d_scale = float(sc.get("disturbance.scale"))

    def disturbance(self, t: float, active: np.ndarray) -> np.ndarray:
        s = self.d_scale * np.sin(self.d_omega * t + self.d_phase) * active
        return np.asarray(s @ self.d_amp)

    def qdd(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray, tau_d: np.ndarray) -> np.ndarray:
        fric = self.viscous * qd + self.coulomb * np.sign(qd)
        tau = self.per_volt * u - fric - self.damping * qd - tau_d
        pq, pv, pt = np.empty_like(q), np.empty_like(qd), np.empty_like(tau)
        pq[self.iv], pv[self.iv], pt[self.iv] = q, qd, tau
        qdd: np.ndarray = np.asarray(pin.aba(self.model, self.data, pq, pv, pt))[self.iv]
        return qdd


@pytest.mark.parametrize("robot", ARMS)
def test_open_loop_matches_pinocchio_aba_in_rk4(robot: str) -> None:
    """``controller="open_loop"`` (u = 0): the robot falls under gravity and
    the disturbance, friction and rotors acting; the same RK4 of ``pin.aba``
    in numpy gives the same recorded states to 1e-9 over 0.2 s."""
    dt, t_final = 1e-4, 0.2
    sc = _arm(robot, t_final=t_final)
    r = pidsmc.simulate(sc, "open_loop", dt=dt, record_every=1)
    assert r.status == "ok" and np.all(r.u == 0.0)
    plant = PinPlant(sc)
    n = sc.dof
    x = np.concatenate([np.asarray(sc.get("initial.q")), np.asarray(sc.get("initial.qd"))])
    zero = np.zeros(n)
    steps = round(t_final / dt)
    on_step = np.round(plant.d_on / dt)

    def f(t: float, x: np.ndarray, active: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], plant.qdd(x[:n], x[n:], zero, plant.disturbance(t, active))])

    qs = [x[:n].copy()]
    for k in range(steps):
        t = k * dt
        active = (k >= on_step).astype(float)  # switches at step boundaries
        k1 = f(t, x, active)
        k2 = f(t + dt / 2, x + dt / 2 * k1, active)
        k3 = f(t + dt / 2, x + dt / 2 * k2, active)
        k4 = f(t + dt, x + dt * k3, active)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        qs.append(x[:n].copy())
    q_pin = np.array(qs)
    moved = float(np.abs(q_pin[-1] - q_pin[0]).max())
    assert moved > 1e-3  # the check is not vacuous: the robot moved
    assert np.abs(r.q - q_pin).max() < 1e-9
    assert np.abs(r.qd[-1] - x[n:]).max() < 1e-9


def test_per_joint_gains_reach_their_joint_on_the_panda() -> None:
    # eq 27 at t = 0 (the integral of S is 0): changing kp on joint j alone
    # changes that joint's commanded voltage by dkp e_j(0) and no other
    # joint's; e(0) != 0 on joints 1, 2, 4, 5 of the standard test.
    sc = _arm("panda", t_final=0.002)
    base = pidsmc.simulate(sc, pidsmc.PidSmc(), dt=5e-5, record_every=1)
    same = pidsmc.simulate(sc, pidsmc.PidSmc(kp=np.full(7, 50.0)), dt=5e-5, record_every=1)
    np.testing.assert_array_equal(same.q, base.q)  # 7 equal gains = Table 1's, bit for bit
    e0 = base.e[0]
    for j in (1, 4):
        kp = np.full(7, 50.0)
        kp[j] += 10.0
        r = pidsmc.simulate(sc, pidsmc.PidSmc(kp=kp), dt=5e-5, record_every=1)
        du = r.u_cmd[0] - base.u_cmd[0]
        others = np.arange(7) != j
        np.testing.assert_array_equal(du[others], 0.0)
        assert math.isclose(du[j], 10.0 * e0[j], rel_tol=1e-12)
        assert not np.array_equal(r.q[-1], base.q[-1])


def test_a_seven_joint_controller_is_one_object() -> None:
    kd1 = np.linspace(40.0, 60.0, 7)
    c = pidsmc.PidSmc(kd1=kd1)
    p = c.params()
    np.testing.assert_array_equal(p["kd1"], kd1)
    assert all(np.shape(p[k]) == (7,) for k in ("kp", "kd2", "k", "ki", "a1", "a2", "gamma"))
    assert pickle.loads(pickle.dumps(c)) == c
    assert pidsmc.PidSmc().with_params({"kd1": kd1}) == c
    assert c.with_params({"kd1[6]": 1.0}).params()["kd1"][6] == 1.0
    assert pidsmc.simulate(_arm("panda", t_final=0.01), c, dt=5e-5).status == "ok"


def test_gains_for_the_wrong_robot_are_refused_naming_the_gain() -> None:
    seven = pidsmc.PidSmc(kd1=np.linspace(40.0, 60.0, 7))
    with pytest.raises(ShapeError, match=r"kd1: expected \(3,\)"):
        pidsmc.simulate(scenarios.standard(), seven)  # the paper's SCARA
    with pytest.raises(
        ShapeError, match=r"kd1: expected 6 \(one per joint of this 6-joint robot\)"
    ):
        pidsmc.simulate(_arm("puma560", t_final=0.01), seven, dt=5e-5)
    with pytest.raises(ShapeError, match=r"kp: expected 7 .* or 3 equal"):
        pidsmc.PidSmc(kd1=np.ones(7), kp=[1.0, 2.0, 3.0])
    with pytest.raises(ShapeError, match=r"kp: expected 1 to 32"):
        pidsmc.PidSmc(kp=np.ones(33))


def test_iosmc_takes_one_adaptation_gain_per_parameter_of_the_tree() -> None:
    sc = _arm("panda", t_final=0.01)
    gains = np.linspace(0.5, 1.5, 12 * 7)
    c = pidsmc.Iosmc(adaptation_gain=gains)
    np.testing.assert_array_equal(c.params()["adaptation_gain"], gains)
    assert pidsmc.simulate(sc, c, dt=2e-5).status == "ok"
    with pytest.raises(ShapeError, match="adaptation_gain"):
        pidsmc.simulate(sc, pidsmc.Iosmc(adaptation_gain=np.linspace(0.5, 1.5, 9)), dt=2e-5)

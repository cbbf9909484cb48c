"""One RK4 step of the PID-SMC closed loop per robot: pidsmc against
Pinocchio's ``aba`` called from Python.

Run from the repository root, in the project venv::

    python benches/robots.py            # full: 10 s runs
    python benches/robots.py --quick    # 0.5 s runs (CI, a smoke test)

For each robot (the 2R, the PUMA 560 and the Franka Panda of
``pidsmc.robots``, on ``pidsmc.scenarios.standard(robot=...)``; the paper's
SCARA through ``pidsmc.paper_scenario()``) it times

* **pidsmc**: one ``pidsmc.simulate(sc, "pid_smc", dt=...)`` run (median of
  three), nanoseconds per RK4 step;
* **pidsmc batch**: ``pidsmc._core.run_batch`` of :data:`BATCH` samples
  (each ``robot.mass[0]`` perturbed by up to 1.5 %, the core's checks of
  every sample included) on one thread (``n_threads=1``; the general
  path steps PID-SMC batches in SIMD lanes across samples), nanoseconds
  per simulation-step (one RK4 step of one sample; median of three);
* **Pinocchio from Python**: the alternative a user has without pidsmc, the
  same closed loop written here in numpy (PID-SMC, eqs 25-28, behind the
  filter, eqs 12-13; the DC motors in torque units, docs/model.md section
  4; the disturbance and the payload event at step boundaries, section 8)
  with the rigid body from ``pinocchio.aba`` (``model.armature = N^2 Jm``,
  the model from ``RobotModel.to_urdf()``), in a classic RK4 loop at the
  same step: nanoseconds per step of one run.

Before the times are reported, the IAE of both (eq 62, integrated as a
state by RK4 in both) must agree on every joint to 1e-6 relative; both are
printed. Times are CPU times of this process (``time.process_time``, both
single-threaded), so that a machine shared with other work does not
inflate them; a ``pidsmc.simulate`` call includes its set-up (validation,
the step-size bound). The SCARA runs without its 3 s event (its event grows each link's
inertia with its mass, the folded formulas of section 3, which a point
mass on a tree does not). The step is the largest grid step at most 1e-4 s
within PID-SMC's RK4 bound (1e-4 s on every robot here). The table is
printed as markdown.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

import pidsmc
from pidsmc import _core, robots, scenarios
from pidsmc._core import ArmScenario, RobotModel
from pidsmc.reproduce import grid_dt

F64 = npt.NDArray[np.float64]

#: The robots, in the table's order.
ROBOTS = ("planar_2r", "scara", "puma560", "panda")
#: Relative agreement of the IAE required before a time is reported.
IAE_RTOL = 1e-6
#: The largest step considered, s (the SCARA's default).
DT_CEILING = 1e-4
#: Samples of the batch timing.
BATCH = 16


def _arr(params: dict[str, Any], path: str) -> F64:
    return np.asarray(params[path], dtype=np.float64)


class PinocchioLoop:
    """The PID-SMC closed loop of a scenario's parameters, on ``pin.aba``.

    Parameters
    ----------
    robot : RobotModel
        The rigid body (its URDF is what Pinocchio loads).
    params : dict
        The scenario's ``params()``: ``robot.viscous``, ``robot.coulomb``,
        ``actuator.*``, ``trajectory.*``, ``disturbance.*``, ``events.*``,
        ``initial.*``, ``t_final``.
    gains : dict
        PID-SMC's ``params()`` (Table 1's by default), broadcast to every
        joint as the core does for uniform gains.
    """

    def __init__(self, robot: RobotModel, params: dict[str, Any], gains: dict[str, Any]) -> None:
        n = robot.dof
        self.n = n
        # One coordinate per continuous joint: read it as revolute (no limits
        # act in ABA), as the core does.
        urdf = robot.to_urdf().replace('type="continuous"', 'type="revolute"')
        self.model = pin.buildModelFromXML(urdf)
        self.model.gravity.linear = np.asarray(robot.gravity_vector, dtype=np.float64)
        assert self.model.nq == self.model.nv == n
        self.jid = [self.model.getJointId(name) for name in robot.joint_names]
        self.iv = np.array([self.model.joints[j].idx_v for j in self.jid])
        gear = _arr(params, "actuator.gear")
        arm = np.zeros(n)
        arm[self.iv] = gear**2 * _arr(params, "actuator.jm")
        self.model.armature = arm
        self.data = self.model.createData()
        self.damping = gear**2 * _arr(params, "actuator.dm")
        self.per_volt = gear * _arr(params, "actuator.kt")
        self.u_max = (
            _arr(params, "actuator.u_max") if "actuator.u_max" in params else np.full(n, np.inf)
        )
        self.viscous = _arr(params, "robot.viscous")
        self.coulomb = _arr(params, "robot.coulomb")
        self.r_off = _arr(params, "trajectory.offset")
        self.r_amp = _arr(params, "trajectory.amplitude")
        self.r_w = _arr(params, "trajectory.omega")
        self.r_ph = _arr(params, "trajectory.phase")
        self.d_scale = float(params["disturbance.scale"])
        self.d_on = _arr(params, "disturbance.t_on").reshape(-1)
        self.d_amp = _arr(params, "disturbance.amplitude").reshape(-1, n)
        self.d_w = _arr(params, "disturbance.omega").reshape(-1)
        self.d_ph = _arr(params, "disturbance.phase").reshape(-1)
        self.ev_time = _arr(params, "events.time").reshape(-1)
        self.ev_mass = _arr(params, "events.mass_delta").reshape(-1, n)
        self.ev_visc = _arr(params, "events.viscous").reshape(-1, n)
        self.ev_coul = _arr(params, "events.coulomb").reshape(-1, n)
        self.q0 = _arr(params, "initial.q")
        self.qd0 = _arr(params, "initial.qd")
        self.t_final = float(params["t_final"])
        g = {k: np.broadcast_to(np.asarray(v, dtype=np.float64)[0], (n,)) for k, v in gains.items()}
        self.kp, self.kd1, self.kd2 = g["kp"], g["kd1"], g["kd2"]
        self.k, self.ki, self.a1, self.a2 = g["k"], g["ki"], g["a1"], g["a2"]
        self.gamma = g["gamma"]
        self.nominal = [self.model.inertias[j].copy() for j in self.jid]

    def _apply_events(self, upto: int, dt: float) -> None:
        """The plant after every event whose step is <= ``upto`` (cumulative
        masses as point masses at each body's centre of mass, friction set)."""
        delta = np.zeros(self.n)
        viscous, coulomb = self.viscous_nominal, self.coulomb_nominal
        for e in np.argsort(self.ev_time, kind="stable"):
            if round(self.ev_time[e] / dt) <= upto:
                delta = delta + self.ev_mass[e]
                viscous, coulomb = self.ev_visc[e], self.ev_coul[e]
        for i, j in enumerate(self.jid):
            base = self.nominal[i]
            self.model.inertias[j] = pin.Inertia(base.mass + delta[i], base.lever, base.inertia)
        self.viscous, self.coulomb = viscous, coulomb

    def reference(self, t: float) -> tuple[F64, F64, F64]:
        arg = self.r_w * t + self.r_ph
        s, c = np.sin(arg), np.cos(arg)
        q = self.r_off + (self.r_amp * s).sum(axis=1)
        qd = (self.r_amp * self.r_w * c).sum(axis=1)
        qdd = -(self.r_amp * self.r_w**2 * s).sum(axis=1)
        return q, qd, qdd

    def disturbance(self, t: float, active: F64) -> F64:
        s = self.d_scale * np.sin(self.d_w * t + self.d_ph) * active
        out: F64 = s @ self.d_amp
        return out

    def f(self, x: F64, r: tuple[F64, F64, F64], tau_d: F64) -> F64:
        """``dx/dt`` of ``x = [q, qd, u_f, int s, iae]``."""
        n = self.n
        q, qd, u_f, xi = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n : 4 * n]
        u_app = np.clip(u_f, -self.u_max, self.u_max)
        tau = (
            self.per_volt * u_app
            - self.viscous * qd
            - self.coulomb * np.sign(qd)
            - self.damping * qd
            - tau_d
        )
        pq, pv, pt = np.empty(n), np.empty(n), np.empty(n)
        pq[self.iv], pv[self.iv], pt[self.iv] = q, qd, tau
        qdd = np.asarray(pin.aba(self.model, self.data, pq, pv, pt))[self.iv]
        e, de, dde = r[0] - q, r[1] - qd, r[2] - qdd
        s = self.a1 * e + self.a2 * de + dde  # eq 25
        u = self.kp * e + self.kd1 * de + self.kd2 * dde + self.ki * xi + self.k * np.sign(s)
        return np.concatenate([qd, qdd, self.gamma * (u - u_f), s, np.abs(e)])

    def run(self, dt: float) -> F64:
        """One run at step ``dt``; returns the IAE per joint."""
        n = self.n
        self.viscous_nominal, self.coulomb_nominal = self.viscous.copy(), self.coulomb.copy()
        x = np.concatenate([self.q0, self.qd0, np.zeros(3 * n)])
        steps = round(self.t_final / dt)
        on_step = np.round(self.d_on / dt)
        ev_steps = sorted(round(t / dt) for t in self.ev_time)
        self._apply_events(0, dt)
        for k in range(steps):
            if k in ev_steps:
                self._apply_events(k, dt)
            t = k * dt
            active = (k >= on_step).astype(np.float64)
            r0, r1, r2 = self.reference(t), self.reference(t + 0.5 * dt), self.reference(t + dt)
            d0, d1, d2 = (self.disturbance(tt, active) for tt in (t, t + 0.5 * dt, t + dt))
            k1 = self.f(x, r0, d0)
            k2 = self.f(x + 0.5 * dt * k1, r1, d1)
            k3 = self.f(x + 0.5 * dt * k2, r1, d1)
            k4 = self.f(x + dt * k3, r2, d2)
            x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self._apply_events(-1, dt)  # back to the nominal body inertias
        iae: F64 = x[4 * n :]
        return iae


@dataclass
class Row:
    """One robot's line of the table."""

    robot: str
    dof: int
    dt: float
    steps: int
    pidsmc_ns: float
    batch_ns: float
    pin_ns: float
    iae_pidsmc: F64
    iae_pin: F64

    @property
    def rel(self) -> float:
        return float(np.max(np.abs(self.iae_pidsmc - self.iae_pin) / np.abs(self.iae_pidsmc)))


def _setup(name: str, t_final: float) -> tuple[Any, RobotModel, dict[str, Any]]:
    """The pidsmc scenario, the rigid body and the parameters Pinocchio runs."""
    if name == "scara":
        sc: Any = pidsmc.paper_scenario().with_params({"events.count": 0, "t_final": t_final})
        return sc, robots.get("scara"), sc.params()
    arm = scenarios.standard(robot=name)
    assert isinstance(arm, ArmScenario)
    arm = arm.with_params({"t_final": t_final})
    return arm, arm.robot, arm.params()


def bench(name: str, t_final: float, repeats: int) -> Row:
    """Time and check one robot."""
    sc, model, params = _setup(name, t_final)
    bound = pidsmc.max_stable_dt(sc, "pid_smc")
    dt = grid_dt(sc, min(DT_CEILING, bound))
    assert dt is not None, name
    steps = round(t_final / dt)
    times = []
    r = None
    for _ in range(repeats):
        start = time.process_time()
        r = pidsmc.simulate(sc, "pid_smc", dt=dt)
        times.append(time.process_time() - start)
    assert r is not None and r.status == "ok", (name, r)
    m0 = float(np.asarray(params["robot.mass"], dtype=np.float64)[0])
    col = (m0 * (1.0 + 0.001 * np.arange(BATCH))).tolist()
    batch_times = []
    for _ in range(repeats):
        start = time.process_time()
        out = _core.run_batch(sc, "pid_smc", ["robot.mass[0]"], [col], dt=dt, n_threads=1)
        batch_times.append(time.process_time() - start)
        assert all(st == "ok" for st in out["status"]), (name, out["status"])
    loop = PinocchioLoop(model, params, pidsmc.PidSmc().params())
    start = time.process_time()
    iae_pin = loop.run(dt)
    pin_time = time.process_time() - start
    return Row(
        name,
        model.dof,
        dt,
        steps,
        statistics.median(times) / steps * 1e9,
        statistics.median(batch_times) / (steps * BATCH) * 1e9,
        pin_time / steps * 1e9,
        np.asarray(r.iae, dtype=np.float64),
        iae_pin,
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the markdown table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--quick", action="store_true", help="0.5 s runs, one repeat")
    p.add_argument("--t-final", type=float, default=None, help="horizon, s (default 10)")
    args = p.parse_args(argv)
    t_final = args.t_final if args.t_final is not None else (0.5 if args.quick else 10.0)
    repeats = 1 if args.quick else 3
    rows = []
    for name in ROBOTS:
        row = bench(name, t_final, repeats)
        print(
            f"{name}: IAE pidsmc {np.array2string(row.iae_pidsmc, precision=10)}\n"
            f"{' ' * len(name)}  IAE pinocchio {np.array2string(row.iae_pin, precision=10)}"
            f"  (max rel. difference {row.rel:.2e})",
            file=sys.stderr,
        )
        assert row.rel < IAE_RTOL, f"{name}: IAE disagree by {row.rel:.2e} (> {IAE_RTOL:g})"
        rows.append(row)
    print(
        f"\nPID-SMC closed loop, one run of t_final = {t_final:g} s, CPU time; "
        f"pidsmc {pidsmc.__version__}, "
        f"pinocchio {pin.__version__}, numpy {np.__version__}, Python "
        f"{platform.python_version()}, {platform.machine()}\n"
    )
    print(
        f"| robot | dof | dt (s) | steps | pidsmc ns/step | pidsmc batch of {BATCH}, 1 thread, "
        "ns/sim-step | pinocchio-python ns/step | ratio (one run) | IAE max rel. diff. |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r.robot} | {r.dof} | {r.dt:g} | {r.steps} | {r.pidsmc_ns:.0f} | "
            f"{r.batch_ns:.0f} | {r.pin_ns:.0f} | {r.pin_ns / r.pidsmc_ns:.0f} | {r.rel:.1e} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

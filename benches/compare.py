"""pidsmc against numpy, numba and scipy on the PID-SMC standard test.

Run from the repository root, in the project venv::

    python benches/compare.py            # full: 10 s runs at dt = 1e-4
    python benches/compare.py --quick    # 1 s runs, fewer repeats (CI)

In one process and one run it measures nanoseconds per (simulation x RK4
step) and simulations per second for:

* pidsmc: one ``pidsmc.simulate`` call, and ``pidsmc._core.run_batch`` of
  B = 64 and 1024 samples (``--quick``: 64 and 256) on 1 thread and on all
  cores;
* the same closed loop written here, independently of the library, from
  ``docs/model.md``: (a) a batched numpy RK4, vectorised across B samples;
  (b) a numba ``@njit`` RK4 with ``prange`` over samples (no allocation in the
  step loop, closed-form 2x2 + 1 solve of the block-diagonal inertia), if
  numba is installed; (c) one scipy ``solve_ivp`` run (adaptive RK45);
  (d) the strongest baselines of ``strong_baselines.py`` (numba with the
  shared signal table, with and without fastmath; JAX vmap + fori_loop).

Every sample b has ``robot.mass[0] = masses[b]`` (B = 1: the nominal 1 kg,
i.e. the standard test itself), in every implementation. Before the time of
a fixed-step baseline is reported, its IAE must agree with pidsmc's at the
same dt and masses to 1e-9 relative; solve_ivp is adaptive and can only
agree to its tolerance, so its difference is reported, not asserted.

Times are medians over at least 3 runs (scipy: 1 run); numba's JIT compile
time is reported separately. The table is printed and written, with the
machine, versions and git commit, to ``benches/results.json``. Outside a git
checkout, set ``PIDSMC_BENCH_COMMIT`` to say which code was measured.
"""

from __future__ import annotations

import argparse
import functools
import gc
import importlib
import itertools
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy
from scipy.integrate import solve_ivp

import pidsmc
from pidsmc import _core

F64 = npt.NDArray[np.float64]

numba: Any
try:
    numba = importlib.import_module("numba")
    prange: Any = numba.prange
except ImportError:  # the benchmark runs without it and says so
    numba = None
    prange = range

DT = 1e-4
AGREEMENT = 1e-9  # relative IAE agreement required of a fixed-step baseline

# ---------------------------------------------------------------------------
# The model, from docs/model.md (sections 3-10), PID-SMC standard test.
# State x (18 components): q (0:3), qd (3:6), u_f (6:9), z = int S (9:12),
# IAE (12:15), ISV (15:18). Parameters equal on every joint are scalars.
# ---------------------------------------------------------------------------

# Robot (section 3, consistent variant): masses, lengths, D33 coefficient,
# viscous v and Coulomb p friction.
MASS = (1.0, 0.8, 0.5)
L1, L2, L3 = 1.0, 1.0, 1.0
D33_COEFF = 1.0 / 3.0
VISCOUS, COULOMB = 0.2, 12.0
# Actuator (section 4): Jm, Dm, N, Kt; reflected N^2 Jm, N^2 Dm and N Kt.
JM = (0.67e-4, 0.42e-4, 0.67e-4)
DM = (0.21, 0.15, 0.21)
GEAR = (9.0, 8.0, 1.0)
KT = (19.0 / 40.0, 19.0 / 80.0, 19.0 / 80.0)
NJ1, NJ2, NJ3 = (GEAR[i] * GEAR[i] * JM[i] for i in range(3))
ND1, ND2, ND3 = (GEAR[i] * GEAR[i] * DM[i] for i in range(3))
NK1, NK2, NK3 = (GEAR[i] * KT[i] for i in range(3))
# PID-SMC, Table 1 (section 6.1), gamma = 20 rad/s (section 5).
KP, KD1, KD2, K_SW, KI, A1, A2, GAMMA = 50.0, 50.0, 10.0, 50.0, 100.0, 5.0, 5.0, 20.0
# Reference (section 7): q_d,j = offset_j + sum_k a_jk sin(w_jk t + phi_jk).
HALF_PI = np.pi / 2
TR_OFFSET = np.array([0.3, 0.4, 0.1])
TR_AMP = np.array([[0.1, 0.3, 0.2], [0.1, 0.3, 0.2], [0.1, 0.2, 0.3]])
TR_OMEGA = np.array([[1.0, 2.0, 3.0], [1.0, 3.0, 4.0], [1.0, 2.0, 3.0]])
TR_PHASE = np.array([[0.0, 0.0, 0.0], [HALF_PI, HALF_PI, HALF_PI], [0.0, HALF_PI, 0.0]])
# Disturbance (section 8): term k, amplitude a_k on every joint, switched on
# at t_on[k], applied from the start time of each step.
DIST_T_ON = np.array([0.0, 1.5, 2.0])
DIST_AMP = np.array([3.0, 5.0, 4.0])
DIST_OMEGA = np.array([1.0, 3.0, 5.0])
# The event at 3 s: masses + 0.5 kg, v = 0.4, p = 1.3 (from that step on).
EVENT_TIME, EVENT_MASS_DELTA, EVENT_VISCOUS, EVENT_COULOMB = 3.0, 0.5, 0.4, 1.3


def check_constants(sc: _core.Scenario) -> None:
    """Fail if the library's defaults are not the model written above."""
    p = sc.params()
    expect: dict[str, Any] = {
        "robot.mass": MASS,
        "robot.length": (L1, L2, L3),
        "robot.d33_coeff": D33_COEFF,
        "robot.viscous": (VISCOUS,) * 3,
        "robot.coulomb": (COULOMB,) * 3,
        "actuator.jm": JM,
        "actuator.dm": DM,
        "actuator.gear": GEAR,
        "actuator.kt": KT,
        "trajectory.offset": TR_OFFSET,
        "trajectory.amplitude": TR_AMP,
        "trajectory.omega": TR_OMEGA,
        "trajectory.phase": TR_PHASE,
        "disturbance.scale": 1.0,
        "disturbance.t_on": DIST_T_ON,
        "disturbance.amplitude": np.repeat(DIST_AMP[:, None], 3, axis=1),
        "disturbance.omega": DIST_OMEGA,
        "disturbance.phase": (0.0,) * 3,
        "events.time": (EVENT_TIME,),
        "events.mass_delta": ((EVENT_MASS_DELTA,) * 3,),
        "events.viscous": ((EVENT_VISCOUS,) * 3,),
        "events.coulomb": ((EVENT_COULOMB,) * 3,),
        "initial.q": (0.0,) * 3,
        "initial.qd": (0.0,) * 3,
    }
    for path, want in expect.items():
        got = np.asarray(p[path], dtype=float)
        if got.shape != np.shape(want) or not np.array_equal(got, np.asarray(want)):
            raise SystemExit(f"library default {path} = {got} differs from the benchmark's {want}")
    if p["robot.variant"] != "consistent":
        raise SystemExit(f"library default robot.variant = {p['robot.variant']}")
    gains = pidsmc.PidSmc().params()
    for name, want_gain in [
        ("kp", KP),
        ("kd1", KD1),
        ("kd2", KD2),
        ("k", K_SW),
        ("ki", KI),
        ("a1", A1),
        ("a2", A2),
        ("gamma", GAMMA),
    ]:
        if not np.array_equal(np.asarray(gains[name], dtype=float), [want_gain] * 3):
            raise SystemExit(f"library default PidSmc {name} = {gains[name]} differs")


def derivative(
    x: Any, out: Any, ref: Any, tau: Any, m1: Any, m2: Any, m3: Any, v: float, p: float
) -> None:
    """Closed-loop right-hand side, written once for every baseline.

    ``x[i]`` and ``out[i]`` are scalars (numba, scipy: one sample) or rows of
    B samples (numpy), as are the masses; ``ref`` holds ``q_d, qd_d, qdd_d``
    (9 values) and ``tau`` the disturbance torque at the stage time.
    Sections 3-6 of docs/model.md: the torque-side plant
    ``(M + N^2 Jm) qdd = N Kt u_f - C qd - F(qd) - N^2 Dm qd - tau_d``,
    solved in closed form (joints 1-2 are a 2x2 block, joint 3 is decoupled),
    then the law, with ``dde`` from the true ``qdd``.
    """
    s2 = np.sin(x[1])
    c2 = np.cos(x[1])
    qd1, qd2, qd3 = x[3], x[4], x[5]
    d11 = (
        L1 * L1 * m1 / 3.0
        + (L1 * L1 + L1 * L2 * c2 + L2 * L2 / 3.0) * m2
        + (L1 * L1 + 2.0 * L1 * L2 * c2 + L2 * L2) * m3
        + NJ1
    )
    d12 = -(0.5 * L1 * L2 * c2 + L2 * L2 / 3.0) * m2 - (L1 * L2 * c2 + L2 * L2) * m3
    d22 = L2 * L2 * m2 / 3.0 + L2 * L2 * m3 + NJ2
    d33 = D33_COEFF * m3 * L3 * L3 + NJ3
    # Christoffel C of M: h = dD11/dq2, C11 = h/2 qd2, C12 = h/2 (qd1 - qd2), C21 = -h/2 qd1.
    h = -(m2 + 2.0 * m3) * L1 * L2 * s2
    cqd1 = 0.5 * h * qd2 * qd1 + 0.5 * h * (qd1 - qd2) * qd2
    cqd2 = -0.5 * h * qd1 * qd1
    r1 = NK1 * x[6] - (cqd1 + (v * qd1 + p * np.sign(qd1)) + ND1 * qd1) - tau[0]
    r2 = NK2 * x[7] - (cqd2 + (v * qd2 + p * np.sign(qd2)) + ND2 * qd2) - tau[1]
    r3 = NK3 * x[8] - ((v * qd3 + p * np.sign(qd3)) + ND3 * qd3) - tau[2]
    det = d11 * d22 - d12 * d12
    qdd = ((d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det, r3 / d33)
    for i in range(3):
        e = ref[i] - x[i]
        de = ref[3 + i] - x[3 + i]
        dde = ref[6 + i] - qdd[i]
        s = A1 * e + A2 * de + dde  # eq 25
        u = KP * e + KD1 * de + KD2 * dde + KI * x[9 + i] + K_SW * np.sign(s)  # eqs 27-28
        out[i] = x[3 + i]
        out[3 + i] = qdd[i]
        out[6 + i] = GAMMA * (u - x[6 + i])  # eq 13
        out[9 + i] = s
        out[12 + i] = np.abs(e)  # eq 62
        out[15 + i] = x[6 + i] * x[6 + i]  # eq 63, u_app = u_f


def reference(t: float, ref: Any) -> None:
    """``q_d, qd_d, qdd_d`` at ``t`` into ``ref`` (9 values), term by term."""
    for j in range(3):
        q = TR_OFFSET[j]
        qd = 0.0
        qdd = 0.0
        for k in range(3):
            a = TR_AMP[j, k]
            w = TR_OMEGA[j, k]
            s = np.sin(w * t + TR_PHASE[j, k])
            c = np.cos(w * t + TR_PHASE[j, k])
            q += a * s
            qd += a * w * c
            qdd -= a * w * w * s
        ref[j] = q
        ref[3 + j] = qd
        ref[6 + j] = qdd


def disturbance(t: float, n_active: int, tau: Any) -> None:
    """Torque of the first ``n_active`` terms at ``t`` into ``tau`` (3 joints)."""
    d = 0.0
    for k in range(n_active):
        d += DIST_AMP[k] * np.sin(DIST_OMEGA[k] * t)
    tau[0] = d
    tau[1] = d
    tau[2] = d


def schedule(n_steps: int, dt: float) -> tuple[npt.NDArray[np.int64], int]:
    """Step indices where disturbance terms switch on, and the event step."""
    on = np.rint(DIST_T_ON / dt).astype(np.int64)
    return on, round(EVENT_TIME / dt)


# --- (a) batched numpy ------------------------------------------------------


def time_signals(n_steps: int, dt: float) -> tuple[F64, F64]:
    """Reference and disturbance at every stage time, vectorised over time.

    They depend on time only, so the batched numpy RK4 computes them once,
    before the step loop, for the 2 N + 1 stage times ``j dt / 2``. Returns
    ``ref`` (2N + 1, 9) and ``tau`` (N, 3 stages, 1): the disturbance of the
    stages at ``t_n``, ``t_n + dt/2`` and ``t_n + dt`` of step n, with the
    terms switched on at the step's start (the same on every joint).
    """
    t = np.arange(2 * n_steps + 1) * (0.5 * dt)
    arg = TR_OMEGA[None] * t[:, None, None] + TR_PHASE[None]
    s = np.sin(arg)
    aw = TR_AMP * TR_OMEGA
    ref = np.empty((t.size, 9))
    ref[:, 0:3] = TR_OFFSET + (TR_AMP * s).sum(axis=2)
    ref[:, 3:6] = (aw * np.cos(arg)).sum(axis=2)
    ref[:, 6:9] = -(aw * TR_OMEGA * s).sum(axis=2)
    on, _ = schedule(n_steps, dt)
    active = np.arange(n_steps)[:, None] >= on[None, :]  # (N, K)
    tau = np.empty((n_steps, 3))
    for stage, offset in enumerate((0, 1, 2)):
        ts = t[2 * np.arange(n_steps) + offset]
        terms = DIST_AMP * np.sin(DIST_OMEGA * ts[:, None])
        tau[:, stage] = np.where(active, terms, 0.0).sum(axis=1)
    return ref, tau


def numpy_derivative(x: F64, out: F64, ref: F64, tau: float, coef: Any, p: float) -> None:
    """Closed-loop right-hand side, vectorised over joints and samples.

    ``x`` and ``out`` are (18, B); ``coef`` are the inertia and damping
    coefficients of the plant phase (:func:`phase_coefficients`).
    """
    a0, a1, b0, b1, d22, d33, hc, damping = coef
    s2 = np.sin(x[1])
    c2 = np.cos(x[1])
    qd = x[3:6]
    d11 = a0 + a1 * c2
    d12 = b0 + b1 * c2
    h = hc * s2
    # Torque balance: N Kt u_f - C qd - (v + N^2 Dm) qd - p sgn(qd) - tau_d.
    r = NK_VEC * x[6:9] - damping * qd - p * np.sign(qd) - tau
    r[0] -= 0.5 * h * qd[1] * qd[0] + 0.5 * h * (qd[0] - qd[1]) * qd[1]
    r[1] += 0.5 * h * qd[0] * qd[0]
    det = d11 * d22 - d12 * d12
    qdd = out[3:6]
    qdd[0] = (d22 * r[0] - d12 * r[1]) / det
    qdd[1] = (d11 * r[1] - d12 * r[0]) / det
    qdd[2] = r[2] / d33
    e = ref[0:3, None] - x[0:3]
    de = ref[3:6, None] - qd
    dde = ref[6:9, None] - qdd
    s = A1 * e + A2 * de + dde
    u = KP * e + KD1 * de + KD2 * dde + KI * x[9:12] + K_SW * np.sign(s)
    out[0:3] = qd
    out[6:9] = GAMMA * (u - x[6:9])
    out[9:12] = s
    out[12:15] = np.abs(e)
    out[15:18] = x[6:9] * x[6:9]


def phase_coefficients(m1: Any, m2: Any, m3: Any, v: float) -> tuple[Any, ...]:
    """``D11 = a0 + a1 cos q2``, ``D12 = b0 + b1 cos q2``, ``D22``, ``D33`` (rotors
    included), ``h = hc sin q2`` and the damping ``v + N^2 Dm`` (3, 1)."""
    a0 = L1 * L1 * m1 / 3.0 + (L1 * L1 + L2 * L2 / 3.0) * m2 + (L1 * L1 + L2 * L2) * m3 + NJ1
    a1 = L1 * L2 * m2 + 2.0 * L1 * L2 * m3
    b0 = -(L2 * L2 / 3.0) * m2 - L2 * L2 * m3
    b1 = -0.5 * L1 * L2 * m2 - L1 * L2 * m3
    d22 = L2 * L2 * m2 / 3.0 + L2 * L2 * m3 + NJ2
    d33 = D33_COEFF * m3 * L3 * L3 + NJ3
    hc = -(m2 + 2.0 * m3) * L1 * L2
    damping = np.array([[v + ND1], [v + ND2], [v + ND3]])
    return a0, a1, b0, b1, d22, d33, hc, damping


NK_VEC = np.array([[NK1], [NK2], [NK3]])


def numpy_batch(masses: F64, t_final: float, dt: float = DT) -> F64:
    """RK4 of B samples at once, every state component a row of B; returns IAE (B, 3)."""
    b = masses.shape[0]
    n_steps = round(t_final / dt)
    _, event = schedule(n_steps, dt)
    ref, tau = time_signals(n_steps, dt)
    x = np.zeros((18, b))
    ks = [np.empty((18, b)) for _ in range(4)]
    pre = phase_coefficients(masses, MASS[1], MASS[2], VISCOUS)
    dm = EVENT_MASS_DELTA
    post = phase_coefficients(masses + dm, MASS[1] + dm, MASS[2] + dm, EVENT_VISCOUS)
    half = 0.5 * dt
    for n in range(n_steps):
        coef, p = (post, EVENT_COULOMB) if n >= event else (pre, COULOMB)
        numpy_derivative(x, ks[0], ref[2 * n], tau[n, 0], coef, p)
        numpy_derivative(x + ks[0] * half, ks[1], ref[2 * n + 1], tau[n, 1], coef, p)
        numpy_derivative(x + ks[1] * half, ks[2], ref[2 * n + 1], tau[n, 1], coef, p)
        numpy_derivative(x + ks[2] * dt, ks[3], ref[2 * n + 2], tau[n, 2], coef, p)
        x = x + (ks[0] + ks[1] * 2.0 + ks[2] * 2.0 + ks[3]) * (dt / 6.0)
    return np.ascontiguousarray(x[12:15].T)


# --- (b) numba ----------------------------------------------------------------


def _numba_kernel() -> Callable[..., F64]:
    """Compile (lazily) the numba kernel: prange over samples, scalar RK4 inside.

    With ``shared`` false each sample evaluates the reference and the
    disturbance at each of its stages (what pidsmc's core does per sample);
    with ``shared`` true it reads them from the tables of
    :func:`time_signals`, computed once for the whole batch.
    """
    njit = numba.njit
    rhs = njit(inline="always")(derivative)
    ref_fn = njit(inline="always")(reference)
    dist_fn = njit(inline="always")(disturbance)

    def kernel(
        masses: F64,
        n_steps: int,
        dt: float,
        on: Any,
        event: int,
        shared: bool,
        ref_table: F64,
        tau_table: F64,
    ) -> F64:
        b = masses.shape[0]
        iae = np.empty((b, 3))
        for i in prange(b):
            # Per-sample work arrays, allocated once, outside the step loop.
            x = np.zeros(18)
            xs = np.empty(18)
            k = np.empty((4, 18))
            ref = np.empty(9)
            tau = np.empty(3)
            for n in range(n_steps):
                t = n * dt
                n_active = 0
                for j in range(on.shape[0]):
                    if n >= on[j]:
                        n_active += 1
                if n >= event:
                    m1 = masses[i] + EVENT_MASS_DELTA
                    m2 = MASS[1] + EVENT_MASS_DELTA
                    m3 = MASS[2] + EVENT_MASS_DELTA
                    v = EVENT_VISCOUS
                    p = EVENT_COULOMB
                else:
                    m1 = masses[i]
                    m2 = MASS[1]
                    m3 = MASS[2]
                    v = VISCOUS
                    p = COULOMB
                for stage in range(4):
                    if stage == 0:
                        ts = t
                        for c in range(18):
                            xs[c] = x[c]
                    else:
                        h = dt if stage == 3 else 0.5 * dt
                        ts = t + h
                        for c in range(18):
                            xs[c] = x[c] + k[stage - 1, c] * h
                    if shared:
                        half = (stage + 1) // 2  # stage times t, t + dt/2, t + dt/2, t + dt
                        for c in range(9):
                            ref[c] = ref_table[2 * n + half, c]
                        for c in range(3):
                            tau[c] = tau_table[n, half]
                    else:
                        ref_fn(ts, ref)
                        dist_fn(ts, n_active, tau)
                    rhs(xs, k[stage], ref, tau, m1, m2, m3, v, p)
                for c in range(18):
                    x[c] = x[c] + (k[0, c] + k[1, c] * 2.0 + k[2, c] * 2.0 + k[3, c]) * (dt / 6.0)
            for j in range(3):
                iae[i, j] = x[12 + j]
        return iae

    compiled: Callable[..., F64] = njit(parallel=True)(kernel)
    return compiled


def numba_batch(
    kernel: Callable[..., F64], masses: F64, t_final: float, shared: bool, dt: float = DT
) -> F64:
    n_steps = round(t_final / dt)
    on, event = schedule(n_steps, dt)
    if shared:
        ref, tau = time_signals(n_steps, dt)
    else:
        ref, tau = np.empty((1, 9)), np.empty((1, 3))
    return kernel(masses, n_steps, dt, on, event, shared, ref, tau)


# --- (c) scipy solve_ivp ------------------------------------------------------


def scipy_run(mass0: float, t_final: float, rtol: float, atol: float) -> tuple[F64, int, int]:
    """Adaptive RK45, restarted at every discontinuity (switches, event).

    Returns IAE (3,), the number of right-hand-side evaluations and of
    accepted steps.
    """
    x = np.zeros(18)
    ref = np.empty(9)
    tau = np.empty(3)
    breaks = sorted({0.0, *DIST_T_ON.tolist(), EVENT_TIME, t_final})
    breaks = [b for b in breaks if b <= t_final]
    nfev = 0
    n_steps = 0
    for t0, t1 in itertools.pairwise(breaks):
        n_active = int(np.count_nonzero(DIST_T_ON <= t0))
        post = t0 >= EVENT_TIME
        dm = EVENT_MASS_DELTA if post else 0.0
        m1, m2, m3 = mass0 + dm, MASS[1] + dm, MASS[2] + dm
        v, p = (EVENT_VISCOUS, EVENT_COULOMB) if post else (VISCOUS, COULOMB)

        def fun(t: float, y: F64, n_active: int, m: tuple[float, ...], v: float, p: float) -> F64:
            out = np.empty(18)
            reference(t, ref)
            disturbance(t, n_active, tau)
            derivative(y.tolist(), out, ref, tau, m[0], m[1], m[2], v, p)
            return out

        sol = solve_ivp(
            fun,
            (t0, t1),
            x,
            method="RK45",
            rtol=rtol,
            atol=atol,
            args=(n_active, (m1, m2, m3), v, p),
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
        x = sol.y[:, -1]
        nfev += int(sol.nfev)
        n_steps += sol.t.size - 1
    return x[12:15].copy(), nfev, n_steps


# --- measurement --------------------------------------------------------------


def cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) jiffies of all CPUs from /proc/stat, if readable."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]
    except OSError:
        return None
    ticks = [int(f) for f in fields]
    return (ticks[7] if len(ticks) > 7 else 0), sum(ticks)


@dataclass
class Case:
    """One configuration to time: ``run`` returns the IAE (B, 3) of its samples.

    Cases are timed round-robin (one run of each case per round), so a
    drifting machine (a shared VM) affects every implementation alike.
    """

    name: str
    batch: int
    threads: int | str
    t_final: float
    run: Callable[[], F64]
    runs: int = 3
    fixed_step: bool = True
    #: False for pidsmc's own rows of other laws: nothing to compare them with
    compared: bool = True
    before: Callable[[], None] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    steal: int = 0
    ticks: int = 0
    iae: F64 | None = None

    def measure(self) -> None:
        if self.before is not None:
            self.before()
        gc.collect()
        before = cpu_ticks()
        c0 = time.process_time()
        t0 = time.perf_counter()
        self.iae = self.run()
        self.wall.append(time.perf_counter() - t0)
        self.cpu.append(time.process_time() - c0)
        after = cpu_ticks()
        if before is not None and after is not None:
            self.steal += after[0] - before[0]
            self.ticks += after[1] - before[1]

    @property
    def steal_fraction(self) -> float | None:
        return self.steal / self.ticks if self.ticks > 0 else None


def machine() -> dict[str, Any]:
    cpuinfo: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if not key.strip():
                break  # end of the first processor's block
            cpuinfo.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    model = cpuinfo.get("model name", "unknown")
    flags = set(cpuinfo.get("flags", "").split())

    def run(*cmd: str) -> str:
        try:
            return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    root = Path(__file__).resolve().parent.parent
    status = run("git", "-C", str(root), "status", "--porcelain")
    return {
        "nproc": run("nproc"),
        "cpu_model": model,
        "cpu_family_model": f"{cpuinfo.get('cpu family', '?')}/{cpuinfo.get('model', '?')}",
        "cpu_mhz": cpuinfo.get("cpu MHz"),
        "simd": sorted(flags & {"sse4_2", "avx", "avx2", "fma", "avx512f"}),
        "hypervisor": "hypervisor" in flags,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__ if numba is not None else None,
        "pidsmc": pidsmc.__version__,
        "git_commit": os.environ.get("PIDSMC_BENCH_COMMIT")
        or run("git", "-C", str(root), "rev-parse", "--short", "HEAD"),
        "git_uncommitted_changes": (
            None if "PIDSMC_BENCH_COMMIT" in os.environ else status not in ("", "unknown")
        ),
        "load_average_at_start": os.getloadavg(),
    }


class Bench:
    """Collects rows; each is checked against pidsmc before its time is kept."""

    def __init__(self, sc: _core.Scenario) -> None:
        self.base = sc
        self.rows: list[dict[str, Any]] = []
        self.failures: list[str] = []
        self._pidsmc_iae: dict[tuple[int, float], F64] = {}

    def masses(self, b: int) -> F64:
        if b == 1:
            return np.array([MASS[0]])
        return np.linspace(0.8, 1.2, b)

    def scenario(self, t_final: float) -> _core.Scenario:
        return self.base.with_params({"t_final": t_final})

    def pidsmc_iae(self, b: int, t_final: float) -> F64:
        """pidsmc's IAE (B, 3) for the same masses, horizon and dt."""
        key = (b, t_final)
        if key not in self._pidsmc_iae:
            out = _core.run_batch(
                self.scenario(t_final), "pid_smc", ["robot.mass[0]"], [self.masses(b)], DT
            )
            assert all(s == "ok" for s in out["status"]), out["status"]
            self._pidsmc_iae[key] = np.asarray(out["iae"])
        return self._pidsmc_iae[key]

    def add(self, case: Case) -> dict[str, Any]:
        b, t_final = case.batch, case.t_final
        n_steps = round(t_final / DT)
        rel = None
        if case.iae is not None and case.compared:
            want = self.pidsmc_iae(b, t_final)
            got = np.asarray(case.iae).reshape(want.shape)
            rel = float(np.max(np.abs(got - want) / np.abs(want)))
        agrees = rel is not None and rel <= AGREEMENT
        med = statistics.median(case.wall)
        cpu_med = statistics.median(case.cpu)
        row: dict[str, Any] = {
            "implementation": case.name,
            "batch": b,
            "threads": case.threads,
            "t_final_s": t_final,
            "dt_s": DT,
            "steps": n_steps,
            "runs": len(case.wall),
            "times_s": case.wall,
            "cpu_times_s": case.cpu,
            "steal_fraction": case.steal_fraction,
            "iae_max_rel_diff": rel,
            "agrees_1e-9": agrees if case.fixed_step and case.compared else None,
            **case.extra,
        }
        if case.fixed_step and case.compared and not agrees:
            self.failures.append(
                f"{case.name} B={b}: IAE differs from pidsmc by {rel} (> {AGREEMENT})"
            )
            row.update(
                median_s=None, ns_per_sim_step=None, sims_per_s=None, cpu_ns_per_sim_step=None
            )
        else:
            # cpu_ns: process CPU time (all threads) per sim-step.
            row.update(
                median_s=med,
                ns_per_sim_step=med / (b * n_steps) * 1e9,
                sims_per_s=b / med,
                cpu_ns_per_sim_step=cpu_med / (b * n_steps) * 1e9,
            )
        self.rows.append(row)
        print(format_row(row), flush=True)
        return row


HEADER = (
    f"{'implementation':<26} {'B':>5} {'threads':>7} {'t_f':>5} {'runs':>4} "
    f"{'median s':>10} {'ns/sim-step':>12} {'sims/s':>10} {'IAE rel diff':>13} "
    f"{'cpu ns':>10} {'steal':>5}"
)


def format_row(r: dict[str, Any]) -> str:
    def num(v: float | None, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    rel = num(r["iae_max_rel_diff"], ".1e")
    if r["agrees_1e-9"] is False:
        rel += " FAIL"
    return (
        f"{r['implementation']:<26} {r['batch']:>5} {r['threads']!s:>7} {r['t_final_s']:>5g} "
        f"{r['runs']:>4} {num(r['median_s'], '.4f'):>10} {num(r['ns_per_sim_step'], '.1f'):>12} "
        f"{num(r['sims_per_s'], '.2f'):>10} {rel:>13} {num(r['cpu_ns_per_sim_step'], '.1f'):>10} "
        f"{num(r['steal_fraction'], '.2f'):>5}"
    )


def find(
    rows: list[dict[str, Any]], name: str, b: int, threads: int | str
) -> dict[str, Any] | None:
    for r in rows:
        if r["implementation"] == name and r["batch"] == b and r["threads"] == threads:
            return r
    return None


def targets(rows: list[dict[str, Any]], big: int, ncpu: int) -> list[dict[str, Any]]:
    """The issue's targets, from the measured rows (None where a row is missing)."""

    def ns(name: str, b: int, threads: int | str) -> float | None:
        r = find(rows, name, b, threads)
        return None if r is None else r["ns_per_sim_step"]

    def ratio(a: float | None, b: float | None) -> float | None:
        return None if a is None or b is None else a / b

    def target(text: str, measured: float | None, goal: float, at_most: bool = False) -> Any:
        met = None if measured is None else (measured <= goal if at_most else measured >= goal)
        return {"target": text, "measured": measured, "goal": goal, "met": met}

    one = ns("pidsmc batch", big, 1)
    shared = ("numba table, fastmath", "numba table", "numba prange, shared signals")
    best_numba = min((v for v in (ns(n, big, 1) for n in shared) if v is not None), default=None)
    rows_out = [
        target(f"pidsmc batch B={big}, 1 thread: ns per sim-step <= 50", one, 50.0, True),
        target(
            f"pidsmc batch vs the fastest numba with shared signals, B={big}, 1 thread (>= 5)",
            ratio(best_numba, one),
            5.0,
        ),
        target(
            f"pidsmc batch vs numba prange (per-sample signals), B={big}, 1 thread (>= 3)",
            ratio(ns("numba prange", big, 1), one),
            3.0,
        ),
        target(
            f"pidsmc batch B={big}: all {ncpu} cores vs 1 thread >= 1.8",
            ratio(one, ns("pidsmc batch", big, ncpu)),
            1.8,
        ),
        target(
            "pidsmc.simulate vs numpy batched B=1, per sim-step: >= 1000",
            ratio(ns("numpy batched", 1, 1), ns("pidsmc simulate", 1, 1)),
            1000.0,
        ),
    ]
    # The issue's share is of a 2 s batch: the validation's time (which
    # does not depend on the horizon) against itself plus the run alone of
    # a 2 s batch at the measured rate per sim-step.
    small = min(r["batch"] for r in rows if r["implementation"] == "pidsmc batch, no check")
    validate = find(rows, "pidsmc validate_batch", small, 1)
    run_ns = ns("pidsmc batch, no check", small, 1)
    share = None
    if validate is not None and validate["median_s"] is not None and run_ns is not None:
        run_2s = run_ns * 1e-9 * small * round(2.0 / DT)
        share = validate["median_s"] / (validate["median_s"] + run_2s)
    rows_out.append(
        target(
            f"step-size bound and validation, B={small}, 1 thread: share of a 2 s batch's time"
            " <= 0.02",
            share,
            0.02,
            True,
        )
    )
    for law in ("ctc", "smc", "iosmc"):
        rows_out.append(
            target(
                f"pidsmc batch {law} vs pid_smc, B={big}, 1 thread: cost ratio <= 2",
                ratio(ns(f"pidsmc batch {law}", big, 1), one),
                2.0,
                True,
            )
        )
    return rows_out


def markdown(result: dict[str, Any]) -> str:
    """The rows and targets of a results.json as Markdown tables (for docs/performance.md)."""

    def num(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    lines = [
        "| implementation | B | threads | t_f (s) | runs | median (s) | ns / sim-step "
        "| sims / s | CPU ns / sim-step | IAE max rel. diff | steal |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['implementation']} | {r['batch']} | {r['threads']} | {r['t_final_s']:g} "
            f"| {r['runs']} | {num(r['median_s'], '.4g')} | {num(r['ns_per_sim_step'], '.4g')} "
            f"| {num(r['sims_per_s'], '.4g')} | {num(r['cpu_ns_per_sim_step'], '.4g')} "
            f"| {num(r['iae_max_rel_diff'], '.1e')} | {num(r['steal_fraction'], '.2f')} |"
        )
    lines += ["", "| target | measured | goal | met |", "|---|---|---|---|"]
    for t in result["targets"]:
        met = {True: "yes", False: "**no**", None: "-"}[t["met"]]
        lines.append(f"| {t['target']} | {num(t['measured'], '.3g')} | {t['goal']:g} | {met} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1 s horizon, fewer repeats (CI)")
    ap.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).resolve().parent / "results.json",
        help="where to write the JSON results (default: benches/results.json)",
    )
    ap.add_argument(
        "--markdown",
        type=Path,
        metavar="RESULTS_JSON",
        help="print the tables of an existing results file as Markdown and exit",
    )
    args = ap.parse_args(argv)
    if args.markdown is not None:
        print(markdown(json.loads(args.markdown.read_text())))
        return 0
    quick: bool = args.quick
    # strong_baselines imports this module's model: give it this copy, not a second one.
    sys.modules.setdefault("compare", sys.modules[__name__])
    sb = importlib.import_module("strong_baselines")
    t_full = 1.0 if quick else 10.0
    # numpy beyond B = 1 is run on a shorter horizon (its cost per step does
    # not depend on the horizon); B = 1 is run on the full one.
    t_numpy_wide = 0.2 if quick else 1.0
    t_scipy = 0.002 if quick else 0.02
    repeats = 3 if quick else 5
    batches = (64, 256) if quick else (64, 1024)
    big = batches[-1]
    ncpu = os.cpu_count() or 1

    sc = pidsmc.paper_scenario()
    check_constants(sc)
    info = machine()
    print(
        f"machine: nproc {info['nproc']}, {info['cpu_model']}; python {info['python']}, "
        f"numpy {info['numpy']}, scipy {info['scipy']}, numba {info['numba']}; "
        f"pidsmc {info['pidsmc']} at {info['git_commit']}"
        f"{' (uncommitted changes)' if info['git_uncommitted_changes'] else ''}; "
        f"load {info['load_average_at_start'][0]:.2f}"
    )
    print(f"PID-SMC standard test, dt = {DT}, {'quick' if quick else 'full'} mode\n")
    bench = Bench(sc)
    notes: list[str] = []

    sc_full = bench.scenario(t_full)
    cases: list[Case] = []

    def pidsmc_single() -> F64:
        return np.asarray(pidsmc.simulate(sc_full, "pid_smc", dt=DT).iae)[None, :]

    def pidsmc_batch(m: F64, threads: int, validate: bool = True, law: str = "pid_smc") -> F64:
        # validate=False runs with neither the up-front validation nor the
        # per-sample step-size bound (check_stability would otherwise pay it
        # inside the run): the run alone, what the checks are a share of.
        out = _core.run_batch(
            sc_full,
            law,
            ["robot.mass[0]"],
            [m],
            DT,
            n_threads=threads,
            validate=validate,
            check_stability=validate,
        )
        return np.asarray(out["iae"])

    # A short untimed batch on the case's threads before each pidsmc case:
    # on this VM the first native call after the seconds of single-threaded
    # Python the numpy and scipy rows take ran up to 60 % slower (an idle
    # core waking), which fell on whichever case came first in a round.
    sc_warm = bench.scenario(0.05)

    def warm(threads: int) -> None:
        m = bench.masses(8)
        _core.run_batch(sc_warm, "pid_smc", ["robot.mass[0]"], [m], DT, n_threads=threads)

    def pidsmc_case(name: str, b: int, threads: int, run: Callable[[], F64], **kw: Any) -> Case:
        return Case(name, b, threads, t_full, run, before=functools.partial(warm, threads), **kw)

    # pidsmc: one simulation through the Python API; batches on 1 thread and
    # all cores (per-sample validation and step bound included, the default).
    cases.append(pidsmc_case("pidsmc simulate", 1, 1, pidsmc_single, runs=repeats))
    for b in batches:
        for threads in (1, ncpu):
            run = functools.partial(pidsmc_batch, bench.masses(b), threads)
            cases.append(pidsmc_case("pidsmc batch", b, threads, run))
    run = functools.partial(pidsmc_batch, bench.masses(batches[0]), 1, False)
    cases.append(pidsmc_case("pidsmc batch, no check", batches[0], 1, run))

    # The validation alone (values, the step grid and each sample's
    # step-size bound: what validate=True adds to a batch), in the same
    # rounds as the run alone, so the share below is of one minute's
    # machine; its time does not grow with the horizon.
    def pidsmc_validate(m: F64) -> F64:
        _core.validate_batch(sc_full, "pid_smc", ["robot.mass[0]"], [m], DT, n_threads=1)
        return np.zeros((len(m), 3))

    run = functools.partial(pidsmc_validate, bench.masses(batches[0]))
    cases.append(pidsmc_case("pidsmc validate_batch", batches[0], 1, run, compared=False))
    # The other laws, one thread (their cost per step against PID-SMC's).
    for law in ("ctc", "smc", "iosmc"):
        run = functools.partial(pidsmc_batch, bench.masses(big), 1, True, law)
        cases.append(pidsmc_case(f"pidsmc batch {law}", big, 1, run, compared=False))

    # (b) numba: compile once (timed apart), then per-sample and shared signals.
    compile_s = None
    extra_compile: dict[str, float] = {}
    if numba is None:
        notes.append("numba is not installed: its rows are skipped (pip install numba)")
        print("numba: not installed, skipped")
    else:
        t0 = time.perf_counter()
        kernel = _numba_kernel()
        numba_batch(kernel, np.array([1.0, 1.0]), DT, shared=False)
        compile_s = time.perf_counter() - t0
        print(f"numba JIT compile: {compile_s:.2f} s")
        variants = [("numba prange", False, b) for b in batches]
        variants.append(("numba prange, shared signals", True, big))
        for name, shared, b in variants:
            for threads in (1, ncpu):
                run = functools.partial(numba_batch, kernel, bench.masses(b), t_full, shared)
                before = functools.partial(numba.set_num_threads, threads)
                cases.append(Case(name, b, threads, t_full, run, before=before))

        # The strongest numba a user would write: the shared signal table,
        # precomputed phase coefficients, inlined tuple right-hand side, with
        # and without fastmath (strong_baselines.py).
        for fastmath in (False, True):
            name = "numba table, fastmath" if fastmath else "numba table"
            t0 = time.perf_counter()
            tk = sb.numba_table(fastmath)
            sb.numba_table_batch(tk, np.array([1.0, 1.0]), DT)
            extra_compile[name] = time.perf_counter() - t0
            for threads in (1, ncpu):
                run = functools.partial(sb.numba_table_batch, tk, bench.masses(big), t_full)
                before = functools.partial(numba.set_num_threads, threads)
                cases.append(Case(name, big, threads, t_full, run, before=before))

    # JAX: vmap + lax.fori_loop, jit on CPU (compiled per horizon: timed apart).
    if sb.jax is None:
        notes.append("jax is not installed: its rows are skipped (pip install jax)")
        print("jax: not installed, skipped")
    else:
        jk = sb.jax_kernel()
        for b in (batches[0], big):
            t0 = time.perf_counter()
            sb.jax_batch(jk, bench.masses(b), t_full)
            extra_compile[f"jax B={b}"] = time.perf_counter() - t0
            run = functools.partial(sb.jax_batch, jk, bench.masses(b), t_full)
            cases.append(Case("jax vmap fori_loop", b, "xla", t_full, run))

    # (a) numpy batched: B = 1 on the full horizon, wider batches shorter.
    for b, tf in [(1, t_full), (batches[0], t_numpy_wide), (big, t_numpy_wide)]:
        run = functools.partial(numpy_batch, bench.masses(b), tf)
        cases.append(Case("numpy batched", b, 1, tf, run))

    # (c) scipy, one run at its default tolerances, on a short horizon.
    rtol, atol = 1e-3, 1e-6
    scipy_case = Case("scipy solve_ivp RK45", 1, 1, t_scipy, lambda: np.empty(0), runs=1)

    def scipy_once() -> F64:
        iae, nfev, accepted = scipy_run(MASS[0], t_scipy, rtol, atol)
        scipy_case.extra.update(
            rtol=rtol, atol=atol, nfev=nfev, accepted_steps=accepted, mean_step_s=t_scipy / accepted
        )
        return iae[None, :]

    scipy_case.run = scipy_once
    scipy_case.fixed_step = False
    cases.append(scipy_case)

    rounds = max(c.runs for c in cases)
    start = time.perf_counter()
    for r in range(rounds):
        for c in cases:
            if r < c.runs:
                c.measure()
        print(f"round {r + 1}/{rounds} done at {time.perf_counter() - start:.0f} s", flush=True)
    if numba is not None:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    print()
    print(HEADER)
    for c in cases:
        bench.add(c)

    ex = scipy_case.extra
    notes.append(
        f"solve_ivp (RK45 at its default rtol = {rtol:g}, atol = {atol:g}, restarted at each "
        "disturbance switch and at the event) is adaptive: its IAE agrees with the fixed-step "
        "dt = 1e-4 solution only to about its tolerance, not to 1e-9. The sliding mode "
        f"(sgn(S) in the law) makes its steps collapse: {ex['accepted_steps']} accepted steps "
        f"and {ex['nfev']} evaluations for the first {t_scipy:g} s (mean step "
        f"{ex['mean_step_s']:.2e} s), so only this short horizon is run; its ns/sim-step "
        "counts fixed steps of dt = 1e-4 over the same horizon."
    )
    notes.append(
        "numpy beyond B = 1 runs a shorter horizon; its cost per step does not depend on it."
    )
    notes.append(
        "pidsmc batch rows include the per-sample validation and step-size bound "
        "(validate=True, the default); the 'no check' row shows the run alone, and the "
        "'validate_batch' row the validation alone (its median s is what counts: it does "
        "not grow with the horizon, so its ns/sim-step means little)."
    )
    notes.append(
        "Cases are timed round-robin, one run of each per round; 'steal' is the share of CPU "
        "time the hypervisor took from this VM during a case's runs (from /proc/stat)."
    )

    tg = targets(bench.rows, big, ncpu)
    print("\ntargets (issue 13):")
    for t in tg:
        val = "n/a" if t["measured"] is None else f"{t['measured']:.3g}"
        met = {True: "met", False: "NOT met", None: "n/a"}[t["met"]]
        print(f"  {t['target']}: {val} ({met})")
    for n in notes:
        print(f"note: {n}")
    result = {
        "mode": "quick" if quick else "full",
        "scenario": "PID-SMC standard test (docs/model.md), robot.mass[0] per sample",
        "masses": "B = 1: 1.0 kg; B > 1: linspace(0.8, 1.2, B) kg",
        "dt_s": DT,
        "machine": info,
        "numba_compile_s": compile_s,
        "other_compile_s": extra_compile,
        "rows": bench.rows,
        "targets": tg,
        "notes": notes,
        "failures": bench.failures,
    }
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    if bench.failures:
        for f in bench.failures:
            print(f"AGREEMENT FAILURE: {f}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

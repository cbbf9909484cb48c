"""Bad inputs: every one must raise the documented exception class, and the
exception must name the parameter at fault, both in ``.parameter`` and in
the message.

The exception tree (``pidsmc.errors``): ``PidsmcError`` is the base;
``ParameterError(PidsmcError, ValueError)`` and its subclasses
(``UnknownParameterError``, ``ShapeError``, ``OffGridError``,
``StepSizeError``, ``UnknownControllerError``) for bad values;
``ParameterTypeError(PidsmcError, TypeError)`` for values of the wrong type.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import pidsmc
from pidsmc import (
    OffGridError,
    ParameterError,
    ParameterTypeError,
    PidsmcError,
    ShapeError,
    StepSizeError,
    UnknownControllerError,
    UnknownParameterError,
)

NAN = math.nan
INF = math.inf

SC = pidsmc.paper_scenario()
#: A short horizon for the checks that need a run to start.
SHORT = SC.with_params({"t_final": 0.01})


def raises_named(
    fn: Callable[[], Any],
    cls: type[PidsmcError],
    parameter: str | tuple[str, ...],
    base: type[Exception] = ValueError,
) -> PidsmcError:
    """Call ``fn`` and check it raises ``cls`` (a PidsmcError and a ``base``)
    whose ``.parameter`` is ``parameter`` (or one of them) and whose message
    contains it. Returns the exception."""
    with pytest.raises(cls) as info:
        fn()
    err = info.value
    assert type(err) is cls, f"expected exactly {cls.__name__}, got {type(err).__name__}: {err}"
    assert isinstance(err, PidsmcError)
    assert isinstance(err, base), f"{type(err).__name__} is not a {base.__name__}"
    allowed = (parameter,) if isinstance(parameter, str) else parameter
    assert err.parameter in allowed, f"parameter {err.parameter!r}, expected {allowed}: {err}"
    assert isinstance(err.parameter, str)
    assert err.parameter in str(err), f"message does not name {err.parameter!r}: {err}"
    return err


# --------------------------------------------------------------------------
# scenario values: zero / negative / NaN / inf
# --------------------------------------------------------------------------

BAD_SCENARIO_VALUES: list[tuple[dict[str, Any], str | tuple[str, ...]]] = [
    # zero and negative masses and lengths
    ({"robot.mass[1]": -1.0}, "robot.mass[1]"),
    ({"robot.mass[0]": 0.0}, "robot.mass[0]"),
    ({"robot.mass": 0.0}, "robot.mass[0]"),
    ({"robot.mass": [1.0, 0.8, -0.5]}, "robot.mass[2]"),
    ({"robot.mass[2]": -0.0}, "robot.mass[2]"),
    ({"robot.length[0]": 0.0}, "robot.length[0]"),
    ({"robot.length[2]": -0.5}, "robot.length[2]"),
    ({"robot.length": -1.0}, "robot.length[0]"),
    ({"robot.d33_coeff": 0.0}, "robot.d33_coeff"),
    ({"actuator.gear[1]": 0.0}, "actuator.gear[1]"),
    ({"actuator.kt[2]": -0.2}, "actuator.kt[2]"),
    ({"actuator.jm[0]": 0.0}, "actuator.jm[0]"),
    # friction must be >= 0
    ({"robot.viscous[1]": -0.1}, "robot.viscous[1]"),
    ({"robot.coulomb[2]": -12.0}, "robot.coulomb[2]"),
    ({"actuator.dm[0]": -0.2}, "actuator.dm[0]"),
    # NaN and inf in several places
    ({"robot.mass[0]": NAN}, "robot.mass[0]"),
    ({"robot.mass": [1.0, INF, 0.5]}, "robot.mass[1]"),
    ({"robot.length[1]": -INF}, "robot.length[1]"),
    ({"robot.viscous[2]": NAN}, "robot.viscous[2]"),
    ({"robot.coulomb": INF}, "robot.coulomb[0]"),
    ({"actuator.kt[1]": NAN}, "actuator.kt[1]"),
    ({"actuator.dm[2]": INF}, "actuator.dm[2]"),
    ({"disturbance.scale": NAN}, "disturbance.scale"),
    ({"disturbance.scale": INF}, "disturbance.scale"),
    # A matrix element: the 2-D path as written, or its row-major flat form.
    (
        {"disturbance.amplitude[1, 2]": INF},
        ("disturbance.amplitude[1, 2]", "disturbance.amplitude[5]"),
    ),
    ({"disturbance.omega[0]": NAN}, "disturbance.omega[0]"),
    ({"trajectory.offset[0]": INF}, "trajectory.offset[0]"),
    ({"trajectory.phase[2, 1]": NAN}, ("trajectory.phase[2, 1]", "trajectory.phase[7]")),
    ({"initial.q[2]": NAN}, "initial.q[2]"),
    ({"initial.qd": [0.0, INF, 0.0]}, "initial.qd[1]"),
    ({"t_final": NAN}, "t_final"),
    ({"t_final": INF}, "t_final"),
    ({"t_final": 0.0}, "t_final"),
    ({"t_final": -1.0}, "t_final"),
    ({"metrics.settle_time": -1.0}, "metrics.settle_time"),
    ({"metrics.settle_time": NAN}, "metrics.settle_time"),
    # times must be >= 0
    ({"disturbance.t_on[1]": -1.5}, "disturbance.t_on[1]"),
    ({"events.time": -3.0}, ("events.time", "events.time[0]")),
    ({"events.time": NAN}, ("events.time", "events.time[0]")),
    # an event may not make a mass negative (or zero)
    ({"events.mass_delta[0, 2]": -0.6}, "events.mass_delta[0, 2]"),
    ({"events.mass_delta[0, 0]": -1.0}, "events.mass_delta[0, 0]"),
    ({"robot.mass[1]": 0.3, "events.mass_delta": -0.4}, "events.mass_delta[0, 1]"),
    ({"events.viscous[0, 1]": -0.4}, ("events.viscous[0, 1]", "events.viscous[1]")),
    ({"events.coulomb[0, 0]": NAN}, ("events.coulomb[0, 0]", "events.coulomb[0]")),
]


@pytest.mark.parametrize(("params", "parameter"), BAD_SCENARIO_VALUES, ids=repr)
def test_bad_scenario_value(params: dict[str, Any], parameter: str | tuple[str, ...]) -> None:
    err = raises_named(lambda: SC.with_params(params), ParameterError, parameter)
    assert hasattr(err, "allowed")


def test_negative_mass_message_and_value() -> None:
    err = raises_named(
        lambda: SC.with_params({"robot.mass[1]": -1}), ParameterError, "robot.mass[1]"
    )
    assert err.value == -1.0  # type: ignore[attr-defined]
    assert "> 0" in str(err)


def test_event_mass_message_says_what_the_mass_becomes() -> None:
    err = raises_named(
        lambda: SC.with_params({"events.mass_delta[0, 2]": -0.6}),
        ParameterError,
        "events.mass_delta[0, 2]",
    )
    assert "robot.mass[2]" in str(err)


def test_failed_with_params_leaves_scenario_unchanged() -> None:
    before = SC.params()
    with pytest.raises(ParameterError):
        SC.with_params({"robot.mass[0]": 2.0, "robot.mass[1]": -1.0})
    after = SC.params()
    assert before.keys() == after.keys()
    for key, value in before.items():
        np.testing.assert_array_equal(after[key], value)


# --------------------------------------------------------------------------
# controller gains: sign conditions of the theorem, NaN / inf
# --------------------------------------------------------------------------

BAD_GAINS: list[tuple[Callable[[], Any], str]] = [
    # eq 29: kI > 0
    (lambda: pidsmc.PidSmc(ki=0), "ki[0]"),
    (lambda: pidsmc.PidSmc(ki=-100), "ki[0]"),
    (lambda: pidsmc.PidSmc(ki=[100, 100, -1]), "ki[2]"),
    # eq 30: kd2 > 0
    (lambda: pidsmc.PidSmc(kd2=0), "kd2[0]"),
    (lambda: pidsmc.PidSmc(kd2=[10, -10, 10]), "kd2[1]"),
    # eq 12: gamma > 0
    (lambda: pidsmc.PidSmc(gamma=0), "gamma[0]"),
    (lambda: pidsmc.PidSmc(gamma=-20), "gamma[0]"),
    (lambda: pidsmc.Ctc(lpf=True, gamma=[20, 0, 20]), "gamma[1]"),
    (lambda: pidsmc.Smc(gamma=-1), "gamma[0]"),
    # positive definite surface weights
    (lambda: pidsmc.PidSmc(a1=0), "a1[0]"),
    (lambda: pidsmc.PidSmc(a2=[5, 5, -5]), "a2[2]"),
    # SMC boundary layer phi > 0, slope c > 0, k >= 0
    (lambda: pidsmc.Smc(phi=0), "phi[0]"),
    (lambda: pidsmc.Smc(phi=[0.05, 0.05, -0.05]), "phi[2]"),
    (lambda: pidsmc.Smc(c=0), "c[0]"),
    (lambda: pidsmc.Smc(k=-1), "k[0]"),
    (lambda: pidsmc.Iosmc(phi=-0.05), "phi[0]"),
    (lambda: pidsmc.Iosmc(adaptation_gain=-1), "adaptation_gain[0]"),
    # CTC: kp, kv > 0
    (lambda: pidsmc.Ctc(kp=0), "kp[0]"),
    (lambda: pidsmc.Ctc(kv=[20, 20, -20]), "kv[2]"),
    # NaN and inf in gains
    (lambda: pidsmc.PidSmc(kp=NAN), "kp[0]"),
    (lambda: pidsmc.PidSmc(kd1=[50, 50, INF]), "kd1[2]"),
    (lambda: pidsmc.PidSmc(k=[50, INF, 50]), "k[1]"),
    (lambda: pidsmc.PidSmc(ki=INF), "ki[0]"),
    (lambda: pidsmc.Ctc(kv=NAN), "kv[0]"),
    (lambda: pidsmc.Smc(k=NAN), "k[0]"),
    (lambda: pidsmc.Iosmc(c=-INF), "c[0]"),
    (lambda: pidsmc.Iosmc(adaptation_gain=[0.1] * 8 + [NAN]), "adaptation_gain[8]"),
    # the same through with_params
    (lambda: pidsmc.PidSmc().with_params({"ki[1]": 0.0}), "ki[1]"),
    (lambda: pidsmc.PidSmc().with_params({"kd2": -1.0}), "kd2[0]"),
    (lambda: pidsmc.PidSmc().with_params({"gamma[2]": NAN}), "gamma[2]"),
    (lambda: pidsmc.Smc().with_params({"phi[1]": 0.0}), "phi[1]"),
    (lambda: pidsmc.Ctc().with_params({"kp": INF}), "kp[0]"),
]


@pytest.mark.parametrize(("make", "parameter"), BAD_GAINS, ids=[p for _, p in BAD_GAINS])
def test_bad_gain(make: Callable[[], Any], parameter: str) -> None:
    raises_named(make, ParameterError, parameter)


def test_failed_controller_with_params_leaves_controller_unchanged() -> None:
    c = pidsmc.PidSmc(ki=50)
    with pytest.raises(ParameterError):
        c.with_params({"ki": -1.0})
    assert c == pidsmc.PidSmc(ki=50)
    np.testing.assert_array_equal(c.params()["ki"], [50.0, 50.0, 50.0])


# --------------------------------------------------------------------------
# NaN / inf passed to the robot methods
# --------------------------------------------------------------------------

R = SC.robot
Q = np.array([0.1, 0.7, -0.3])
QD = np.array([0.4, -1.2, 0.9])


BAD_STATES: list[tuple[Callable[[], Any], str | tuple[str, ...]]] = [
    (lambda: R.mass_matrix([0.0, NAN, 0.0]), "q[1]"),
    (lambda: R.inertia([INF, 0.0, 0.0]), "q[0]"),
    (lambda: R.mass_matrix_h([0.0, 0.0, -INF]), "q[2]"),
    (lambda: R.gravity([NAN, 0.0, 0.0]), "q[0]"),
    (lambda: R.gravity_h([0.0, 0.0, NAN]), "q[2]"),
    (lambda: R.coriolis(Q, [0.0, NAN, 0.0]), "qd[1]"),
    (lambda: R.coriolis([NAN, 0.0, 0.0], QD), "q[0]"),
    (lambda: R.coriolis_h(Q, [INF, 0.0, 0.0]), "qd[0]"),
    (lambda: R.friction([0.0, 0.0, INF]), "qd[2]"),
    (lambda: R.friction_h([NAN, 0.0, 0.0]), "qd[0]"),
    (lambda: R.acceleration(Q, QD, [NAN, 0.0, 0.0]), "u_f[0]"),
    (lambda: R.acceleration(Q, QD, [0.0, 0.0, 0.0], [0.0, 0.0, INF]), "tau_d[2]"),
    (lambda: R.acceleration([0.0, INF, 0.0], QD, [0.0, 0.0, 0.0]), "q[1]"),
    # a batch: row 1, column 1 (2-D path, or the flat index of the row-major batch)
    (
        lambda: R.mass_matrix(np.array([[0.0, 0.0, 0.0], [0.0, INF, 0.0]])),
        ("q[1, 1]", "q[4]"),
    ),
]


# ids by position and parameter, not by the lambdas' reprs (addresses differ
# between processes, which pytest-xdist's workers must agree on)
@pytest.mark.parametrize(
    ("call", "parameter"),
    BAD_STATES,
    ids=[f"{i}-{parameter}" for i, (_, parameter) in enumerate(BAD_STATES)],
)
def test_non_finite_state(call: Callable[[], Any], parameter: str | tuple[str, ...]) -> None:
    raises_named(call, ParameterError, parameter)


# --------------------------------------------------------------------------
# dt, t_final and the step grid
# --------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [0.0, -0.0, -1e-4, NAN, INF, -INF])
def test_bad_dt(dt: float) -> None:
    err = raises_named(lambda: pidsmc.simulate(SHORT, "ctc", dt=dt), ParameterError, "dt")
    assert not isinstance(err, StepSizeError)


@pytest.mark.parametrize(
    ("controller", "dt"),
    [
        (pidsmc.PidSmc(gamma=200), 1e-4),  # docs/model.md section 11: gamma >= 200 blows up at 1e-4
        (pidsmc.PidSmc(), 1e-3),  # docs/model.md section 11: gamma = 20 blows up at 1e-3
        ("pid_smc", 1e-3),
        ("smc", 1e-3),
        (pidsmc.Ctc(lpf=True, gamma=5000), 1e-3),  # filter mode 5000 1/s
    ],
    ids=["pid_smc-gamma200-1e-4", "PidSmc()-1e-3", "pid_smc-1e-3", "smc-1e-3", "ctc-lpf-1e-3"],
)
def test_step_beyond_stability_bound(controller: Any, dt: float) -> None:
    err = raises_named(lambda: pidsmc.simulate(SHORT, controller, dt=dt), StepSizeError, "dt")
    max_dt = err.max_dt  # type: ignore[attr-defined]
    assert isinstance(max_dt, float)
    assert 0.0 < max_dt < dt
    # the message states the bound
    numbers = [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", str(err))]
    assert any(math.isclose(x, max_dt, rel_tol=1e-3) for x in numbers), str(err)
    # and it is the bound max_stable_dt reports
    assert math.isclose(pidsmc.max_stable_dt(SHORT, controller), max_dt, rel_tol=1e-12)


def test_step_bound_gamma_200_is_below_1e_4_and_a_smaller_step_runs() -> None:
    c = pidsmc.PidSmc(gamma=200)
    err = raises_named(lambda: pidsmc.simulate(SC, c, dt=1e-4), StepSizeError, "dt")
    assert err.max_dt < 1e-4  # type: ignore[attr-defined]
    # docs/model.md section 11: the bound is about 0.0116 / gamma
    assert 0.0116 / 200 * 0.8 < err.max_dt < 0.0116 / 200 * 1.2  # type: ignore[attr-defined]
    r = pidsmc.simulate(SHORT, c, dt=5e-5)
    assert r.status == "ok"


def test_t_final_below_dt() -> None:
    sc = SC.with_params({"t_final": 1e-5})
    err = raises_named(lambda: pidsmc.simulate(sc, "ctc", dt=1e-4), ParameterError, "t_final")
    assert not isinstance(err, OffGridError)


@pytest.mark.parametrize(
    ("params", "dt", "parameter"),
    [
        ({"t_final": 1.00005}, 1e-4, "t_final"),
        ({"t_final": 0.0105}, 1e-3, "t_final"),
        ({"t_final": 10.0}, 3e-4, "t_final"),
        ({"t_final": 0.01, "events.time": 0.00015}, 1e-4, "events.time[0]"),
        ({"t_final": 0.01, "events.time": 2.5e-3}, 1e-3, "events.time[0]"),
        ({"t_final": 0.01, "disturbance.t_on[1]": 0.00015}, 1e-4, "disturbance.t_on[1]"),
        ({"t_final": 0.01, "disturbance.t_on[2]": 0.0015}, 1e-3, "disturbance.t_on[2]"),
    ],
)
def test_off_grid(params: dict[str, Any], dt: float, parameter: str) -> None:
    sc = SC.with_params(params)
    err = raises_named(lambda: pidsmc.simulate(sc, "ctc", dt=dt), OffGridError, parameter)
    nearest = err.nearest  # type: ignore[attr-defined]
    # the suggested time is on the grid
    assert abs(nearest / dt - round(nearest / dt)) < 1e-6


def test_paper_event_time_is_off_a_coarse_grid() -> None:
    # 3 s (the mass jump) and 1.5 s (a disturbance switch) are not multiples of 0.7 ms
    with pytest.raises(OffGridError) as info:
        pidsmc.simulate(SC, "ctc", dt=7e-4)
    assert info.value.parameter in ("t_final", "events.time[0]", "disturbance.t_on[1]")


def test_negative_record_every() -> None:
    raises_named(
        lambda: pidsmc.simulate(SHORT, "ctc", record_every=-1), ParameterError, "record_every"
    )


# --------------------------------------------------------------------------
# shapes
# --------------------------------------------------------------------------

BAD_SHAPES: list[tuple[Callable[[], Any], str]] = [
    (lambda: SC.with_params({"robot.mass": [1.0, 2.0]}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": [1.0, 0.8, 0.5, 0.1]}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": []}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": np.ones((3, 1))}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass[0]": [1.0, 2.0, 3.0]}), "robot.mass[0]"),
    (lambda: SC.with_params({"robot.mass[3]": 1.0}), "robot.mass[3]"),
    (lambda: SC.with_params({"disturbance.amplitude": [1.0, 2.0, 3.0]}), "disturbance.amplitude"),
    (lambda: SC.with_params({"disturbance.amplitude[3, 0]": 1.0}), "disturbance.amplitude[3, 0]"),
    (lambda: SC.with_params({"t_final": [1.0, 2.0]}), "t_final"),
    # two gains make a 2-joint controller: refused where it meets the SCARA
    (lambda: pidsmc.simulate(SHORT, pidsmc.PidSmc(kp=[1.0, 2.0])), "kp"),
    (
        lambda: pidsmc.simulate(SHORT, pidsmc.Iosmc(adaptation_gain=[0.1, 0.1, 0.1])),
        "adaptation_gain",
    ),
    (lambda: pidsmc.PidSmc(kp=np.ones((2, 3))), "kp"),
    (lambda: pidsmc.PidSmc(kp=np.ones(33)), "kp"),
    (lambda: R.mass_matrix([1.0, 2.0]), "q"),
    (lambda: R.mass_matrix(np.zeros((4, 2))), "q"),
    (lambda: R.mass_matrix(np.zeros((2, 3, 3))), "q"),
    (lambda: R.mass_matrix(1.0), "q"),
    (lambda: R.gravity(np.zeros(4)), "q"),
    (lambda: R.friction(np.zeros((3, 2))), "qd"),
    (lambda: R.coriolis(Q, np.zeros((2, 3))), "qd"),
    (lambda: R.coriolis(np.zeros((2, 3)), np.zeros((3, 3))), "qd"),
    (lambda: R.acceleration(Q, QD, [1.0, 2.0]), "u_f"),
]


@pytest.mark.parametrize(("call", "parameter"), BAD_SHAPES, ids=[p for _, p in BAD_SHAPES])
def test_bad_shape(call: Callable[[], Any], parameter: str) -> None:
    raises_named(call, ShapeError, parameter)


# --------------------------------------------------------------------------
# unknown names
# --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["pid", "PID_SMC", "lqr", " ctc", ""])
def test_unknown_controller(name: str) -> None:
    err = raises_named(lambda: pidsmc.simulate(SHORT, name), UnknownControllerError, "controller")
    assert f"'{name}'" in str(err)
    raises_named(lambda: pidsmc.max_stable_dt(SHORT, name), UnknownControllerError, "controller")


@pytest.mark.parametrize(
    "path",
    [
        "robot.mas",
        "robot",
        "mass",
        "robot.mass.x",
        "Robot.mass",
        "robot.mass[x]",
        "robot.mass[-1]",
        "robot.mass[",
        "events.mass",
        "initial.qdd",
    ],
)
def test_unknown_parameter(path: str) -> None:
    raises_named(lambda: SC.with_params({path: 1.0}), UnknownParameterError, path)
    raises_named(lambda: SC.get(path), UnknownParameterError, path)


@pytest.mark.parametrize("path", ['robot.mass"', "robot\\mass", "robot.ma\tss"])
def test_unknown_parameter_with_special_characters_is_named_in_message(path: str) -> None:
    # The message must contain the path exactly as given (not an escaped form),
    # so that `.parameter in str(err)` holds for every input.
    raises_named(lambda: SC.with_params({path: 1.0}), UnknownParameterError, path)


@pytest.mark.parametrize(
    ("make", "path"),
    [
        (lambda: pidsmc.PidSmc().with_params({"kq": 1.0}), "kq"),
        (lambda: pidsmc.PidSmc().with_params({"lpf": True}), "lpf"),
        (lambda: pidsmc.Ctc().with_params({"k": 1.0}), "k"),
        (lambda: pidsmc.Smc().with_params({"adaptation_gain": 1.0}), "adaptation_gain"),
        (lambda: pidsmc.Iosmc().with_params({"robot.mass": 1.0}), "robot.mass"),
    ],
)
def test_unknown_controller_parameter(make: Callable[[], Any], path: str) -> None:
    raises_named(make, UnknownParameterError, path)


# --------------------------------------------------------------------------
# wrong types
# --------------------------------------------------------------------------

WRONG_TYPES: list[tuple[Callable[[], Any], str]] = [
    (lambda: SC.with_params({"robot.mass": "heavy"}), "robot.mass"),
    (lambda: SC.with_params({"t_final": "10"}), "t_final"),
    (lambda: SC.with_params({"robot.mass[1]": "0.8"}), "robot.mass[1]"),
    (lambda: SC.with_params({"robot.mass": ["a", 1.0, 2.0]}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": None}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": object()}), "robot.mass"),
    (lambda: SC.with_params({"robot.mass": 1 + 2j}), "robot.mass"),
    (lambda: SC.with_params({"robot.variant": 1}), "robot.variant"),
    (lambda: pidsmc.PidSmc(kp="50"), "kp"),
    (lambda: pidsmc.Smc(phi=[0.05, "x", 0.05]), "phi"),  # type: ignore[arg-type]
    (lambda: pidsmc.Ctc(friction_compensation=1), "friction_compensation"),  # type: ignore[arg-type]
    (lambda: pidsmc.PidSmc().with_params({"gamma": "fast"}), "gamma"),
    (lambda: R.mass_matrix("abc"), "q"),
    (lambda: R.friction(None), "qd"),  # type: ignore[arg-type]
    (lambda: pidsmc.simulate(SHORT, 5), "controller"),  # type: ignore[arg-type]
    (lambda: pidsmc.simulate(SHORT, None), "controller"),  # type: ignore[arg-type]
    (lambda: pidsmc.max_stable_dt(SHORT, 1.0), "controller"),  # type: ignore[arg-type]
    # simulate's own numeric arguments
    (lambda: pidsmc.simulate(SHORT, "ctc", dt="1e-4"), "dt"),  # type: ignore[arg-type]
    (lambda: pidsmc.simulate(SHORT, "ctc", record_every="10"), "record_every"),  # type: ignore[arg-type]
    (lambda: pidsmc.simulate(SHORT, "ctc", record_every=2.5), "record_every"),  # type: ignore[arg-type]
]


@pytest.mark.parametrize(("call", "parameter"), WRONG_TYPES, ids=[p for _, p in WRONG_TYPES])
def test_wrong_type(call: Callable[[], Any], parameter: str) -> None:
    raises_named(call, ParameterTypeError, parameter, base=TypeError)


def test_non_str_parameter_path() -> None:
    raises_named(lambda: SC.with_params({1: 1.0}), ParameterTypeError, "params", base=TypeError)  # type: ignore[dict-item]


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda: SC.with_params({"robot.variant": "foo"}), "robot.variant"),
        (lambda: SC.with_params({"robot.variant": "Consistent"}), "robot.variant"),
        (lambda: pidsmc.Ctc(lpf="maybe"), "lpf"),  # type: ignore[arg-type]
        (lambda: pidsmc.Smc().with_params({"lpf": "yes"}), "lpf"),
    ],
)
def test_bad_option_value(make: Callable[[], Any], parameter: str) -> None:
    raises_named(make, ParameterError, parameter)


def test_every_error_class_is_in_the_tree() -> None:
    for cls in (
        ParameterError,
        UnknownParameterError,
        ShapeError,
        OffGridError,
        StepSizeError,
        UnknownControllerError,
    ):
        assert issubclass(cls, PidsmcError)
        assert issubclass(cls, ValueError)
    assert issubclass(ParameterTypeError, PidsmcError)
    assert issubclass(ParameterTypeError, TypeError)


def test_shape_errors_carry_typed_shapes() -> None:
    """``expected``/``got`` are tuples (None a free dimension), not text."""
    sc = pidsmc.paper_scenario()
    with pytest.raises(ShapeError) as info:
        sc.with_params({"robot.mass": [1.0, 2.0]})
    e = info.value
    assert (e.expected, e.got, e.broadcast) == ((3,), (2,), True)
    assert str(e) == "robot.mass: expected shape (3,) or a scalar value(s), got shape [2]"
    with pytest.raises(ShapeError) as info:
        sc.robot.mass_matrix(np.zeros((2, 4)))
    assert (info.value.expected, info.value.got, info.value.broadcast) == ((None, 3), (2, 4), False)
    with pytest.raises(ShapeError) as info:
        sc.robot.coriolis(np.zeros((2, 3)), np.zeros((5, 3)))
    assert (info.value.expected, info.value.got) == ((2, 3), (5, 3))

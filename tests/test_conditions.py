"""``pidsmc.check_conditions``: the theorem's conditions (29)-(33)."""

from __future__ import annotations

import numpy as np
import pytest

import pidsmc
from pidsmc.conditions import reference, rho_along_reference

SAMPLES = 2001


@pytest.fixture(scope="module")
def table1() -> pidsmc.conditions.Conditions:
    return pidsmc.check_conditions("pid_smc", pidsmc.paper_scenario(), samples=SAMPLES)


def test_table1_passes_29_to_32(table1: pidsmc.conditions.Conditions) -> None:
    for n in (29, 30, 31, 32):
        assert table1[n].satisfied, table1[n]
    assert table1[29].margin == 100.0
    assert table1[30].margin == 10.0
    assert table1[31].margin == 0.0 and table1[32].margin == 0.0
    assert [c.number for c in table1.conditions] == ["29", "30", "31", "32", "33", "33+D"]


def test_33_is_evaluated_with_a_margin(table1: pidsmc.conditions.Conditions) -> None:
    c = table1[33]
    gamma_k = 20.0 * 50.0
    assert c.margin == pytest.approx(gamma_k - table1.rho.max_norm)
    assert c.satisfied == (c.margin > 0)
    assert np.isfinite(table1.rho.rho).all() and table1.rho.max_norm > 0
    # gamma F_H of the nominal Coulomb torque on joint 3 alone: 20 * 12 / 0.2375 = 1010 V/s
    assert table1.rho.max_per_joint[2] > 1000.0
    assert table1["33+D"].margin == pytest.approx(gamma_k - table1.rho.max_norm_total)
    assert table1.all_satisfied == all(table1[n].satisfied for n in (29, 30, 31, 32, 33))


def test_violating_31_and_32_is_flagged() -> None:
    sc = pidsmc.paper_scenario()
    c = pidsmc.check_conditions(pidsmc.PidSmc(kp=40.0), sc, samples=101)
    assert not c[31].satisfied and c[31].margin == pytest.approx(-10.0)
    assert c[32].satisfied and c[29].satisfied and c[30].satisfied
    assert not c.all_satisfied
    c = pidsmc.check_conditions(pidsmc.PidSmc(kd1=[50.0, 50.0, 60.0]), sc, samples=101)
    assert c[31].satisfied and not c[32].satisfied
    assert c[32].margin == pytest.approx(-10.0)
    # a consistent non-default gain set passes (31)-(32)
    c = pidsmc.check_conditions(pidsmc.PidSmc(kd2=4.0, kp=20.0, kd1=8.0, a2=2.0), sc, samples=101)
    assert c[31].satisfied and c[32].satisfied


def test_a_larger_switching_gain_moves_33_only() -> None:
    sc = pidsmc.paper_scenario()
    base = pidsmc.check_conditions("pid_smc", sc, samples=SAMPLES)
    big = pidsmc.check_conditions(pidsmc.PidSmc(k=100.0), sc, samples=SAMPLES)
    assert big[33].margin == pytest.approx(base[33].margin + 20.0 * 50.0)
    assert big[33].satisfied


def test_markdown_table(table1: pidsmc.conditions.Conditions) -> None:
    md = table1.to_markdown()
    assert str(table1) == md
    lines = md.splitlines()
    assert len(lines) == 2 + 6
    n_cells = len(lines[0].split("|"))
    for line in lines:
        # pipes inside cells are escaped, so an unescaped split keeps the column count
        assert len(line.replace("\\|", "").split("|")) == n_cells
    d = table1.to_dict()
    assert d["conditions"][2]["number"] == "31" and d["conditions"][2]["satisfied"] is True


@pytest.mark.parametrize(
    "controller", ["ctc", "smc", "iosmc", pidsmc.Ctc(), pidsmc.Smc(), pidsmc.Iosmc()]
)
def test_other_controllers_are_refused(controller: object) -> None:
    with pytest.raises(pidsmc.ParameterError, match="PID-SMC") as info:
        pidsmc.check_conditions(controller, pidsmc.paper_scenario())  # type: ignore[arg-type]
    assert info.value.parameter == "controller"


def test_unknown_and_wrong_type() -> None:
    sc = pidsmc.paper_scenario()
    with pytest.raises(pidsmc.UnknownControllerError):
        pidsmc.check_conditions("pid-smc", sc)
    with pytest.raises(pidsmc.ParameterTypeError):
        pidsmc.check_conditions(42, sc)  # type: ignore[arg-type]


def _reference_voltage(robot: pidsmc.Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """Eq 5 along a trajectory: u_f = M_H qdd + C_H qd + F_H + G_H, split off Coulomb."""
    u = (
        np.einsum("nij,nj->ni", robot.mass_matrix_h(q), qdd)
        + np.einsum("nij,nj->ni", robot.coriolis_h(q, qd), qd)
        + robot.friction_h(qd)
        + robot.gravity_h(q)
    )
    p = robot.params()
    coulomb = p["robot.coulomb"] / (p["actuator.gear"] * p["actuator.kt"]) * np.sign(qd)
    return u, u - coulomb


def test_rho_is_d_dt_u_plus_gamma_u_along_the_reference() -> None:
    """Eqs 17-21 assembled term by term equal (d/dt + gamma) of eq 5 on q = q_d.

    An independent route: eq 5 gives the voltage that holds the plant on the
    reference, eq 13 then needs gamma u = du_f/dt + gamma u_f; the smooth part
    is differentiated numerically here with a different step.
    """
    sc = pidsmc.paper_scenario().with_params({"t_final": 2.9})  # before the 3 s event
    gamma = np.array([20.0, 35.0, 50.0])
    est = rho_along_reference(sc, gamma, samples=581)
    t = est.t
    h = 1e-4
    q, qd, qdd, _ = reference(sc, t)
    _, smooth_p = _reference_voltage(sc.robot, *reference(sc, t + h)[:3])
    _, smooth_m = _reference_voltage(sc.robot, *reference(sc, t - h)[:3])
    u, _ = _reference_voltage(sc.robot, q, qd, qdd)
    expected = (smooth_p - smooth_m) / (2 * h) + gamma * u
    # skip samples next to a velocity reversal, where the Coulomb sign flips within +-h
    flips = np.any(np.sign(reference(sc, t + h)[1]) != np.sign(reference(sc, t - h)[1]), axis=1)
    ok = ~flips
    assert ok.sum() > 500
    np.testing.assert_allclose(est.rho[ok], expected[ok], rtol=1e-5, atol=1e-5)


def test_rho_uses_the_plant_in_force() -> None:
    sc = pidsmc.paper_scenario()
    late = sc.with_params({"events.time": 9.0})
    a = rho_along_reference(sc, 20.0, samples=1001)
    b = rho_along_reference(late, 20.0, samples=1001)
    before = a.t < 3.0
    np.testing.assert_array_equal(a.rho[before], b.rho[before])
    between = (a.t >= 3.0) & (a.t < 9.0)
    assert np.max(np.abs(a.rho[between] - b.rho[between])) > 1.0
    # the paper's event lowers the Coulomb coefficient: joint 3's bound drops after 3 s
    assert np.max(np.abs(a.rho[between, 2])) < np.max(np.abs(a.rho[before, 2]))
    # a two-event scenario (model uncertainty from t = 0) is handled too
    two = rho_along_reference(pidsmc.scenarios.model_uncertainty(), 20.0, samples=1001)
    assert not np.allclose(two.rho[before], a.rho[before])


def test_disturbance_share() -> None:
    sc = pidsmc.paper_scenario()
    est = rho_along_reference(sc, 20.0, samples=1001)
    zero = rho_along_reference(sc.with_params({"disturbance.scale": 0.0}), 20.0, samples=1001)
    np.testing.assert_array_equal(est.rho, zero.rho)
    assert np.all(zero.disturbance == 0.0)
    # at t = 0 only 3 sin t is on: (d/dt + gamma) 3 sin t = 3 at t = 0, over N Kt
    nkt = np.array([9 * 0.475, 8 * 0.2375, 0.2375])
    np.testing.assert_allclose(est.disturbance[0], 3.0 / nkt, rtol=1e-12)

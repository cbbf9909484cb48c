"""Measured mode: noisy sampled positions, filtered differentiator, ZOH.

The tolerances against the ideal mode are measured facts of this model,
not targets: with a held control and estimates one sample old, the
smooth CTC law tracks the ideal run closely, while the acceleration
feedback of PID-SMC (kd2 dde, eq 27) makes it more sensitive to the
differentiator bandwidth (docs/model.md, measured mode).
"""

from __future__ import annotations

import numpy as np
import pytest

import pidsmc

SHORT = pidsmc.paper_scenario().with_params({"t_final": 1.0})


def measured(**extra: object) -> pidsmc.Scenario:
    params: dict[str, object] = {"measurement.mode": "measured"}
    params.update({f"measurement.{k}": v for k, v in extra.items()})
    return SHORT.with_params(params)


def test_ideal_is_default() -> None:
    assert SHORT.params()["measurement.mode"] == "ideal"


@pytest.mark.parametrize(
    ("controller", "bandwidth", "rtol"), [("ctc", 2e3, 0.01), ("pid_smc", 5e3, 0.03)]
)
def test_zero_noise_at_rk4_rate_close_to_ideal(
    controller: str, bandwidth: float, rtol: float
) -> None:
    ideal = pidsmc.simulate(SHORT, controller, dt=1e-4)
    meas = pidsmc.simulate(measured(bandwidth=bandwidth, sample_time=1e-4), controller, dt=1e-4)
    assert meas.status == "ok"
    np.testing.assert_allclose(meas.iae, ideal.iae, rtol=rtol)


def test_noise_reproducible_and_seeded() -> None:
    sc = measured(noise_std=[1e-4, 1e-4, 1e-4], sample_time=1e-3, bandwidth=200.0)
    a = pidsmc.simulate(sc, "ctc", dt=1e-4, seed=7)
    b = pidsmc.simulate(sc, "ctc", dt=1e-4, seed=7)
    c = pidsmc.simulate(sc, "ctc", dt=1e-4, seed=8)
    assert np.array_equal(a.iae, b.iae) and np.array_equal(a.isv, b.isv)
    assert not np.array_equal(a.iae, c.iae)


def test_noise_free_runs_do_not_depend_on_seed() -> None:
    sc = measured(sample_time=1e-3, bandwidth=200.0)
    a = pidsmc.simulate(sc, "ctc", dt=1e-4, seed=1)
    b = pidsmc.simulate(sc, "ctc", dt=1e-4, seed=2)
    assert np.array_equal(a.iae, b.iae)


def test_batch_noise_keyed_by_global_index() -> None:
    sc = measured(noise_std=[1e-4, 1e-4, 1e-4], sample_time=1e-3, bandwidth=200.0).with_params(
        {"t_final": 0.2}
    )
    scale = np.ones(6)
    whole = pidsmc._core.run_batch(sc, "ctc", ["disturbance.scale"], [scale], seed=3)
    tail = pidsmc._core.run_batch(
        sc, "ctc", ["disturbance.scale"], [scale[4:]], seed=3, first_index=4
    )
    assert np.array_equal(whole["iae"][4:], tail["iae"])
    # Same parameters, different streams: different noise.
    assert not np.array_equal(whole["iae"][0], whole["iae"][1])


def test_sample_time_must_be_on_grid() -> None:
    with pytest.raises(pidsmc.OffGridError) as err:
        pidsmc.simulate(measured(sample_time=1.5e-4), "ctc", dt=1e-4)
    assert err.value.parameter == "measurement.sample_time"


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("measurement.noise_std[1]", -1.0),
        ("measurement.bandwidth", 0.0),
        ("measurement.sample_time", -1e-3),
    ],
)
def test_bad_measurement_values(path: str, value: float) -> None:
    with pytest.raises(pidsmc.ParameterError) as err:
        SHORT.with_params({path: value})
    assert err.value.parameter == path
    assert path in str(err.value)


def test_unknown_mode() -> None:
    with pytest.raises(pidsmc.ParameterError) as err:
        SHORT.with_params({"measurement.mode": "noisy"})
    assert err.value.parameter == "measurement.mode"

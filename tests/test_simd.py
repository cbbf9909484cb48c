"""The core's runtime SIMD dispatch: the level it names, forcing a level,
and the rule that the level never changes a result."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

import pidsmc
from pidsmc import _core

LAWS = ("pid_smc", "ctc", "smc", "iosmc")


@pytest.fixture
def restore_level() -> Iterator[None]:
    """Put back the level that was active (forcing is process-wide)."""
    before = _core.simd_level()
    yield
    _core._force_simd(before)


def _bits(batch: dict[str, Any]) -> dict[str, bytes]:
    # Bytes, not values: NaN entries must match too, and bit for bit.
    names = ("iae", "isv", "max_error", "chattering", "diverged_at")
    return {k: np.ascontiguousarray(batch[k]).tobytes() for k in names}


def test_the_active_level_is_an_available_one() -> None:
    levels = _core._simd_levels()
    assert levels[0] == "baseline"
    assert _core.simd_level() in levels


@pytest.mark.usefixtures("restore_level")
def test_forcing_takes_each_available_level_and_auto_the_best() -> None:
    for level in _core._simd_levels():
        assert _core._force_simd(level) == level
        assert _core.simd_level() == level
    assert _core._force_simd("auto") == _core._simd_levels()[-1]


@pytest.mark.usefixtures("restore_level")
def test_unknown_or_unavailable_levels_are_refused() -> None:
    _core._force_simd("baseline")
    with pytest.raises(ValueError, match="unknown SIMD level 'avx9'"):
        _core._force_simd("avx9")
    if "v3" not in _core._simd_levels():
        with pytest.raises(ValueError, match="not available"):
            _core._force_simd("v3")
    # A refusal keeps the level that was active.
    assert _core.simd_level() == "baseline"


@pytest.mark.usefixtures("restore_level")
@pytest.mark.parametrize("law", LAWS)
def test_every_level_gives_the_same_batch_bit_for_bit(law: str) -> None:
    sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
    # Nine samples: two full lane groups and a partial one.
    masses = np.linspace(0.6, 1.4, 9)
    results = {}
    for level in _core._simd_levels():
        _core._force_simd(level)
        batch = _core.run_batch(sc, law, ["robot.mass[0]"], [masses], dt=1e-4, n_threads=1)
        assert batch["status"] == ["ok"] * len(masses), law
        results[level] = (_bits(batch), batch["status"])
    first = results["baseline"]
    for level, got in results.items():
        assert got == first, f"{law} on {level}"


@pytest.mark.usefixtures("restore_level")
@pytest.mark.parametrize("law", LAWS)
def test_every_level_gives_the_same_bits_on_any_thread_count(law: str) -> None:
    # Issue 13's determinism rule on each level's own copy of the kernel:
    # 13 samples (three full lane groups and a partial one) split over one
    # and over two threads. Under PID-SMC sample 5 (a near-massless third
    # link, with the step-size check off) diverges, so its group ends a
    # lane early.
    sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
    masses = np.linspace(0.3, 0.66, 13)
    masses[5] = 1e-3
    kw: dict[str, Any] = {"dt": 2e-4, "validate": False, "check_stability": False}
    results = {}
    for level in _core._simd_levels():
        _core._force_simd(level)
        for n_threads in (1, 2):
            batch = _core.run_batch(sc, law, ["robot.mass[2]"], [masses], n_threads=n_threads, **kw)
            results[level, n_threads] = (_bits(batch), batch["status"])
    status = results["baseline", 1][1]
    assert status.count("ok") == len(masses) - (law == "pid_smc"), (law, status)
    if law == "pid_smc":
        assert status[5] == "diverged"
    for key, got in results.items():
        assert got == results["baseline", 1], f"{law} on {key}"


@pytest.mark.usefixtures("restore_level")
@pytest.mark.parametrize("law", LAWS)
def test_a_limited_batch_equals_recorded_lone_runs_on_every_level(law: str) -> None:
    # Voltage limits run in the lane kernel; a recorded run takes the
    # general path: the two must agree bit for bit, on every level, with
    # lanes that mix binding, one-joint and no limits.
    inf = float("inf")
    sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
    limits = np.array(
        [[4.0, 4.0, 4.0], [inf, 6.0, inf], [inf, inf, inf], [2.0, inf, 1.5], [5.0, 5.0, 5.0]]
    )
    paths = [f"actuator.u_max[{j}]" for j in range(3)]
    cols: list[Any] = [limits[:, j] for j in range(3)]
    lone = []
    for row in limits:
        one = sc.with_params({p: float(u) for p, u in zip(paths, row, strict=True)})
        r = _core.simulate(one, law, dt=1e-4, record_every=10)
        lone.append([r.iae, r.isv, r.max_error, r.chattering])
    want = np.array(lone).transpose(1, 0, 2)  # (metric, sample, joint)
    for level in _core._simd_levels():
        _core._force_simd(level)
        batch = _core.run_batch(sc, law, paths, cols, dt=1e-4, n_threads=1)
        got = np.array([batch[k] for k in ("iae", "isv", "max_error", "chattering")])
        assert got.tobytes() == want.tobytes(), f"{law} on {level}"
    # The 1.5 V limit binds: it changes the run.
    assert not np.array_equal(want[:, 3], want[:, 2])

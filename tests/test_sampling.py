"""Samplers: seeded, reproducible, in bounds, DataFrames keyed by path."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import pidsmc
from pidsmc import sampling

DISTS = {"robot.mass[0]": stats.uniform(0.8, 0.4), "disturbance.scale": stats.norm(1, 0.2)}
BOUNDS = {"robot.mass[0]": (0.8, 1.2), "robot.mass[1]": (0.5, 1.0), "disturbance.scale": (0, 2)}


def test_monte_carlo_seeded_and_shaped() -> None:
    a = sampling.monte_carlo(DISTS, n=500, seed=3)
    b = sampling.monte_carlo(DISTS, n=500, seed=3)
    c = sampling.monte_carlo(DISTS, n=500, seed=4)
    assert list(a.columns) == list(DISTS)
    assert a.shape == (500, 2)
    assert isinstance(a.index, pd.RangeIndex)
    assert all(a.dtypes == np.float64)
    pd.testing.assert_frame_equal(a, b)
    assert not np.array_equal(a.to_numpy(), c.to_numpy())
    m = a["robot.mass[0]"]
    assert m.min() >= 0.8 and m.max() <= 1.2
    assert abs(a["disturbance.scale"].mean() - 1.0) < 0.05
    assert abs(a["disturbance.scale"].std() - 0.2) < 0.03


def test_monte_carlo_columns_keyed_by_path() -> None:
    # A column's draws do not depend on the other columns.
    both = sampling.monte_carlo(DISTS, n=50, seed=0)
    alone = sampling.monte_carlo({"disturbance.scale": DISTS["disturbance.scale"]}, n=50, seed=0)
    np.testing.assert_array_equal(both["disturbance.scale"], alone["disturbance.scale"])
    swapped = sampling.monte_carlo(dict(reversed(DISTS.items())), n=50, seed=0)
    pd.testing.assert_frame_equal(both, swapped[list(DISTS)])
    # Independent streams per path, even with the same distribution.
    same = sampling.monte_carlo({"a": stats.uniform(), "b": stats.uniform()}, n=50, seed=0)
    assert not np.array_equal(same["a"], same["b"])


def test_global_random_state_untouched() -> None:
    np.random.seed(123)  # noqa: NPY002 (the legacy global state is what is checked)
    before = np.random.get_state()[1].copy()  # type: ignore[index]  # noqa: NPY002
    sampling.monte_carlo(DISTS, n=10, seed=0)
    sampling.latin_hypercube(BOUNDS, n=10, seed=0)
    sampling.sobol(BOUNDS, n=8, seed=0)
    after = np.random.get_state()[1]  # type: ignore[index]  # noqa: NPY002
    np.testing.assert_array_equal(after, before)


@pytest.mark.parametrize("sampler", [sampling.latin_hypercube, sampling.sobol])
def test_qmc_seeded_in_bounds(sampler) -> None:
    a = sampler(BOUNDS, n=64, seed=1)
    pd.testing.assert_frame_equal(a, sampler(BOUNDS, n=64, seed=1))
    assert not np.array_equal(a.to_numpy(), sampler(BOUNDS, n=64, seed=2).to_numpy())
    assert list(a.columns) == list(BOUNDS)
    assert a.shape == (64, 3)
    for path, (lo, hi) in BOUNDS.items():
        assert a[path].min() >= lo and a[path].max() <= hi, path
        # Space-filling: every quarter of each range is hit.
        quarters = np.floor((a[path] - lo) / (hi - lo) * 4).clip(0, 3)
        assert set(quarters) == {0, 1, 2, 3}, path


def test_latin_hypercube_one_sample_per_stratum() -> None:
    n = 37
    a = sampling.latin_hypercube(BOUNDS, n=n, seed=5)
    for path, (lo, hi) in BOUNDS.items():
        strata = np.floor((a[path].to_numpy() - lo) / (hi - lo) * n).astype(int).clip(0, n - 1)
        assert sorted(strata) == list(range(n)), path


def test_grid_full_factorial() -> None:
    g = sampling.grid({"robot.mass[0]": [0.8, 1.0, 1.2], "disturbance.scale": [0, 1]})
    assert list(g.columns) == ["robot.mass[0]", "disturbance.scale"]
    assert g.to_numpy().tolist() == [
        [0.8, 0.0],
        [0.8, 1.0],
        [1.0, 0.0],
        [1.0, 1.0],
        [1.2, 0.0],
        [1.2, 1.0],
    ]
    assert all(g.dtypes == np.float64)


def test_bad_sampler_input_names_the_key() -> None:
    with pytest.raises(pidsmc.ParameterError, match=r"robot.mass\[0\].*low < high") as e:
        sampling.latin_hypercube({"robot.mass[0]": (1.2, 0.8)}, n=4, seed=0)
    assert e.value.parameter == "robot.mass[0]"
    with pytest.raises(pidsmc.ParameterTypeError, match="frozen distribution") as t:
        sampling.monte_carlo({"robot.mass[0]": 1.0}, n=4, seed=0)  # type: ignore[dict-item]
    assert t.value.parameter == "robot.mass[0]"
    with pytest.raises(pidsmc.ParameterError, match="n = 0"):
        sampling.monte_carlo(DISTS, n=0, seed=0)
    with pytest.raises(pidsmc.ParameterError, match="seed"):
        sampling.sobol(BOUNDS, n=8, seed=-1)
    with pytest.raises(pidsmc.ParameterError, match="non-empty"):
        sampling.grid({"robot.mass[0]": []})
    with pytest.raises(pidsmc.ParameterError, match="finite"):
        sampling.grid({"robot.mass[0]": [1.0, float("nan")]})
    with pytest.raises(pidsmc.ParameterError, match="at least one"):
        sampling.monte_carlo({}, n=3, seed=0)

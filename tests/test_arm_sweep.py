"""Batches and sweeps on any robot (``ArmScenario``): rows equal single
runs, metric columns per joint, resume and executors, pickling, the TOML
``robot`` key."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import pidsmc
from pidsmc import _core, scenarios, sweep_cli
from pidsmc.vocabulary import metric_columns

SC = scenarios.standard(robot="planar_2r").with_params({"t_final": 0.3})
MASSES = np.array([0.8, 0.9, 1.0, 1.1, 1.2])


def test_pickle_and_json_give_the_scenario_back_exactly() -> None:
    for robot in ("planar_2r", "puma560", "panda"):
        sc = scenarios.standard(robot=robot).with_params({"actuator.u_max": 12.0})
        assert pickle.loads(pickle.dumps(sc)) == sc
        assert _core.ArmScenario.from_json(sc.to_json()) == sc
    with pytest.raises(pidsmc.ParameterError, match="json"):
        _core.ArmScenario.from_json('{"format": "x"}')


def test_batch_rows_equal_single_runs_bit_for_bit() -> None:
    res = _core.run_batch(SC, "smc", ["robot.mass[1]"], [MASSES], dt=1e-4, n_threads=2)
    assert res["iae"].shape == (5, 2) and res["status"] == ["ok"] * 5
    for i, m in enumerate(MASSES):
        alone = pidsmc.simulate(SC.with_params({"robot.mass[1]": m}), "smc", dt=1e-4)
        assert res["iae"][i].tobytes() == alone.iae.tobytes()
        assert res["isv"][i].tobytes() == alone.isv.tobytes()


def test_an_invalid_sample_is_named_and_the_others_run() -> None:
    bad = MASSES.copy()
    bad[2] = -1.0
    with pytest.raises(pidsmc.ParameterError, match=r"sample 2: robot.mass\[1\]"):
        _core.run_batch(SC, "smc", ["robot.mass[1]"], [bad], dt=1e-4)
    res = _core.run_batch(SC, "smc", ["robot.mass[1]"], [bad], dt=1e-4, validate=False)
    assert res["status"] == ["ok", "ok", "invalid", "ok", "ok"]
    with pytest.raises(pidsmc.StepSizeError, match="sample 0"):
        _core.validate_batch(SC, "smc", ["robot.mass[1]"], [MASSES], dt=1e-3)


def test_a_sweep_has_one_column_per_joint_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "arm.parquet"
    kw: dict[str, Any] = {
        "controllers": ["smc", "pid_smc"],
        "dt": 1e-4,
        "progress": False,
        "chunk_size": 2,
    }
    df = pidsmc.sweep(SC, {"robot.mass[1]": MASSES}, out=out, **kw)
    assert list(df.columns[3:11]) == list(metric_columns(2))
    assert (df["status"] == "ok").all() and len(df) == 10
    again = pidsmc.sweep(SC, {"robot.mass[1]": MASSES}, out=out, **kw)
    pd.testing.assert_frame_equal(df, again)
    on_disk = pd.read_parquet(out)
    assert set(on_disk.columns) >= set(metric_columns(2))


def test_a_sweep_on_an_executor_equals_the_local_one() -> None:
    kw: dict[str, Any] = {"controllers": ["smc"], "dt": 1e-4, "progress": False, "chunk_size": 2}
    local = pidsmc.sweep(SC, {"robot.mass[1]": MASSES}, **kw)
    with ProcessPoolExecutor(2) as ex:
        remote = pidsmc.sweep(SC, {"robot.mass[1]": MASSES}, executor=ex, **kw)
    pd.testing.assert_frame_equal(local, remote)


def test_the_toml_robot_key_runs_the_case_on_that_robot(tmp_path: Path) -> None:
    spec = tmp_path / "arm.toml"
    spec.write_text(
        'scenario = "load_disturbance"\nrobot = "planar_2r"\ncontrollers = ["smc"]\n'
        "n = 2\n[overrides]\nt_final = 0.2\n"
        '[distributions]\n"robot.mass[1]" = { dist = "uniform", loc = 0.8, scale = 0.4 }\n'
    )
    sc = sweep_cli.load_spec(spec)["sc"]
    assert isinstance(sc, _core.ArmScenario) and sc.dof == 2
    assert float(sc.get("disturbance.scale")) == 2.0
    spec.write_text(spec.read_text().replace('"planar_2r"', '"nope"'))
    with pytest.raises(pidsmc.ParameterError, match="robot = 'nope': unknown robot"):
        sweep_cli.load_spec(spec)


def test_tuning_runs_on_any_robot_and_the_voltage_limit_binds() -> None:
    # SMC on the 2R arm, k and c tuned on 4 mass samples, 12 candidates:
    # the search runs on an ArmScenario and improves on the start; with a
    # 3 V amplifier every candidate's applied voltage stays within it.
    sc = SC.with_params({"t_final": 0.4})
    samples = pd.DataFrame({"robot.mass[1]": MASSES[:4]})
    space = {"k": (3.0, 300.0, "log"), "c": (1.0, 30.0, "log")}
    kw: dict[str, Any] = {"budget": 12, "seed": 1, "dt": 5e-5, "progress": False, "popsize": 4}
    res = pidsmc.tune(sc, "smc", space, samples, **kw)
    hist = res.history
    assert len(hist) == 12 and hist["feasible"].any()
    # The start's objective recomputed apart (a sweep, numpy's p95 of the
    # summed IAE): the best candidate beats it.
    start = pidsmc.sweep(sc, samples, controllers=["smc"], dt=5e-5, progress=False)
    start_p95 = np.percentile(start["iae_1"] + start["iae_2"], 95)
    assert hist.loc[hist["feasible"], "objective"].min() < start_p95
    limited = sc.with_params({"actuator.u_max": 3.0})
    best = pidsmc.simulate(limited, res.best, dt=5e-5, record_every=10)
    assert np.abs(best.u).max() <= 3.0
    free = pidsmc.simulate(sc, res.best, dt=5e-5, record_every=10)
    assert np.abs(free.u).max() > 3.0


def test_external_noise_runs_on_any_robot_and_is_seeded() -> None:
    # The measured mode on a tree (docs/model.md section 15): seeded noise,
    # one stream per sample in a batch, the same in a lone run of that
    # stream; the scenario pickles with its measurement block.
    sc = scenarios.external_noise(robot="planar_2r").with_params({"t_final": 0.3})
    assert sc.get("measurement.mode") == "measured"
    assert pickle.loads(pickle.dumps(sc)) == sc
    a = pidsmc.simulate(sc, "ctc", dt=5e-5, seed=1)
    assert a.iae.tobytes() == pidsmc.simulate(sc, "ctc", dt=5e-5, seed=1).iae.tobytes()
    assert a.iae.tobytes() != pidsmc.simulate(sc, "ctc", dt=5e-5, seed=2).iae.tobytes()
    res = _core.run_batch(sc, "ctc", ["robot.mass[1]"], [np.ones(2)], dt=5e-5, seed=1)
    assert res["iae"][0].tobytes() == a.iae.tobytes()  # sample 0 draws stream 0
    assert res["iae"][1].tobytes() != a.iae.tobytes()


def test_per_joint_gains_are_tuned_on_a_two_joint_arm() -> None:
    # A 2-joint SMC as the start: each joint's k is its own coordinate of
    # the search, and the best controller carries them per joint.
    sc = SC.with_params({"t_final": 0.2})
    samples = pd.DataFrame({"robot.mass[1]": MASSES[:2]})
    space = {"k[0]": (3.0, 300.0, "log"), "k[1]": (3.0, 300.0, "log")}
    kw: dict[str, Any] = {"budget": 8, "seed": 2, "dt": 5e-5, "progress": False, "popsize": 4}
    res = pidsmc.tune(sc, pidsmc.Smc(k=[30.0, 30.0]), space, samples, **kw)
    k = res.best.params()["k"]
    assert np.shape(k) == (2,) and k[0] != k[1]
    feasible = res.history[res.history["feasible"]]
    row = feasible.loc[feasible["objective"].idxmin()]
    np.testing.assert_array_equal(k, [row["k[0]"], row["k[1]"]])
    assert all(3.0 <= x <= 300.0 for x in k)

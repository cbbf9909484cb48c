"""pidsmc.sweep: the table, determinism, resume (even after SIGKILL), Ctrl-C,
executors (process pool, Dask), recorded failures and bad input."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import pidsmc
from pidsmc import sampling
from pidsmc.sweeps import METRIC_COLUMNS, SweepError, SweepWarning, default_chunk_size

ROOT = Path(__file__).resolve().parents[1]
SC = pidsmc.paper_scenario().with_params({"t_final": 0.05})
DISTS = {"robot.mass[0]": stats.uniform(0.8, 0.4), "disturbance.scale": stats.norm(1, 0.2)}
TWO = ["pid_smc", "smc"]
#: Measured mode: noisy sampled positions, the one random input of a run.
NOISY = SC.with_params({"measurement.mode": "measured", "measurement.noise_std": [1e-3] * 3})


def _samples(n: int, seed: int = 0) -> pd.DataFrame:
    return sampling.monte_carlo(DISTS, n=n, seed=seed)


def _parts(out: Path) -> list[Path]:
    return sorted(out.glob("part-*.parquet"))


# --------------------------------------------------------------------------
# The table


def test_table_columns_and_values_equal_simulate() -> None:
    samples = _samples(4)
    df = pidsmc.sweep(SC, samples, controllers=TWO, progress=False)
    assert list(df.columns) == [
        "sample",
        "controller",
        "robot.mass[0]",
        "disturbance.scale",
        *METRIC_COLUMNS,
        "status",
        "diverged_at",
        "error",
    ]
    assert df.attrs["complete"] is True
    assert df["controller"].tolist() == ["pid_smc"] * 4 + ["smc"] * 4
    assert df["sample"].tolist() == [0, 1, 2, 3] * 2
    assert (df["status"] == "ok").all()
    assert df["diverged_at"].isna().all() and df["error"].isna().all()
    for i in range(len(df)):
        sample, controller = int(df["sample"][i]), str(df["controller"][i])
        params = {p: float(samples[p][sample]) for p in DISTS}
        assert [df[p][i] for p in DISTS] == list(params.values())
        r = pidsmc.simulate(SC.with_params(params), controller, dt=1e-4)
        for m in ("iae", "isv", "max_error", "chattering"):
            got = df[[f"{m}_{j}" for j in (1, 2, 3)]].to_numpy()[i]
            np.testing.assert_array_equal(got, getattr(r, m), err_msg=m)


@pytest.mark.parametrize("sc", [SC, NOISY], ids=["ideal", "measured"])
def test_bit_identical_across_threads_and_chunks(sc: pidsmc.Scenario) -> None:
    samples = _samples(15, seed=1)
    kw: dict[str, Any] = {"controllers": TWO, "progress": False, "validate": False, "seed": 5}
    ref = pidsmc.sweep(sc, samples, n_threads=1, chunk_size=7, **kw)
    for n_threads, chunk_size in [(2, 1000), (2, 7), (1, 3)]:
        got = pidsmc.sweep(sc, samples, n_threads=n_threads, chunk_size=chunk_size, **kw)
        pd.testing.assert_frame_equal(got, ref)


def test_seed_keys_the_measurement_noise() -> None:
    samples = pd.DataFrame({"robot.mass[0]": [1.0, 1.0, 1.0]})
    kw: dict[str, Any] = {"controllers": ["pid_smc"], "progress": False}
    a = pidsmc.sweep(NOISY, samples, seed=1, **kw)
    b = pidsmc.sweep(NOISY, samples, seed=2, **kw)
    # Same parameters, but each sample has its own noise stream (seed, index).
    assert a["iae_1"].nunique() == 3
    assert not np.array_equal(a["iae_1"], b["iae_1"])
    # Sample 0 of a sweep draws the stream simulate uses.
    r = pidsmc.simulate(NOISY.with_params({"robot.mass[0]": 1.0}), "pid_smc", seed=1)
    np.testing.assert_array_equal(a[["iae_1", "iae_2", "iae_3"]].to_numpy()[0], r.iae)
    ideal = pidsmc.sweep(SC, samples, seed=1, **kw)
    assert ideal["iae_1"].nunique() == 1


def test_sample_is_position_and_whole_array_paths() -> None:
    masses = np.array([[1.0, 0.8, 0.5], [1.1, 0.7, 0.6], [0.9, 0.9, 0.4]])
    by_element = pd.DataFrame({f"robot.mass[{j}]": masses[:, j] for j in range(3)})
    by_element.index = [10, 20, 30]  # positions, not labels, are sample numbers
    a = pidsmc.sweep(SC, by_element, controllers=["ctc"], progress=False)
    b = pidsmc.sweep(SC, {"robot.mass": masses}, controllers=["ctc"], progress=False)
    assert a["sample"].tolist() == [0, 1, 2]
    np.testing.assert_array_equal(a[list(METRIC_COLUMNS)], b[list(METRIC_COLUMNS)])
    np.testing.assert_array_equal(np.stack(b["robot.mass"].to_list()), masses)


def test_controller_objects_and_labels() -> None:
    samples = _samples(2)
    soft = pidsmc.PidSmc(k=[20.0, 20.0, 20.0])
    df = pidsmc.sweep(SC, samples, controllers={"default": "pid_smc", "soft": soft}, progress=False)
    assert df["controller"].unique().tolist() == ["default", "soft"]
    r = pidsmc.simulate(SC.with_params(dict(samples.iloc[1])), soft)
    np.testing.assert_array_equal(df[["iae_1", "iae_2", "iae_3"]].to_numpy()[3], r.iae)
    with pytest.raises(pidsmc.ParameterError, match="appears twice"):
        pidsmc.sweep(SC, samples, controllers=["pid_smc", pidsmc.PidSmc()], progress=False)


def test_default_chunk_size() -> None:
    assert default_chunk_size(10) == 10
    assert default_chunk_size(1000) == 256
    assert default_chunk_size(30_000) == 300
    assert default_chunk_size(100_000) == 1000
    assert default_chunk_size(10_000_000) == 4096


# --------------------------------------------------------------------------
# Resume


def test_resume_after_deleting_a_part(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    samples = _samples(12, seed=2)
    kw: dict[str, Any] = {"controllers": TWO, "progress": False, "chunk_size": 4}
    ref = pidsmc.sweep(SC, samples, **kw)
    first = pidsmc.sweep(SC, samples, out=out, **kw)
    pd.testing.assert_frame_equal(first, ref)
    parts = _parts(out)
    assert len(parts) == 6 and (out / "_manifest.json").exists()
    stamps = {p.name: p.stat().st_mtime_ns for p in parts}
    parts[4].unlink()
    again = pidsmc.sweep(SC, samples, out=out, **kw)  # chunk_size also from the manifest
    pd.testing.assert_frame_equal(again, ref)
    after = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    assert after.keys() == stamps.keys()
    assert [n for n in stamps if after[n] != stamps[n]] == [parts[4].name]
    # The dataset alone reads back as the table (parameters as float64).
    disk = pd.read_parquet(out)
    assert len(disk) == 24 and not disk.duplicated(["controller", "sample"]).any()
    np.testing.assert_array_equal(disk[list(METRIC_COLUMNS)], ref[list(METRIC_COLUMNS)])
    # A finished sweep reruns from disk alone.
    pd.testing.assert_frame_equal(pidsmc.sweep(SC, samples, out=out, **kw), ref)


#: The sweep the SIGKILL test runs in a subprocess (light imports: no scipy,
#: no pytest) and then again in-process: 40 chunks of 2 samples.
_KILL_CODE = """
import sys
import numpy as np
import pandas as pd
import pidsmc
sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
samples = pd.DataFrame({"robot.mass[0]": np.linspace(0.8, 1.2, 80),
                        "disturbance.scale": np.linspace(0.5, 1.5, 80)[::-1]})
df = pidsmc.sweep(sc, samples, controllers=["smc"], chunk_size=2, out=sys.argv[1],
                  progress=False, validate=False)
"""


def _kill_samples() -> pd.DataFrame:
    df: pd.DataFrame = pd.DataFrame(
        {
            "robot.mass[0]": np.linspace(0.8, 1.2, 80),
            "disturbance.scale": np.linspace(0.5, 1.5, 80)[::-1],
        }
    )
    return df


def test_resume_after_sigkill(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILL_CODE, str(out)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 120
    try:
        while not _parts(out):
            assert proc.poll() is None, proc.communicate()[1].decode()
            assert time.monotonic() < deadline, "no part appeared"
            time.sleep(0.001)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    killed = len(_parts(out))
    assert 1 <= killed < 40, killed  # really mid-sweep
    kw: dict[str, Any] = {"controllers": ["smc"], "progress": False}
    ref = pidsmc.sweep(SC, _kill_samples(), **kw)
    resumed = pidsmc.sweep(SC, _kill_samples(), out=out, **kw)  # chunk_size from the manifest
    pd.testing.assert_frame_equal(resumed, ref)
    assert len(_parts(out)) == 40
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    assert pd.read_parquet(out)["sample"].tolist() == list(range(80))


def test_ctrl_c_returns_finished_chunks_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    samples = _samples(60, seed=3)
    kw: dict[str, Any] = {"controllers": ["smc"], "progress": False, "chunk_size": 2}
    armed = threading.Event()
    fired: list[float] = []

    def handler(signum: int, frame: object) -> None:
        if armed.is_set():
            armed.clear()
            raise KeyboardInterrupt

    def fire() -> None:
        deadline = time.monotonic() + 60
        # Two parts: the first is then surely in the table too.
        while len(_parts(out)) < 2 and time.monotonic() < deadline:
            time.sleep(0.001)
        armed.set()
        fired.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    old = signal.signal(signal.SIGINT, handler)
    try:
        thread = threading.Thread(target=fire)
        thread.start()
        with pytest.warns(SweepWarning, match="interrupted"):
            partial = pidsmc.sweep(SC, samples, out=out, validate=False, **kw)
        returned = time.perf_counter()
        thread.join()
    finally:
        signal.signal(signal.SIGINT, old)
    assert returned - fired[0] < 1.0
    assert partial.attrs["complete"] is False
    assert 0 < len(partial) < 60 and len(partial) % 2 == 0
    on_disk = set(pd.read_parquet(out)["sample"])
    assert set(partial["sample"]) <= on_disk
    ref = pidsmc.sweep(SC, samples, **kw)
    pd.testing.assert_frame_equal(pidsmc.sweep(SC, samples, out=out, **kw), ref)


def test_a_ctrl_c_during_a_part_write_keeps_the_table_and_the_disk_equal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The race CI once hit, made certain: the Ctrl-C lands while the second
    # part is being written. It must wait for the write, so every returned
    # row is on disk (before, the rows were returned but the part was lost).
    import pyarrow.parquet as pq

    out = tmp_path / "runs.parquet"
    writes: list[int] = []
    real_write = pq.write_table

    def write_then_ctrl_c(table: Any, where: Any, **kw: Any) -> None:
        writes.append(1)
        if len(writes) == 2:
            os.kill(os.getpid(), signal.SIGINT)
        real_write(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", write_then_ctrl_c)
    kw: dict[str, Any] = {"controllers": ["smc"], "progress": False, "chunk_size": 2}
    # Python's own Ctrl-C handler, as in a terminal: a process started in the
    # background by a shell inherits SIGINT ignored, and then never sees it.
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.warns(SweepWarning, match="interrupted"):
            partial = pidsmc.sweep(SC, _samples(12), out=out, validate=False, **kw)
    finally:
        signal.signal(signal.SIGINT, old)
    assert sorted(partial["sample"]) == [0, 1, 2, 3]
    assert set(pd.read_parquet(out)["sample"]) == {0, 1, 2, 3}


def test_empty_samples_give_an_empty_table() -> None:
    df = pidsmc.sweep(SC, {"robot.mass[0]": np.empty(0)}, controllers=TWO, progress=False)
    assert len(df) == 0 and "iae_1" in df.columns and df.attrs["complete"] is True


def test_manifest_mismatch_is_an_error(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    samples = _samples(6)
    pidsmc.sweep(SC, samples, controllers=["smc"], out=out, progress=False)
    changes: list[tuple[dict[str, Any], str]] = [
        ({"samples": _samples(6, seed=1)}, "samples_sha256"),
        ({"dt": 5e-5}, "dt"),
        ({"seed": 1}, "seed"),
        ({"controllers": ["ctc"]}, "controllers"),
        ({"sc": SC.with_params({"disturbance.scale": 2.0})}, "scenario"),
        ({"chunk_size": 2}, "chunk_size"),
    ]
    for change, key in changes:
        kw: dict[str, Any] = {"sc": SC, "samples": samples, "controllers": ["smc"], **change}
        with pytest.raises(SweepError, match=f"'{key}' differs") as e:
            pidsmc.sweep(out=out, progress=False, **kw)
        assert e.value.parameter == "out" and e.value.key == key  # type: ignore[attr-defined]
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not a pidsmc sweep dataset"):
        pidsmc.sweep(SC, samples, controllers=["smc"], out=other, progress=False)
    assert isinstance(SweepError("x"), pidsmc.PidsmcError)


# --------------------------------------------------------------------------
# Executors


def test_process_pool_identical_to_local(tmp_path: Path) -> None:
    samples = _samples(10, seed=4)
    kw: dict[str, Any] = {"controllers": TWO, "progress": False, "chunk_size": 5, "seed": 9}
    ref = pidsmc.sweep(NOISY, samples, **kw)
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
        got = pidsmc.sweep(NOISY, samples, executor=ex, n_threads=1, out=tmp_path / "r", **kw)
    pd.testing.assert_frame_equal(got, ref)


def test_dask_local_cluster_identical_to_local() -> None:
    distributed = pytest.importorskip("distributed")
    samples = _samples(10, seed=5)
    kw: dict[str, Any] = {"controllers": TWO, "progress": False, "chunk_size": 5, "seed": 9}
    ref = pidsmc.sweep(NOISY, samples, **kw)
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=50,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        got = pidsmc.sweep(NOISY, samples, executor=client.get_executor(), n_threads=1, **kw)
    pd.testing.assert_frame_equal(got, ref)


class _FlakyExecutor(cf.Executor):
    """Runs tasks inline; the 2nd raises, the 3rd comes from "another version"."""

    def __init__(self) -> None:
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        fut: cf.Future[Any] = cf.Future()
        if self.calls == 2:
            fut.set_exception(RuntimeError("worker lost"))
        else:
            res = fn(*args, **kwargs)
            if self.calls == 3:
                res["version"] = "0.0.0"
            fut.set_result(res)
        return fut


def test_executor_failures_are_recorded_then_retried(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    samples = _samples(12, seed=6)
    kw: dict[str, Any] = {"controllers": ["smc"], "progress": False, "chunk_size": 4}
    with pytest.warns(SweepWarning, match="2 of 3 chunks failed"):
        df = pidsmc.sweep(SC, samples, executor=_FlakyExecutor(), out=out, **kw)
    assert len(df) == 12 and df.attrs["complete"] is False
    assert df["status"].tolist() == ["ok"] * 4 + ["failed"] * 8
    errors = df["error"].tolist()
    assert errors[4].startswith("chunk 1 (samples 4..7) failed: RuntimeError: worker lost")
    assert "pidsmc 0.0.0" in errors[8]
    assert df.loc[4:, list(METRIC_COLUMNS)].isna().all().all()
    assert len(_parts(out)) == 1  # failures are not kept: a rerun retries them
    ref = pidsmc.sweep(SC, samples, **kw)
    pd.testing.assert_frame_equal(pidsmc.sweep(SC, samples, out=out, **kw), ref)


# --------------------------------------------------------------------------
# Bad input: clear errors before any run


def _no_run(tmp_path: Path, exc: type[Exception], match: str, **kw: Any) -> Any:
    out = tmp_path / "bad.parquet"
    args: dict[str, Any] = {"sc": SC, "controllers": ["pid_smc"], "progress": False, **kw}
    with pytest.raises(exc, match=match) as e:
        pidsmc.sweep(out=out, **args)
    assert not out.exists()  # nothing ran, nothing written
    return e.value


def test_unknown_path(tmp_path: Path) -> None:
    e = _no_run(
        tmp_path, pidsmc.UnknownParameterError, "robot.mas", samples={"robot.mas[0]": [1.0]}
    )
    assert e.parameter == "robot.mas[0]"


def test_wrong_column_length_and_shape(tmp_path: Path) -> None:
    e = _no_run(
        tmp_path,
        pidsmc.ShapeError,
        r"disturbance.scale: 2 samples, but robot.mass\[0\] has 3",
        samples={"robot.mass[0]": [1.0, 1.1, 1.2], "disturbance.scale": [1.0, 2.0]},
    )
    assert e.parameter == "disturbance.scale"
    e = _no_run(tmp_path, pidsmc.ShapeError, r"robot.mass\[0\]", samples={"robot.mass": [1.0]})
    assert e.parameter == "robot.mass"


def test_nan_names_path_and_sample(tmp_path: Path) -> None:
    samples = _samples(5)
    samples.loc[3, "disturbance.scale"] = np.nan
    e = _no_run(tmp_path, pidsmc.ParameterError, "sample 3: disturbance.scale", samples=samples)
    assert (e.parameter, e.sample) == ("disturbance.scale", 3)


def test_negative_mass_from_a_distribution(tmp_path: Path) -> None:
    samples = sampling.monte_carlo({"robot.mass[1]": stats.norm(0.8, 0.5)}, n=40, seed=0)
    first = int(np.argmax(samples["robot.mass[1]"].to_numpy() <= 0))
    assert samples["robot.mass[1]"][first] <= 0
    e = _no_run(
        tmp_path, pidsmc.ParameterError, rf"sample {first}: robot.mass\[1\]", samples=samples
    )
    assert (e.parameter, e.sample) == ("robot.mass[1]", first)


def test_dt_beyond_stability_bound_of_some_samples(tmp_path: Path) -> None:
    # pid_smc: max dt 5.7e-4 s at robot.mass[2] = 0.5, 4.6e-4 s at 0.1.
    samples = pd.DataFrame({"robot.mass[2]": [0.5, 0.45, 0.1, 0.5]})
    e = _no_run(
        tmp_path, pidsmc.StepSizeError, r"sample 2 \(pid_smc\): dt", samples=samples, dt=5e-4
    )
    assert (e.parameter, e.sample, e.controller) == ("dt", 2, "pid_smc")
    assert e.max_dt < 5e-4
    # validate=False leaves the bound to the chunks: the same error, after chunks 0-1 ran.
    out = tmp_path / "late.parquet"
    with pytest.raises(pidsmc.StepSizeError, match=r"sample 2 \(pid_smc\)") as late:
        pidsmc.sweep(SC, samples, controllers=["pid_smc"], dt=5e-4, chunk_size=1, out=out,
                     validate=False, progress=False)  # fmt: skip
    assert late.value.sample == 2  # type: ignore[attr-defined]
    assert len(_parts(out)) == 2


def test_off_grid_and_other_arguments(tmp_path: Path) -> None:
    e = _no_run(
        tmp_path, pidsmc.OffGridError, "sample 1: t_final", samples={"t_final": [0.05, 0.05005]}
    )
    assert (e.parameter, e.sample) == ("t_final", 1)
    _no_run(
        tmp_path, pidsmc.UnknownControllerError, "foo", samples=_samples(2), controllers=["foo"]
    )
    _no_run(tmp_path, pidsmc.ParameterError, "dt", samples=_samples(2), dt=-1.0)
    _no_run(tmp_path, pidsmc.ParameterTypeError, "numbers", samples={"t_final": ["a"]})


# --------------------------------------------------------------------------
# The TOML command line


def test_cli_runs_the_example_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from pidsmc.sweep_cli import main

    out, csv = tmp_path / "runs.parquet", tmp_path / "table.csv"
    spec = str(ROOT / "examples" / "sweep.toml")
    argv = [spec, "--n", "2", "--out", str(out), "--csv", str(csv), "--no-progress"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "**iae**" in text and "| ctc | ok | 2 |" in text
    table = pd.read_csv(csv)
    assert len(table) == 8 and table["controller"].unique().tolist() == list(pidsmc.CONTROLLERS)
    assert len(_parts(out)) == 4
    assert main(argv) == 0  # resumes: nothing left to run


def _spec(tmp_path: Path, text: str) -> str:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return str(path)


def test_cli_rejects_unknown_keys_naming_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from pidsmc.sweep_cli import SpecError, load_spec, main

    base = 'n = 2\n[overrides]\nt_final = 0.01\n[distributions]\n"robot.mass[0]" = '
    spec = _spec(tmp_path, "samples = 5\n" + base + '{ dist = "uniform", loc = 1, scale = 1 }\n')
    assert main([spec, "--no-progress"]) == 2
    assert "unknown key 'samples'" in capsys.readouterr().err
    for text, key in [
        (base + '{ dist = "unifrom" }\n', "distributions.robot.mass[0].dist"),
        (base + '{ dist = "uniform", lo = 1 }\n', "distributions.robot.mass[0]"),
        ('n = 2\n[grid]\n"t_final" = [0.01]\n', "n"),
        ('[bounds]\n"robot.mass[0]" = [1, 2]\n', "n"),
        ('n = 2\nsampler = "grid"\n[bounds]\n"robot.mass[0]" = [1, 2]\n', "sampler"),
        ('scenario = "mine"\n[grid]\nt_final = [0.01]\n', "scenario"),
        ('[overrides]\n"robot.mas" = 1.0\n[grid]\nt_final = [0.01]\n', "overrides.robot.mas"),
    ]:
        with pytest.raises(SpecError) as e:
            load_spec(_spec(tmp_path, text))
        assert e.value.parameter == key, (text, str(e.value))
    # Errors of the sweep itself (an unknown path) exit with 2 too.
    bad = _spec(tmp_path, base.replace("robot.mass[0]", "robot.mas[0]") + '{ dist = "norm" }\n')
    assert main([bad, "--no-progress"]) == 2
    assert "unknown parameter" in capsys.readouterr().err


def test_cli_spec_samplers(tmp_path: Path) -> None:
    from pidsmc.sweep_cli import load_spec

    kw = load_spec(
        _spec(
            tmp_path,
            'n = 8\nseed = 3\nsampler = "sobol"\ncontrollers = ["ctc"]\n'
            '[bounds]\n"robot.mass[0]" = [0.8, 1.2]\n[overrides.disturbance]\nscale = 0.5\n',
        )
    )
    pd.testing.assert_frame_equal(
        kw["samples"], sampling.sobol({"robot.mass[0]": (0.8, 1.2)}, n=8, seed=3)
    )
    assert kw["sc"].get("disturbance.scale") == 0.5 and kw["controllers"] == ["ctc"]
    grid = load_spec(_spec(tmp_path, '[grid]\n"robot.mass[0]" = [1, 2]\nt_final = [0.1, 0.2]\n'))
    assert grid["samples"].shape == (4, 2) and grid["out"] is None


@pytest.mark.parametrize("name", pidsmc.scenarios.names())
def test_cli_spec_scenario_is_the_named_case(tmp_path: Path, name: str) -> None:
    from pidsmc.sweep_cli import load_spec

    text = f'scenario = "{name}"\n[grid]\n"robot.mass[0]" = [1.0]\n'
    kw = load_spec(_spec(tmp_path, text))
    assert kw["sc"].to_json() == pidsmc.scenarios.get(name).to_json()
    # With [overrides] on top of the case, not of the paper's scenario.
    text = f'scenario = "{name}"\n[overrides]\nt_final = 0.5\n[grid]\n"robot.mass[0]" = [1.0]\n'
    sc = load_spec(_spec(tmp_path, text))["sc"]
    assert sc.to_json() == pidsmc.scenarios.get(name).with_params({"t_final": 0.5}).to_json()


def test_cli_spec_scenario_paper_is_the_default(tmp_path: Path) -> None:
    from pidsmc.sweep_cli import load_spec

    grid = '[grid]\n"robot.mass[0]" = [1.0]\n'
    paper = pidsmc.paper_scenario().to_json()
    assert load_spec(_spec(tmp_path, grid))["sc"].to_json() == paper
    assert load_spec(_spec(tmp_path, 'scenario = "paper"\n' + grid))["sc"].to_json() == paper


def test_cli_spec_errors_name_the_key_and_the_allowed_values(tmp_path: Path) -> None:
    from pidsmc.sweep_cli import SpecError, load_spec

    base = 'n = 2\n[distributions]\n"robot.mass[0]" = { dist = "uniform", loc = 1, scale = 1 }\n'
    for text, key, words in [
        ('scenario = "mine"\n', "scenario", ["'mine'", *pidsmc.scenarios.names(), "paper"]),
        ('controllers = ["pid"]\n', "controllers", ["'pid'", *pidsmc.CONTROLLERS]),
        ('sampler = "halton"\n', "sampler", ["'halton'", "'sobol'", "'latin_hypercube'"]),
        ("dt = -1.0\n", "dt", ["dt = -1.0", "greater than 0"]),
        ('n_threads = "2"\n', "n_threads", ["n_threads = '2'", "integer"]),
        ("seed = true\n", "seed", ["seed = True", "integer"]),
    ]:
        with pytest.raises(SpecError) as e:
            load_spec(_spec(tmp_path, text + base))
        assert e.value.parameter == key, (text, str(e.value))
        assert all(w in str(e.value) for w in words), (text, str(e.value))

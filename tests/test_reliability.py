"""Issue 9's ten classes, one section each: nothing mixed, nothing lost,
every bad input named, every long call stoppable.

1. a sweep owns its ``out`` (two processes), parts verifiably its own;
2. an executor's results are checked (a lying executor);
3. ``n_threads`` bounded; 4. sizes bounded before any work;
5. Ctrl-C latency (measured, generous bound) and finished samples kept;
6. aliasing sample columns refused; 7. one numeric rule (no coercion);
8. read-only results; 9. CLI exit codes; 10. messages that say what is wrong.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

import pidsmc
from pidsmc import _core, cli, sampling
from pidsmc import sweep as _sweep_fn
from pidsmc.errors import ParameterError, ParameterTypeError
from pidsmc.sweeps import METRIC_COLUMNS, SweepError, SweepWarning
from pidsmc.sweeps import execute as SWEEP  # the module whose run_chunk the sweep calls

ROOT = Path(__file__).resolve().parents[1]
SC = pidsmc.paper_scenario().with_params({"t_final": 0.05})


def _masses(n: int, lo: float = 0.8) -> dict[str, Any]:
    return {"robot.mass[0]": np.linspace(lo, lo + 0.4, n)}


# --------------------------------------------------------------------------
# 1. Two sweeps, one out


_HOLDER = """
import sys, numpy as np, pidsmc
sc = pidsmc.paper_scenario().with_params({"t_final": 0.5})
samples = {"robot.mass[0]": np.linspace(0.8, 1.2, int(sys.argv[2]))}
pidsmc.sweep(sc, samples, controllers=["smc"], out=sys.argv[1], chunk_size=2, progress=False)
"""


def test_a_second_process_is_refused_naming_the_holder(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    a = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out), "1000"], cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("part-*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert a.poll() is None, "the first sweep ended before the test could race it"
        sc = pidsmc.paper_scenario().with_params({"t_final": 0.5})
        # The same sweep (which would resume) and another one (other samples).
        for samples in (_masses(1000), _masses(1000, lo=0.5)):
            assert a.poll() is None
            with pytest.raises(SweepError, match=f"another sweep \\(pid {a.pid} on ") as e:
                pidsmc.sweep(
                    sc, samples, controllers=["smc"], out=out, chunk_size=2, progress=False
                )
            assert e.value.parameter == "out"
    finally:
        assert a.wait(timeout=120) == 0
    # The holder's dataset is whole and its own.
    df = pd.read_parquet(out)
    assert df["sample"].tolist() == list(range(1000))
    np.testing.assert_array_equal(df["robot.mass[0]"], np.linspace(0.8, 1.2, 1000))
    # The lock went with the holder: the same sweep now resumes (nothing to run).
    samples = {"robot.mass[0]": np.linspace(0.8, 1.2, 1000)}
    again = pidsmc.sweep(sc, samples, controllers=["smc"], out=out, chunk_size=2, progress=False)
    assert len(again) == 1000 and again.attrs["complete"]


def test_a_part_from_another_sweep_is_refused_on_resume(tmp_path: Path) -> None:
    kw: dict[str, Any] = {"controllers": ["smc"], "chunk_size": 4, "progress": False}
    mine, theirs = tmp_path / "mine", tmp_path / "theirs"
    pidsmc.sweep(SC, _masses(8), out=mine, **kw)
    pidsmc.sweep(SC, _masses(8, lo=0.5), out=theirs, **kw)
    # Same controller, same indices, other samples: only the hash tells.
    part = "part-00-000001.parquet"
    (mine / part).write_bytes((theirs / part).read_bytes())
    with pytest.raises(SweepError, match=r"not made by this sweep's samples 4\.\.7"):
        pidsmc.sweep(SC, _masses(8), out=mine, **kw)


# --------------------------------------------------------------------------
# 2. A lying executor


class _Lying(cf.Executor):
    """Runs each task here, then hands back ``tamper(result)`` for chunk 0."""

    def __init__(self, tamper: Callable[[dict[str, Any]], Any]) -> None:
        self.tamper = tamper

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        fut: cf.Future[Any] = cf.Future()
        res = fn(*args, **kwargs)
        fut.set_result(self.tamper(res) if args[0].start == 0 else res)
        return fut


def _short(r: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (v[:-1] if hasattr(v, "__len__") and not isinstance(v, str) else v) for k, v in r.items()
    }


_LIES: dict[str, Callable[[dict[str, Any]], Any]] = {
    "a row short": _short,
    "a column missing": lambda r: {k: v for k, v in r.items() if k != "status"},
    "not a dict": lambda r: list(r.values()),
    "other samples": lambda r: {**r, "sample": np.asarray(r.get("sample", np.arange(4))) + 4},
    "a bad status": lambda r: {**r, "status": ["fine"] * len(r["status"])},
    "a wrong shape": lambda r: {**r, "iae": np.asarray(r["iae"])[:, :2]},
}


@pytest.mark.parametrize("lie", list(_LIES))
def test_a_lying_executor_gives_failed_rows_never_a_short_table(lie: str, tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    kw: dict[str, Any] = {"controllers": ["smc"], "chunk_size": 4, "progress": False, "out": out}
    with pytest.warns(SweepWarning, match="malformed result"):
        df = pidsmc.sweep(SC, _masses(12), executor=_Lying(_LIES[lie]), **kw)
    assert df["sample"].tolist() == list(range(12))
    assert (df["status"] == "failed").tolist() == [True] * 4 + [False] * 8
    assert not df.attrs["complete"]
    assert not (out / "part-00-000000.parquet").exists()  # never written
    # An honest rerun fills the gap and equals a sweep that never met the liar.
    ref = pidsmc.sweep(SC, _masses(12), controllers=["smc"], chunk_size=4, progress=False)
    pd.testing.assert_frame_equal(pidsmc.sweep(SC, _masses(12), **kw), ref)


# --------------------------------------------------------------------------
# 3. n_threads


def test_n_threads_beyond_the_bound_is_refused_before_any_thread() -> None:
    cap = _core.max_threads()
    assert cap == 4 * (os.cpu_count() or 1) or cap % 4 == 0  # 4 x the usable CPUs
    for call in (
        lambda t: pidsmc.sweep(SC, _masses(2), controllers=["smc"], n_threads=t, progress=False),
        lambda t: _core.run_batch(SC, "smc", ["robot.mass[0]"], [np.ones(2)], n_threads=t),
        lambda t: _core.validate_batch(SC, "smc", ["robot.mass[0]"], [np.ones(2)], n_threads=t),
    ):
        with pytest.raises(ParameterError, match=f"n_threads = {cap + 1}: .*CPUs") as e:
            call(cap + 1)
        assert e.value.parameter == "n_threads"
    df = pidsmc.sweep(SC, _masses(2), controllers=["smc"], n_threads=cap, progress=False)
    assert len(df) == 2


def _batch_iae(threads: int) -> list[list[float]]:
    out = _core.run_batch(
        SC, "smc", ["robot.mass[0]"], [np.linspace(0.9, 1.1, 4)], n_threads=threads
    )
    iae: list[list[float]] = np.asarray(out["iae"]).tolist()
    return iae


@pytest.mark.skipif(sys.platform != "linux", reason="fork is the default start method on Linux")
def test_a_lent_worker_pool_serves_later_calls_and_a_forked_child() -> None:
    # A batch call gives its rayon pool back for the next one with the same
    # n_threads (crates/pidsmc-py/src/pools.rs). A child forked after that
    # (multiprocessing's default here) inherits the idle pools but not
    # their threads: its calls must build their own, not wait on threads
    # that do not exist. Same rows whatever the count or the process.
    ref = {t: _batch_iae(t) for t in (2, 1)}
    assert _batch_iae(2) == ref[2] == ref[1] and _batch_iae(1) == ref[1]
    ctx = multiprocessing.get_context("fork")
    with warnings.catch_warnings():
        # Python 3.12+ warns that forking a process with threads may
        # deadlock: the very case this test makes sure does not.
        warnings.simplefilter("ignore", DeprecationWarning)
        with ctx.Pool(1) as workers:
            for t in (2, 1, 2):
                assert workers.apply_async(_batch_iae, (t,)).get(timeout=120) == ref[t]


# --------------------------------------------------------------------------
# 4. Sizes


def test_a_grid_too_large_is_refused_before_it_is_built() -> None:
    values = {f"p{i}": list(np.linspace(1, 2, 10)) for i in range(12)}
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"rows .* = 1e\+12 exceeds the limit of 1e\+07"):
        sampling.grid(values)
    assert time.perf_counter() - start < 1.0
    small = {"robot.mass[0]": [1.0, 2.0, 3.0], "robot.mass[1]": [1.0, 2.0, 3.0]}
    with pytest.raises(ParameterError, match="max_rows="):
        sampling.grid(small, max_rows=8)
    assert sampling.grid(small, max_rows=9).shape == (9, 2)
    assert sampling.MAX_GRID_ROWS == 10_000_000


def test_a_run_too_long_is_refused_before_it_starts() -> None:
    sc = pidsmc.paper_scenario()
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"1e-12 s = 10000000000000 RK4 steps .*max_steps="):
        pidsmc.simulate(sc, "pid_smc", dt=1e-12)
    with pytest.raises(ParameterError, match="max_steps="):
        pidsmc.sweep(sc, _masses(2), controllers=["smc"], dt=1e-10, progress=False)
    assert time.perf_counter() - start < 1.0
    short = sc.with_params({"t_final": 0.01})  # 100 steps at dt = 1e-4
    with pytest.raises(ParameterError, match="exceeds the limit of 99"):
        pidsmc.simulate(short, "smc", max_steps=99)
    assert pidsmc.simulate(short, "smc", max_steps=100).steps == 100
    with pytest.raises(ParameterError, match="exceeds the limit of 99"):
        pidsmc.sweep(short, _masses(2), controllers=["smc"], max_steps=99, progress=False)
    with pytest.raises(ParameterError, match=r"runs \(samples x controllers\) = 4 exceeds"):
        pidsmc.sweep(short, _masses(2), controllers=["smc", "ctc"], max_runs=3, progress=False)
    assert _core.MAX_STEPS == 10**8


# --------------------------------------------------------------------------
# 5. Ctrl-C


@contextmanager
def _sigint_after(ready: threading.Event, delay: float) -> Iterator[list[float]]:
    """Send this process a SIGINT ``delay`` s after ``ready`` is set; yield its time."""
    fired: list[float] = []

    def fire() -> None:
        if ready.wait(timeout=60):
            time.sleep(delay)
            fired.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    thread = threading.Thread(target=fire)
    thread.start()
    try:
        yield fired
    finally:
        thread.join()
        signal.signal(signal.SIGINT, old)


#: The bound of the latency tests: the goal is 0.5 s at any horizon; the
#: machine running the tests may be loaded.
LATENCY = 1.0

#: Samples of the 0.5 s horizon runs that Ctrl-C stops 0.3 s in: enough
#: work (over a second on two cores with the AVX2 lane kernel, a few
#: times more on baseline SSE2) that the signal always comes while they run.
CHUNK = 6000


def test_ctrl_c_stops_a_short_horizon_sweep_fast_and_keeps_finished_samples(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Issue 9's case: a 0.5 s horizon (5,000 steps, under the 8,192 steps
    # between polls inside a run), one chunk of many samples in progress.
    sc = pidsmc.paper_scenario().with_params({"t_final": 0.5})
    samples = _masses(CHUNK)
    out = tmp_path / "runs.parquet"
    running = threading.Event()
    real = SWEEP.run_chunk

    def run_chunk(task: Any) -> Any:
        running.set()
        return real(task)

    monkeypatch.setattr(SWEEP, "run_chunk", run_chunk)
    kw: dict[str, Any] = {"controllers": ["smc"], "chunk_size": CHUNK, "progress": False}
    with _sigint_after(running, 0.3) as fired:
        with pytest.warns(SweepWarning, match="interrupted"):
            df = pidsmc.sweep(sc, samples, out=out, **kw)
        returned = time.perf_counter()
    latency = returned - fired[0]
    assert latency < LATENCY, f"stopped {latency:.2f} s after Ctrl-C"
    assert not df.attrs["complete"]
    assert 0 < len(df) < CHUNK, len(df)  # the finished samples of the chunk in progress
    assert set(df["status"]) == {"ok"}
    # They are on disk, marked; resuming runs only the others and equals an
    # uninterrupted sweep.
    on_disk = pd.read_parquet(out)
    assert (on_disk["status"] == "interrupted").sum() == CHUNK - len(df)
    monkeypatch.setattr(SWEEP, "run_chunk", real)
    resumed = pidsmc.sweep(sc, samples, out=out, **kw)
    ref = pidsmc.sweep(sc, samples, **kw)
    pd.testing.assert_frame_equal(resumed, ref)
    healed = pd.read_parquet(out)  # the marked rows were replaced in place
    assert healed["sample"].tolist() == list(range(CHUNK)) and set(healed["status"]) == {"ok"}
    np.testing.assert_array_equal(healed[list(METRIC_COLUMNS)], ref[list(METRIC_COLUMNS)])


def test_ctrl_c_stops_a_validation_fast() -> None:
    sc = pidsmc.paper_scenario()
    # Some 2.3 s of checks on two cores (about 11.5 us each on AVX2; 40,000
    # had been enough at 45 us, and finished before the signal came at 11).
    cols: list[Any] = [np.linspace(0.8, 1.2, 400_000)]
    started = threading.Event()
    with _sigint_after(started, 0.3) as fired:
        started.set()
        begin = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            _core.validate_batch(sc, "pid_smc", ["robot.mass[0]"], cols)
        returned = time.perf_counter()
    assert returned - begin > 0.25  # it was running when the signal came
    assert returned - fired[0] < LATENCY


def test_ctrl_c_stops_a_long_run_fast_after_its_warning() -> None:
    sc = pidsmc.paper_scenario().with_params({"t_final": 2.0})
    started = threading.Event()
    with _sigint_after(started, 0.3) as fired:
        started.set()
        with (
            pytest.warns(pidsmc.errors.LongRunWarning, match=r"20000000 RK4 steps .*, about 20 s"),
            pytest.raises(KeyboardInterrupt),
        ):
            pidsmc.simulate(sc, "smc", dt=1e-7)
        returned = time.perf_counter()
    assert returned - fired[0] < LATENCY


def test_run_batch_interrupted_hands_back_the_finished_rows() -> None:
    # 2 s: the runs (not the validation of the 1,500 samples before them)
    # are still going 0.3 s in, even on the AVX2 lane kernel.
    sc = pidsmc.paper_scenario().with_params({"t_final": 2.0})
    started = threading.Event()
    with _sigint_after(started, 0.3):
        started.set()
        with pytest.raises(KeyboardInterrupt) as e:
            _core.run_batch(sc, "smc", ["robot.mass[0]"], [np.linspace(0.8, 1.2, 1500)])
    partial = e.value.partial  # type: ignore[attr-defined]
    status = np.array(partial["status"])
    assert set(status) == {"ok", "interrupted"} and (status == "ok").any()
    iae = np.asarray(partial["iae"])
    assert np.isfinite(iae[status == "ok"]).all() and np.isnan(iae[status != "ok"]).all()


# --------------------------------------------------------------------------
# 6. Aliasing


@pytest.mark.parametrize(
    "cols",
    [
        {"robot.mass[0]": np.ones(2), "robot.mass[ 0 ]": np.ones(2)},
        {"robot.mass": np.ones((2, 3)), "robot.mass[0]": np.ones(2)},
        {"disturbance.amplitude[1, 0]": np.ones(2), "disturbance.amplitude[3]": np.ones(2)},
        {"disturbance.amplitude[1][0]": np.ones(2), "disturbance.amplitude[1,0]": np.ones(2)},
    ],
)
def test_columns_writing_one_element_are_refused(cols: dict[str, Any]) -> None:
    with pytest.raises(ParameterError, match=r"same parameter element|appears twice"):
        pidsmc.sweep(SC, cols, controllers=["smc"], progress=False)
    paths = list(cols)
    with pytest.raises(ParameterError, match="same parameter element"):
        _core.run_batch(SC, "smc", paths, list(cols.values()))


def test_paths_are_normalised() -> None:
    df = pidsmc.sweep(
        SC, pd.DataFrame({"robot.mass[ 0 ]": [0.9, 1.1]}), controllers=["smc"], progress=False
    )
    assert "robot.mass[0]" in df.columns
    with pytest.raises(ParameterError, match="appears twice"):
        sampling.grid({"robot.mass[0]": [1.0], " robot.mass[0] ": [2.0]})
    assert list(sampling.grid({"disturbance.amplitude[1][0]": [1.0]})) == [
        "disturbance.amplitude[1, 0]"
    ]


# --------------------------------------------------------------------------
# 7. One numeric rule


BAD_NUMBERS: dict[str, Any] = {
    "bool": True,
    "numpy bool": np.bool_(True),
    "bool array": np.array([True, False, True]),
    "complex": 1 + 0j,
    "complex array": np.array([1 + 2j, 1, 1]),
    "datetime64": np.array(["2024-01-01"] * 3, dtype="datetime64[D]"),
    "timedelta64": np.timedelta64(1, "s"),
    "numeric string": "1.0",
    "string array": np.array(["1.0", "1.0", "1.0"]),
    "masked array": np.ma.masked_array([1.0, 2.0, 3.0], mask=[False, True, False]),
    "list with a bool": [1.0, True, 1.0],
    "list with a string": [1.0, "1", 1.0],
}


def _entry_points() -> dict[str, Callable[[Any], Any]]:
    robot = pidsmc.paper_scenario().robot
    return {
        "with_params": lambda v: SC.with_params({"robot.mass": v}),
        "simulate dt": lambda v: pidsmc.simulate(SC, "smc", dt=v),
        "robot method": lambda v: robot.mass_matrix(v),
        "controller gain": lambda v: pidsmc.PidSmc().with_params({"kp": v}),
        "sampling.grid": lambda v: sampling.grid({"robot.mass[0]": v}),
        "sampling bounds": lambda v: sampling.sobol({"robot.mass[0]": v}, 4, seed=0),
        "sweep column": lambda v: pidsmc.sweep(SC, {"robot.mass[0]": v}, progress=False),
        "run_batch column": lambda v: _core.run_batch(SC, "smc", ["robot.mass[0]"], [v]),
    }


@pytest.mark.parametrize("kind", list(BAD_NUMBERS))
@pytest.mark.parametrize("entry", list(_entry_points()))
def test_only_real_numbers_pass_the_boundary(entry: str, kind: str) -> None:
    with pytest.raises(ParameterTypeError) as e:
        _entry_points()[entry](BAD_NUMBERS[kind])
    assert e.value.parameter, "the error names no parameter"


def test_real_numbers_of_every_kind_still_pass() -> None:
    for v in (1, 1.0, np.float32(1.5), np.int64(2), [1, 1, 1], np.array([1, 2, 3], np.int8)):
        SC.with_params({"robot.mass": v})
    assert pidsmc.simulate(SC, "smc", dt=np.float64(1e-4), seed=np.uint64(3)).status == "ok"


# --------------------------------------------------------------------------
# 8. Read-only results


def test_sim_result_arrays_are_read_only() -> None:
    r = pidsmc.simulate(SC, "pid_smc", record_every=10)
    before = r.metrics()
    for name in (
        "iae",
        "isv",
        "max_error",
        "chattering",
        "t",
        "q",
        "qd",
        "q_des",
        "e",
        "u",
        "u_cmd",
    ):
        arr = getattr(r, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 999.0
    assert r.metrics() == before
    np.copy(r.iae)[0] = 999.0  # a copy is the user's to change


# --------------------------------------------------------------------------
# 9. The CLI


def _spec(tmp_path: Path, body: str, name: str = "spec.toml") -> str:
    path = tmp_path / name
    path.write_text('n = 4\ncontrollers = ["smc"]\n[overrides]\nt_final = 0.01\n' + body)
    return str(path)


_GOOD = '[distributions]\n"robot.mass[0]" = { dist = "uniform", loc = 0.8, scale = 0.4 }\n'


def _cli_cases(tmp_path: Path) -> dict[str, list[str]]:
    afile = tmp_path / "afile"
    afile.write_text("x")
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"n = 4\n# \xff\xfe\n")
    grid = tmp_path / "grid.toml"  # 12 paths of 10 values: 1e12 rows
    grid.write_text(
        "[grid]\n"
        + "".join(
            f'"{p}[{j}]" = [{", ".join(str(1 + 0.1 * k) for k in range(10))}]\n'
            for p in ("robot.mass", "robot.length", "robot.viscous", "robot.coulomb")
            for j in range(3)
        )
    )
    good = _spec(tmp_path, _GOOD, "good.toml")
    return {
        "reproduce --dt inf": ["reproduce", "-q", "--dt", "inf"],
        "reproduce --dt nan": ["reproduce", "-q", "--dt", "nan"],
        "reproduce --dt beyond every stability bound": ["reproduce", "-q", "--dt", "0.05"],
        "reproduce --dt off the grid": ["reproduce", "-q", "--dt", "3e-4"],
        "reproduce --t-final inf": ["reproduce", "-q", "--t-final", "inf"],
        "reproduce --out a file": ["reproduce", "-q", "--out", str(afile)],
        "sweep scale = -1": ["sweep", _spec(tmp_path, _GOOD.replace("0.4", "-1"), "neg.toml")],
        "sweep non-UTF-8 spec": ["sweep", str(latin)],
        "sweep --out under a file": ["sweep", good, "--out", str(afile / "runs")],
        "sweep --out a file": ["sweep", good, "--out", str(afile)],
        "sweep --csv in a missing directory": [
            "sweep",
            good,
            "--csv",
            str(tmp_path / "no" / "x.csv"),
        ],
        "sweep --plot unknown extension": ["sweep", good, "--plot", str(tmp_path / "x.xyz")],
        "sweep [grid] of 1e12 rows": ["sweep", str(grid)],
        "sweep n_threads 1e6": ["sweep", good, "--n-threads", "1000000"],
    }


def test_cli_bad_input_exits_2_with_one_line_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from pidsmc.reproduce import runs as report

    def no_work(*a: Any, **k: Any) -> Any:
        raise AssertionError("work started")

    monkeypatch.setattr(SWEEP, "run_chunk", no_work)
    monkeypatch.setattr(report, "run_all", no_work)
    for case, argv in _cli_cases(tmp_path).items():
        code = cli.main(argv)
        err = capsys.readouterr().err
        assert code == 2, f"{case}: exit {code}, {err!r}"
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1 and "error" in lines[0], f"{case}: {err!r}"


def test_cli_output_failing_after_the_sweep_keeps_the_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def full_disk(*a: Any, **k: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", full_disk)
    out = tmp_path / "runs.parquet"
    spec = _spec(tmp_path, _GOOD)
    code = cli.main(
        ["sweep", spec, "--no-progress", "--out", str(out), "--csv", str(tmp_path / "t.csv")]
    )
    captured = capsys.readouterr()
    assert code == 1
    assert "No space left" in captured.err and str(out) in captured.err
    assert "| smc |" in captured.out  # the summary was printed
    assert len(pd.read_parquet(out)) == 4  # and the runs are kept


# --------------------------------------------------------------------------
# 10. Messages


def test_every_listed_parameter_can_be_read() -> None:
    sc = pidsmc.paper_scenario()
    for path, value in sc.params().items():
        got = sc.get(path)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(got, value)
        else:
            assert got == value, path
    assert sc.get("measurement.mode") == "ideal"
    assert sc.get("robot.variant") == "consistent"


def test_messages_name_the_problem() -> None:
    with pytest.raises(
        ParameterError, match=r"^seed = 18446744073709551616: must be .*2\*\*64"
    ) as e:
        pidsmc.simulate(SC, "smc", seed=2**64)
    assert not isinstance(e.value, TypeError)
    with pytest.raises(ParameterError) as e2:
        SC.with_params({"robot.mass[0]": -1e300})
    assert "-1e300" in str(e2.value) and len(str(e2.value)) < 80
    d = json.loads(SC.to_json())
    d["trajectory"]["amplitude"] = d["trajectory"]["amplitude"][:-1]
    with pytest.raises(pidsmc.ShapeError, match=r"trajectory.amplitude: expected \(3, 3\)"):
        pidsmc.Scenario.from_json(json.dumps(d))
    d = json.loads(SC.to_json())
    d["disturbance"]["t_on"] = d["disturbance"]["t_on"][:-1]
    with pytest.raises(pidsmc.ShapeError, match=r"^disturbance.t_on: expected \(3,\)"):
        pidsmc.Scenario.from_json(json.dumps(d))


@pytest.mark.parametrize(
    ("arg", "value"), [("executor", 3), ("controllers", 3), ("out", 3), ("n_threads", 1.5)]
)
def test_wrong_types_are_named_up_front(arg: str, value: Any) -> None:
    with pytest.raises(ParameterTypeError) as e:
        _sweep_fn(SC, _masses(2), progress=False, **{arg: value})
    assert e.value.parameter == arg


def test_an_unwritable_out_fails_before_any_chunk(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[Any] = []
    monkeypatch.setattr(SWEEP, "run_chunk", lambda task: calls.append(task))
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(SweepError, match="out="):
        pidsmc.sweep(SC, _masses(2), controllers=["smc"], out=afile / "runs", progress=False)
    assert calls == []


def test_reproduce_output_failing_after_the_runs_keeps_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from pidsmc import report

    def full_disk(*a: Any, **k: Any) -> Any:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report.Report, "write", full_disk)
    code = cli.main(["reproduce", "-q", "--t-final", "0.05", "--out", str(tmp_path / "r")])
    captured = capsys.readouterr()
    assert code == 1
    assert "No space left" in captured.err
    assert "pid_smc" in captured.out and "IAE" in captured.out  # the tables were printed

"""Monte Carlo robustness sweeps: many uncertain closed loops, in chunks.

:func:`sweep` runs every sample of a parameter table (see
:mod:`pidsmc.sampling`) under one or more controllers on the Rust batch
runner and returns one row of metrics per (controller, sample).

>>> import pidsmc
>>> from scipy import stats
>>> sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
>>> samples = pidsmc.sampling.monte_carlo({"robot.mass[0]": stats.uniform(0.8, 0.4)}, 8, seed=0)
>>> df = pidsmc.sweep(sc, samples, controllers=["pid_smc", "smc"], progress=False)
>>> df.shape[0], list(df.status.unique())
(16, ['ok'])

The notes on validation, chunks, Ctrl-C, results on disk and resume,
executors and clusters, and randomness are in the docstring of
:func:`sweep` (``help(pidsmc.sweep)``; ``pidsmc.sweep`` is the function,
this module is ``sys.modules["pidsmc.sweep"]``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import math
import os
import signal
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt
import pandas as pd
from tqdm import tqdm

from pidsmc import _core
from pidsmc._core import Ctc, Iosmc, PidSmc, Scenario, Smc
from pidsmc.errors import (
    ParameterError,
    ParameterTypeError,
    PidsmcError,
    ShapeError,
    StepSizeError,
)

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = [
    "METRICS",
    "METRIC_COLUMNS",
    "ChunkTask",
    "ControllerLike",
    "SweepError",
    "SweepWarning",
    "default_chunk_size",
    "run_chunk",
    "sweep",
]

#: A controller: a name of :data:`pidsmc.CONTROLLERS` or a controller object.
ControllerLike: TypeAlias = "str | PidSmc | Ctc | Smc | Iosmc"

#: The metric families of a run, each with one column per link (``iae_1``...).
METRICS = ("iae", "isv", "max_error", "chattering")

#: The metric columns of a sweep table, in order.
METRIC_COLUMNS = tuple(f"{m}_{j}" for m in METRICS for j in (1, 2, 3))

_CONTROLLER_TYPES = (PidSmc, Ctc, Smc, Iosmc)
_MANIFEST = "_manifest.json"
_FORMAT = "pidsmc-sweep/1"
_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]


class SweepError(PidsmcError):
    """A sweep cannot run or resume: ``out`` holds another sweep, or is corrupt."""


class SweepWarning(UserWarning):
    """A sweep returned an incomplete table (interrupted, or failed chunks)."""


# --------------------------------------------------------------------------
# The task shipped to executors


@dataclasses.dataclass(frozen=True)
class ChunkTask:
    """One (chunk, controller) pair of a sweep: everything a worker needs.

    Attributes
    ----------
    scenario_json : str
        The base scenario, ``Scenario.to_json()``.
    controller : str
        A controller name, or a controller's ``to_json()`` if
        ``controller_is_json``.
    controller_is_json : bool
        Whether ``controller`` is JSON.
    paths : tuple of str
        The parameter paths overridden per sample.
    columns : tuple of numpy.ndarray
        One ``float64`` array per path, shape ``(len, *shape)``.
    dt : float
        RK4 step, s.
    n_threads : int or None
        Worker threads of the batch runner (None: all cores).
    seed : int
        Measurement-noise seed of the sweep.
    start : int
        Global index of the chunk's first sample (its noise stream).
    """

    scenario_json: str
    controller: str
    controller_is_json: bool
    paths: tuple[str, ...]
    columns: tuple[_F64, ...]
    dt: float
    n_threads: int | None
    seed: int
    start: int
    #: True if the samples were validated up front (``sweep(validate=True)``),
    #: so the chunk skips the per-sample checks instead of paying them twice.
    prevalidated: bool = False


def run_chunk(task: ChunkTask) -> dict[str, Any]:
    """Run one chunk on the Rust batch runner (the task executors receive).

    A top-level function of picklable arguments, so any
    :class:`concurrent.futures.Executor` can run it.

    Parameters
    ----------
    task : ChunkTask

    Returns
    -------
    dict
        What ``pidsmc._core.run_batch`` returns, plus ``"version"``: the
        pidsmc version of the process that ran it.
    """
    scenario = Scenario.from_json(task.scenario_json)
    controller: ControllerLike = (
        _core._controller_from_json(task.controller) if task.controller_is_json else task.controller
    )
    result = _core.run_batch(
        scenario,
        controller,
        list(task.paths),
        list(task.columns),
        dt=task.dt,
        n_threads=task.n_threads,
        validate=not task.prevalidated,
        check_stability=not task.prevalidated,
        seed=task.seed,
        first_index=task.start,
    )
    result["version"] = _core.__version__
    return result


# --------------------------------------------------------------------------
# Inputs


@dataclasses.dataclass(frozen=True)
class _Controller:
    label: str
    obj: ControllerLike

    @property
    def wire(self) -> tuple[str, bool]:
        if isinstance(self.obj, str):
            return self.obj, False
        return self.obj.to_json(), True

    def manifest(self) -> dict[str, Any]:
        text, is_json = self.wire
        return {"label": self.label, "spec": json.loads(text) if is_json else text}


def _controllers(
    sc: Scenario,
    controllers: Sequence[ControllerLike] | Mapping[str, ControllerLike] | None,
) -> list[_Controller]:
    if controllers is None:
        from pidsmc import CONTROLLERS

        controllers = list(CONTROLLERS)
    if isinstance(controllers, str) or isinstance(controllers, _CONTROLLER_TYPES):
        controllers = [controllers]
    if isinstance(controllers, Mapping):
        items = [(str(k), v) for k, v in controllers.items()]
    else:
        items = [(c if isinstance(c, str) else getattr(c, "name", repr(c)), c) for c in controllers]
    if not items:
        raise ParameterError("controllers: give at least one controller", "controllers")
    out: list[_Controller] = []
    seen: set[str] = set()
    for label, c in items:
        if not isinstance(c, str) and not isinstance(c, _CONTROLLER_TYPES):
            raise ParameterTypeError(
                "controllers: expected names (pidsmc.CONTROLLERS) or PidSmc/Ctc/Smc/Iosmc "
                f"objects, got {c!r}",
                "controllers",
            )
        if label in seen:
            raise ParameterError(
                f"controllers: the label {label!r} appears twice; pass a dict "
                "{label: controller} to tell them apart",
                "controllers",
                value=label,
            )
        seen.add(label)
        # Checks the name (UnknownControllerError) and the gains.
        _core.max_stable_dt(sc, c)
        out.append(_Controller(label, c))
    return out


def _check_dt(dt: float) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
        raise ParameterTypeError(f"dt: expected a number of seconds, got {dt!r}", "dt", value=dt)
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt = {dt}: must be finite and > 0", "dt", value=dt)
    return dt


def _check_int(name: str, value: int | None, minimum: int, allow_none: bool) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(f"{name}: expected an integer, got {value!r}", name, value=value)
    if value < minimum:
        raise ParameterError(
            f"{name} = {value}: must be >= {minimum}",
            name,
            value=int(value),
            allowed=f">= {minimum}",
        )
    return int(value)


def default_chunk_size(n: int) -> int:
    """The default chunk size for ``n`` samples: ``clamp(ceil(n / 100), 256, 4096)``, <= n.

    About a hundred chunks per controller for large sweeps (fine progress,
    little work lost to a kill), at least 256 samples per call: each call
    ends with its threads finishing their last blocks at different times,
    and with 64-sample chunks that idle tail cost ~5 % of a sweep.
    """
    return max(1, min(n, min(4096, max(256, math.ceil(n / 100)))))


@dataclasses.dataclass(frozen=True)
class _Samples:
    paths: list[str]
    columns: list[_F64]  # (n, *shape) float64
    frame: pd.DataFrame  # the sample columns of the output table
    n: int

    def chunk(self, start: int, stop: int) -> tuple[_F64, ...]:
        return tuple(np.ascontiguousarray(c[start:stop]) for c in self.columns)

    def sha256(self) -> str:
        h = hashlib.sha256()
        for p, c in zip(self.paths, self.columns, strict=True):
            h.update(json.dumps([p, list(c.shape)]).encode())
            h.update(np.ascontiguousarray(c, dtype="<f8").tobytes())
        return h.hexdigest()


def _as_float_column(path: str, values: Any) -> _F64:
    kind = getattr(values, "dtype", np.dtype(object)).kind
    if kind in "USb" or (kind == "O" and any(isinstance(v, (str, bytes, bool)) for v in values)):
        raise ParameterTypeError(f"{path}: sample values must be numbers, got {values!r:.60}", path)
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.dtype == object:
        # An object column of per-sample arrays (a whole-array path).
        try:
            arr = np.stack([np.asarray(v, dtype=np.float64) for v in values])
        except (TypeError, ValueError) as exc:
            raise ParameterTypeError(
                f"{path}: sample values must be numbers (or arrays of numbers): {exc}", path
            ) from None
    return arr


def _samples(sc: Scenario, samples: pd.DataFrame | Mapping[str, npt.ArrayLike]) -> _Samples:
    if isinstance(samples, pd.DataFrame):
        names = list(samples.columns)
        raw: dict[str, Any] = {}
        for name in names:
            if not isinstance(name, str):
                raise ParameterTypeError(
                    f"samples: column names must be parameter paths, got {name!r}", "samples"
                )
        if len(set(names)) != len(names):
            dup = next(p for p in names if names.count(p) > 1)
            raise ParameterError(f"samples: the column {dup!r} appears twice", dup)
        for name in names:
            raw[name] = samples[name].to_numpy()
    elif isinstance(samples, Mapping):
        raw = {}
        for name, v in samples.items():
            if not isinstance(name, str):
                raise ParameterTypeError(
                    f"samples: keys must be parameter paths, got {name!r}", "samples"
                )
            raw[name] = v
    else:
        raise ParameterTypeError(
            "samples: expected a pandas DataFrame (pidsmc.sampling) or a dict of columns, "
            f"got {type(samples).__name__}",
            "samples",
        )
    if not raw:
        raise ParameterError("samples: give at least one parameter column", "samples")
    paths: list[str] = []
    columns: list[_F64] = []
    n: int | None = None
    first = ""
    for path, values in raw.items():
        shape = np.shape(sc.get(path))  # UnknownParameterError names the path
        col = _as_float_column(path, values)
        if col.ndim == 0:
            raise ShapeError(f"{path}: expected one value per sample, got a scalar", path)
        if n is None:
            n, first = col.shape[0], path
        elif col.shape[0] != n:
            raise ShapeError(
                f"{path}: {col.shape[0]} samples, but {first} has {n}; "
                "every column needs one value per sample",
                path,
                allowed=f"{n} samples",
            )
        size = int(np.prod(shape))
        if col.shape[1:] != shape:
            if col.ndim == 1 and size == 1:
                pass
            elif col.ndim == 2 and col.shape[1] == size:
                col = col.reshape((n, *shape))
            else:
                hint = f"; or sweep single elements such as {path}[0]" if shape else ""
                raise ShapeError(
                    f"{path}: each sample needs a value of shape {shape}, "
                    f"got {col.shape[1:]}{hint}",
                    path,
                    allowed=f"shape {shape} per sample",
                )
        bad = ~np.isfinite(col.reshape(col.shape[0], max(1, size))).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ParameterError(
                f"sample {i}: {path} = {_raw_value(col[i])}: must be finite",
                path,
                sample=i,
                value=_raw_value(col[i]),
                allowed="finite",
            )
        paths.append(path)
        columns.append(np.ascontiguousarray(col))
    assert n is not None
    frame = (
        samples.reset_index(drop=True)
        if isinstance(samples, pd.DataFrame)
        else pd.DataFrame(
            {p: (c if c.ndim == 1 else list(c)) for p, c in zip(paths, columns, strict=True)}
        )
    )
    return _Samples(paths, columns, frame, n)


def _raw_value(v: Any) -> Any:
    """A sample value for a message: a float, or a list for an array."""
    a = np.asarray(v)
    return float(a) if a.ndim == 0 else a.tolist()


def _with_sample(exc: PidsmcError, sample: int, controller: str | None = None) -> PidsmcError:
    """The same error, naming the sample (its position in the samples table)."""
    message = str(exc)
    local = exc.__dict__.get("sample")
    if local is not None and message.startswith(f"sample {local}: "):
        message = message[len(f"sample {local}: ") :]
    where = f"sample {sample}" + (f" ({controller})" if controller else "")
    details = {k: v for k, v in exc.details.items() if k not in ("sample", "controller")}
    new = type(exc)(f"{where}: {message}", exc.parameter, **details, sample=sample)
    if controller is not None:
        new.controller = controller  # type: ignore[attr-defined]
    return new


#: Samples per validation call: the core's validation does not poll Ctrl-C,
#: so a Ctrl-C waits for at most one block (about 0.5 s on two cores).
_VALIDATE_BLOCK = 384


class _DeferredSigint:
    """Remember a Ctrl-C during the core's validation and deliver it after the block.

    The core hands signals to Python while it works but only stops a run,
    not a validation, so a Ctrl-C there would be lost; this handler records
    it and :meth:`check` passes it on to the previous handler (which raises
    :class:`KeyboardInterrupt` by default). Only the main thread gets signals.
    """

    def __enter__(self) -> _DeferredSigint:
        self.hit = False
        self.installed = threading.current_thread() is threading.main_thread()
        self.old: Any = signal.signal(signal.SIGINT, self._record) if self.installed else None
        return self

    def _record(self, signum: int, frame: Any) -> None:
        self.hit = True

    def check(self) -> None:
        if self.hit:
            self.hit = False
            if callable(self.old):
                self.old(signal.SIGINT, None)
            elif self.old != signal.SIG_IGN:
                raise KeyboardInterrupt

    def __exit__(self, *exc: object) -> None:
        if self.installed:
            signal.signal(signal.SIGINT, self.old if self.old is not None else signal.SIG_DFL)
        if exc[0] is None:
            self.check()


def _label_if_step(exc: PidsmcError, ctrl: _Controller) -> str | None:
    # Only the stability bound depends on the controller.
    return ctrl.label if isinstance(exc, StepSizeError) else None


def _validate(
    sc: Scenario,
    ctrls: list[_Controller],
    s: _Samples,
    dt: float,
    pending: list[list[bool]],
    bounds: list[tuple[int, int]],
    n_threads: int | None,
    progress: bool,
) -> None:
    """The core's own checks on every pending sample, in parallel, before any run.

    ``_core.validate_batch`` checks every sample of a block (ranges, event
    grid, each sample's stability bound) in parallel and raises for the
    lowest invalid index, which is mapped back to the global sample index.
    """
    todo = [
        np.concatenate([np.arange(a, b) for (a, b), p in zip(bounds, pend, strict=True) if p])
        if any(pend)
        else np.empty(0, dtype=np.int64)
        for pend in pending
    ]
    total = sum(len(t) for t in todo)
    with (
        _DeferredSigint() as sigint,
        tqdm(
            total=total,
            desc="validate",
            unit="check",
            disable=not (progress and total >= 2 * _VALIDATE_BLOCK),
            leave=False,
        ) as bar,
    ):
        for ctrl, idx in zip(ctrls, todo, strict=True):
            for first in range(0, len(idx), _VALIDATE_BLOCK):
                sel = idx[first : first + _VALIDATE_BLOCK]
                cols = [c[sel] for c in s.columns]
                try:
                    _core.validate_batch(sc, ctrl.obj, s.paths, cols, dt=dt, n_threads=n_threads)
                except ParameterError as exc:
                    bad = exc.__dict__.get("sample")
                    if not isinstance(bad, int):
                        raise
                    raise _with_sample(exc, int(sel[bad]), _label_if_step(exc, ctrl)) from None
                sigint.check()
                bar.update(len(sel))


# --------------------------------------------------------------------------
# Chunk results


@dataclasses.dataclass
class _Chunk:
    ci: int
    k: int
    sample: _I64
    metrics: _F64  # (len, 12), METRIC_COLUMNS order
    status: list[str]
    diverged_at: _F64
    error: list[str | None]
    failed: bool = False

    @classmethod
    def from_result(cls, ci: int, k: int, start: int, res: Mapping[str, Any]) -> _Chunk:
        n = len(res["status"])
        metrics = np.column_stack(
            [np.asarray(res[m], dtype=np.float64).reshape(n, 3) for m in METRICS]
        ).reshape(n, 12)
        return cls(
            ci,
            k,
            np.arange(start, start + n, dtype=np.int64),
            metrics,
            [str(x) for x in res["status"]],
            np.asarray(res["diverged_at"], dtype=np.float64).reshape(n),
            [None if e is None else str(e) for e in res["error"]],
        )

    @classmethod
    def failure(cls, ci: int, k: int, start: int, stop: int, message: str) -> _Chunk:
        n = stop - start
        return cls(
            ci,
            k,
            np.arange(start, stop, dtype=np.int64),
            np.full((n, 12), np.nan),
            ["failed"] * n,
            np.full(n, np.nan),
            [message] * n,
            failed=True,
        )

    def table(self, label: str, s: _Samples) -> pa.Table:
        import pyarrow as pa  # pyarrow is slow to import

        cols: dict[str, Any] = {
            "sample": pa.array(self.sample, pa.int64()),
            "controller": pa.array([label] * len(self.sample), pa.string()),
        }
        for p, c in zip(s.paths, s.columns, strict=True):
            part = c[self.sample]
            cols[p] = (
                pa.array(part, pa.float64())
                if part.ndim == 1
                else pa.array(part.reshape(len(part), -1).tolist(), pa.list_(pa.float64()))
            )
        for j, name in enumerate(METRIC_COLUMNS):
            cols[name] = pa.array(self.metrics[:, j], pa.float64())
        cols["status"] = pa.array(self.status, pa.string())
        cols["diverged_at"] = pa.array(self.diverged_at, pa.float64())
        cols["error"] = pa.array(self.error, pa.string())
        return pa.table(cols)

    @classmethod
    def read(cls, path: Path, ci: int, k: int, label: str, start: int, stop: int) -> _Chunk:
        import pyarrow.parquet as pq

        names = ["sample", "controller", *METRIC_COLUMNS, "status", "diverged_at", "error"]
        try:
            t = pq.read_table(path, columns=names)
        except Exception as exc:
            raise SweepError(
                f"{path}: cannot read this part ({exc}); delete it to run the chunk again",
                "out",
            ) from exc
        sample = np.asarray(t.column("sample").to_numpy(), dtype=np.int64)
        controller = set(t.column("controller").to_pylist())
        if not np.array_equal(sample, np.arange(start, stop)) or controller != {label}:
            raise SweepError(
                f"{path}: expected samples {start}..{stop - 1} of {label!r}; "
                "the part does not belong to this sweep; delete it to run the chunk again",
                "out",
            )
        metrics = np.column_stack(
            [np.asarray(t.column(c).to_numpy(), dtype=np.float64) for c in METRIC_COLUMNS]
        ).reshape(len(sample), 12)
        return cls(
            ci,
            k,
            sample,
            metrics,
            [str(x) for x in t.column("status").to_pylist()],
            np.asarray(t.column("diverged_at").to_numpy(), dtype=np.float64),
            t.column("error").to_pylist(),
        )


def _assemble(
    chunks: list[_Chunk], ctrls: list[_Controller], s: _Samples, complete: bool
) -> pd.DataFrame:
    chunks = sorted(chunks, key=lambda c: (c.ci, c.k))
    sample = np.concatenate([c.sample for c in chunks]) if chunks else np.empty(0, dtype=np.int64)
    metrics = np.vstack([c.metrics for c in chunks]) if chunks else np.empty((0, 12))
    labels = np.array(
        [ctrls[c.ci].label for c in chunks for _ in range(len(c.sample))], dtype=object
    )
    cols: dict[str, Any] = {"sample": sample, "controller": labels}
    for p in s.paths:
        cols[p] = s.frame[p].to_numpy()[sample]
    for j, name in enumerate(METRIC_COLUMNS):
        cols[name] = metrics[:, j]
    cols["status"] = np.array([x for c in chunks for x in c.status], dtype=object)
    cols["diverged_at"] = np.concatenate([c.diverged_at for c in chunks]) if chunks else np.empty(0)
    cols["error"] = np.array([x for c in chunks for x in c.error], dtype=object)
    df: pd.DataFrame = pd.DataFrame(cols)
    df.attrs["complete"] = complete
    return df


# --------------------------------------------------------------------------
# The dataset on disk


def _write_atomic(path: Path, write: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _part_name(ci: int, k: int) -> str:
    return f"part-{ci:02d}-{k:06d}.parquet"


def _is_temp(path: Path) -> bool:
    return path.name.startswith(".") and path.name.endswith(".tmp")


def _check_out(out: Path, manifest: dict[str, Any]) -> bool:
    """Whether ``out`` holds this sweep already (raise if it holds anything else); no writes."""
    if not out.exists():
        return False
    if not out.is_dir():
        raise SweepError(f"out={str(out)!r} is a file; give a directory path", "out")
    path = out / _MANIFEST
    if not path.exists():
        others = sorted(p.name for p in out.iterdir() if not _is_temp(p))
        if others:
            raise SweepError(
                f"out={str(out)!r} is not empty and has no {_MANIFEST}: it is not a pidsmc "
                f"sweep dataset ({', '.join(others[:3])}{', ...' if len(others) > 3 else ''})",
                "out",
            )
        return False
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SweepError(f"{path}: unreadable manifest ({exc})", "out") from exc
    for key in sorted(set(old) | set(manifest)):
        if old.get(key) != manifest.get(key):
            raise SweepError(
                f"out={str(out)!r} holds a different sweep: {key!r} differs "
                f"(on disk: {_short(old.get(key))}; this call: {_short(manifest.get(key))}); "
                "use another out= or delete the directory",
                "out",
                key=key,
            )
    return True


def _create_out(out: Path, manifest: dict[str, Any]) -> None:
    """Create ``out`` and its manifest if needed; remove temp files a killed run left."""
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.iterdir():
        if _is_temp(stale):
            stale.unlink(missing_ok=True)
    path = out / _MANIFEST
    if not path.exists():
        text = json.dumps(manifest, indent=1, sort_keys=True)
        _write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _short(v: Any) -> str:
    text = json.dumps(v, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _manifest_chunk_size(out: Path) -> int | None:
    path = out / _MANIFEST
    try:
        value = json.loads(path.read_text(encoding="utf-8")).get("chunk_size")
    except (OSError, ValueError):
        return None
    return value if isinstance(value, int) else None


# --------------------------------------------------------------------------
# sweep


def sweep(
    sc: Scenario,
    samples: pd.DataFrame | Mapping[str, npt.ArrayLike],
    controllers: Sequence[ControllerLike] | Mapping[str, ControllerLike] | None = None,
    dt: float = 1e-4,
    seed: int = 0,
    progress: bool = True,
    out: str | os.PathLike[str] | None = None,
    n_threads: int | None = None,
    chunk_size: int | None = None,
    executor: cf.Executor | None = None,
    validate: bool = True,
) -> pd.DataFrame:
    """Run every sample under every controller; one row of metrics per run.

    Parameters
    ----------
    sc : Scenario
        The base scenario; each sample overrides some of its paths.
    samples : pandas.DataFrame or mapping of str to array_like
        One column per parameter path, one row per sample (see
        :mod:`pidsmc.sampling`). A whole-array path (``"robot.mass"``)
        takes per-sample arrays: an object column of arrays, or a
        ``(n, *shape)`` array in a dict.
    controllers : sequence or mapping, optional
        Names (:data:`pidsmc.CONTROLLERS`) and/or controller objects
        (labelled by their ``name``), or a dict ``{label: controller}``.
        Default: all four.
    dt : float
        RK4 step, s (default 1e-4).
    seed : int
        Measurement-noise seed: sample ``i`` draws from the stream
        ``(seed, i)`` (only the measured mode has noise; see the
        notes).
    progress : bool
        Show a tqdm progress bar over the runs (default True).
    out : path, optional
        Directory of a Parquet dataset the finished chunks are written to;
        an existing one from the same sweep is resumed.
    n_threads : int, optional
        Threads of each batch call (default: all cores, of the worker when
        an executor is given).
    chunk_size : int, optional
        Samples per batch call (default :func:`default_chunk_size`, or the
        manifest's when resuming).
    executor : concurrent.futures.Executor, optional
        Run the chunks on it (a ``ProcessPoolExecutor``, or a Dask
        ``Client(...).get_executor()``) instead of in this process.
    validate : bool
        Run the core's checks of every sample (ranges, event grid,
        stability bound) before any run (default True); False leaves them
        to each chunk (see the notes).

    Returns
    -------
    pandas.DataFrame
        Columns ``sample``, ``controller``, the sample columns,
        :data:`METRIC_COLUMNS`, ``status``, ``diverged_at``, ``error``;
        rows sorted by controller then sample; ``attrs["complete"]``.

    Raises
    ------
    pidsmc.ParameterError
        Invalid input (its ``parameter`` and ``sample`` name the path and
        the sample), before any run.
    SweepError
        ``out`` holds a different sweep, or an unreadable part.

    Warns
    -----
    SweepWarning
        The table is incomplete: interrupted by Ctrl-C, or some chunks
        failed (status ``"failed"``).

    Notes
    -----
    **How a sweep runs.**

    1. **Validation, before any run.** In Python: the controllers, ``dt``,
       the paths (each must exist), the column lengths and shapes, and
       finiteness. Then (``validate=True``, the default) the core's own checks
       of every sample for every controller, in parallel: value ranges (a
       negative mass, say), the event grid (``t_final``, ``events.time``,
       ``disturbance.t_on`` multiples of ``dt``) and ``dt`` against the
       sample's RK4 stability bound. The first invalid sample raises a
       :class:`pidsmc.ParameterError` subclass whose ``parameter`` is the path
       (``"dt"`` for the stability bound), whose ``sample`` is the sample's
       position in ``samples`` and whose message names both (and the
       controller); nothing has run and nothing is written. This pass costs
       what the batch runner's own validation costs (the stability bound:
       about 2-3 ms of CPU per sample and controller, some 2 % of a 10 s
       horizon, but comparable to a 0.1 s one), so it is paid twice;
       ``validate=False`` skips it: the same errors are then raised by the
       chunk holding the first bad sample, once the chunks before it have run
       (and are kept with ``out=``).
    2. **Chunks.** Samples are cut into chunks of ``chunk_size`` (default
       ``clamp(ceil(n / 100), 256, 4096)``); each (chunk, controller) pair is one
       call of the Rust batch runner (``pidsmc._core.run_batch``: rayon, GIL
       released), chunk-major so a partial result covers every controller. A
       tqdm bar counts runs (samples x controllers).
    3. **The table.** Rows sorted by controller (in the order given) then
       sample: ``sample`` (position in ``samples``), ``controller`` (label),
       the sample columns, ``iae_1..3``, ``isv_1..3``, ``max_error_1..3``,
       ``chattering_1..3``, ``status`` (``"ok"``, ``"diverged"``,
       ``"invalid"``, or ``"failed"`` for a chunk whose task raised),
       ``diverged_at`` (s, NaN unless diverged) and ``error`` (message or
       missing). Results depend only on the inputs, never on ``n_threads``,
       ``chunk_size`` or the executor.

    **Ctrl-C.**
    Ctrl-C stops a sweep within about a second (the Rust runner polls for it
    every 20 ms): ``sweep`` then returns the rows of the chunks that finished,
    warns with :class:`SweepWarning`, and sets ``df.attrs["complete"] = False``
    (``True`` otherwise). With ``out=`` those chunks are already on disk and
    calling the same sweep again resumes. A Ctrl-C during validation (which
    the core does not poll) is held until the current block of samples is
    checked, at most about half a second, then raises
    :class:`KeyboardInterrupt`: nothing has run.

    **Results on disk, resume.**
    With ``out="runs.parquet"``, ``out`` is a directory holding a Parquet
    dataset: one file ``part-CC-KKKKKK.parquet`` per finished (controller CC,
    chunk KKKKKK), each written to a hidden temporary file and renamed into
    place (atomic: a killed process never leaves a half-written part), plus
    ``_manifest.json`` (the base scenario as JSON, the controllers, paths,
    sample shapes, ``n``, ``chunk_size``, ``dt``, ``seed``, the pidsmc
    version and a SHA-256 of the samples). The leading underscore makes
    pyarrow skip it, so ``pandas.read_parquet("runs.parquet")`` reads the runs
    (parameter columns as ``float64``). Calling the same sweep again with the
    same ``out`` resumes: finished parts are read back, only the missing ones
    run, and the table equals that of an uninterrupted run, with no sample lost
    or duplicated, even after ``kill -9``. A manifest that does not match the
    call (other samples, scenario, controllers, ``dt``, ``seed``, ``chunk_size``
    or pidsmc version) raises :class:`SweepError`. Chunks whose task failed are
    not written, so a rerun retries them. Two processes must not write the same
    ``out`` at once.

    **Executors and clusters.**
    ``executor=`` takes any :class:`concurrent.futures.Executor`. Each
    (chunk, controller) pair becomes one task, :func:`run_chunk` applied to a
    picklable :class:`ChunkTask` (scenario JSON, controller, paths, column
    arrays, ``dt``, ``n_threads``, ``seed``, first sample index), which runs the
    Rust batch runner on the worker's cores (``n_threads`` per task, default
    all). Validation, Parquet writes and the table stay in the calling process.
    A task that raises, or a worker that runs another pidsmc version, becomes a
    recorded per-chunk failure: rows with status ``"failed"`` and the message
    in ``error``, plus a :class:`SweepWarning`, never a silently partial table.
    The executor belongs to the caller, which shuts it down.

    On a Dask cluster (``pip install "dask[distributed]"``; every worker needs
    the same pidsmc version installed)::

        from distributed import Client
        client = Client("tcp://scheduler:8786")   # dask scheduler address
        df = pidsmc.sweep(sc, samples, executor=client.get_executor(),
                          n_threads=None, out="runs.parquet")

    Give each worker process all the cores of its machine
    (``dask worker tcp://scheduler:8786 --nworkers 1 --nthreads 1``) and let
    ``n_threads=None`` use them all, or run several worker processes and set
    ``n_threads`` to the cores of each. On one machine,
    ``concurrent.futures.ProcessPoolExecutor`` works the same way.

    **Randomness.**
    The only random input of a run is the measurement noise of the measured
    mode (``measurement.mode = "measured"`` with ``measurement.noise_std``
    > 0; the default ideal mode has none). The core draws it from ChaCha8
    keyed by ``(seed, global sample index)``: ``seed`` is passed to every task
    with the global index of the task's first sample, so a sweep is
    bit-identical whatever the thread count, chunk size, executor or machine,
    and a resumed sweep continues the same streams (``seed`` is in the
    manifest). Sample ``i`` of a sweep uses stream ``i``, whereas
    :func:`pidsmc.simulate` uses stream 0. The samples themselves come from
    the samplers' own seeds (:mod:`pidsmc.sampling`).

    Examples
    --------
    >>> import pidsmc
    >>> from scipy import stats
    >>> sc = pidsmc.paper_scenario().with_params({"t_final": 0.05})
    >>> samples = pidsmc.sampling.monte_carlo(
    ...     {"robot.mass[0]": stats.uniform(0.8, 0.4)}, n=8, seed=0)
    >>> df = pidsmc.sweep(sc, samples, controllers=["pid_smc", "smc"], progress=False)
    >>> df.shape[0], list(df.status.unique())
    (16, ['ok'])
    """
    if not isinstance(sc, Scenario):
        raise ParameterTypeError(
            f"sc: expected a pidsmc.Scenario, got {type(sc).__name__}", "scenario"
        )
    dt = _check_dt(dt)
    seed_ = _check_int("seed", seed, 0, allow_none=False)
    assert seed_ is not None
    if seed_ >= 2**64:
        raise ParameterError(f"seed = {seed_}: must be < 2**64", "seed", value=float(seed_))
    n_threads = _check_int("n_threads", n_threads, 1, allow_none=True)
    ctrls = _controllers(sc, controllers)
    s = _samples(sc, samples)
    out_dir = None if out is None else Path(out)
    if chunk_size is None and out_dir is not None:
        chunk_size = _manifest_chunk_size(out_dir)
    cs = (
        default_chunk_size(s.n)
        if chunk_size is None
        else _check_int("chunk_size", chunk_size, 1, False)
    )
    assert cs is not None
    n_chunks = math.ceil(s.n / cs)
    bounds = [(k * cs, min(s.n, (k + 1) * cs)) for k in range(n_chunks)]

    done: list[_Chunk] = []
    pending = [[True] * n_chunks for _ in ctrls]
    if out_dir is not None:
        manifest = {
            "format": _FORMAT,
            "pidsmc_version": _core.__version__,
            "scenario": json.loads(sc.to_json()),
            "controllers": [c.manifest() for c in ctrls],
            "paths": s.paths,
            "shapes": [list(c.shape[1:]) for c in s.columns],
            "n": s.n,
            "chunk_size": cs,
            "dt": dt,
            "seed": seed_,
            "samples_sha256": s.sha256(),
        }
        resuming = _check_out(out_dir, manifest)
        for ci, ctrl in enumerate(ctrls):
            for k, (a, b) in enumerate(bounds):
                part = out_dir / _part_name(ci, k)
                if resuming and part.exists():
                    done.append(_Chunk.read(part, ci, k, ctrl.label, a, b))
                    pending[ci][k] = False

    if validate:
        _validate(sc, ctrls, s, dt, pending, bounds, n_threads, progress)
    if out_dir is not None:
        _create_out(out_dir, manifest)

    scenario_json = sc.to_json()
    tasks: dict[tuple[int, int], ChunkTask] = {}
    for k, (a, b) in enumerate(bounds):
        for ci, ctrl in enumerate(ctrls):
            if pending[ci][k]:
                text, is_json = ctrl.wire
                tasks[(ci, k)] = ChunkTask(
                    scenario_json=scenario_json,
                    controller=text,
                    controller_is_json=is_json,
                    paths=tuple(s.paths),
                    columns=s.chunk(a, b),
                    dt=dt,
                    n_threads=n_threads,
                    seed=seed_,
                    start=a,
                    prevalidated=validate,
                )

    def finish(ci: int, k: int, res: Any = None, exc: BaseException | None = None) -> None:
        a, b = bounds[k]
        if exc is None and isinstance(res, Mapping) and res.get("version") != _core.__version__:
            exc = SweepError(
                f"the worker runs pidsmc {res.get('version')}, this process "
                f"{_core.__version__}; install the same version everywhere"
            )
        if exc is not None:
            message = f"chunk {k} (samples {a}..{b - 1}) failed: {type(exc).__name__}: {exc}"
            done.append(_Chunk.failure(ci, k, a, b, message))
            return
        chunk = _Chunk.from_result(ci, k, a, res)
        if out_dir is not None:
            import pyarrow.parquet as pq

            table = chunk.table(ctrls[ci].label, s)
            _write_atomic(out_dir / _part_name(ci, k), lambda tmp: pq.write_table(table, tmp))
        done.append(chunk)

    runs_done = sum(len(c.sample) for c in done)
    interrupted = False
    with tqdm(
        total=s.n * len(ctrls), initial=runs_done, desc="sweep", unit="run", disable=not progress
    ) as bar:
        try:
            if executor is None:
                _run_local(tasks, finish, bar, ctrls)
            else:
                _run_executor(executor, tasks, finish, bar, ctrls)
        except KeyboardInterrupt:
            interrupted = True

    failed = [c for c in done if c.failed]
    finished = sum(len(c.sample) for c in done)
    if interrupted:
        warnings.warn(
            f"sweep interrupted: {finished} of {s.n * len(ctrls)} runs finished"
            + (f"; rerun with out={str(out_dir)!r} to resume" if out_dir is not None else ""),
            SweepWarning,
            stacklevel=2,
        )
    if failed:
        warnings.warn(
            f"{len(failed)} of {n_chunks * len(ctrls)} chunks failed (rows with status "
            f"'failed'); first: {failed[0].error[0]}"
            + (f"; rerun with out={str(out_dir)!r} to retry them" if out_dir is not None else ""),
            SweepWarning,
            stacklevel=2,
        )
    return _assemble(done, ctrls, s, complete=not interrupted and not failed)


def _globalize(exc: ParameterError, task: ChunkTask, label: str) -> PidsmcError:
    local = exc.__dict__.get("sample")
    if isinstance(local, int):
        return _with_sample(
            exc, task.start + local, label if isinstance(exc, StepSizeError) else None
        )
    return exc


def _run_local(
    tasks: dict[tuple[int, int], ChunkTask],
    finish: Callable[..., None],
    bar: tqdm[Any],
    ctrls: list[_Controller],
) -> None:
    for (ci, k), task in tasks.items():
        try:
            res = run_chunk(task)
        except ParameterError as exc:
            raise _globalize(exc, task, ctrls[ci].label) from None
        except Exception as exc:
            finish(ci, k, exc=exc)
        else:
            finish(ci, k, res)
        bar.update(len(task.columns[0]))


def _run_executor(
    executor: cf.Executor,
    tasks: dict[tuple[int, int], ChunkTask],
    finish: Callable[..., None],
    bar: tqdm[Any],
    ctrls: list[_Controller],
) -> None:
    futures: dict[cf.Future[dict[str, Any]], tuple[int, int]] = {}
    try:
        for key, task in tasks.items():
            try:
                futures[executor.submit(run_chunk, task)] = key
            except Exception as exc:  # a broken or shut-down executor
                finish(*key, exc=exc)
                bar.update(len(task.columns[0]))
        for fut in _completed(futures):
            ci, k = futures.pop(fut)
            task = tasks[(ci, k)]
            try:
                res = fut.result()
            except ParameterError as exc:
                raise _globalize(exc, task, ctrls[ci].label) from None
            except (Exception, cf.CancelledError) as exc:
                finish(ci, k, exc=exc)
            else:
                finish(ci, k, res)
            bar.update(len(task.columns[0]))
    finally:
        for fut in futures:
            fut.cancel()


def _completed(
    futures: dict[cf.Future[dict[str, Any]], tuple[int, int]],
) -> Iterator[cf.Future[dict[str, Any]]]:
    # Short waits keep Ctrl-C responsive whatever the executor's futures do.
    waiting = set(futures)
    while waiting:
        finished, waiting_ = cf.wait(waiting, timeout=0.2, return_when=cf.FIRST_COMPLETED)
        waiting = set(waiting_)
        yield from sorted(finished, key=lambda f: futures[f])

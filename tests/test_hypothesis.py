"""Property tests: thousands of parameter sets, valid and invalid, through
``with_params``, the controller constructors and ``simulate``.

Every outcome must be one of

* a value (scenario / controller) whose parameters are all finite and are
  exactly what was written (scalars broadcast, later writes win),
* a ``SimResult`` with status ``"ok"`` and all-finite metrics,
* a ``SimResult`` with status ``"diverged"``, NaN metrics and a
  ``diverged_at`` in ``(0, t_final]``,
* an exception that is a ``pidsmc.PidsmcError`` whose ``.parameter`` is a
  non-empty str that appears in the message and names something the caller
  wrote,

never another exception type, a crash, or NaN metrics with status ``"ok"``.

Unknown paths are drawn from printable ASCII without ``"`` and ``\\``: the
messages quote the path Rust-``Debug``-style, so those characters (and
control characters) are escaped; that is covered by a deterministic test in
``test_errors.py`` rather than by every example here.
"""

from __future__ import annotations

import math
import string
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import pidsmc

SC = pidsmc.paper_scenario()
PARAMS: dict[str, Any] = SC.params()
NUMERIC = {k: np.asarray(v, dtype=float) for k, v in PARAMS.items() if not isinstance(v, str)}
KNOWN_BASES = set(PARAMS)

CLASSES: dict[str, type[Any]] = {
    "pid_smc": pidsmc.PidSmc,
    "ctc": pidsmc.Ctc,
    "smc": pidsmc.Smc,
    "iosmc": pidsmc.Iosmc,
}
CTRL_DEFAULTS: dict[str, dict[str, Any]] = {n: c().params() for n, c in CLASSES.items()}

BASE = settings(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# --------------------------------------------------------------------------
# values
# --------------------------------------------------------------------------

SPECIAL = [
    0.0,
    -0.0,
    -1.0,
    1.0,
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-308,
    5e-324,
    1e12,
    -1e12,
    1e-12,
]

any_float = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.floats(min_value=1e-6, max_value=1e2),
)

junk = st.one_of(
    st.text(max_size=5),
    st.none(),
    st.just([[1.0, 2.0], [3.0]]),  # ragged
    st.just({"a": 1.0}),
    st.just(object()),
    st.just(1 + 2j),
    st.just(10**400),
)


def _array(shape: tuple[int, ...]) -> st.SearchStrategy[Any]:
    n = int(np.prod(shape)) if shape else 1
    return st.lists(any_float, min_size=n, max_size=n).map(
        lambda xs: np.array(xs, dtype=float).reshape(shape)
    )


def _wrong_shape(shape: tuple[int, ...]) -> st.SearchStrategy[Any]:
    n = int(np.prod(shape)) if shape else 1
    return st.one_of(
        st.sampled_from([k for k in range(7) if k not in (1, n)]).flatmap(
            lambda k: st.lists(st.floats(0.1, 10.0), min_size=k, max_size=k)
        ),
        st.just(np.ones((n, 1)) if n > 1 else np.ones((2, 2))),
    )


def value_for(shape: tuple[int, ...]) -> st.SearchStrategy[Any]:
    """A value for a parameter of this shape: scalars (broadcast), arrays of
    the right shape, arrays of a wrong shape, junk."""
    return st.one_of(
        any_float,
        any_float.map(lambda x: [x]),
        _array(shape),
        _array(shape).map(lambda a: a.tolist()),
        _wrong_shape(shape),
        junk,
    )


# --------------------------------------------------------------------------
# paths
# --------------------------------------------------------------------------

# (path, base, flat index or None, shape written)
Entry = tuple[str, str, int | None, Any]


def _element_paths(params: dict[str, np.ndarray]) -> list[tuple[str, str, int]]:
    out: list[tuple[str, str, int]] = []
    for base, arr in params.items():
        if arr.ndim == 1:
            out += [(f"{base}[{i}]", base, i) for i in range(arr.shape[0])]
        elif arr.ndim == 2:
            r, c = arr.shape
            for i in range(r):
                for j in range(c):
                    k = i * c + j
                    out += [(f"{base}[{i}, {j}]", base, k), (f"{base}[{i}][{j}]", base, k)]
                    out.append((f"{base}[{k}]", base, k))
    return out


def _bad_index_paths(params: dict[str, np.ndarray]) -> list[str]:
    out = []
    for base, arr in params.items():
        if arr.ndim == 0:
            out.append(f"{base}[0]")
        elif arr.ndim == 1:
            out += [f"{base}[{arr.shape[0]}]", f"{base}[0, 0]"]
        else:
            out += [
                f"{base}[{arr.shape[0]}, 0]",
                f"{base}[0, {arr.shape[1]}]",
                f"{base}[{arr.size}]",
            ]
        out += [f"{base}[x]", f"{base}[-1]", f"{base}[", f"{base}[]"]
    return out


SAFE = "".join(c for c in string.printable if c not in '"\\' and c not in string.whitespace) + " "


def _is_unknown(path: str) -> bool:
    base = path.split("[")[0].strip()
    return base not in KNOWN_BASES and path.strip() != ""


def _typos(names: list[str]) -> st.SearchStrategy[str]:
    @st.composite
    def typo(draw: st.DrawFn) -> str:
        name = draw(st.sampled_from(names))
        i = draw(st.integers(0, len(name) - 1))
        how = draw(st.sampled_from(["drop", "swap", "insert", "upper"]))
        if how == "drop":
            return name[:i] + name[i + 1 :]
        if how == "swap" and i + 1 < len(name):
            return name[:i] + name[i + 1] + name[i] + name[i + 2 :]
        if how == "upper":
            return name[:i] + name[i].upper() + name[i + 1 :]
        return name[:i] + draw(st.sampled_from("xq_.")) + name[i:]

    return typo()


def unknown_paths(names: list[str]) -> st.SearchStrategy[str]:
    return st.one_of(
        st.text(alphabet=SAFE, min_size=1, max_size=20),
        _typos(names),
        st.sampled_from([n.upper() for n in names] + [n + ".x" for n in names]),
    ).filter(_is_unknown)


def entries(
    params: dict[str, np.ndarray], options: dict[str, list[Any]]
) -> st.SearchStrategy[Entry]:
    """One (path, value) write, tagged with what it is meant to touch."""
    names = list(params) + list(options)
    elements = _element_paths(params)
    whole = st.sampled_from(sorted(params)).flatmap(
        lambda b: value_for(params[b].shape).map(lambda v: (b, b, None, v))
    )
    elem = st.sampled_from(elements).flatmap(
        lambda e: value_for(()).map(lambda v: (e[0], e[1], e[2], v))
    )
    bad_index = st.sampled_from(_bad_index_paths(params)).flatmap(
        lambda p: any_float.map(lambda v: (p, p.split("[")[0], None, v))
    )
    unknown = st.tuples(unknown_paths(names), any_float).map(lambda t: (t[0], t[0], None, t[1]))
    strategies = [whole, elem, bad_index, unknown]
    if options:
        strategies.append(
            st.sampled_from(sorted(options)).flatmap(
                lambda o: st.sampled_from(options[o]).map(lambda v: (o, o, None, v))
            )
        )
    return st.one_of(*strategies)


SC_OPTIONS: dict[str, list[Any]] = {
    "robot.variant": ["consistent", "as_printed", "foo", "", 1, True, None, 2.5],
}

# --------------------------------------------------------------------------
# outcome checks
# --------------------------------------------------------------------------


def _base(path: str) -> str:
    return path.split("[")[0].strip()


def check_error(err: BaseException, written: list[str]) -> None:
    """A library error: a PidsmcError naming (in .parameter and message) one
    of the paths the caller wrote (or an element of it)."""
    assert isinstance(err, pidsmc.PidsmcError), f"{type(err).__name__}: {err}"
    event(f"error: {type(err).__name__}")
    assert isinstance(err, ValueError | TypeError), type(err).__mro__
    p = err.parameter
    assert isinstance(p, str), repr(p)
    assert p != "", str(err)
    assert p in str(err), f"message does not name {p!r}: {err}"
    if written:
        allowed = set(written) | {_base(w) for w in written}
        assert p in allowed or _base(p) in allowed, (p, written, str(err))


def _as_float_array(value: Any) -> np.ndarray:
    return np.asarray(value, dtype=float)


class Refused(Exception):
    """The model says this write must raise."""


def _resize_gains(numeric: dict[str, np.ndarray], base: str, m: int) -> None:
    """A controller given ``m`` values for a whole gain becomes an ``m``-joint
    controller (``ControllerSpec::resize_gains``): IOSMC's adaptation gains
    alone are resized; otherwise every per-joint gain gets ``m`` entries, the
    uniform ones broadcast, a non-uniform one of another length refused."""
    cap = 12 * 32 if base == "adaptation_gain" else 32
    if not 1 <= m <= cap:
        raise Refused(base)
    if base == "adaptation_gain":
        numeric[base] = np.zeros(m)
        return
    for k, v in numeric.items():
        if k == "adaptation_gain" or v.size == m:
            continue
        if k != base and np.any(v != v.reshape(-1)[0]):
            raise Refused(k)
        numeric[k] = np.full(m, v.reshape(-1)[0])


def expected_after(
    start: dict[str, Any], writes: list[Entry], *, resize: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The parameters a successful ``with_params`` must produce; ``resize``
    for a controller, whose gains take the length of a vector written whole
    (raises ``Refused`` where that must fail)."""
    numeric = {
        k: np.array(v, dtype=float, copy=True)
        for k, v in start.items()
        if not isinstance(v, str | bool)
    }
    opts = {k: v for k, v in start.items() if isinstance(v, str | bool)}
    for _path, base, flat, value in writes:
        if base in opts:
            opts[base] = value
            continue
        arr = _as_float_array(value)
        if resize and flat is None and arr.ndim == 1 and arr.size not in (1, numeric[base].size):
            _resize_gains(numeric, base, arr.size)
        target = numeric[base]
        if flat is None:
            numeric[base] = np.array(
                np.broadcast_to(arr.reshape(()) if arr.size == 1 else arr, target.shape)
            )
        else:
            flat_view = target.reshape(-1)
            flat_view[flat] = arr.reshape(())
    return numeric, opts


def check_params(
    got: dict[str, Any], start: dict[str, Any], writes: list[Entry], *, resize: bool = False
) -> None:
    numeric, opts = expected_after(start, writes, resize=resize)
    assert set(got) == set(start)
    for k, want in numeric.items():
        g = np.asarray(got[k], dtype=float)
        # Every value is finite but a voltage limit, infinite for "none".
        assert np.all(np.isfinite(g) | ((k == "actuator.u_max") & (g == np.inf))), (k, g)
        np.testing.assert_array_equal(g, want, err_msg=k)
    for k, want in opts.items():
        if isinstance(got[k], bool):
            assert got[k] == (want if isinstance(want, bool) else want == "true"), (k, got[k], want)
        else:
            assert got[k] == want, (k, got[k], want)


def _as_mapping(writes: list[Entry]) -> tuple[dict[str, Any], list[Entry]]:
    """The dict passed to with_params and the writes it performs, in order:
    a repeated path keeps its first position and its last value."""
    last: dict[str, Entry] = {}
    for w in writes:
        last[w[0]] = w
    return {p: w[3] for p, w in last.items()}, list(last.values())


# --------------------------------------------------------------------------
# 1. with_params on a scenario (cheap)
# --------------------------------------------------------------------------


@settings(max_examples=1000, parent=BASE)
@given(st.lists(entries(NUMERIC, SC_OPTIONS), min_size=1, max_size=4))
def test_scenario_with_params(writes: list[Entry]) -> None:
    mapping, effective = _as_mapping(writes)
    try:
        new = SC.with_params(mapping)
    except pidsmc.PidsmcError as err:
        check_error(err, list(mapping))
        return
    assert isinstance(new, pidsmc.Scenario)
    check_params(new.params(), PARAMS, effective)
    # it survives the JSON form that pickle uses, bit for bit, and validates again
    assert pidsmc.Scenario.from_json(new.to_json()) == new


# --------------------------------------------------------------------------
# 2. controllers: constructors and with_params
# --------------------------------------------------------------------------


def _ctrl_numeric(name: str) -> dict[str, np.ndarray]:
    return {
        k: np.asarray(v, dtype=float)
        for k, v in CTRL_DEFAULTS[name].items()
        if not isinstance(v, bool)
    }


def _ctrl_options(name: str) -> dict[str, list[Any]]:
    opts = [k for k, v in CTRL_DEFAULTS[name].items() if isinstance(v, bool)]
    return {k: [True, False, "true", "false", "yes", 1, None, 0.0] for k in opts}


@st.composite
def controller_case(draw: st.DrawFn) -> tuple[str, dict[str, Any], list[Entry]]:
    name = draw(st.sampled_from(sorted(CLASSES)))
    numeric = _ctrl_numeric(name)
    options = _ctrl_options(name)
    kw_names = draw(
        st.lists(st.sampled_from(sorted(numeric) + sorted(options)), unique=True, max_size=4)
    )
    kwargs: dict[str, Any] = {}
    for k in kw_names:
        if k in options:
            kwargs[k] = draw(st.sampled_from(options[k]))
        else:
            kwargs[k] = draw(value_for(numeric[k].shape))
    writes = draw(st.lists(entries(numeric, options), max_size=3))
    return name, kwargs, writes


@settings(max_examples=500, parent=BASE)
@given(controller_case())
def test_controller_construction(case: tuple[str, dict[str, Any], list[Entry]]) -> None:
    name, kwargs, writes = case
    cls = CLASSES[name]
    try:
        c = cls(**kwargs)
    except pidsmc.PidsmcError as err:
        check_error(err, list(kwargs))
        return
    # None means "default" for a keyword
    start_writes: list[Entry] = [(k, k, None, v) for k, v in kwargs.items() if v is not None]
    check_params(c.params(), CTRL_DEFAULTS[name], start_writes, resize=True)
    mapping, effective = _as_mapping(writes)
    before = c.params()
    try:
        d = c.with_params(mapping)
    except pidsmc.PidsmcError as err:
        # a resize may name a per-joint gain the constructor was given
        check_error(err, list(mapping) + list(kwargs))
        assert c == cls(**kwargs)  # unchanged
        return
    assert type(d) is cls
    check_params(d.params(), before, effective, resize=True)


# --------------------------------------------------------------------------
# 3. simulate: scenario + controller + dt + recording
# --------------------------------------------------------------------------

FACTORS_VALID = [0.0, 1e-3, 0.1, 0.5, 0.9, 1.0, 1.1, 2.0, 10.0, 1e3]
FACTORS_BAD = [-1.0, math.nan, math.inf, 1e300, 1e-300, 1e12]
TIME_VALUES = [0.0, 0.002, 0.005, 0.01, 0.0105, 0.02, 0.03, 3.0, -0.01, math.nan]
TIME_PATHS = {"events.time", "disturbance.t_on", "t_final", "metrics.settle_time"}

factor = st.one_of(
    st.sampled_from(FACTORS_VALID),
    st.sampled_from(FACTORS_VALID),
    st.sampled_from(FACTORS_VALID),
    st.sampled_from(FACTORS_BAD),
    st.floats(min_value=0.0, max_value=5.0),
)

#: Pushes that make a short run diverge (or nearly).
DIVERGE: list[dict[str, Any]] = [
    {"disturbance.scale": 1e6},
    {"disturbance.scale": 1e8},
    {"disturbance.scale": 1e12},
    {"disturbance.scale": 1e10},
    {"initial.qd": [2e6, 0.0, 0.0]},
    {"initial.q": [0.0, 0.0, 2e4]},
    {"robot.mass[2]": 1e-9},
]


@st.composite
def scenario_mods(draw: st.DrawFn) -> dict[str, Any]:
    """Mostly plausible changes (defaults times a factor), some invalid."""
    mods: dict[str, Any] = {}
    elements = _element_paths(NUMERIC)
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["whole"] * 4 + ["elem"] * 3 + ["bad"]))
        if kind == "bad":
            bad = st.one_of(
                st.sampled_from(_bad_index_paths(NUMERIC)), unknown_paths(list(NUMERIC))
            )
            mods[draw(bad)] = draw(any_float)
            continue
        if kind == "whole":
            path = draw(st.sampled_from(sorted(NUMERIC)))
            default = NUMERIC[path]
        else:
            path, base, flat = draw(st.sampled_from(elements))
            default = NUMERIC[base].reshape(-1)[flat]
        if _base(path) in TIME_PATHS:
            mods[path] = draw(st.sampled_from(TIME_VALUES))
        else:
            with np.errstate(all="ignore"):
                mods[path] = (np.asarray(default, dtype=float) * draw(factor)).tolist()
    if draw(st.integers(0, 3)) == 0:
        mods.update(draw(st.sampled_from(DIVERGE)))
    if draw(st.booleans()):
        mods["robot.variant"] = draw(st.sampled_from(["consistent", "as_printed"]))
    mods["t_final"] = draw(st.sampled_from([0.01, 0.02, 0.05]))
    return mods


@st.composite
def controllers(draw: st.DrawFn) -> Any:
    kind = draw(st.sampled_from(["name"] * 4 + ["object"] * 5 + ["unknown"]))
    if kind == "name":
        return draw(st.sampled_from([*sorted(CLASSES), "open_loop"]))
    if kind == "unknown":
        return draw(st.sampled_from(["pid", "PID_SMC", "", "lqr", "ctc "]))
    name = draw(st.sampled_from(sorted(CLASSES)))
    kwargs: dict[str, Any] = {}
    for k, v in CTRL_DEFAULTS[name].items():
        if not draw(st.integers(0, 3)) == 0:
            continue
        if isinstance(v, bool):
            kwargs[k] = draw(st.booleans())
        else:
            with np.errstate(all="ignore"):
                kwargs[k] = (np.asarray(v, dtype=float) * draw(factor)).tolist()
    return (name, kwargs)


@settings(max_examples=500, parent=BASE)
@given(
    scenario_mods(),
    controllers(),
    st.sampled_from([1e-3, 5e-4, 2e-4, 1e-4, 1e-4]),
    st.sampled_from([0, 0, 0, 1, 3, 10, 0, 0, 1, -1]),
)
def test_simulate_outcomes(mods: dict[str, Any], ctrl: Any, dt: float, record_every: int) -> None:
    written = list(mods)
    try:
        sc = SC.with_params(mods)
    except pidsmc.PidsmcError as err:
        check_error(err, written)
        return
    try:
        if isinstance(ctrl, tuple):
            name, kwargs = ctrl
            controller: Any = CLASSES[name](**kwargs)
        else:
            controller = ctrl
    except pidsmc.PidsmcError as err:
        check_error(err, list(ctrl[1]))
        return
    try:
        r = pidsmc.simulate(sc, controller, dt=dt, record_every=record_every)
    except pidsmc.StepSizeError as err:
        check_error(err, ["dt"])
        assert err.parameter == "dt"
        max_dt = err.max_dt  # type: ignore[attr-defined]
        assert not (max_dt >= dt), (max_dt, dt)
        bound = pidsmc.max_stable_dt(sc, controller)
        assert bound == max_dt or (math.isnan(bound) and math.isnan(max_dt))
        return
    except pidsmc.PidsmcError as err:
        check_error(err, [*written, "dt", "controller", "record_every", "t_final"])
        return
    t_final = sc.t_final
    metrics = {m: np.asarray(getattr(r, m)) for m in ("iae", "isv", "max_error", "chattering")}
    for m, v in metrics.items():
        assert v.shape == (3,), m
    assert record_every >= 0
    # a run that was allowed to start is inside the stability bound
    assert dt <= pidsmc.max_stable_dt(sc, controller)
    event(f"status: {r.status}")
    if r.status == "ok":
        for m, v in metrics.items():
            assert np.all(np.isfinite(v)), (m, v, mods, ctrl, dt)
        assert r.diverged_at is None
        assert r.steps == round(t_final / dt)
        if record_every > 0:
            n_rec = r.steps // record_every + 1
            assert r.t.shape == (n_rec,)
            for name in ("q", "qd", "q_des", "e", "u", "u_cmd"):
                arr = getattr(r, name)
                assert arr.shape == (n_rec, 3)
                assert np.all(np.isfinite(arr)), name
        else:
            assert r.t.shape == (0,)
    elif r.status == "diverged":
        for m, v in metrics.items():
            assert np.all(np.isnan(v)), (m, v)
        d = r.diverged_at
        assert isinstance(d, float)
        assert 0.0 < d <= t_final * (1 + 1e-12), (d, t_final)
        assert 1 <= r.steps <= round(t_final / dt)
        assert math.isclose(r.steps * dt, d, rel_tol=1e-9)
        assert np.all(np.isfinite(r.q))
    else:
        raise AssertionError(f"unknown status {r.status!r}")


# --------------------------------------------------------------------------
# batches against single runs
# --------------------------------------------------------------------------

_MASS = st.floats(0.05, 3.0, allow_nan=False)


@settings(max_examples=60, parent=BASE)
@given(
    masses=st.lists(st.tuples(_MASS, _MASS, _MASS, st.floats(0.0, 3.0)), min_size=1, max_size=11),
    controller=st.sampled_from(sorted(CLASSES)),
    n_threads=st.sampled_from([1, 2]),
)
def test_batch_rows_are_the_single_runs_bit_for_bit(
    masses: list[tuple[float, float, float, float]], controller: str, n_threads: int
) -> None:
    # Any batch size (lane groups of 4, partly filled), any masses and
    # disturbance scale, either thread count: every row of run_batch is
    # what simulate() gives for that sample, bit for bit: the same metrics
    # (a run that diverges does so at the same time), or the same refusal
    # (a step beyond the sample's stability bound).
    sc = SC.with_params({"t_final": 0.03})
    paths = ["robot.mass[0]", "robot.mass[1]", "robot.mass[2]", "disturbance.scale"]
    cols: list[Any] = [np.array([m[k] for m in masses]) for k in range(4)]
    out = pidsmc._core.run_batch(
        sc, controller, paths, cols, dt=1e-4, n_threads=n_threads, validate=False
    )
    for i, m in enumerate(masses):
        try:
            r = pidsmc.simulate(
                sc.with_params(dict(zip(paths, m, strict=True))), controller, dt=1e-4
            )
        except pidsmc.PidsmcError as e:
            event("refused")
            assert out["status"][i] == "invalid"
            assert out["error"][i] == str(e)
            continue
        event(r.status)
        assert out["status"][i] == r.status
        if r.status == "diverged":
            assert out["diverged_at"][i] == r.diverged_at
        for name in ("iae", "isv", "max_error", "chattering"):
            np.testing.assert_array_equal(np.asarray(out[name])[i], getattr(r, name), err_msg=name)


# --------------------------------------------------------------------------
# 5. issue 9's rules: one numeric rule in Python and in the binding, paths
#    in one spelling, overlapping sample columns refused, sizes bounded
# --------------------------------------------------------------------------

#: Values that are not real numbers (each a ParameterTypeError everywhere).
not_real = st.one_of(
    st.booleans(),
    st.lists(st.booleans(), min_size=1, max_size=4).map(np.array),
    st.complex_numbers(allow_nan=False, max_magnitude=1e3),
    st.lists(st.complex_numbers(allow_nan=False, max_magnitude=1e3), min_size=3, max_size=3).map(
        np.array
    ),
    st.integers(0, 10**6).map(lambda s: np.array([s, s, s], dtype="datetime64[s]")),
    st.integers(0, 10**6).map(lambda s: np.timedelta64(s, "ms")),
    st.floats(allow_nan=False).map(str),
    st.lists(st.floats(0.1, 10.0), min_size=3, max_size=3).map(lambda x: np.array(x).astype(str)),
    st.lists(st.floats(0.1, 10.0), min_size=3, max_size=3).map(
        lambda x: np.ma.masked_array(x, mask=[False, True, False])
    ),
    st.lists(st.floats(0.1, 10.0), min_size=2, max_size=2).map(lambda x: [*x, True]),
)


@settings(max_examples=400, parent=BASE)
@given(st.one_of(not_real, value_for((3,))))
def test_one_numeric_rule_in_python_and_in_the_binding(value: Any) -> None:
    from pidsmc import _checks

    try:
        _checks.real_array("robot.mass", value)
        python_refuses = False
    except pidsmc.ParameterTypeError:
        python_refuses = True
    except pidsmc.ParameterError:
        python_refuses = False  # an int beyond float64: a range error, not a type
    try:
        SC.with_params({"robot.mass": value})
        binding_refuses = False
    except pidsmc.ParameterTypeError as err:
        check_error(err, ["robot.mass"])
        binding_refuses = True
    except pidsmc.PidsmcError:
        binding_refuses = False  # a real number, but a bad value or shape
    assert python_refuses == binding_refuses, (value, python_refuses, binding_refuses)


@settings(max_examples=300, parent=BASE)
@given(not_real, st.sampled_from(sorted(NUMERIC)))
def test_non_real_values_are_refused_naming_the_path(value: Any, path: str) -> None:
    try:
        SC.with_params({path: value})
    except pidsmc.ParameterTypeError as err:
        check_error(err, [path])
    else:
        raise AssertionError(f"{path} = {value!r} accepted")


ELEMENTS = _element_paths(NUMERIC)


def _respell(path: str, spaces: list[int]) -> str:
    """``path`` with spaces inserted around the brackets and commas."""
    out, k = [], 0
    for c in path:
        if c in "[],":
            out.append(" " * spaces[k % len(spaces)])
            k += 1
        out.append(c)
    return "".join(out) + " " * spaces[0]


@settings(max_examples=300, parent=BASE)
@given(st.sampled_from(ELEMENTS), st.lists(st.integers(0, 2), min_size=1, max_size=4))
def test_a_path_has_one_spelling(element: tuple[str, str, int], spaces: list[int]) -> None:
    from pidsmc import _checks

    path = element[0]
    assert _checks.param_path(_respell(path, spaces)) == _checks.param_path(path)


def _touches(e: tuple[str, str, int | None]) -> set[tuple[str, int]]:
    """The elements a column writes: (base, flat index), from the test's own table."""
    base, flat = e[1], e[2]
    size = NUMERIC[base].size
    return {(base, i) for i in (range(size) if flat is None else [flat])}


columns = st.one_of(
    st.sampled_from(ELEMENTS),
    st.sampled_from([b for b in sorted(NUMERIC) if NUMERIC[b].size > 0]).map(
        lambda b: (b, b, None)
    ),
)


@settings(max_examples=400, parent=BASE)
@given(st.lists(columns, min_size=1, max_size=4))
def test_sample_columns_that_share_an_element_are_refused(cols: list[Any]) -> None:
    paths = [c[0] for c in cols]
    values: list[Any] = [
        np.ones((1, *NUMERIC[c[1]].shape)) if c[2] is None else np.ones(1) for c in cols
    ]
    seen: set[tuple[str, int]] = set()
    shared = False
    for c in cols:
        shared |= bool(_touches(c) & seen)
        seen |= _touches(c)
    try:
        pidsmc._core.validate_batch(SC, "pid_smc", paths, values)
        refused = False
    except pidsmc.ParameterError as err:
        refused = "same parameter element" in str(err)
        assert refused or err.parameter in paths, str(err)
    assert refused == shared, (paths, shared)


@settings(max_examples=200, parent=BASE)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=5), st.integers(1, 10**6))
def test_grid_rows_bounded_before_building(lengths: list[int], max_rows: int) -> None:
    values = {f"p{i}": list(range(1, k + 1)) for i, k in enumerate(lengths)}
    rows = math.prod(lengths)
    try:
        df = pidsmc.sampling.grid(values, max_rows=max_rows)
    except pidsmc.ParameterError as err:
        assert rows > max_rows and err.parameter == "values", str(err)
    else:
        assert rows <= max_rows and len(df) == rows

"""Sweep benchmarks for issue 4: thread scaling, Python-layer overhead,
peak memory against the number of samples, and a 10,000-sample sweep.

Run: ``python benches/sweep_bench.py [--quick]``. Every figure is a ratio
against a baseline measured in the same process (or, for memory, in the
same session), never an absolute target.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import pidsmc
from pidsmc import _core


def thread_scaling(sc: pidsmc.Scenario, n: int, repeats: int) -> dict[str, object]:
    """``run_batch`` of the same samples on 1 and 2 threads, alternately."""
    masses = np.linspace(0.8, 1.2, n)
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for threads in (1, 2):
            start = time.perf_counter()
            _core.run_batch(
                sc, "pid_smc", ["robot.mass[0]"], [masses], n_threads=threads, validate=False
            )
            times[threads].append(time.perf_counter() - start)
    one, two = float(np.median(times[1])), float(np.median(times[2]))
    return {
        "samples": n,
        "repeats": repeats,
        "t_1_thread_s": one,
        "t_2_threads_s": two,
        "times_1_thread_s": times[1],
        "times_2_threads_s": times[2],
        "speedup": one / two,
    }


def python_overhead(sc: pidsmc.Scenario, n: int, repeats: int) -> dict[str, float]:
    """The same samples through ``pidsmc.sweep`` (sampling table, chunks,
    Parquet, progress bar) and straight through the Rust batch runner
    (``validate_batch`` + ``run_batch``), timed alternately so a drifting
    machine affects both alike."""
    masses = np.linspace(0.8, 1.2, n)
    samples = pidsmc.sampling.grid({"robot.mass[0]": list(masses)})

    def direct() -> None:
        _core.validate_batch(sc, "pid_smc", ["robot.mass[0]"], [masses])
        _core.run_batch(
            sc, "pid_smc", ["robot.mass[0]"], [masses], validate=False, check_stability=False
        )

    def layer() -> None:
        with tempfile.TemporaryDirectory() as d:
            pidsmc.sweep(sc, samples, controllers=["pid_smc"], progress=True, out=Path(d) / "r")

    t_direct: list[float] = []
    t_layer: list[float] = []
    for _ in range(repeats):
        for fn, times in ((direct, t_direct), (layer, t_layer)):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    d, s = float(np.median(t_direct)), float(np.median(t_layer))
    return {
        "samples": n,
        "repeats": repeats,
        "direct_s": d,
        "sweep_s": s,
        "direct_times_s": t_direct,
        "sweep_times_s": t_layer,
        "overhead_percent": 100 * (s / d - 1),
    }


_CHILD = """
import resource, sys, numpy as np, pidsmc
n = int(sys.argv[1])
sc = pidsmc.paper_scenario().with_params({"t_final": 0.002})
s = pidsmc.sampling.grid({"robot.mass[0]": list(np.linspace(0.8, 1.2, n))})
df = pidsmc.sweep(sc, s, controllers=["ctc"], progress=False, validate=False)
assert len(df) == n
print(int(df.memory_usage(deep=True).sum()), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_memory(sizes: list[int]) -> dict[str, float]:
    out: dict[str, float] = {}
    for n in sizes:
        res = subprocess.run(
            [sys.executable, "-c", _CHILD, str(n)], capture_output=True, text=True, check=True
        )
        table, rss = res.stdout.split()[-2:]
        out[f"peak_rss_mib_{n}"] = int(rss) / 1024
        out[f"table_mib_{n}"] = int(table) / 2**20
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    horizon = 1.0 if args.quick else 10.0
    sc = pidsmc.paper_scenario().with_params({"t_final": horizon})
    repeats = 1 if args.quick else 5
    results: dict[str, object] = {
        "machine": {"nproc": os.cpu_count()},
        "horizon_s": horizon,
        "threads": thread_scaling(sc, 16 if args.quick else 256, repeats),
        "python_layer": python_overhead(sc, 16 if args.quick else 1024, repeats),
        "memory": peak_memory([1_000, 10_000] if args.quick else [1_000, 100_000]),
    }
    if not args.quick:
        samples = pidsmc.sampling.grid({"robot.mass[0]": list(np.linspace(0.8, 1.2, 10_000))})
        start = time.perf_counter()
        pidsmc.sweep(pidsmc.paper_scenario(), samples, controllers=["pid_smc"], progress=True)
        results["sweep_10000_standard_test_s"] = time.perf_counter() - start
    results["self_rusage_maxrss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(results, indent=2))
    Path(__file__).with_name("sweep_results.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

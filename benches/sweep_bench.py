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


def _median_time(fn: object, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def thread_scaling(sc: pidsmc.Scenario, n: int, repeats: int) -> dict[str, float]:
    masses = np.linspace(0.8, 1.2, n)

    def run(threads: int) -> None:
        _core.run_batch(
            sc, "pid_smc", ["robot.mass[0]"], [masses], n_threads=threads, validate=False
        )

    one = _median_time(lambda: run(1), repeats)
    two = _median_time(lambda: run(2), repeats)
    return {"samples": n, "t_1_thread_s": one, "t_2_threads_s": two, "speedup": one / two}


def python_overhead(sc: pidsmc.Scenario, n: int, repeats: int) -> dict[str, float]:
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

    t_direct = _median_time(direct, repeats)
    t_layer = _median_time(layer, repeats)
    return {
        "samples": n,
        "direct_s": t_direct,
        "sweep_s": t_layer,
        "overhead_percent": 100 * (t_layer / t_direct - 1),
    }


_CHILD = """
import resource, sys, numpy as np, pidsmc
n = int(sys.argv[1])
sc = pidsmc.paper_scenario().with_params({"t_final": 0.002})
s = pidsmc.sampling.grid({"robot.mass[0]": list(np.linspace(0.8, 1.2, n))})
df = pidsmc.sweep(sc, s, controllers=["ctc"], progress=False, validate=False)
assert len(df) == n
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_memory(sizes: list[int]) -> dict[str, float]:
    out: dict[str, float] = {}
    for n in sizes:
        res = subprocess.run(
            [sys.executable, "-c", _CHILD, str(n)], capture_output=True, text=True, check=True
        )
        out[f"peak_rss_mib_{n}"] = int(res.stdout.split()[-1]) / 1024
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    args = p.parse_args()
    horizon = 1.0 if args.quick else 10.0
    sc = pidsmc.paper_scenario().with_params({"t_final": horizon})
    repeats = 1 if args.quick else 3
    results: dict[str, object] = {
        "machine": {"nproc": os.cpu_count()},
        "horizon_s": horizon,
        "threads": thread_scaling(sc, 16 if args.quick else 64, repeats),
        "python_layer": python_overhead(sc, 16 if args.quick else 64, repeats),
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

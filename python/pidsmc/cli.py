"""Command line: ``pidsmc reproduce`` runs the paper's standard test.

Prints Table 2 (IAE) and Table 3 (ISV) with this library's values beside
the paper's, per link, plus max |e| after the settling time and the
chattering measure, and the ranking per link compared with the paper's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

import numpy as np

from pidsmc import CONTROLLERS, paper_scenario, simulate
from pidsmc.paper import LABELS, TABLE2_IAE, TABLE3_ISV, ranking


def _run_standard_test(dt: float, t_final: float | None) -> dict[str, dict[str, object]]:
    sc = paper_scenario()
    if t_final is not None:
        sc = sc.with_params({"t_final": t_final})
    out: dict[str, dict[str, object]] = {}
    for name in CONTROLLERS:
        start = time.perf_counter()
        r = simulate(sc, name, dt=dt)
        elapsed = time.perf_counter() - start
        print(f"  {LABELS[name]:8s} {r.status:8s} {elapsed * 1e3:7.1f} ms", file=sys.stderr)
        out[name] = {
            "status": r.status,
            "diverged_at": r.diverged_at,
            "iae": r.iae.tolist(),
            "isv": r.isv.tolist(),
            "max_error": r.max_error.tolist(),
            "chattering": r.chattering.tolist(),
        }
    return out


def _table(
    title: str,
    ours: dict[str, tuple[float, float, float]],
    paper: dict[str, tuple[float, float, float]] | None,
    fmt: str,
) -> str:
    header = "| link | " + " | ".join(
        f"{LABELS[n]} (ours)" + (f" | {LABELS[n]} (paper)" if paper else "") for n in CONTROLLERS
    )
    cols = len(CONTROLLERS) * (2 if paper else 1)
    lines = [f"**{title}**", "", header + " |", "|---" * (cols + 1) + "|"]
    for link in range(3):
        cells = []
        for n in CONTROLLERS:
            cells.append(format(ours[n][link], fmt))
            if paper:
                cells.append(format(paper[n][link], fmt))
        lines.append(f"| {link + 1} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _rankings(
    ours: dict[str, tuple[float, float, float]], paper: dict[str, tuple[float, float, float]]
) -> str:
    lines = [
        "| link | ranking (ours, best first) | ranking (paper) | agrees |",
        "|---|---|---|---|",
    ]
    for link in range(3):
        a = [LABELS[n] for n in ranking(ours, link)]
        b = [LABELS[n] for n in ranking(paper, link)]
        lines.append(
            f"| {link + 1} | {' < '.join(a)} | {' < '.join(b)} | {'yes' if a == b else 'no'} |"
        )
    return "\n".join(lines)


def _as3(results: dict[str, dict[str, object]], key: str) -> dict[str, tuple[float, float, float]]:
    out: dict[str, tuple[float, float, float]] = {}
    for n in CONTROLLERS:
        v = np.asarray(results[n][key], dtype=float)
        out[n] = (float(v[0]), float(v[1]), float(v[2]))
    return out


def reproduce(argv: Sequence[str]) -> int:
    """``pidsmc reproduce``: the standard test for the four controllers."""
    p = argparse.ArgumentParser(prog="pidsmc reproduce", description=reproduce.__doc__)
    p.add_argument("--dt", type=float, default=1e-4, help="RK4 step, s (default 1e-4)")
    p.add_argument("--t-final", type=float, default=None, help="horizon, s (default 10)")
    p.add_argument("--format", choices=["md", "json"], default="md")
    args = p.parse_args(argv)
    print(f"pidsmc reproduce: standard test, dt = {args.dt:g} s", file=sys.stderr)
    results = _run_standard_test(args.dt, args.t_final)
    if args.format == "json":
        print(json.dumps(results, indent=2))
        return 0
    iae, isv = _as3(results, "iae"), _as3(results, "isv")
    parts = [
        _table("Table 2: IAE (rad s)", iae, TABLE2_IAE, ".4f"),
        _table("Table 3: ISV (V^2 s)", isv, TABLE3_ISV, ".4g"),
        _table("max |e| after the settling time (rad)", _as3(results, "max_error"), None, ".3e"),
        _table(
            "chattering: total variation of the voltage per second (V/s)",
            _as3(results, "chattering"),
            None,
            ".1f",
        ),
        "**IAE ranking per link**\n\n" + _rankings(iae, TABLE2_IAE),
        "The paper's tables cannot be matched numerically (docs/model.md, NOTES section 8): "
        "what is compared is the experiment and the ranking.",
    ]
    statuses = {n: results[n]["status"] for n in CONTROLLERS}
    if any(s != "ok" for s in statuses.values()):
        parts.append(f"Runs that did not finish: {statuses}")
    print("\n\n".join(parts))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pidsmc`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"reproduce": reproduce}
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in commands:
        print(
            "usage: pidsmc {reproduce} [options]\n\n  reproduce  run the paper's standard test "
            "and print its tables beside the paper's",
            file=sys.stderr,
        )
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())

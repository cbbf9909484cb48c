"""Monte Carlo robustness of the four controllers (issue 4's study).

``python examples/robustness.py [--n 1000] [--out robustness] [--t-final 10]``

Samples the three link masses uniformly within +-20 % of the paper's
values and the disturbance scale from a normal N(1, 0.2) truncated to
[0.5, 1.5], runs the standard test (10 s, dt = 1e-4) of every sample under
PID-SMC, IOSMC, SMC and CTC with :func:`pidsmc.sweep`, and writes to
``--out``:

- ``runs.parquet/``: the resumable sweep dataset (rerun to resume);
- ``robustness_iae.png``: :func:`pidsmc.plot.robustness`, IAE per link (box
  plots, log axis);
- ``summary.md``: per controller and link the median, 5th and 95th
  percentiles of IAE, the number of runs that did not finish, and the
  share of samples in which each controller has the smallest IAE.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pandas as pd
from scipy import stats

import pidsmc

NOMINAL_MASS = (1.0, 0.8, 0.5)  # kg, the paper's robot


def samples(n: int, seed: int) -> pd.DataFrame:
    dists = {
        f"robot.mass[{i}]": stats.uniform(0.8 * m, 0.4 * m) for i, m in enumerate(NOMINAL_MASS)
    }
    # truncnorm's a, b are in units of the scale around loc: [0.5, 1.5]
    dists["disturbance.scale"] = stats.truncnorm(-2.5, 2.5, loc=1.0, scale=0.2)
    return pidsmc.sampling.monte_carlo(dists, n=n, seed=seed)


def summary(df: pd.DataFrame) -> str:
    ok = df[df["status"] == "ok"]
    lines = [
        f"{df['sample'].nunique()} samples x {df['controller'].nunique()} controllers;"
        f" runs not finished: {int((df['status'] != 'ok').sum())}",
        "",
        "| controller | link | IAE median | IAE p5 | IAE p95 | smallest IAE in |",
        "|---|---|---|---|---|---|",
    ]
    for j in (1, 2, 3):
        col = f"iae_{j}"
        wide = ok.pivot(index="sample", columns="controller", values=col).dropna()
        best = wide.idxmin(axis=1).value_counts(normalize=True)
        for name, g in ok.groupby("controller", sort=False):
            q = g[col].quantile([0.05, 0.5, 0.95])
            lines.append(
                f"| {name} | {j} | {q[0.5]:.4g} | {q[0.05]:.4g} | {q[0.95]:.4g} |"
                f" {100 * best.get(name, 0.0):.1f} % |"
            )
    return "\n".join(lines) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--n", type=int, default=1000, help="samples (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t-final", type=float, default=10.0, help="horizon, s (default 10)")
    p.add_argument("--out", type=Path, default=Path("robustness"))
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sc = pidsmc.paper_scenario().with_params({"t_final": args.t_final})
    start = time.perf_counter()
    df = pidsmc.sweep(
        sc,
        samples(args.n, args.seed),
        controllers=list(pidsmc.CONTROLLERS),
        dt=1e-4,
        seed=args.seed,
        out=args.out / "runs.parquet",
    )
    elapsed = time.perf_counter() - start
    fig = pidsmc.plot.robustness(df, "iae", "box", log=True)
    fig.savefig(args.out / "robustness_iae.png", dpi=120)
    text = summary(df)
    (args.out / "summary.md").write_text(text + f"\nsweep wall time: {elapsed:.1f} s\n")
    print(text)
    print(f"sweep wall time {elapsed:.1f} s; wrote {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

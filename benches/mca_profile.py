"""Where a kernel's cycles go, by simulation: callgrind finds the hot path,
llvm-mca runs it on a model of the CPU.

The reference VM has no hardware performance counters, so this is the
profile that says what bounds a kernel (docs/performance.md, session 17):
callgrind counts how often each instruction of the hottest function runs,
the instructions of its hot path (those run at least ``--min-share`` as
often as the most frequent one) are laid out in address order, a
contiguous run of them executed k times as often as the step repeated k
times (an RK4 stage loop), and ``llvm-mca`` simulates that trace on
``--mcpu``'s pipeline model: cycles per iteration (one pass of the hot
path: a lane group's step, or a lone run's), the busiest resources, and
why dispatch stalled. Jumps and calls are dropped (the trace is the path
taken).

Usage (from the repository root, after ``cargo build --profile ci
--example batch_profile --example one_run``)::

    RAYON_NUM_THREADS=1 python benches/mca_profile.py -- \\
        target/ci/examples/batch_profile pid_smc 64 0.1
    python benches/mca_profile.py -- target/ci/examples/one_run 0.2 pid_smc

Needs valgrind, binutils (objdump, nm) and llvm-mca (Debian: ``llvm``);
x86-64 only. A development tool: nothing in the package imports it.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import re
import subprocess
import sys
import tempfile
from pathlib import Path


def instruction_counts(cg_file: Path) -> collections.Counter[int]:
    """Self cost (instructions executed) per instruction address."""
    cost: collections.Counter[int] = collections.Counter()
    skip = False
    for line in cg_file.read_text().splitlines():
        if line.startswith("calls="):
            skip = True  # the next line is the call's inclusive cost
            continue
        m = re.match(r"^(0x[0-9a-f]+)\s+(\d+)", line)
        if m:
            if not skip:
                cost[int(m.group(1), 16)] += int(m.group(2))
            skip = False
        else:
            skip = False
    return cost


def functions(binary: str) -> list[tuple[int, str]]:
    """The binary's text symbols, sorted by address."""
    out = subprocess.run(
        ["nm", "-C", "--defined-only", binary], capture_output=True, text=True, check=True
    )
    syms = []
    for line in out.stdout.splitlines():
        p = line.split(" ", 2)
        if len(p) == 3 and p[1] in "tTwW":
            syms.append((int(p[0], 16), p[2]))
    return sorted(syms)


def hot_trace(
    binary: str, cost: collections.Counter[int], min_share: float
) -> tuple[str, list[str], int]:
    """The hottest function's name, its hot path as a trace, and the count of one pass."""
    syms = functions(binary)
    addrs = [a for a, _ in syms]
    by_fn: collections.Counter[int] = collections.Counter()
    for a, c in cost.items():
        i = bisect.bisect_right(addrs, a) - 1
        if i >= 0:
            by_fn[i] += c
    i = by_fn.most_common(1)[0][0]
    start, name = syms[i]
    end = syms[i + 1][0] if i + 1 < len(syms) else start + (1 << 20)
    dis = subprocess.run(
        [
            "objdump",
            "-d",
            "--no-show-raw-insn",
            f"--start-address={start:#x}",
            f"--stop-address={end:#x}",
            binary,
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = []
    for line in dis.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m and cost.get(int(m.group(1), 16), 0):
            ops = m.group(3).split("#")[0].strip()
            rows.append((cost[int(m.group(1), 16)], f"{m.group(2)} {ops}".strip()))
    top = max(c for c, _ in rows)
    hot = [(c, ins) for c, ins in rows if c >= min_share * top]
    base = min(c for c, _ in hot)
    trace: list[str] = []
    k = 0
    while k < len(hot):
        # A contiguous run of one count, repeated count / base times.
        j = k
        while j < len(hot) and hot[j][0] == hot[k][0]:
            j += 1
        body = [ins for _, ins in hot[k:j] if not ins.startswith(("j", "call", "ret", "nop"))]
        trace += body * max(1, round(hot[k][0] / base))
        k = j
    return name, trace, base


def latencies(out: str) -> list[int]:
    """Each trace line's latency from llvm-mca's instruction info table."""
    table = out.split("[1]    [2]    [3]    [4]    [5]    [6]    Instructions:")[1]
    lat = []
    for line in table.splitlines()[1:]:
        if not line.strip():
            break
        lat.append(int(line.split()[1]))
    return lat


def _regs(operand: str) -> list[str]:
    # xmm and ymm of one number are one register.
    return ["%y" + r[2:] if r.startswith("%x") else r for r in re.findall(r"%[a-z0-9]+", operand)]


def chain_cycles(trace: list[str], lat: list[int], forward: int, passes: int = 4) -> float:
    """The trace's dependency chain per pass with unlimited resources.

    Each instruction starts when its inputs are ready: registers, and a
    load from an address a store of the trace wrote (the same operand
    text) ``forward`` cycles after the store. A load-op's register inputs
    join after its load (LLVM's ReadAdvance: the load's 7 cycles are not
    on their path). Passes follow each other, so the chain carried from
    step to step through the state counts; the last pass's finish over
    ``passes`` is the figure.
    """
    ready: dict[str, float] = {}
    mem: dict[str, float] = {}
    finish = 0.0
    for _ in range(passes):
        for ins, latency in zip(trace, lat, strict=True):
            mn, _, ops = ins.partition(" ")
            parts = re.split(r",(?![^(]*\))", ops.strip()) if ops.strip() else []
            dst = parts[-1] if parts else ""
            compare = mn.startswith(("cmp", "test", "vucomi", "vcomi", "vtest"))
            store = len(parts) >= 2 and "(" in dst and not compare
            reads_dst = compare or store or mn.startswith(("vfm", "vblendv"))
            reads = parts if reads_dst else (parts[:-1] or parts)
            load_op = any("(" in p for p in parts[:-1]) and not mn.startswith(
                ("vmov", "mov", "vbroadcast", "lea")
            )
            advance = 7 if load_op else 0
            t0 = 0.0
            for p in reads:
                if "(" in p and not (store and p == dst):
                    t0 = max(t0, mem.get(p, -1e9) + forward)
                    t0 = max([t0] + [ready.get(r, 0.0) for r in _regs(p)])
                else:
                    t0 = max([t0] + [ready.get(r, 0.0) - advance for r in _regs(p)])
            t1 = t0 + latency
            finish = max(finish, t1)
            if store:
                mem[dst] = t1
            elif not compare and "(" not in dst:
                for r in _regs(dst):
                    ready[r] = t1
    return finish / passes


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--mcpu", default="znver3", help="llvm-mca's CPU model (default znver3, the reference VM)"
    )
    ap.add_argument(
        "--min-share",
        type=float,
        default=0.1,
        help="hot path: instructions run at least this share as often as the most frequent one",
    )
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument(
        "--trace-out", type=Path, help="also write the hot path (llvm-mca's input) to this file"
    )
    ap.add_argument("command", nargs="+", help="the binary and its arguments")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cg = Path(tmp) / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--dump-instr=yes",
                "--dump-line=no",
                "--compress-pos=no",
                "--compress-strings=no",
                f"--callgrind-out-file={cg}",
                *a.command,
            ],
            check=True,
            capture_output=True,
        )
        name, trace, passes = hot_trace(a.command[0], instruction_counts(cg), a.min_share)
        s = Path(tmp) / "trace.s"
        s.write_text("\n".join(trace) + "\n")
        if a.trace_out:
            a.trace_out.write_text(s.read_text())
        out = subprocess.run(
            [
                "llvm-mca",
                f"-mcpu={a.mcpu}",
                f"-iterations={a.iterations}",
                "-dispatch-stats",
                "-bottleneck-analysis",
                "-instruction-info",
                str(s),
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    cycles = int(re.search(r"Total Cycles:\s+(\d+)", out).group(1)) / a.iterations  # type: ignore[union-attr]
    rthr = re.search(r"Block RThroughput:\s+([\d.]+)", out).group(1)  # type: ignore[union-attr]
    print(f"hottest function: {name[:100]}")
    print(f"hot path: {len(trace)} instructions per pass, {passes} passes")
    print(f"llvm-mca -mcpu={a.mcpu}: {cycles:.0f} cycles per pass; resource bound {rthr}")
    lat = latencies(out)
    print(
        "  dependency chain alone (unlimited resources), cycles per pass: "
        f"{chain_cycles(trace, lat, 0):.0f} (stores forward at once), "
        f"{chain_cycles(trace, lat, 7):.0f} (7 cycles)"
    )
    names = dict(re.findall(r"^\[([\d.]+)\]\s+- (\S+)", out, re.M))
    m = re.search(r"Resource pressure per iteration:\n(.*)\n(.*)\n", out)
    if m:
        cols = re.findall(r"\[([\d.]+)\]", m.group(1))
        busy = [
            (names.get(c, c), float(v))
            for c, v in zip(cols, m.group(2).split(), strict=False)
            if v != "-"
        ]
        busy.sort(key=lambda kv: -kv[1])
        print("  busiest, cycles per pass: " + ", ".join(f"{n} {v:.0f}" for n, v in busy[:6]))
    keep = re.compile(
        r"^\s*(- Zn3FPP|- \w+Port|RAT|RCU|SCHEDQ|LQ|SQ"
        r"|Resource Pressure|Data Dependencies|Cycles with)"
    )
    for line in out.splitlines():
        if keep.match(line) and "[ 0.00% ]" not in line and not re.search(r":\s+0\s*$", line):
            print("  " + line.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())

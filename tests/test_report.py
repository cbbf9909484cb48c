"""``pidsmc reproduce`` end to end on a short horizon, and the report's pieces."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pidsmc
from pidsmc import report
from pidsmc.cli import main
from pidsmc.paper import PAPER_ORDER, TABLE2_IAE, ranking

FILES = ("fig2.png", "fig3.png", "fig4.png", "report.md", "metrics.csv", "metrics.json")
PIXELS = (
    round(report.FIG_SIZE[0] * report.FIG_DPI),
    round(report.FIG_SIZE[1] * report.FIG_DPI),
)
CSV_COLUMNS = (
    ["case", "controller", "label", "status", "diverged_at", "dt", "t_final"]
    + [f"{k}_{i}" for k in ("iae", "isv", "max_error", "chattering") for i in (1, 2, 3)]
    + [f"paper_{k}_{i}" for i in (1, 2, 3) for k in ("iae", "isv")]
)


def run_cli(*args: str) -> tuple[int, str]:
    """Run ``pidsmc reproduce ARGS -q`` in-process; (exit code, stdout)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["reproduce", *args, "-q"])
    return code, out.getvalue()


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk (and check the signature)."""
    data = path.read_bytes()[:24]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    return int(w), int(h)


_PIPE = re.compile(r"(?<!\\)\|")


def md_tables(text: str) -> list[list[list[str]]]:
    """Every markdown table of ``text``: a list of rows, each a list of cells."""
    tables: list[list[list[str]]] = []
    block: list[str] = []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            block.append(line)
            continue
        if block:
            rows = [[c.strip() for c in _PIPE.split(r.strip())[1:-1]] for r in block]
            tables.append(rows)
            block = []
    return tables


def check_tables(text: str) -> int:
    """Every table row has its header's cell count; returns the number of tables."""
    tables = md_tables(text)
    for rows in tables:
        header, sep, *body = rows
        assert all(re.fullmatch(r":?-{3,}:?", c) for c in sep), sep
        assert len(sep) == len(header)
        assert body, f"table without rows: {header}"
        for row in body:
            assert len(row) == len(header), (header, row)
    return len(tables)


@pytest.fixture(scope="module")
def short_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One ``pidsmc reproduce --t-final 1 --claims`` run shared by the tests."""
    out = tmp_path_factory.mktemp("report")
    code, stdout = run_cli("--t-final", "1", "--claims", "--out", str(out))
    assert code == 0
    return out, stdout


def test_every_file_is_written(short_report: tuple[Path, str]) -> None:
    out, _ = short_report
    for name in FILES:
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name


def test_figures_are_pngs_of_the_expected_size(short_report: tuple[Path, str]) -> None:
    import matplotlib.image

    out, _ = short_report
    for name in ("fig2.png", "fig3.png", "fig4.png"):
        assert png_size(out / name) == PIXELS
        img = matplotlib.image.imread(out / name)
        assert img.shape[:2] == (PIXELS[1], PIXELS[0])
        assert float(np.std(img)) > 0.01, f"{name} is blank"


def test_report_md_embeds_figures_and_tables_parse(short_report: tuple[Path, str]) -> None:
    out, stdout = short_report
    md = (out / "report.md").read_text()
    for fig in ("fig2.png", "fig3.png", "fig4.png"):
        assert f"]({fig})" in md
    for heading in (
        "Table 2: IAE",
        "Table 3: ISV",
        "max |e|",
        "Chattering",
        "IAE ranking per link",
        "Stability conditions (29)-(33)",
        "Robustness cases",
        "Claims check",
    ):
        assert heading in md, heading
    # Tables 2-3, max |e|, chattering, 2 rankings, conditions, cases, 2 claims tables
    assert check_tables(md) == 10
    assert check_tables(stdout) == 10
    assert "fig2.png" not in stdout  # the terminal gets the tables, not the embeds


def test_table2_holds_ours_and_the_papers(short_report: tuple[Path, str]) -> None:
    out, _ = short_report
    table2 = md_tables((out / "report.md").read_text())[0]
    header, _, *body = table2
    assert header[0] == "link" and len(body) == 3
    col = header.index("Proposed (paper)")
    assert [float(r[col]) for r in body] == list(TABLE2_IAE["pid_smc"])
    data = json.loads((out / "metrics.json").read_text())
    ours = header.index("SMC (ours)")
    assert [float(r[ours]) for r in body] == pytest.approx(data["runs"]["smc"]["iae"], abs=1e-4)


def test_metrics_csv(short_report: tuple[Path, str]) -> None:
    out, _ = short_report
    df = pd.read_csv(out / "metrics.csv")
    assert list(df.columns) == CSV_COLUMNS
    assert df.shape == (4, len(CSV_COLUMNS))
    assert list(df["controller"]) == list(pidsmc.CONTROLLERS)
    assert (df["status"] == "ok").all()
    assert (df["t_final"] == 1.0).all()
    assert np.isfinite(df[[f"iae_{i}" for i in (1, 2, 3)]].to_numpy()).all()


def test_metrics_json_matches_simulate(short_report: tuple[Path, str]) -> None:
    out, _ = short_report
    data = json.loads((out / "metrics.json").read_text())
    assert data["case"] == "standard" and data["t_final"] == 1.0
    assert set(data["runs"]) == set(pidsmc.CONTROLLERS)
    sc = pidsmc.paper_scenario().with_params({"t_final": 1.0})
    direct = pidsmc.simulate(sc, "iosmc", dt=1e-4)
    assert data["runs"]["iosmc"]["iae"] == pytest.approx(direct.iae.tolist(), rel=1e-12)
    assert set(data["cases"]) == set(pidsmc.scenarios.names())
    assert data["conditions"]["conditions"][0]["number"] == "29"
    assert data["studies"] == {"step_size": None, "gamma": None}


def test_python_dash_m_format_json(tmp_path: Path) -> None:
    args = ["reproduce", "--t-final", "0.2", "--format", "json", "--out", str(tmp_path)]
    proc = subprocess.run(
        [sys.executable, "-m", "pidsmc", *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    data = json.loads(proc.stdout)
    assert data == json.loads((tmp_path / "metrics.json").read_text())
    assert data["t_final"] == 0.2 and data["claims"] is None
    assert re.search(r"\[\s*1/\d+\]", proc.stderr)  # progress on stderr
    for name in FILES:
        assert (tmp_path / name).is_file()


def test_claims_section(short_report: tuple[Path, str]) -> None:
    out, stdout = short_report
    md = (out / "report.md").read_text()
    assert "## Claims check" in md and "## Claims check" in stdout
    assert "reproduce the paper's IAE ordering" in md
    claims = json.loads((out / "metrics.json").read_text())["claims"]
    keys = [c["key"] for c in claims]
    assert keys == [
        "defaults",
        "initial_on_trajectory",
        "t_final_2",
        "t_final_5",
        "t_final_10",
        "iosmc_fixed",
        "friction_swapped",
        "ctc_friction",
        "lpf_all",
        "as_printed",
    ]
    for c in claims:
        assert c["applicable"]
        assert len(c["ranking_iae"]) == 3 and len(c["matches_paper"]) == 3
        assert set(c["runs"]) == set(pidsmc.CONTROLLERS)
        assert all(r["status"] == "ok" for r in c["runs"].values())
    by_key = {c["key"]: c for c in claims}
    assert by_key["t_final_5"]["runs"]["ctc"]["iae"] != by_key["t_final_2"]["runs"]["ctc"]["iae"]
    fixed, default = by_key["iosmc_fixed"]["runs"], by_key["defaults"]["runs"]
    assert fixed["pid_smc"]["iae"] == default["pid_smc"]["iae"]
    assert fixed["iosmc"]["iae"] != default["iosmc"]["iae"]


def test_refused_step_is_reported_not_raised(tmp_path: Path) -> None:
    # dt = 1e-3 is beyond the RK4 bound of PID-SMC, SMC and IOSMC (docs/model.md s. 11).
    code, stdout = run_cli("--t-final", "0.2", "--dt", "1e-3", "--out", str(tmp_path))
    assert code == 0
    df = pd.read_csv(tmp_path / "metrics.csv")
    status = dict(zip(df["controller"], df["status"], strict=True))
    assert status == {"pid_smc": "refused", "iosmc": "refused", "smc": "refused", "ctc": "ok"}
    assert "refused" in stdout
    check_tables(stdout)
    for name in FILES:
        assert (tmp_path / name).is_file()
    assert json.loads((tmp_path / "metrics.json").read_text())["runs"]["smc"]["max_dt"] > 0


def test_studies_short(tmp_path: Path) -> None:
    code, stdout = run_cli("--t-final", "0.1", "--out", str(tmp_path), "--studies")
    assert code == 0
    assert "## Study: step-size convergence" in stdout
    assert "## Study: filter bandwidth gamma" in stdout
    for name in ("study_dt.png", "study_gamma.png"):
        assert png_size(tmp_path / name) == PIXELS
    check_tables((tmp_path / "report.md").read_text())
    studies = json.loads((tmp_path / "metrics.json").read_text())["studies"]
    step = studies["step_size"]
    assert len(step) == len(pidsmc.CONTROLLERS) * len(report.STUDY_DTS)
    refused = {(r["controller"], r["dt"]) for r in step if r["status"] == "refused"}
    assert ("pid_smc", 1e-3) in refused and ("ctc", 1e-3) not in refused
    for r in step:
        assert (r["status"] == "refused") == (r["dt"] > r["max_stable_dt"])
    gam = studies["gamma"]
    assert [r["gamma"] for r in gam] == list(report.STUDY_GAMMAS)
    for r in gam:
        assert r["status"] == "ok"
        assert r["dt"] <= r["max_stable_dt"]
        assert r["common"]["dt"] == min(x["dt"] for x in gam)


def test_grid_dt() -> None:
    sc = pidsmc.paper_scenario()
    assert report.grid_dt(sc, 5.67e-4) == 5e-4
    assert report.grid_dt(sc, 1.16e-5) == 1e-5
    assert report.grid_dt(sc, 2.4e-4) == 2e-4
    assert report.grid_dt(sc, 1e-9) is None
    # 1.0003 s is a multiple of 1e-4 but of no larger grid step
    assert report.grid_dt(sc.with_params({"t_final": 1.0003}), 1e-3) == 1e-4


def test_ranking_puts_failed_runs_last() -> None:
    nan3 = (math.nan, math.nan, math.nan)
    runs = {
        "pid_smc": report.Run("pid_smc", "ok", 1e-4, iae=(1.0, 1.0, 1.0)),
        "iosmc": report.Run("iosmc", "refused", 1e-4, iae=nan3),
        "smc": report.Run("smc", "ok", 1e-4, iae=(2.0, 0.5, 3.0)),
        "ctc": report.Run("ctc", "diverged", 1e-4, iae=nan3, diverged_at=0.3),
    }
    order = report.rankings(runs, "iae")
    assert order[0] == ["pid_smc", "smc", "iosmc", "ctc"]
    assert order[1] == ["smc", "pid_smc", "iosmc", "ctc"]
    claim = report.Claim("x", "x", runs)
    assert claim.matches == [False, False, False]
    assert claim.proposed_best == [True, False, True]
    good = {n: report.Run(n, "ok", 1e-4, iae=(float(i),) * 3) for i, n in enumerate(PAPER_ORDER)}
    assert report.Claim("y", "y", good).matches == [True, True, True]
    assert ranking(TABLE2_IAE, 1) == list(PAPER_ORDER)


def test_md_table_escapes_pipes() -> None:
    text = report.md_table(["a", "b"], [["x | y", "max |e|"]])
    rows = md_tables(text)[0]
    assert rows[2] == ["x \\| y", "max \\|e\\|"]
    with pytest.raises(ValueError, match="cells"):
        report.md_table(["a", "b"], [["only one"]])

"""Shipping: one version, the licence and metadata of the installed package, the
release gate (scripts/release_check.py), the wheel audit (scripts/audit_wheel.py)
and the release workflow against the commands CI runs (scripts/check.sh)."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import re
import shutil
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
import yaml

import pidsmc
from pidsmc.cli import main

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib  # type: ignore[import-not-found,unused-ignore]

ROOT = Path(__file__).resolve().parent.parent
WORKFLOW = ROOT / ".github" / "workflows" / "release.yml"


def _script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cargo_version() -> str:
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())
    return str(cargo["workspace"]["package"]["version"])


# ---------------------------------------------------------------------------
# One version, shown everywhere


def test_version_is_the_workspace_version_everywhere() -> None:
    # three independent routes from Cargo.toml: CARGO_PKG_VERSION compiled into
    # the extension, maturin's wheel metadata, and the file itself
    want = _cargo_version()
    assert pidsmc.__version__ == want
    assert importlib.metadata.version("pidsmc") == want


def test_cli_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"pidsmc {_cargo_version()}\n"


def test_cli_usage_names_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert "[--version]" in capsys.readouterr().err


def test_changelog_has_a_section_for_the_version() -> None:
    text = (ROOT / "CHANGELOG.md").read_text()
    assert re.search(rf"^## \[{re.escape(_cargo_version())}\]", text, re.MULTILINE)


# ---------------------------------------------------------------------------
# Licence and metadata of the installed wheel


def test_license_file_matches_the_declared_licence() -> None:
    assert (ROOT / "LICENSE").read_text().startswith("MIT License\n")
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["license"] == "MIT"
    assert tomllib.loads((ROOT / "Cargo.toml").read_text())["workspace"]["package"]["license"] == (
        "MIT"
    )
    meta = importlib.metadata.metadata("pidsmc")
    assert meta["License-Expression"] == "MIT"
    files = importlib.metadata.files("pidsmc") or []
    shipped = [f for f in files if f.name == "LICENSE"]
    assert shipped, "the wheel does not ship LICENSE"
    assert shipped[0].read_text() == (ROOT / "LICENSE").read_text()


def test_installed_metadata_is_complete() -> None:
    meta = importlib.metadata.metadata("pidsmc")
    urls = {u.split(",", 1)[0].strip() for u in meta.get_all("Project-URL") or []}
    assert {"Homepage", "Documentation", "Source", "Issues", "Changelog"} <= urls
    assert "robotics" in (meta["Keywords"] or "")
    classifiers = meta.get_all("Classifier") or []
    assert "Programming Language :: Rust" in classifiers
    assert "Intended Audience :: Science/Research" in classifiers
    assert any(c.startswith("Development Status ::") for c in classifiers)
    assert meta["Author"] or meta["Author-email"]
    extras = set(meta.get_all("Provides-Extra") or [])
    assert {"test", "dev", "bench", "docs"} <= extras


def test_ci_requirements_are_the_wheels_extras() -> None:
    # scripts/check.sh installs scripts/requirements.py's list while the wheel
    # builds, then the wheel with --no-deps: the list must name what pip would
    # resolve from the wheel's own metadata for pidsmc[dev,bench,docs]
    # (maturin's Requires-Dist, an independent route from pyproject.toml).
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    meta = [Requirement(line) for line in importlib.metadata.requires("pidsmc") or []]

    def extra_of(req: Requirement) -> str:
        m = re.search(r'extra == "([^"]+)"', str(req.marker or ""))
        return m[1] if m else ""

    extras, want = {"", "dev", "bench", "docs"}, set()
    grown = True
    while grown:
        grown = False
        for req in meta:
            if extra_of(req) not in extras:
                continue
            if req.name == "pidsmc":
                grown |= not req.extras <= extras
                extras |= req.extras
            else:
                want.add(canonicalize_name(req.name))
    assert "test" in extras  # dev = ["pidsmc[test]", ...] was followed
    requirements = _script("requirements").requirements
    listed = requirements(["dev", "bench", "docs"])
    assert {canonicalize_name(Requirement(r).name) for r in listed} == want
    assert "pin" in want and "numpy" in want
    with pytest.raises(SystemExit, match="unknown extra 'nope'"):
        requirements(["nope"])


# ---------------------------------------------------------------------------
# The release gate


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A copy of the files scripts/release_check.py reads."""
    for name in ("Cargo.toml", "pyproject.toml", "CHANGELOG.md"):
        shutil.copy(ROOT / name, tmp_path / name)
    for crate in ("dynamics", "pidsmc-py"):
        (tmp_path / "crates" / crate).mkdir(parents=True)
        shutil.copy(ROOT / "crates" / crate / "Cargo.toml", tmp_path / "crates" / crate)
    return tmp_path


def _date_the_changelog(root: Path, version: str) -> None:
    path = root / "CHANGELOG.md"
    text = path.read_text()
    heading = rf"^## \[{re.escape(version)}\].*$"
    text, n = re.subn(heading, f"## [{version}] - 2026-12-16", text, count=1, flags=re.M)
    assert n == 1
    path.write_text(text)


def test_release_check_passes_on_the_tree() -> None:
    assert _script("release_check").main([]) == 0


def test_release_check_tag_must_be_the_version(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check = _script("release_check")
    ver = _cargo_version()
    _date_the_changelog(project, ver)
    assert check.main(["--root", str(project), "--tag", f"v{ver}"]) == 0
    assert check.main(["--root", str(project), "--tag", "v9.9.9"]) == 1
    assert f"is not v{ver}" in capsys.readouterr().err


def test_release_check_refuses_an_undated_changelog(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check = _script("release_check")
    ver = _cargo_version()
    text = (project / "CHANGELOG.md").read_text()
    heading = rf"^## \[{re.escape(ver)}\].*$"
    text = re.sub(heading, f"## [{ver}] - Unreleased", text, count=1, flags=re.M)
    (project / "CHANGELOG.md").write_text(text)
    assert check.main(["--root", str(project)]) == 0  # CI: fine until released
    assert check.main(["--root", str(project), "--tag", f"v{ver}"]) == 1
    assert "not YYYY-MM-DD" in capsys.readouterr().err


def test_release_check_refuses_a_second_version(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    crate = project / "crates" / "dynamics" / "Cargo.toml"
    crate.write_text(crate.read_text().replace("version.workspace = true", 'version = "0.0.9"'))
    assert _script("release_check").main(["--root", str(project)]) == 1
    assert "version.workspace = true" in capsys.readouterr().err


def test_release_check_source_url_must_be_the_repository(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    check = _script("release_check")
    source = tomllib.loads((project / "pyproject.toml").read_text())["project"]["urls"]["Source"]
    repo = source.removeprefix("https://github.com/")
    assert check.main(["--root", str(project), "--repository", repo]) == 0
    assert check.main(["--root", str(project), "--repository", "someone/else"]) == 1
    assert "someone/else" in capsys.readouterr().err


def test_release_check_needs_a_changelog_section(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cargo = project / "Cargo.toml"
    text = re.sub(r'^version = ".*"$', 'version = "7.7.7"', cargo.read_text(), count=1, flags=re.M)
    cargo.write_text(text)
    assert _script("release_check").main(["--root", str(project)]) == 1
    assert "no section `## [7.7.7]`" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# The wheel audit (auditwheel show --json reports, as auditwheel 6 writes them)

_GOOD = "pidsmc-0.1.0-cp310-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl"


def _report(**changes: Any) -> dict[str, Any]:
    report: dict[str, Any] = {
        "pure": False,
        "overall_tag": "manylinux_2_17_x86_64",
        "versioned_symbols": {"libc.so.6": ["GLIBC_2.17"]},
        "external_libs": {},
        "unsupported_isa": False,
    }
    report.update(changes)
    return report


def test_audit_accepts_a_manylinux2014_wheel() -> None:
    assert _script("audit_wheel").problems(Path(_GOOD), _report()) == []
    aarch64 = _GOOD.replace("x86_64", "aarch64")
    assert (
        _script("audit_wheel").problems(
            Path(aarch64), _report(overall_tag="manylinux_2_17_aarch64")
        )
        == []
    )


@pytest.mark.parametrize(
    ("name", "report", "reason"),
    [
        # what `pip install .` gives on this machine: the build machine's glibc
        (
            "pidsmc-0.1.0-cp310-abi3-manylinux_2_35_x86_64.whl",
            _report(overall_tag="manylinux_2_35_x86_64"),
            "manylinux2014_x86_64",
        ),
        (_GOOD, _report(overall_tag="manylinux_2_28_x86_64"), "not manylinux_2_17"),
        (_GOOD, _report(external_libs={"libgfortran.so.5": None}), "outside the manylinux"),
        (_GOOD, _report(pure=True), "pure Python"),
        (_GOOD, _report(unsupported_isa=True), "instruction-set"),
        ("pidsmc-0.1.0-cp310-abi3-linux_x86_64.whl", _report(), "manylinux2014_x86_64"),
    ],
)
def test_audit_refuses(name: str, report: dict[str, Any], reason: str) -> None:
    found = _script("audit_wheel").problems(Path(name), report)
    assert any(reason in p for p in found), found


# ---------------------------------------------------------------------------
# The release workflow: it parses, and runs what CI runs


def _workflow() -> dict[Any, Any]:
    wf = yaml.safe_load(WORKFLOW.read_text())
    assert isinstance(wf, dict)
    return wf


def _runs(job: dict[str, Any]) -> list[str]:
    return [str(step["run"]) for step in job["steps"] if "run" in step]


def _targets(job: dict[str, Any]) -> set[str]:
    return {p["target"] for p in job["strategy"]["matrix"]["platform"]}


def test_workflow_builds_every_platform_and_the_sdist() -> None:
    jobs = _workflow()["jobs"]
    assert _targets(jobs["linux"]) == {"x86_64", "aarch64"}
    assert _targets(jobs["macos"]) == {"x86_64", "aarch64"}
    assert "windows" in jobs["windows"]["runs-on"]
    for name in ("linux", "macos", "windows"):
        assert "bash scripts/dist.sh smoke dist/pidsmc-*.whl" in _runs(jobs[name]), name
    assert "bash scripts/dist.sh wheel dist" in _runs(jobs["linux"])
    assert "bash scripts/dist.sh sdist dist" in _runs(jobs["sdist"])
    assert "bash scripts/dist.sh smoke dist/pidsmc-*.tar.gz" in _runs(jobs["sdist"])
    for name in ("macos", "windows"):
        built = [s for s in jobs[name]["steps"] if "maturin-action" in s.get("uses", "")]
        assert built and "--release --locked" in built[0]["with"]["args"], name


def test_workflow_publishes_on_a_version_tag_by_trusted_publishing() -> None:
    wf = _workflow()
    on = wf.get("on", wf.get(True))  # YAML 1.1 reads a bare `on` as true
    assert isinstance(on, dict)
    assert "v*" in on["push"]["tags"]
    release = wf["jobs"]["release"]
    assert set(release["needs"]) == {"linux", "macos", "windows", "sdist"}
    assert "startsWith(github.ref, 'refs/tags/v')" in release["if"]
    assert release["permissions"]["id-token"] == "write"
    assert wf["permissions"] == {"contents": "read"}
    uses = [s.get("uses", "") for s in release["steps"]]
    assert any(u.startswith("pypa/gh-action-pypi-publish@") for u in uses)
    publish = next(s for s in release["steps"] if "gh-action-pypi-publish" in s.get("uses", ""))
    assert "password" not in publish.get("with", {})  # no token: trusted publishing
    gate = [r for r in _runs(release) if "scripts/release_check.py" in r]
    assert gate and '--tag "$GITHUB_REF_NAME"' in gate[0]
    assert uses.index(next(u for u in uses if "pypi-publish" in u)) > next(
        i for i, s in enumerate(release["steps"]) if "release_check" in s.get("run", "")
    )


def test_workflow_runs_the_commands_ci_runs() -> None:
    check_sh = (ROOT / "scripts" / "check.sh").read_text()
    in_ci = set(re.findall(r"bash scripts/dist\.sh (\w+)", check_sh))
    in_workflow = {
        m
        for job in _workflow()["jobs"].values()
        for r in _runs(job)
        for m in re.findall(r"bash scripts/dist\.sh (\w+)", r)
    }
    assert in_workflow, "the workflow runs no scripts/dist.sh command"
    assert in_workflow <= in_ci, in_workflow - in_ci
    assert "python scripts/release_check.py" in check_sh

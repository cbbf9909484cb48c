"""The named robustness cases, ``pidsmc.scenarios``."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import pidsmc
from pidsmc import scenarios
from pidsmc.cli import main


def test_names() -> None:
    names = scenarios.names()
    assert names == (
        "standard",
        "model_uncertainty",
        "load_disturbance",
        "payload_variation",
        "external_noise",
    )
    assert set(scenarios.DESCRIPTIONS) == set(names)
    for n in names:
        assert callable(getattr(scenarios, n))


@pytest.mark.parametrize("name", scenarios.names())
def test_each_case_runs_a_short_horizon(name: str) -> None:
    sc = scenarios.get(name)
    assert isinstance(sc, pidsmc.Scenario)
    assert sc.to_json() == getattr(scenarios, name)().to_json()
    short = sc.with_params({"t_final": 0.3})
    for ctl in pidsmc.CONTROLLERS:
        r = pidsmc.simulate(short, ctl, dt=1e-4)
        assert r.status == "ok", (name, ctl)
        assert np.isfinite(r.iae).all()


def test_standard_is_the_paper() -> None:
    assert scenarios.standard().to_json() == pidsmc.paper_scenario().to_json()


def test_model_uncertainty_changes_the_plant_only() -> None:
    sc = scenarios.model_uncertainty()
    p, paper = sc.params(), pidsmc.paper_scenario().params()
    # the controllers' (nominal) model is the paper's
    for key in ("robot.mass", "robot.viscous", "robot.coulomb", "robot.length"):
        np.testing.assert_array_equal(p[key], paper[key])
    np.testing.assert_array_equal(sc.robot.mass_matrix([0.1, 0.2, 0.3]), paper_mass())
    # the plant is off nominal from t = 0, then the paper's 3 s event follows
    np.testing.assert_array_equal(p["events.time"], [0.0, 3.0])
    np.testing.assert_allclose(p["events.mass_delta"][0], 0.2 * paper["robot.mass"])
    np.testing.assert_allclose(p["events.viscous"][0], 1.2 * paper["robot.viscous"])
    np.testing.assert_allclose(p["events.coulomb"][0], 0.8 * paper["robot.coulomb"])
    np.testing.assert_array_equal(p["events.mass_delta"][1], paper["events.mass_delta"][0])
    np.testing.assert_array_equal(p["events.coulomb"][1], paper["events.coulomb"][0])
    # and it matters: the same controller tracks differently before 3 s
    short = {"t_final": 1.0}
    a = pidsmc.simulate(sc.with_params(short), "smc")
    b = pidsmc.simulate(pidsmc.paper_scenario().with_params(short), "smc")
    assert not np.allclose(a.iae, b.iae, rtol=1e-6)


def paper_mass() -> np.ndarray:
    return pidsmc.paper_scenario().robot.mass_matrix([0.1, 0.2, 0.3])


def test_load_disturbance_and_payload() -> None:
    assert float(scenarios.load_disturbance().get("disturbance.scale")) == 2.0
    p = scenarios.payload_variation().params()
    np.testing.assert_array_equal(p["events.mass_delta"], [[0.5, 0.5, 1.0]])
    np.testing.assert_array_equal(p["events.time"], [3.0])
    # everything else is the standard test
    for name in ("load_disturbance", "payload_variation"):
        d = json.loads(scenarios.get(name).to_json())
        s = json.loads(scenarios.standard().to_json())
        changed = {k for k in d if d[k] != s[k]}
        assert changed == ({"disturbance"} if name == "load_disturbance" else {"events"})


def test_unknown_case() -> None:
    with pytest.raises(pidsmc.ParameterError, match="unknown case") as info:
        scenarios.get("no_such_case")
    assert info.value.parameter == "case"


def test_reproduce_case(tmp_path) -> None:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        args = ["--case", "payload_variation", "--t-final", "0.2", "--format", "json"]
        code = main(["reproduce", *args, "--out", str(tmp_path), "-q"])
    assert code == 0
    data = json.loads(out.getvalue())
    assert data["case"] == "payload_variation"
    assert list(data["cases"]) == list(scenarios.names())
    # the case's own runs are the ones summarised for it
    assert data["cases"]["payload_variation"]["smc"]["iae"] == data["runs"]["smc"]["iae"]
    md = (tmp_path / "report.md").read_text()
    assert "# pidsmc reproduce: payload_variation" in md
    assert "not for 'payload_variation'" in md


def test_external_noise_is_measured_and_seeded() -> None:
    sc = scenarios.external_noise().with_params({"t_final": 0.3})
    assert sc.params()["measurement.mode"] == "measured"
    a = pidsmc.simulate(sc, "ctc", seed=1)
    b = pidsmc.simulate(sc, "ctc", seed=1)
    c = pidsmc.simulate(sc, "ctc", seed=2)
    assert a.status == "ok" and np.array_equal(a.iae, b.iae)
    assert not np.array_equal(a.iae, c.iae)

"""From a verdict to a design (issue 24): the thrust window, the optimiser, the operating region.

Every result is checked against a brute force: the window and the optimum of a thrust scale
against an exhaustive screen of a small envelope and the closed form, a two-variable design
against a grid of designs each judged on every envelope point, the region's boundary against
``middeck verify`` just inside and just outside it.
"""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import middeck
from middeck import cli
from middeck.synthesis import design
from middeck.synthesis.evaluate import Evaluator, Point
from middeck.synthesis.spec import DesignError, parse
from middeck.synthesis.window import ROWS
from middeck.verification.screen import AXIS_KEYS, Screen, signed_peaks

BELLY = {"forward_surface": 4, "earth_surface": 2}  # thesis figure 3.2: belly forward
SCALE_ALL = {"keys": ["thrusters.units[*].force_scale"], "low": 0.5, "high": 4.0, "scale": True}


def _env(**extra) -> dict:
    env = {
        "seeds": 1,
        "confirm": 1,
        "step": "",
        "screen_dt_s": 2.0,
        "orbit.altitude_km": [200.0, 260.0],
        "orbit.noon_time_s": [0.0, 5100.0],
        "cabin.pressure_psi": [10.2, 14.7],
        "host.attitude": [BELLY],
    }
    env.update(extra)
    return env


def _points(env: dict) -> list[dict]:
    """Every point of an envelope whose dimensions are all sets (the whole envelope)."""
    dims = {k: v for k, v in env.items() if "." in k}
    out = []
    for combo in itertools.product(*dims.values()):
        ov = {}
        for k, v in zip(dims, combo, strict=True):
            if isinstance(v, dict):
                ov.update({f"{k}.{a}": b for a, b in v.items()})
            else:
                ov[k] = v
        out.append(ov)
    return out


@pytest.fixture(scope="module")
def base():
    return middeck.preset("dice-shuttle-1997").model_copy(update={"envelope": None})


@pytest.fixture(scope="module")
def scaled(base):
    env = _env()
    spec = {"objective": "thrust", "variables": {"k": SCALE_ALL}}
    return env, design(base, spec, env, confirm=False)


def test_signed_peaks_are_exact_over_every_fan_subset(base):
    # the exact subset per sign against all 2^6 subsets of six optional fans
    fans = ("F1", "F3", "F5", "A1", "A3", "A5")
    screen = Screen(base, 2.0, fans)
    _, _, case = screen.values({"orbit.altitude_km": 230.0})
    got = signed_peaks(case)
    brute = np.zeros((6, 2))
    for on in itertools.product((0, 1), repeat=len(fans)):
        w = case.host + case.fixed + np.asarray(on) @ case.optional  # (T, 6)
        brute[:, 0] = np.maximum(brute[:, 0], w.max(axis=0))
        brute[:, 1] = np.maximum(brute[:, 1], (-w).max(axis=0))
    np.testing.assert_allclose(got, brute, rtol=1e-12, atol=1e-18)


def test_the_thrust_window_equals_a_brute_force_over_the_envelope(base, scaled):
    env, res = scaled
    screen = Screen(base, env["screen_dt_s"])
    loads = np.array([screen.loads(p) for p in _points(env)])  # (P, 6, 2)
    need = np.concatenate([loads[:, :3].reshape(len(loads), 6), loads[:, 3:].max(axis=2)], axis=1)
    margin = base.requirements.min_margin
    for i, row in enumerate(res.window):
        assert (row.kind, row.axis, row.sign) == ROWS[i]
        assert row.least == pytest.approx(margin * need[:, i].max(), rel=1e-12, abs=1e-15)
    # the runaway ceiling: the present authority times E_limit / E at the densest point
    dense = {**_points(env)[0], "cabin.pressure_psi": 14.7}
    energy = screen.values(dense)[0]["runaway_energy"]
    x = next(r for r in res.window if (r.kind, r.axis, r.sign) == ("force", "x", "-"))
    assert x.most == pytest.approx(x.present * base.requirements.impact_energy_limit_J / energy)
    assert x.least > x.present  # belly forward at 200 km: DICE needs more x thrust than it has


def test_the_optimum_of_a_thrust_scale_is_the_closed_form(base, scaled):
    # Authority (and the margin along the worst disturbance) is linear in a scale k of every
    # thruster's force, so the least k that passes is min_margin / (the worst margin at k = 1)
    # over every point: the closed form the optimiser must find to 1e-6.
    env, res = scaled
    screen = Screen(base, env["screen_dt_s"])
    ev = Evaluator(base, res.spec, env["screen_dt_s"], ())
    pts = [Point(p) for p in _points(env)]
    judged = ev.judge([1.0], (), pts)
    worst_margin = min(
        v for (key, _), v in zip(judged.labels, judged.slacks + 1.0, strict=True)
        if key.startswith("margin_")
    )  # fmt: skip
    k_closed = 1.0 / worst_margin  # slack + 1 = margin / min_margin at k = 1
    assert res.found.design["k"] == pytest.approx(k_closed, rel=1e-6)
    assert res.found.feasible and res.found.worst >= 0.0
    assert res.found.objective == pytest.approx(res.present.objective * k_closed, rel=1e-6)
    # every point of the envelope passes at the optimum, and fails a hair below it
    below = ev.judge([k_closed * (1 - 1e-4)], (), pts)
    assert not below.feasible
    assert min(screen.values(p)[0]["margin_force_x"] for p in _points(env)) < 1.0
    assert "margin" in " ".join(res.binding)


def test_no_design_within_the_bounds_is_said_so(base):
    env = _env()
    spec = {"objective": "thrust", "variables": {"k": {**SCALE_ALL, "high": 1.3}}}
    res = design(base, spec, env, confirm=False)
    assert not res.ok and res.exit_code == 1
    assert res.found.design["k"] == pytest.approx(1.3)  # the least violating: the most thrust
    assert "margin_force_x" in res.failing() and "NO DESIGN" in res.headline()


def test_runaway_closes_the_window_and_names_the_dimension(base):
    # With a 0.05 J limit no thrust scale passes: the least x authority exceeds the runaway
    # ceiling, and leaving out the low pressure (or the low altitude) would open it.
    s = base.with_overrides({"requirements.impact_energy_limit_J": 0.05})
    env = {**_env(), "orbit.altitude_km": {"low": 200.0, "high": 400.0}}
    res = design(s, {"objective": "thrust", "variables": {"k": SCALE_ALL}}, env, confirm=False)
    x = next(r for r in res.window if (r.axis, r.sign) == ("x", "-") and r.kind == "force")
    assert x.empty and "exceeds the runaway ceiling" in x.closed_by
    assert "orbit.altitude_km" in x.closed_by or "cabin.pressure_psi" in x.closed_by
    assert not res.ok


@pytest.mark.slow
def test_no_cheaper_design_on_a_grid_of_two_variables(base):
    # Two scales (the horizontal thrusters F1-F3 and the vertical F4-F6): a 25 x 25 grid of
    # designs, each judged on every point of the envelope, finds no passing design cheaper than
    # the optimiser's (1e-3 relative: the grid's spacing is coarser).
    env = _env()
    spec = {
        "objective": "thrust",
        "variables": {
            "h": {"keys": [f"thrusters.units[{i}].force_scale" for i in range(3)], "low": 0.5,
                  "high": 4.0, "scale": True},
            "v": {"keys": [f"thrusters.units[{i}].force_scale" for i in range(3, 6)], "low": 0.5,
                  "high": 4.0, "scale": True},
        },
    }  # fmt: skip
    res = design(base, spec, env, confirm=False)
    assert res.ok
    ev = Evaluator(base, res.spec, env["screen_dt_s"], ())
    pts = [Point(p) for p in _points(env)]
    best = math.inf
    for h in np.linspace(0.5, 4.0, 25):
        for v in np.linspace(0.5, 4.0, 25):
            j = ev.judge([h, v], (), pts)
            if j.feasible:
                best = min(best, j.objective)
    assert res.found.objective <= best * (1 + 1e-3)


def test_design_table_errors_are_one_line_naming_the_key(base):
    cases = [
        ({"variables": {}}, "design.variables"),
        (
            {
                "variables": {
                    "k": {"keys": ["thrusters.units[*].nope"], "low": 1, "high": 2, "scale": True}
                }
            },
            "design.variables.k.keys",
        ),  # fmt: skip
        (
            {"variables": {"k": {"keys": ["orbit.altitude_km"], "low": 100, "high": 300}}},
            "design.variables.k.low",
        ),  # fmt: skip
        (
            {"variables": {"k": {"keys": ["orbit.altitude_km"], "low": 3, "high": 2}}},
            "design.variables.k",
        ),  # fmt: skip
        ({"objective": "power", "variables": {"k": SCALE_ALL}}, "design.objective"),
        ({"variables": {"k": SCALE_ALL}, "tolerance": -1}, "design.tolerance"),
        (
            {"variables": {"k": {"keys": ["thrusters.model"], "values": ["table", "rocket"]}}},
            "design.variables.k.values[1]",
        ),  # fmt: skip
    ]
    for table, key in cases:
        with pytest.raises(DesignError) as e:
            parse(table, base)
        assert str(e.value).startswith(key) and "\n" not in str(e.value), (table, str(e.value))


def _write_design_scenario(tmp_path: Path, high: float = 4.0) -> Path:
    f = tmp_path / "study.toml"
    env = _env()
    lines = ['extends = "dice-shuttle-1997"', "[envelope]"]
    for k, v in env.items():
        if k == "host.attitude":
            continue
        lines.append(f"{json.dumps(k)} = {json.dumps(v)}")
    lines += ['[[envelope."host.attitude"]]', "forward_surface = 4", "earth_surface = 2"]
    lines += ["[design]", 'objective = "thrust"', "[design.variables]",
              f'k = {{keys = ["thrusters.units[*].force_scale"], low = 0.5, high = {high}, '
              "scale = true}"]  # fmt: skip
    f.write_text("\n".join(lines) + "\n")
    return f


@pytest.mark.slow
def test_the_design_toml_and_the_set_lines_pass_verify_on_their_own(tmp_path, capsys):
    study = _write_design_scenario(tmp_path)
    out = tmp_path / "d"
    assert cli.main(["design", str(study), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    found = json.loads((out / "design.json").read_text())
    assert found["ok"] and found["verify"]["ok"]
    assert cli.main(["verify", str(out / "design.toml"), "--workers", "1", "--quiet"]) == 0
    text_a = capsys.readouterr().out
    sets = []
    for line in found["set_lines"]:
        sets += ["--set", line.split("'")[1]]
    assert cli.main(["verify", str(study), "--workers", "1", "--quiet", *sets]) == 0
    text_b = capsys.readouterr().out
    assert text_a.splitlines()[-1] == text_b.splitlines()[-1]  # the same verdict
    # bounds that admit no passing design: exit 1, saying what fails
    (tmp_path / "b").mkdir()
    bad = _write_design_scenario(tmp_path / "b", high=1.2)
    assert cli.main(["design", str(bad), "--no-confirm", "--quiet"]) == 1
    assert "NO DESIGN" in capsys.readouterr().out


REGION_ENV = {
    "seeds": 1,
    "confirm": 1,
    "step": "",
    "orbit.altitude_km": {"low": 200.0, "high": 300.0},
    "cabin.pressure_psi": {"low": 10.2, "high": 14.7},
    "host.attitude": [BELLY],
}
"""The region tests' envelope: altitude x pressure, belly forward."""


def test_a_sampled_region_is_a_subset_of_the_exhaustive_one_and_says_so(base):
    # 3 noon times x 2 atmospheres x 2 jet models = 12 combinations of the other dimensions:
    # exhaustive by default; with max_combinations = 4, a sample of 6 of the 12 narrowed to 3.
    # Every sampled combination lies on the exhaustive lattice, so at every cell the sampled
    # slack is >= the exhaustive one (never more pessimistic), and the text says it was sampled.
    from middeck.synthesis import region as reg

    env = {
        **REGION_ENV,
        "orbit.noon_time_s": [0.0, 2550.0, 5100.0],
        "disturbances.atmosphere.model": ["heald1997", "nrlmsis"],
        "disturbances.air_jets.model": ["momentum", "heald1997"],
    }
    full = reg.operating_region(base, env, grid=(3, 2))
    part = reg.operating_region(base, env, grid=(3, 2), max_combinations=4, samples=6, keep=3)
    assert full.others.exhaustive and full.others.combinations == 12
    assert not part.others.exhaustive and part.others.sampled == 6 and part.others.used <= 3
    assert np.all(part.maps[0].slack >= full.maps[0].slack - 1e-12)
    assert "sampled" in " ".join(part.text()) and "all 12 combinations" in " ".join(full.text())
    # keeping every sampled combination equals the exhaustive map when the sample is the lattice
    whole = reg.operating_region(base, env, grid=(3, 2), max_combinations=4, samples=12, keep=12)
    assert_allclose(whole.maps[0].slack, full.maps[0].slack, rtol=0, atol=1e-12)


def test_the_region_boundary_agrees_with_verify_inside_and_outside(base):
    # The region's boundary along altitude at 10.2 psi, belly forward (refined to 100 km / 2^5
    # / 4 = 0.8 km); verify's screened worst margin 1 km above it passes, 1 km below it fails.
    from middeck.synthesis.region import operating_region

    env = {**REGION_ENV, "orbit.noon_time_s": [5100.0]}
    region = operating_region(base, env, grid=(5, 2))
    (m,) = region.maps
    psi, edge, side = m.boundary[0]
    assert psi == pytest.approx(10.2) and side == "above" and 200.0 < edge < 300.0
    for alt, passes in ((edge + 1.0, True), (edge - 1.0, False)):
        env_at = {**env, "orbit.altitude_km": [alt], "cabin.pressure_psi": [10.2]}
        res = middeck.verify(base, env_at, workers=1)
        screened = {r.key: r.screened for r in res.requirements}
        worst = min(screened[k] / base.requirements.min_margin for k in AXIS_KEYS)
        worst = min(worst, screened["margin_direction"] / base.requirements.min_margin)
        assert (worst >= 1.0) == passes, (alt, worst)

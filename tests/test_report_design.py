"""The report's "What would make it pass" section, on a verdict that fails.

The thrust window, the sizing chart and the operating region are each tested against brute force
in test_design.py; here the section's own claims are checked: the window is the verdict's
search (no second search), the chart's marked optimum passes its points and sits on their
boundary (1 % less thrust fails one), and the page shows the section after the verdict.
"""

import re

import numpy as np
import pytest

import middeck
from middeck.reporting.build import _png
from middeck.reporting.design_part import default_spec, design_part
from middeck.synthesis import spec as spec_mod
from middeck.synthesis.evaluate import Evaluator, Point
from middeck.synthesis.window import thrust_window

ENVELOPE = {
    "maxiter": 3,
    "seeds": 1,
    "confirm": 1,
    "orbit.altitude_km": {"low": 200.0, "high": 450.0},
    "orbit.noon_time_s": {"low": 0.0, "high": 5700.0},
    "cabin.pressure_psi": {"low": 10.2, "high": 14.7},
    "host.attitude": [
        {"forward_surface": 1, "earth_surface": 4},
        {"forward_surface": 4, "earth_surface": 2},
    ],
}
"""Both of DICE's attitudes over altitude, time of day and pressure: belly forward at 200 km
fails."""


@pytest.fixture(scope="module")
def failing():
    # the preset's 420 s: the Orbiter's free drift turns it over minutes (belly forward at
    # 200 km its drag pitches it), so a shorter run would not see the worst disturbance
    s = middeck.preset("dice-shuttle-1997").with_overrides({"envelope": ENVELOPE})
    result = middeck.verify(s, workers=1)
    assert not result.ok  # the case this section exists for
    return s, result, design_part(s, result, _png)


def test_the_window_is_the_verdicts_own_search(failing):
    s, result, part = failing
    base = s.model_copy(update={"envelope": None, "design": None})
    again = thrust_window(base, result.envelope_spec, result.search)
    assert [r["least"] for r in part["window"]] == [r.to_dict()["least"] for r in again]
    assert len(part["window"]) == 9
    # the verdict fails a force margin: some row's present authority is below its least
    assert any(r["present"] < r["least"] for r in part["window"] if r["kind"] == "force")


def test_the_charts_optimum_passes_and_is_on_the_boundary(failing):
    s, result, part = failing
    z = part["sizing"]
    assert z["optimum"] is not None and z["optimum_objective"] > z["present_objective"]
    base = s.model_copy(update={"envelope": None, "design": None})
    table, _ = default_spec(base)
    spec = spec_mod.parse(table, base)
    env = result.envelope_spec
    ev = Evaluator(base, spec, env.screen_dt_s, ())
    points = {}
    for cands in result.search.candidates.values():
        for c in cands:
            p = Point(dict(c.overrides))
            points.setdefault(p.ident, p)
    points = list(points.values())
    assert z["points"] == len(points)
    x = np.array([z["optimum"][v.name] for v in spec.continuous])
    assert ev.judge(x, (), points).feasible
    # on the boundary: 1 % less of every variable fails (an interior optimum would be a defect),
    # unless a variable sits at its lower bound
    lower = np.array([v.low for v in spec.continuous])
    shrunk = np.maximum(lower, 0.99 * x)
    assert not ev.judge(shrunk, (), points).feasible
    # and no design on a coarse grid that passes costs less (screened, the same points)
    grid = np.linspace(0.5, 4.0, 8)
    cheaper = [
        (a, b)
        for a in grid
        for b in grid
        if ev.judge(np.array([a, b]), (), points).feasible
        and ev.judge(np.array([a, b]), (), points).objective < z["optimum_objective"] * (1 - 1e-6)
    ]
    assert cheaper == []


def test_the_region_names_the_failing_attitude(failing):
    _, _, part = failing
    lines = part["region"]
    assert len(lines) == 3 and re.search(r"of all \d+ combinations", lines[2])  # exhaustive
    assert lines[0].startswith("passes in nose forward") and "whole" in lines[0]
    assert "belly forward" in lines[1] and "only above orbit.altitude_km" in lines[1]


@pytest.mark.slow
@pytest.mark.browser
def test_the_page_shows_the_section_after_the_verdict(tmp_path):
    s = middeck.preset("dice-shuttle-1997").with_overrides({"envelope": ENVELOPE})
    page = middeck.report(s, tmp_path / "r")
    html = page.read_text()
    assert html.index('id="verdict"') < html.index('id="make-it-pass"') < html.index('id="cabin"')
    assert 'href="#make-it-pass"' in html and "2. What would make it pass" in html
    numbers = [int(n) for n in re.findall(r"<h2>(\d+)\. ", html)]
    assert numbers == list(range(1, len(numbers) + 1))
    for alt in ("thrust window", "sizing chart", "operating region"):
        assert f'alt="{alt}" src="data:image/png;base64,' in html
    assert 'id="thrust-window"' in html and "too weak" in html
    assert 'id="operating-region"' in html
    # the verdict's why: the deciding margin, its case in words and the cause, under the verdict
    assert (
        html.index('id="verdict-line"')
        < html.index('id="verdict-why"')
        < html.index('id="envelope-verdict"')
    )
    why = html[html.index('id="verdict-why"') :]
    why = why[: why.index("</p>")]
    assert "Deciding: authority margin" in why and "belly forward, tail to Earth" in why
    assert "mN of thrust along x" in why
    # in a real browser at 1280 x 800 (skips with a message where Chromium is not installed):
    # the section is drawn, its window has a header and nine rows, its three figures load
    from test_report import _driver

    d = _driver()
    try:
        d.get(page.as_uri())
        box = d.execute_script(
            "const r = document.getElementById('verdict-why').getBoundingClientRect();"
            "return [r.top, r.bottom, window.innerHeight];"
        )
        section = d.execute_script(
            "const s = document.getElementById('make-it-pass'); if (!s) return null;"
            "return [s.querySelectorAll('#thrust-window tr').length,"
            " Array.from(s.querySelectorAll('img')).filter(i => i.complete && i.naturalWidth > 0)"
            ".length, s.getBoundingClientRect().height];"
        )
    finally:
        d.quit()
    assert section is not None and section[0] == 10 and section[1] == 3 and section[2] > 300
    assert 0 <= box[0] and box[1] <= box[2]  # the margin and its cause in the first viewport


def test_a_vector_envelope_point_is_written_out():
    # the ISS envelope's attitude box is a vector: its point in the window table is a list (the
    # report once stopped on it with "must be real number, not list")
    from middeck.reporting.build import _fmt

    assert _fmt([-4.0, -3.0, 0.123456], 3) == "[-4, -3, 0.123]"
    assert (
        _fmt({"forward_surface": 4, "earth_surface": 2})
        == "{forward_surface = 4, earth_surface = 2}"
    )
    assert _fmt(["PM1-1"]) == "[PM1-1]" and _fmt(True) == "true" and _fmt(float("inf")) == "inf"


# --------------------------------------------------------------------------- why it fails
def test_the_explanation_names_the_margin_the_case_and_the_cause(failing):
    s, result, _ = failing
    e = result.explanation
    assert not e.ok and e.key in ("margin_force_x", "margin_direction") and e.basis == "screened"
    assert e.value < 1.0 and "belly forward, tail to Earth" in e.case and "200 km" in e.case
    assert "10.2 psi" in e.case
    # the cause: who pushes along -x, against how much thrust; its numbers are the screen's own
    assert "along -x" in e.cause and "mN of thrust along x" in e.cause
    assert "69% of the reference" in e.cause  # 10.2 / 14.7 psi: the fan laws' density ratio
    nums = re.search(r"with ([\d.]+) mN at t = [\d.]+ s, against ([\d.]+) mN", e.cause)
    peak, auth = float(nums.group(1)), float(nums.group(2))
    from middeck.verification.screen import Screen

    env = result.envelope_spec
    base = s.model_copy(update={"envelope": None, "design": None})
    x_margin = Screen(base, env.screen_dt_s).values(e.point)[0]["margin_force_x"]
    # both printed to 3 significant figures: 10.2 and 14.6 are each within 0.05 of the truth,
    # so their ratio within 0.05 / 10.15 + 0.05 / 14.55 = 0.84 % of it
    assert auth / peak == pytest.approx(x_margin, rel=0.05 / auth + 0.05 / peak)
    # each named share is a source's push at that instant, those the other way named too;
    # the pushes less the offsets are the peak (each printed to 3 figures; the unnamed ones are
    # each under 5 % of the peak)
    push = [float(v) for v in re.findall(r"\(([\d.]+) mN\)", e.cause)]
    back = [float(v) for v in re.findall(r"\(([\d.]+) mN the other way\)", e.cause)]
    assert push and abs(sum(push) - sum(back) - peak) < 0.1 * peak
    assert any("hold error" in c for c in e.consequences)
    d = result.to_dict()["explanation"]
    assert d["headline"].startswith("deciding: ") and d["cause"] == e.cause


def _result_of(scenario, rows):
    from middeck.verification import RequirementResult, VerifyResult

    reqs = [
        RequirementResult(k, n, sense, unit, True, limit, value, {}, screened=None)
        for k, n, sense, unit, limit, value in rows
    ]
    return VerifyResult(scenario.name, "test", reqs, "", 0, 0, {})


def test_the_iss_flyer_fails_on_its_runaway_and_the_cause_says_so():
    from middeck.sim.requirements import runaway
    from middeck.verification.explain import explain

    s = middeck.preset("iss-freeflyer")
    run = runaway(s)
    rows = [
        ("margin_force_x", "authority margin, force along x", ">=", "", 1.0, 850.0),
        ("runaway_energy", "runaway impact energy", "<=", "J", 0.5, run["impact_energy_J"]),
    ]
    e = explain(s, _result_of(s, rows))
    assert not e.ok and e.key == "runaway_energy"
    assert f"{run['impact_energy_J']:.3g} J against the 0.5 J allowed" in e.cause
    assert "stuck full on" in e.cause and f"{run['impact_speed_m_s']:.3g} m/s" in e.cause
    assert e.consequences == []


def test_a_passing_verdict_names_its_tightest_margin():
    from middeck.verification.explain import explain

    s = middeck.preset("dice-shuttle-1997")
    rows = [
        ("margin_force_x", "authority margin, force along x", ">=", "", 1.0, 2.27),
        ("margin_force_z", "authority margin, force along z", ">=", "", 1.0, 12.1),
        ("runaway_energy", "runaway impact energy", "<=", "J", 0.5, 0.122),
    ]
    e = explain(s, _result_of(s, rows))
    assert e.ok and e.key == "margin_force_x"
    assert e.headline().startswith("tightest: authority margin, force along x 2.27")
    assert "mN of thrust along x" in e.cause

"""The verdict is never better than the truth (issue 22): caches, cut-short runs, consistency.

Each test compares what a cache, a search or a run cut short produced with an independent or
exhaustive computation on a small case.
"""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import middeck
from middeck.core import sources as src
from middeck.verification.screen import HOST_READS, Screen

ROOT = Path(__file__).resolve().parents[1]
AF = "disturbances.air_field."


@pytest.fixture(scope="module")
def iss_field(tmp_path_factory):
    """The synthetic ISS example field (examples/make_iss_field.py), coarse: 0.25 m, 4 steps."""
    path = ROOT / "examples" / "make_iss_field.py"
    spec = importlib.util.spec_from_file_location("make_iss_field", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path_factory.mktemp("field") / "iss.nc"
    assert mod.main(["--out", str(out), "--spacing", "0.25", "--steps", "4"]) == 0
    return out


def _field_scenario(path, combine="replace"):
    return middeck.preset(
        "iss-freeflyer",
        {
            AF + "enabled": True,
            AF + "file": str(path),
            AF + "combine": combine,
            "simulation.duration_s": 60.0,
        },
    )


SCRIPT = """
import json, sys
import middeck
from middeck.verification.screen import HOST_READS, Screen
s = middeck.load_scenario(sys.argv[1])
vals, _, _ = Screen(s, 2.0).values({"cabin.pressure_psi": float(sys.argv[2])})
print(json.dumps({k: v for k, v in vals.items()}))
"""


def _fresh(scenario, psi, tmp_path) -> dict:
    """The screened values at one pressure from a fresh process (no cache of any kind)."""
    f = tmp_path / f"s{psi}.toml"
    f.write_text(scenario.to_toml())
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(f), str(psi)],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("combine", ["replace", "add"])
def test_screen_with_an_air_field_is_not_stale_across_cabin_pressures(iss_field, tmp_path, combine):
    # The air field's drag at home is part of the host's time series, and it scales with the
    # cabin density (and, combined with the ventilation, uses it). One Screen evaluated at two
    # pressures, in both orders, must give what a fresh process gives at each (1e-9 relative).
    s = _field_scenario(iss_field, combine)
    if combine == "add":
        s = s.with_overrides({"cabin.ventilation_C_m_s": [0.12, 0.0, 0.0]})
    fresh = {psi: _fresh(s, psi, tmp_path) for psi in (14.7, 10.2)}
    for order in ((14.7, 10.2), (10.2, 14.7)):
        screen = Screen(s, 2.0)
        for psi in order:
            got, _, _ = screen.values({"cabin.pressure_psi": psi})
            for key, want in fresh[psi].items():
                assert got[key] == pytest.approx(want, rel=1e-9), (order, psi, key)
    # and the pressure matters here: the field's drag is a real share of the y disturbance
    assert fresh[10.2]["margin_force_y"] != pytest.approx(fresh[14.7]["margin_force_y"], rel=1e-3)


def test_a_source_that_reads_the_cabin_pressure_in_the_host_part_is_keyed_by_it(monkeypatch):
    # A synthetic source of the host's part that declares it reads the cabin's density: the
    # host part's key follows the declaration, with no list of prefixes anywhere.
    extra = src.Source(
        name="synthetic",
        label="synthetic",
        kind="real",
        host_caused=False,
        has_force=True,
        has_torque=False,
        reads=("cabin.density",),
        description="a test source",
    )
    from middeck.verification import screen as sc

    monkeypatch.setattr(sc, "HOST_READS", sc._reads([*sc.AT_HOME, extra]))
    from middeck.scenario.keys import touching

    a = touching({"cabin.pressure_psi": 10.2}, sc.HOST_READS)
    b = touching({"cabin.pressure_psi": 14.7}, sc.HOST_READS)
    assert a != b
    # without it the host part does not read the cabin (the real registry: the field reads it)
    assert touching({"cabin.pressure_psi": 10.2}, HOST_READS) != ()  # air_field reads "cabin"
    no_field = [s for s in sc.AT_HOME if s.name != "air_field"]
    assert touching({"cabin.pressure_psi": 10.2}, sc._reads(no_field)) == ()


def test_wheels_without_the_flyers_gyroscopic_term_are_refused():
    # The body's Euler term -omega x (I omega + h) holds the rigid body and the wheels' parts
    # together; switching off the first and keeping the second is not a body (momentum drifts).
    with pytest.raises(middeck.ScenarioError) as e:
        middeck.load_scenario(ROOT / "examples" / "dice-wheels.toml").with_overrides(
            {"disturbances.flyer_gyroscopic.enabled": False}
        )
    msg = str(e.value)
    assert "disturbances.flyer_gyroscopic.enabled" in msg and "wheels.enabled" in msg


BELLY_FORWARD = {"forward_surface": 4, "earth_surface": 2}  # thesis figure 3.2


def _small_envelope() -> dict:
    """DICE belly forward, every value discrete, so that 16 points are the whole envelope."""
    return {
        "seeds": 1,
        "confirm": 2,
        "step": "",
        "screen_dt_s": 2.0,
        "orbit.altitude_km": [200.0, 300.0],
        "orbit.noon_time_s": [0.0, 5100.0],
        "cabin.pressure_psi": [10.2, 14.7],
        "disturbances.air_jets.model": ["momentum", "heald1997"],
        "host.attitude": [BELLY_FORWARD],
    }


def test_the_reported_worst_margin_is_no_better_than_an_exhaustive_screen(dice):
    # The envelope's worst point leaves the cabin box in closed loop, so its confirmed margin is
    # measured only until the stop. The verdict must still be no better than the exhaustive
    # screen's minimum over every point (1e-3 relative), and say where its value comes from.
    env = _small_envelope()
    res = middeck.verify(dice, env, workers=1)
    screen = Screen(dice.model_copy(update={"envelope": None}), env["screen_dt_s"])
    truth: dict[str, float] = {}
    for alt in env["orbit.altitude_km"]:
        for noon in env["orbit.noon_time_s"]:
            for psi in env["cabin.pressure_psi"]:
                for jets in env["disturbances.air_jets.model"]:
                    ov = {
                        "orbit.altitude_km": alt,
                        "orbit.noon_time_s": noon,
                        "cabin.pressure_psi": psi,
                        "disturbances.air_jets.model": jets,
                        "host.attitude.forward_surface": 4,
                        "host.attitude.earth_surface": 2,
                    }
                    vals, _, _ = screen.values(ov)
                    for k, v in vals.items():
                        if k.startswith("margin_"):
                            truth[k] = min(truth.get(k, np.inf), v)
    by_key = {r.key: r for r in res.requirements}
    for key, lowest in truth.items():
        r = by_key[key]
        assert r.value <= lowest * (1 + 1e-3), (key, r.value, lowest, r.basis)
    fx = by_key["margin_force_x"]
    assert fx.value < 1.0 and not res.ok  # DICE fails along x, belly forward at 200 km
    # the case this guards: the confirmation at the worst point left the box, and its value up
    # to the stop was better than the screen's; the verdict says so
    assert fx.cut_short and fx.confirmed > fx.value and fx.basis == "screened"
    assert "cut short" in fx.basis_text() and "screened" in res.text()
    d = fx.to_dict()
    assert d["basis"] == "screened" and d["cut_short"] and d["confirmed"] > d["value"]


def test_bases_that_differ_in_the_thrusters_share_the_host_part(dice, monkeypatch):
    # The host's part is keyed by what it reads of the base: a second design (other thruster
    # scales) screens the same host points without propagating the host again.
    from middeck.verification import screen as sc

    calls = []
    real = sc.propagate_host
    monkeypatch.setattr(sc, "propagate_host", lambda *a, **k: calls.append(1) or real(*a, **k))
    base = dice.model_copy(update={"envelope": None})
    other = base.with_overrides({f"thrusters.units[{i}].force_scale": 1.7 for i in range(6)})
    ov = {"orbit.altitude_km": 312.5, "cabin.pressure_psi": 11.0}
    a, _, _ = Screen(base, 2.0).values(ov)
    n = len(calls)
    b, _, _ = Screen(other, 2.0).values(ov)
    assert n >= 1 and len(calls) == n  # no second propagation
    assert b["margin_force_x"] != a["margin_force_x"]  # but the authority is the other design's
    # a base that differs in the host does propagate again
    Screen(base.with_overrides({"orbit.altitude_km": 250.0}), 2.0).values(
        {"cabin.pressure_psi": 11.0}
    )
    assert len(calls) == n + 1

"""Scenario files, presets, overrides and one-line errors."""

import tomllib

import numpy as np
import pytest

import middeck
from middeck.scenario import ScenarioError, parse_set
from middeck.scenario.loader import apply_overrides


def test_presets_are_listed_and_load():
    names = middeck.list_presets()
    assert "dice-shuttle-1997" in names and "dice-shuttle-1997-listed" in names
    for n in names:
        assert middeck.preset(n).name == n


def test_dice_preset_holds_the_thesis_values(dice):
    assert dice.orbit.altitude_km == 200.0 and dice.orbit.noon_time_s == 0.0
    assert (dice.host.attitude.forward_surface, dice.host.attitude.earth_surface) == (1, 4)
    assert dice.host.mass_kg == 68500.0
    assert dice.host.inertia_kg_m2 == (1206677.0, 9450050.0, 9829679.0)
    assert dice.host.cm_structural_in == (1080.0, 0.0, 380.0)
    assert dice.host.cp_structural_in == (1192.0, 0.0, 270.0)
    assert dice.host.home_structural_in == (490.0, 0.0, 370.0)
    assert [(s.area_m2, s.solar_k) for s in dice.host.surfaces] == [
        (64.1, 1.30),
        (64.1, 1.58),
        (367.0, 1.40),
        (367.0, 1.02),
        (212.7, 1.40),
        (212.7, 1.40),
    ]
    assert len(dice.disturbances.air_jets.fans_on) == 15
    assert dice.freeflyer.mass_kg == 22.7 and dice.freeflyer.radius_m == 0.1515
    assert dice.freeflyer.inertia_kg_m2 == (0.0477, 0.00923, 0.00923)
    r_cp = dice.host.point_m("cp") - dice.host.point_m("cm")
    np.testing.assert_allclose(r_cp, [2.84, 0.0, -2.79], atol=0.005)  # MODEL.md section 6


def test_listed_case(dice):
    s = middeck.preset("dice-shuttle-1997-listed")
    assert s.orbit.altitude_km == 450.0 and s.orbit.noon_time_s == 2000.0
    assert s.host.mass_kg == dice.host.mass_kg


def test_toml_round_trip(dice, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(dice.to_toml())
    assert middeck.load_scenario(p) == dice


def test_extends_a_preset_and_a_file(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = 300.0\n')
    child = tmp_path / "child.toml"
    child.write_text('extends = "base.toml"\nname = "child"\n[cabin]\npressure_psi = 10.2\n')
    s = middeck.load_scenario(child)
    assert s.orbit.altitude_km == 300.0 and s.cabin.pressure_psi == 10.2 and s.name == "child"
    np.testing.assert_allclose(s.cabin.density, 1.2 * 10.2 / 14.7, rtol=1e-15)


def test_circular_extends(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(ScenarioError, match="circular"):
        middeck.load_scenario(a)


def test_overrides(dice):
    s = dice.with_overrides(
        {
            "orbit.altitude_km": 300,
            "host.surfaces[0].drag_cd": 2.6,
            "disturbances.air_jets.fans_on": ["F5", "A5"],
        }
    )
    assert s.orbit.altitude_km == 300.0 and s.host.surfaces[0].drag_cd == 2.6
    assert s.disturbances.air_jets.fans_on == ["F5", "A5"]
    assert dice.orbit.altitude_km == 200.0  # the original is untouched


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("orbit.altitude_km=300", "orbit.altitude_km", 300),
        ('disturbances.air_jets.model="momentum"', "disturbances.air_jets.model", "momentum"),
        ("host.rotation=ideal_hold", "host.rotation", "ideal_hold"),
        (
            'disturbances.air_jets.fans_on=["F5", "A5"]',
            "disturbances.air_jets.fans_on",
            ["F5", "A5"],
        ),
        ("disturbances.drag.enabled=false", "disturbances.drag.enabled", False),
    ],
)
def test_parse_set(text, key, value):
    assert parse_set(text) == (key, value)


@pytest.mark.parametrize(
    "text, value",
    [
        ("thrusters.failed=[PM1-1]", ["PM1-1"]),
        ("thrusters.failed=[PM1-1, PM2-3]", ["PM1-1", "PM2-3"]),
        ("disturbances.air_jets.fans_on=F1,F5", ["F1", "F5"]),
        ("thrusters.failed=[]", []),
        ('thrusters.failed=["PM1-1"]', ["PM1-1"]),  # quoted, as TOML
        ("x.y=[1, 2.5]", [1, 2.5]),  # numbers stay numbers
        ("x.y=[a, 2]", ["a", 2]),
    ],
)
def test_set_takes_bare_words_in_a_list(text, value):
    # a bare word is a string on its own (model=heald1997) and inside a list or after a comma
    assert parse_set(text)[1] == value


def test_surfaces_by_name_or_number():
    s = middeck.preset("dice-shuttle-1997")
    for forward, earth, codes in (
        ("belly", "tail", (4, 2)),
        ("Payload_Bay", "nose", (3, 1)),
        ("-z", "+x", (4, 2)),
        (4, 2, (4, 2)),
    ):
        t = s.with_overrides(
            {"host.attitude.forward_surface": forward, "host.attitude.earth_surface": earth}
        )
        assert (t.host.attitude.forward_surface, t.host.attitude.earth_surface) == codes
    with pytest.raises(ScenarioError, match=r"host.attitude.forward_surface.*4 belly.*'wing'"):
        s.with_overrides({"host.attitude.forward_surface": "wing"})


@pytest.mark.parametrize(
    "overrides, key, words",
    [
        ({"orbit.altitude_km": 119}, "orbit.altitude_km", "greater than 119"),
        ({"orbit.altitude_km": 100.0}, "orbit.altitude_km", "got 100.0"),
        (
            {"host.attitude.earth_surface": 2},
            "host.attitude.earth_surface",
            "allowed: 3 payload bay, 4 belly, 5 starboard, 6 port",
        ),
        ({"host.mass_kg": -5}, "host.mass_kg", "greater than 0"),
        ({"freeflyer.mass_kg": 0}, "freeflyer.mass_kg", "greater than 0"),
        ({"host.inertia_kg_m2": [1.0, 1.0, -1.0]}, "host.inertia_kg_m2", "positive definite"),
        (
            {"host.inertia_kg_m2": [[1, 2, 0], [2, 1, 0], [0, 0, 1]]},
            "host.inertia_kg_m2",
            "positive",
        ),
        (
            {"disturbances.air_jets.fans_on": ["F1", "F10"]},
            "disturbances.air_jets.fans_on[1]",
            "F10",
        ),
        ({"orbit.altitud_km": 300}, "orbit.altitud_km", "did you mean 'orbit.altitude_km'"),
        ({"orbit.beta_deg": "high"}, "orbit.beta_deg", "valid number"),
        ({"orbit.beta_deg": float("nan")}, "orbit.beta_deg", "finite"),
        ({"orbit.beta_deg": float("inf")}, "orbit.beta_deg", "finite"),
        ({"host.attitude.mode": "sun"}, "host.attitude.mode", "'lvlh', 'lvlh_euler' or 'inertial'"),
        ({"host.rotation": "spin"}, "host.rotation", "'free_drift' or 'ideal_hold'"),
        ({"disturbances.atmosphere.model": "jacchia"}, "disturbances.atmosphere.model", "nrlmsis"),
        (
            {"disturbances.air_jets.fans[0].diameter_m": 0},
            "disturbances.air_jets.fans[0].diameter_m",
            "greater than 0",
        ),
        ({"survey.dt_s": 0}, "survey.dt_s", "greater than 0"),
        ({"survey.duration_s": 10.5}, "survey.duration_s", "multiple of dt_s"),
        ({"cabin.pressure_psi": -1}, "cabin.pressure_psi", "greater than 0"),
    ],
)
def test_bad_values_name_the_key(dice, overrides, key, words):
    with pytest.raises(ScenarioError) as e:
        dice.with_overrides(overrides)
    assert e.value.key == key
    assert words in e.value.message
    assert "\n" not in str(e.value)


def test_toml_syntax_error_names_the_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[orbit]\naltitude_km = = 300\n")
    with pytest.raises(ScenarioError) as e:
        middeck.load_scenario(p)
    assert e.value.key == "orbit.altitude_km" and "invalid TOML" in e.value.message


def test_scenario_file_is_data_only(tmp_path):
    # a string that looks like code stays a string and fails validation as one
    p = tmp_path / "evil.toml"
    p.write_text('extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = "__import__(\'os\')"\n')
    with pytest.raises(ScenarioError, match="valid number"):
        middeck.load_scenario(p)


def test_every_schema_field_is_documented_or_named_with_its_unit():
    from pydantic import BaseModel

    from middeck.scenario import schema

    missing = []
    for name in dir(schema):
        cls = getattr(schema, name)
        if (
            isinstance(cls, type)
            and issubclass(cls, BaseModel)
            and cls.__module__.startswith(schema.__name__)
        ):
            for fname, f in cls.model_fields.items():
                if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel):
                    continue  # a sub-section
                unit_in_name = any(
                    fname.endswith(u)
                    for u in ("_km", "_deg", "_s", "_kg", "_m", "_in", "_psi", "_m2", "_rad")
                )
                if not (f.description or unit_in_name or fname in ("name", "enabled")):
                    missing.append(f"{cls.__name__}.{fname}")
    assert not missing, missing


def test_apply_overrides_out_of_range_index(dice):
    with pytest.raises(ScenarioError, match="out of range"):
        apply_overrides(dice.to_dict(), {"host.surfaces[9].area_m2": 1.0})


def test_dump_is_valid_toml_with_comments(dice):
    text = dice.to_toml()
    assert "# [km] orbit altitude" in text
    assert tomllib.loads(text)["host"]["surfaces"][2]["name"] == "cargo bay"

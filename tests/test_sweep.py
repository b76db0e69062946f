"""Sweep files, the Zarr store, resume and the summary."""

import json

import numpy as np
import pytest
import xarray as xr

import middeck
from middeck import cli
from middeck.scenario import ScenarioError
from middeck.sweep import spec as sp
from middeck.sweep.runner import run_block

SWEEP = """
base = "dice-shuttle-1997"
runs = 3
seed = 11
block_size = 2
record = ["position"]
record_every = 50

[set]
"simulation.duration_s" = 30.0
"simulation.jet_update" = "step"

[grid]
"orbit.altitude_km" = [200.0, 300.0]

[random]
"cabin.pressure_psi" = {dist = "uniform", low = 10.2, high = 14.7}
"disturbances.air_jets.fans_on" = {dist = "subset", values = ["F1", "F5", "F6", "A5"], p = 0.5}
"host.attitude.earth_surface" = {dist = "choice", values = [3, 4]}
"""


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP)
    return p


def test_expansion_is_deterministic_and_independent_of_blocks(sweep_file):
    spec, base, _ = sp.load_sweep(sweep_file)
    assert spec.total_runs == 6
    a = [sp.run_overrides(spec, i) for i in range(6)]
    b = [sp.run_overrides(spec, i) for i in reversed(range(6))][::-1]
    assert a == b
    assert [o["orbit.altitude_km"] for o in a] == [200.0] * 3 + [300.0] * 3
    assert all(10.2 <= o["cabin.pressure_psi"] <= 14.7 for o in a)
    assert len({sp.run_seed(spec, i) for i in range(6)}) == 6
    other = spec.model_copy(update={"block_size": 5})
    assert [sp.run_overrides(other, i) for i in range(6)] == a


@pytest.mark.parametrize(
    "text, key",
    [
        ('base = "dice-shuttle-1997"\nrunz = 3\n', "runz"),
        (
            'base = "dice-shuttle-1997"\n[grid]\n"orbit.altitude_km" = [100.0]\n',
            "grid.orbit.altitude_km",
        ),
        (
            'base = "dice-shuttle-1997"\n[random]\n"orbit.altitude_km" = '
            '{dist = "uniform", low = 50.0, high = 300.0}\n',
            "random.orbit.altitude_km",
        ),
        ('base = "nowhere.toml"\n', "base"),
        ('base = "dice-shuttle-1997"\nrecord = ["speed"]\n', "record[0]"),
        (
            'base = "dice-shuttle-1997"\n[random]\n"cabin.pressure_psi" = {dist = "gauss"}\n',
            "random.cabin.pressure_psi",
        ),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as e:
        sp.load_sweep(p)
    assert e.value.key.startswith(key), (e.value.key, e.value.message)


def make_store(out, spec, base, text):
    """A new, empty store made as ``middeck sweep`` makes it: whole, locked, with its manifest."""
    from middeck.io.outdir import OutputFolder
    from middeck.sweep import store

    first = sp.scenario_for(spec, base, 0)
    n_time = first.simulation.steps // spec.record_every + 1
    with OutputFolder(out, "sweep") as folder:
        store.create(folder.path, spec, base, text, n_time, len(first.thrusters.units), "")
        folder.commit()
    return store.open_existing(out, spec, base)


def test_sweep_store_resume_and_summary(sweep_file, tmp_path, capsys):
    spec, base, text = sp.load_sweep(sweep_file)
    out = tmp_path / "s.zarr"
    # a store interrupted after its first block: create it, write one block, stop
    from middeck.sweep import store

    g = make_store(out, spec, base, text)
    store.write_block(g, 0, run_block(spec.model_dump(mode="json"), base, 0))
    ds = xr.open_zarr(out, consolidated=False)
    assert list(ds.done.values) == [1, 1, 0, 0, 0, 0]  # valid and readable mid-sweep
    assert (
        cli.main(
            ["sweep", str(sweep_file), "--out", str(out), "--resume", "--quiet", "--workers", "1"]
        )
        == 0
    )
    ds = xr.open_zarr(out, consolidated=False)
    assert list(ds.done.values) == [1] * 6  # every run exactly once
    assert (ds.status.values == 0).all()
    assert json.loads(str(ds.params.values[3]))["orbit.altitude_km"] == 300.0
    assert ds.attrs["versions"]["middeck"] and (ds.seed.values >= 0).all()
    assert ds.position.shape == (6, 7, 3)  # 300 steps, every 50th
    # a fresh run of the same sweep gives the same numbers (determinism across workers)
    out2 = tmp_path / "t.zarr"
    assert (
        cli.main(["sweep", str(sweep_file), "--out", str(out2), "--quiet", "--workers", "2"]) == 0
    )
    ds2 = xr.open_zarr(out2, consolidated=False)
    np.testing.assert_array_equal(ds.position.values, ds2.position.values)
    np.testing.assert_array_equal(ds.rms_position_error_m.values, ds2.rms_position_error_m.values)
    capsys.readouterr()
    assert cli.main(["sweep", "--summary", str(out)]) == 0
    text = capsys.readouterr().out
    assert "6 of 6 runs finished" in text and "margin force x" in text and "meet it" in text
    # the swept keys are coordinates along run, and middeck.open_sweep can group by them
    assert "orbit.altitude_km" in ds.coords and "orbit.altitude_km" not in ds.data_vars
    ds3 = middeck.open_sweep(out)
    by_alt = ds3.rms_position_error_m.groupby("orbit.altitude_km").mean()
    alts = sorted(set(ds.params.values.tolist()), key=str)
    assert by_alt.sizes["orbit.altitude_km"] == len(
        {json.loads(p)["orbit.altitude_km"] for p in alts}
    )
    for alt in by_alt["orbit.altitude_km"].values:
        want = ds.rms_position_error_m.values[ds["orbit.altitude_km"].values == alt].mean()
        assert float(by_alt.sel({"orbit.altitude_km": alt})) == want
    # the report's sweep section says what the sweep covered (it once said "100 % meet every
    # requirement" under a failing verdict without saying it covered 200 and 300 km only)
    from middeck.reporting import build as rb
    from middeck.reporting import figures as rf

    part = rb._sweep_section(out, {}, rf)
    assert "orbit.altitude_km 200, 300" in part["covered"], part["covered"]
    assert "host.attitude.earth_surface 3, 4" in part["covered"] and part["fixed"] == ""
    # requirement_value carries no non-standard attribute; its units are a coordinate
    assert "units_each" not in ds.get("requirement_value", xr.DataArray()).attrs


def test_existing_store_needs_resume_or_force(sweep_file, tmp_path, capsys):
    spec, base, text = sp.load_sweep(sweep_file)
    out = tmp_path / "s.zarr"
    make_store(out, spec, base, text)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    assert cli.main(["sweep", str(sweep_file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_resume_after_the_base_scenario_changed_is_refused(tmp_path, capsys):
    base_file = tmp_path / "base.toml"
    base_file.write_text('extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = 300.0\n')
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "base.toml"\nruns = 2\n[set]\n"simulation.duration_s" = 10.0\n')
    spec, base, text = sp.load_sweep(sweep)
    out = tmp_path / "s.zarr"
    make_store(out, spec, base, text)
    fingerprint = spec.fingerprint(base)
    base_file.write_text('extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = 350.0\n')
    spec2, base2, text2 = sp.load_sweep(sweep)
    assert text2 == text and spec2.fingerprint(base2) != fingerprint  # same file, new base
    code = cli.main(["sweep", str(sweep), "--out", str(out), "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "base scenario changed" in err and len(err.strip().splitlines()) == 1
    ds = xr.open_zarr(out, consolidated=False)
    assert (ds.done.values == 0).all()  # nothing was run into the old store


@pytest.mark.parametrize(
    "text, key, says",
    [
        ('runs = "2"', "runs", "valid integer"),
        ("runs = true", "runs", "valid integer"),
        ("runs = 2.5", "runs", "valid integer"),
        ('seed = "1"', "seed", "valid integer"),
        ("block_size = 2.0", "block_size", "valid integer"),
    ],
)
def test_sweep_numbers_are_strict(tmp_path, text, key, says):
    p = tmp_path / "s.toml"
    p.write_text(f'base = "dice-shuttle-1997"\n{text}\n')
    with pytest.raises(ScenarioError) as e:
        sp.load_sweep(p)
    assert e.value.key == key and says in e.value.message


def test_every_draw_is_validated_not_only_run_0(tmp_path):
    # P(draw < 0) = 9 % per run: run 0 is fine, a later run is not
    p = tmp_path / "s.toml"
    p.write_text(
        'base = "dice-shuttle-1997"\nruns = 40\nseed = 3\n[random]\n'
        '"control.tuning.position_bandwidth_rad_s" = {dist = "normal", mean = 0.4, std = 0.3}\n'
    )
    spec = sp.SweepSpec.model_validate(
        {
            "base": "dice-shuttle-1997",
            "runs": 40,
            "seed": 3,
            "random": {
                "control.tuning.position_bandwidth_rad_s": {
                    "dist": "normal",
                    "mean": 0.4,
                    "std": 0.3,
                }
            },
        }
    )
    draws = [
        sp.run_overrides(spec, i)["control.tuning.position_bandwidth_rad_s"] for i in range(40)
    ]
    bad = [i for i, d in enumerate(draws) if d <= 0]
    assert draws[0] > 0 and bad  # the case the old corner check missed
    with pytest.raises(ScenarioError) as e:
        sp.load_sweep(p)
    assert e.value.key == "random.control.tuning.position_bandwidth_rad_s"
    assert e.value.message.startswith(f"run {bad[0]} draws")


def test_every_grid_point_is_validated(tmp_path):
    good = ", ".join(f"{200.0 + i:.1f}" for i in range(120))
    p = tmp_path / "s.toml"
    p.write_text(
        f'base = "dice-shuttle-1997"\n[grid]\n"orbit.altitude_km" = [{good}, 50.0]\n'
        f'"orbit.beta_deg" = [{", ".join(str(float(i)) for i in range(90))}]\n'
    )
    with pytest.raises(ScenarioError) as e:
        sp.load_sweep(p)
    assert e.value.key == "grid.orbit.altitude_km" and "119" in e.value.message  # point 10800


def test_fast_validation_equals_full_validation(tmp_path):
    from middeck.scenario.loader import apply_overrides, validate

    base = sp._base_dict("dice-shuttle-1997", tmp_path)
    check = sp._Checker(base, validate(base))
    for ov in (
        {"cabin.pressure_psi": 12.0},
        {"orbit.altitude_km": 300.0, "host.attitude.earth_surface": 3},
        {"simulation.dt_s": 0.05, "control.rate_hz": 20.0},
    ):
        check(ov)
        validate(apply_overrides(base, ov))
    for ov in (
        {"cabin.pressure_psi": -1.0},
        {"control.rate_hz": 15.0},  # a cross-section check (the period is not whole steps)
        {"freeflyer.mass_kg": 1e6},
    ):
        with pytest.raises(ScenarioError) as fast:
            check(ov)
        with pytest.raises(ScenarioError) as full:
            validate(apply_overrides(base, ov))
        assert (fast.value.key, fast.value.message) == (full.value.key, full.value.message)

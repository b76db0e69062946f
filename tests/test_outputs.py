"""Outputs as xarray and CF users expect them: run.nc, survey.nc, batches, the sweep store."""

import json
import re
import warnings

import numpy as np
import pytest
import xarray as xr

import middeck
from middeck import cli
from middeck.core import sources as src
from middeck.sim import requirements as rq
from middeck.sim.run import summary_of
from middeck.sim.summary import axis_budget, survey_peaks
from middeck.sweep import spec as sp

CF_STANDARD_NAMES = {"time", "air_density"}
"""The only CF standard names middeck uses; everything else has a long_name only."""


@pytest.fixture(scope="module")
def short():
    return middeck.preset(
        "dice-shuttle-1997", {"simulation.duration_s": 30.0, "survey.duration_s": 60.0}
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory, short):
    out = tmp_path_factory.mktemp("nc")
    run = middeck.simulate(short, seed=3)
    run.to_netcdf(out / "run.nc")
    middeck.survey(short).to_netcdf(out / "survey.nc")
    return out


def _check_cf(ds):
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.time.attrs["units"] == "s" and ds.time.attrs["standard_name"] == "time"
    assert ds.time.attrs["axis"] == "T" and ds.time.attrs["long_name"]
    assert "component" in ds.axis.attrs["long_name"]
    for name, v in ds.variables.items():
        assert v.attrs.get("long_name"), name
        if v.dtype.kind == "f":
            if name in ("requirement_value", "requirement_limit"):  # mixed units: per element
                assert "units" not in v.attrs and "requirement_unit" in ds.coords, name
            else:
                assert "units" in v.attrs, name
        if "standard_name" in v.attrs:
            assert v.attrs["standard_name"] in CF_STANDARD_NAMES, name


@pytest.mark.parametrize("name", ["run.nc", "survey.nc"])
def test_netcdf_files_follow_cf(files, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_dataset(files / name)
    _check_cf(ds)
    assert ds.position.sel(axis="x").dims == ("time",)
    if name == "run.nc":
        assert ds.thruster.attrs["long_name"] == "thruster name"
        assert list(ds.status.attrs["flag_values"]) == [0, 1, 2, 3]
        assert ds.status.attrs["flag_meanings"] == "ok non_finite left_the_cabin left_the_air_field"
    else:
        assert ds.density.attrs["standard_name"] == "air_density"
    ds.close()


def test_a_single_run_has_the_batch_summary_variables(short):
    one = middeck.simulate(short, seed=5)
    batch = middeck.simulate(short, runs=2, record=["position"])  # seeds 0 and 1 ... of short
    summary_vars = {
        v for v in batch.data_vars if "run" in batch[v].dims and "time" not in batch[v].dims
    }
    assert summary_vars <= set(one.data_vars) | set(one.coords)
    for name in summary_vars:
        assert batch[name].dims[1:] == one[name].dims, name
        assert batch[name].attrs == one[name].attrs, name
    # the variables say what the JSON summary says
    s = summary_of(one)
    np.testing.assert_allclose(one.margin_force.values, s["margin"]["force"])
    np.testing.assert_allclose(one.authority_torque.values, s["authority"]["torque_Nm"])
    np.testing.assert_allclose(one.peak_disturbance_force.values, s["peak_disturbance"]["force_N"])
    assert float(one.runaway_energy_J) == s["runaway"]["impact_energy_J"]
    checks = rq.run_checks(short, s)
    assert list(one.requirement.values) == [c.key for c in checks]
    assert list(one.requirement_met.values) == [c.ok for c in checks]
    assert bool(one.requirements_passed) == rq.verdict(checks).ok
    assert one.margin_force.sel(axis="x").item() == s["margin"]["force"][0]
    # run 0 of a batch is the run simulated alone with its seed
    alone = middeck.simulate(short, seed=int(batch.seed[0]))
    np.testing.assert_array_equal(batch.margin_force.isel(run=0).values, alone.margin_force.values)
    np.testing.assert_array_equal(
        batch.requirement_value.isel(run=0).values, alone.requirement_value.values
    )


def test_axis_budget_adds_up_at_the_total_peak(short):
    ds = middeck.survey(short)
    b = axis_budget(ds)
    peaks = survey_peaks(ds)
    for q, names in (("force", src.FORCE_SOURCES), ("torque", src.TORQUE_SOURCES)):
        part = b[q]
        assert list(part["sources"]) == list(names)
        total = np.array(part["total"])
        summed = np.sum([part["sources"][n]["at_total_peak"] for n in names], axis=0)
        np.testing.assert_allclose(summed, total, rtol=1e-12, atol=1e-15 * np.abs(total).max())
        for k, t_star in enumerate(part["time_s"]):
            x = ds[f"{q}_total"].sel(time=t_star).values[k]
            assert x == total[k] and abs(x) == np.abs(ds[f"{q}_total"].values[:, k]).max()
        for n in names:
            signed = np.array(part["sources"][n]["peak"])
            # its magnitude is the per-axis peak of survey_peaks, its sign the data's
            np.testing.assert_array_equal(
                np.abs(signed), peaks[f"peak_{q}_axis_{'N' if q == 'force' else 'Nm'}"][n]
            )
            col = ds[f"{q}_{n}"].values
            for k in range(3):
                assert signed[k] in col[:, k]


def test_survey_summary_holds_the_budget(tmp_path, capsys, short):
    assert (
        cli.main(
            [
                "survey",
                "--preset",
                "dice-shuttle-1997",
                "--duration",
                "30",
                "--out",
                str(tmp_path / "s"),
            ]
        )
        == 0
    )
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert set(summary["axis_budget"]) == {"force", "torque"}
    assert (tmp_path / "s" / "figures" / "cabin_top.png").exists()
    assert (tmp_path / "s" / "figures" / "cabin_side.png").exists()


SWEEP = """
base = "dice-shuttle-1997"
runs = 2
seed = 7
block_size = 2
record = ["position", "thrust"]
record_every = 100

[set]
"simulation.duration_s" = 20.0

[grid]
"orbit.altitude_km" = [250.0, 350.0]

[random]
"cabin.pressure_psi" = {dist = "uniform", low = 10.2, high = 14.7}
"disturbances.air_jets.fans_on" = {dist = "subset", values = ["F1", "F5", "A5"], p = 0.5}
"disturbances.air_jets.model" = {dist = "choice", values = ["momentum", "heald1997"]}
"host.attitude.earth_surface" = {dist = "choice", values = [3, 4]}
"""


def test_sweep_store_opens_in_xarray_as_it_is(tmp_path, capsys):
    f = tmp_path / "sweep.toml"
    f.write_text(SWEEP)
    out = tmp_path / "mc.zarr"
    assert cli.main(["sweep", str(f), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    assert "2 blocks (4 runs) written" in capsys.readouterr().out
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # consolidated metadata: no warning on open
        ds = xr.open_zarr(out)
    for c in ("run", "axis", "thruster", "time", "fan"):
        assert c in ds.coords, c
    assert list(ds.axis.values) == ["x", "y", "z"] and ds.sizes["run"] == 4
    assert list(ds.thruster.values) == [
        u.name for u in middeck.preset("dice-shuttle-1997").thrusters.units
    ]
    assert ds.margin_force.sel(axis="x").dims == ("run",)
    assert ds.thrust.sel(thruster=str(ds.thruster.values[0])).dims == ("run", "time")
    np.testing.assert_allclose(ds.time.values, np.arange(ds.sizes["time"]) * 10.0)
    for name, v in ds.variables.items():
        assert v.attrs.get("long_name"), name
        if v.dtype.kind in "fiu" and name not in ("run",):
            assert "units" in v.attrs or "flag_values" in v.attrs, name
    assert ds["orbit.altitude_km"].attrs["units"] == "km"
    assert ds["cabin.pressure_psi"].attrs["units"] == "psi"
    assert ds.position.attrs["units"] == "m" and ds.position.attrs["frame"] == "C"
    assert not any(v.startswith("param_") for v in ds.data_vars)
    spec, _, _ = sp.load_sweep(f)
    fans = ds["disturbances.air_jets.fans_on"]
    assert fans.dims == ("run", "fan") and fans.dtype == bool
    assert list(ds.fan.values) == ["F1", "F5", "A5"]
    for i in range(4):
        o = sp.run_overrides(spec, i)
        assert float(ds["orbit.altitude_km"][i]) == o["orbit.altitude_km"]
        assert float(ds["cabin.pressure_psi"][i]) == o["cabin.pressure_psi"]
        assert str(ds["disturbances.air_jets.model"].values[i]) == o["disturbances.air_jets.model"]
        assert float(ds["host.attitude.earth_surface"][i]) == o["host.attitude.earth_surface"]
        members = [str(m) for m, on in zip(ds.fan.values, fans.values[i], strict=True) if on]
        assert members == o["disturbances.air_jets.fans_on"]
        assert json.loads(str(ds.params.values[i])) == o
    # the summary prints margins as the verdict does: significant figures, "> 1000" when huge
    assert cli.main(["sweep", "--summary", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if ln.startswith("margin force y"))
    assert "> 1000" in line and not re.search(r"\d{5}", line)
    # a subset sweep of runs picks out by value: the runs with F5 on
    with_f5 = ds.sel(fan="F5")["disturbances.air_jets.fans_on"].values
    assert with_f5.dtype == bool and with_f5.shape == (4,)

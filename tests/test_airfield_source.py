"""The air-field disturbance source in the 6-DOF kernels (issue 15, phase B).

Oracles: the numpy reference of :mod:`middeck.core.airfield` (the kernels pinned to it at 1e-12
inside ``flyer_rhs`` and along a closed-loop run), the quadratic-drag ODE of a free-flyer released
in a uniform wind (scipy's DOP853 and its closed form), and the shell's geometry written out here
for the time spent outside a field.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import middeck
from middeck import cli, params
from middeck.airflow import field_attrs, write_field
from middeck.core import sources as src
from middeck.core.airfield import SHELL_RADIUS_FACTOR, air_field_wrench_C, air_velocity_C
from middeck.core.sources import N_SOURCES
from middeck.engine.flyer import FAULT_LEFT_FIELD, flyer_rhs, jets_at
from middeck.engine.host import propagate_host
from middeck.sim.batch import RECORDABLE, STATUS
from middeck.sim.run import summary_of
from middeck.sim.summary import peak_table, survey_peaks
from middeck.sim.survey import SimulationFault

OFF = src.all_off()
AF = "disturbances.air_field."


def _uniform_file(path, u, lo=(-5.0, -2.0, -2.0), hi=(5.0, 2.0, 2.0), n=(3, 3, 3)):
    """A steady field of one wind u [m/s] over the box lo..hi [m] of G."""
    x, y, z = (np.linspace(lo[a], hi[a], n[a]) for a in range(3))
    step = np.broadcast_to(np.asarray(u, dtype=float), (*n, 3)).copy()
    write_field(path, x, y, z, None, [step], field_attrs("uniform", "tests", True), "float64")
    return path


@pytest.fixture(scope="module")
def iss_field(tmp_path_factory):
    """The synthetic ISS example field (examples/make_iss_field.py), coarse: 0.25 m, 4 steps."""
    path = Path(__file__).resolve().parents[1] / "examples" / "make_iss_field.py"
    spec = importlib.util.spec_from_file_location("make_iss_field", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path_factory.mktemp("field") / "iss.nc"
    assert mod.main(["--out", str(out), "--spacing", "0.25", "--steps", "4"]) == 0
    return out


def _field_on(path, overrides=None, base="iss-freeflyer"):
    return middeck.preset(base, {AF + "enabled": True, AF + "file": str(path), **(overrides or {})})


def _dcm_CD(q):
    """The engine's rotation polynomial R(q) (= dcm_CD for q = q_DC; not a rotation if |q| != 1)."""
    x, y, z, s = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * s), 2 * (x * z + y * s)],
            [2 * (x * y + z * s), 1 - 2 * (x * x + z * z), 2 * (y * z - x * s)],
            [2 * (x * z - y * s), 2 * (y * z + x * s), 1 - 2 * (x * x + y * y)],
        ]
    )


# --------------------------------------------------------------------------- the registry
def test_the_registry_lists_the_air_field_everywhere(iss_field):
    # Define once, derive everywhere: the new source reaches every list without special cases.
    s = src.BY_NAME["air_field"]
    assert s.kind == "real" and s.has_force and s.has_torque and not s.host_caused
    assert "force_air_field" in src.output_variables() and "torque_air_field" in RECORDABLE
    assert OFF[AF + "enabled"] is False
    sc = _field_on(iss_field, {"survey.duration_s": 5.0, "survey.trajectory": "home"})
    ds = middeck.survey(sc)
    assert ds.force_air_field.attrs["source_kind"] == "real"
    assert ds.torque_air_field.attrs["units"] == "N m"
    peaks = survey_peaks(ds)
    assert peaks["peak_force_N"]["air_field"] > 1e-4  # [N] ~ 1/2 rho C_D A (0.13 m/s)^2
    assert "air_field" in peak_table(peaks)
    parts = sum(ds[f"force_{n}"].values for n in src.FORCE_SOURCES)
    assert_allclose(ds.force_total.values, parts, rtol=1e-12, atol=1e-18)
    # all off reaches the field too: the thesis cases' "all off" switches it off
    quiet = sc.with_overrides(OFF)
    assert params.enabled_sources(quiet).sum() == 0
    assert params.flyer_params(quiet).air_field.shell_D.shape == (0, 3)  # inert, nothing read


# --------------------------------------------------------------------------- kernel vs numpy
@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {AF + "combine": "add", AF + "time_mode": "loop", AF + "shell_points": 12},
        {AF + "outside": "nearest", AF + "frame.euler321_deg": [10.0, -5.0, 3.0]},
    ],
)
def test_flyer_kernel_air_field_matches_numpy(iss_field, rng, overrides):
    # The compiled right-hand side's air-field force (C) and torque (D) against the numpy
    # reference at 1e-12, at a moving, turning state with a non-unit quaternion (as at an RK4
    # stage) and a time between the field's samples; with only the field on, the state
    # derivative is the field's wrench alone.
    s = _field_on(
        iss_field,
        {
            **OFF,
            AF + "enabled": True,
            "freeflyer.cm_offset_D_m": [0.01, -0.02, 0.005],
            "cabin.ventilation_C_m_s": [0.05, -0.02, 0.01],
            **overrides,
        },
    )
    hs, _ = propagate_host(params.host_config(s), 20, 1.0)
    p = params.flyer_params(s)
    j = 17
    t = 0.5 * j + 151.3  # beyond the 120 s span: held, or looped
    r = tuple(rng.uniform(-0.5, 0.5, 3))
    v = tuple(rng.normal(size=3) * 0.02)
    q = rng.normal(size=4)
    q = tuple(1.001 * q / np.linalg.norm(q))
    w = tuple(rng.normal(size=3) * 0.05)
    sf, st = np.zeros((N_SOURCES, 3)), np.zeros((N_SOURCES, 3))
    zero = (0.0, 0.0, 0.0)
    fj, tj = jets_at(r, q, p)
    _, dv, _, dw = flyer_rhs(r, v, q, w, j, hs, p, zero, zero, fj, tj, sf, st, t)
    m_CD = _dcm_CD(q)
    f, tau_C, _ = air_field_wrench_C(r, v, m_CD, w, t, p.air_field)
    i = src.INDEX["air_field"]
    assert np.linalg.norm(f) > 1e-5  # [N]: the field acts here
    assert_allclose(sf[i], f, rtol=1e-12, atol=1e-12 * np.linalg.norm(f))
    tau_D = m_CD.T @ tau_C
    assert_allclose(st[i], tau_D, rtol=1e-12, atol=1e-12 * np.linalg.norm(tau_D))
    assert_allclose(dv, f / p.mass, rtol=1e-12, atol=1e-12 * np.linalg.norm(f) / p.mass)
    assert_allclose(dw, p.inv_inertia_D @ tau_D, rtol=1e-12, atol=1e-12 * np.linalg.norm(dw))
    # a different stage time gives a different force (the field breathes): t reaches the kernel
    sf2 = np.zeros((N_SOURCES, 3))
    flyer_rhs(r, v, q, w, j, hs, p, zero, zero, fj, tj, sf, st, 40.0)
    flyer_rhs(r, v, q, w, j, hs, p, zero, zero, fj, tj, sf2, st, 65.0)
    assert np.linalg.norm(sf2[i] - sf[i]) > 1e-2 * np.linalg.norm(f)


# --------------------------------------------------------------------------- closed forms
def test_uniform_field_drift_matches_the_quadratic_drag_ode(tmp_path):
    # Released at rest in a uniform wind u, the free-flyer (CM at its centre, so no torque)
    # accelerates as m dv/dt = 1/2 rho C_D A |u - v| (u - v). Oracles: scipy's DOP853 on that
    # ODE, and its closed form r = u t - u_hat ln(1 + c |u| t) / c, c = rho C_D A / (2 m).
    u = np.array([0.09, -0.04, 0.03])
    s = _field_on(
        _uniform_file(tmp_path / "uniform.nc", u),
        {
            **OFF,
            AF + "enabled": True,
            "freeflyer.cm_offset_D_m": [0.0, 0.0, 0.0],
            "survey.trajectory": "drift",
            "survey.dt_s": 0.5,
            "survey.duration_s": 300.0,
        },
    )
    ds = middeck.survey(s)
    ff = s.freeflyer
    k = 0.5 * s.cabin.density * ff.drag_cd * ff.cabin_drag_area
    c = k / ff.mass_kg

    def rhs(_, x):
        rel = u - x[3:]
        return np.concatenate([x[3:], c * np.linalg.norm(rel) * rel])

    t = ds.time.values
    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(6), "DOP853", t_eval=t, rtol=1e-12, atol=1e-15)
    assert_allclose(ds.position.values, sol.y[:3].T, rtol=0, atol=1e-9)  # [m]
    assert_allclose(ds.velocity.values, sol.y[3:].T, rtol=0, atol=1e-11)  # [m/s]
    speed = np.linalg.norm(u)
    closed = np.outer(t, u) - np.outer(np.log1p(c * speed * t) / c, u / speed)
    assert_allclose(ds.position.values, closed, rtol=0, atol=1e-9)  # [m]
    assert np.linalg.norm(ds.position.values[-1]) > 0.3  # [m]: a real drift
    # the recorded force is the closed-form drag at each recorded state; no torque, no turning
    rel = u - ds.velocity.values
    expect = k * np.linalg.norm(rel, axis=-1, keepdims=True) * rel
    assert_allclose(ds.force_air_field.values, expect, rtol=1e-12)
    assert np.abs(ds.torque_air_field.values).max() < 1e-15 * np.abs(expect).max()  # [N m]
    assert np.abs(ds.attitude.values).max() < 1e-12  # [rad]
    assert ds.attrs["air_field_outside_s"] == 0.0


# --------------------------------------------------------------------------- the closed loop
def test_closed_loop_holds_station_in_the_example_field(iss_field):
    # The ISS preset flies through the synthetic field (replace mode: the field is all the cabin
    # air) and holds station; the recorded field force at every step is the numpy reference at
    # the recorded state and the step's time t = k dt (so the stage clock reaches the kernel).
    s = _field_on(iss_field, {AF + "time_mode": "loop", "simulation.duration_s": 150.0})
    ds = middeck.simulate(s)
    sm = summary_of(ds)
    assert sm["status"] == "ok" and sm["air_field_outside_s"] == 0.0
    assert sm["air_field_first_outside_s"] is None
    assert sm["rms_position_error_m"] < s.requirements.hold_rms_error_m
    assert sm["max_position_error_m"] < 5e-3  # [m]
    assert np.all(ds.force_air_jets.values == 0.0) and np.all(ds.force_cabin_drag.values == 0.0)
    p = params.air_field_params(s, 150.0)
    dcm_CD = Rotation.from_rotvec(ds.attitude.values).as_matrix()
    dcm_DC = dcm_CD.swapaxes(-1, -2)
    f, tau_C, n_out = air_field_wrench_C(
        ds.position.values,
        ds.velocity.values,
        dcm_CD,
        ds.angular_velocity.values,
        ds.time.values,
        p,
    )
    assert np.all(n_out == 0)
    scale = np.abs(f).max()
    assert_allclose(ds.force_air_field.values, f, rtol=1e-9, atol=1e-9 * scale)
    tau_D = np.einsum("tij,tj->ti", dcm_DC, tau_C)
    assert_allclose(ds.torque_air_field.values, tau_D, rtol=1e-8, atol=1e-8 * np.abs(tau_D).max())
    # physics: held at home, the free-flyer feels about 1/2 rho C_D A |u| u of the wind at home
    u_home, _ = air_velocity_C(np.zeros(3), ds.time.values, p)
    ff = s.freeflyer
    k = 0.5 * s.cabin.density * ff.drag_cd * ff.cabin_drag_area
    point = k * np.linalg.norm(u_home, axis=-1, keepdims=True) * u_home
    assert_allclose(np.linalg.norm(f, axis=-1), np.linalg.norm(point, axis=-1), rtol=0.05)


# --------------------------------------------------------------------------- leaving the field
SMALL = {"lo": (-0.5, -0.5, -0.5), "hi": (0.5, 0.5, 0.5)}
WIND = (0.15, 0.0, 0.0)


def _small_field_drift(tmp_path, outside, **extra):
    path = _uniform_file(tmp_path / f"small_{outside}.nc", WIND, **SMALL)
    return _field_on(
        path,
        {
            **OFF,
            AF + "enabled": True,
            AF + "outside": outside,
            "freeflyer.cm_offset_D_m": [0.0, 0.0, 0.0],
            "survey.trajectory": "drift",
            "survey.dt_s": 0.5,
            "survey.duration_s": 150.0,
            **extra,
        },
    )


def _outside_steps(position, s):
    """Indices k >= 1 of states with a shell point (octahedron, radius sqrt(3)/2 R, D = C: no
    torque acts) beyond the small field's extent: the shell's geometry written out."""
    rho = SHELL_RADIUS_FACTOR * s.freeflyer.radius_m
    pts = position[1:, None, :] + rho * np.concatenate([np.eye(3), -np.eye(3)])
    out = np.any((pts < SMALL["lo"]) | (pts > SMALL["hi"]), axis=(-1, -2))
    return np.flatnonzero(out) + 1


def test_time_outside_the_field_is_counted(tmp_path):
    # Survey: the drift's attrs against the shell geometry applied to its records; closed loop
    # (thrusters off, so it drifts): the kernel's running count against the same geometry.
    s = _small_field_drift(tmp_path, "nearest")
    ds = middeck.survey(s)
    steps = _outside_steps(ds.position.values, s)
    assert 10 < steps.size < ds.time.size - 10
    assert ds.attrs["air_field_outside_s"] == steps.size * 0.5
    assert ds.attrs["air_field_first_outside_s"] == steps[0] * 0.5
    loop = s.with_overrides({"thrusters.enabled": False, "simulation.duration_s": 150.0})
    run = middeck.simulate(loop, record_every=1)
    sm = summary_of(run)
    steps = _outside_steps(run.position.values, loop)
    dt = loop.simulation.dt_s
    assert steps.size > 10 and sm["air_field_outside_s"] == pytest.approx(steps.size * dt)
    assert sm["air_field_first_outside_s"] == pytest.approx(steps[0] * dt)
    # under "zero", there is no wind beyond the edge: once every shell point is out, the
    # free-flyer coasts, slowed by the still air
    zs = _small_field_drift(tmp_path, "zero")
    z = middeck.survey(zs)
    rho = SHELL_RADIUS_FACTOR * zs.freeflyer.radius_m
    gone = np.flatnonzero(z.position.values[:, 0] - rho > SMALL["hi"][0])
    assert gone.size > 10 and np.all(np.diff(z.velocity.values[gone[0] + 1 :, 0]) < 0)
    assert np.all(np.diff(z.velocity.values[: gone[0] - 2, 0]) > 0)  # pushed until then


def test_stop_mode_stops_the_run_with_its_fault(tmp_path, capsys):
    s = _small_field_drift(tmp_path, "stop")
    nearest = middeck.survey(_small_field_drift(tmp_path, "nearest"))
    first = _outside_steps(nearest.position.values, s)[0]
    with pytest.raises(SimulationFault) as err:
        middeck.survey(s)
    assert err.value.code == FAULT_LEFT_FIELD and err.value.time_s == first * 0.5
    assert "left the air field's extent" in str(err.value)
    assert 'disturbances.air_field.outside = "stop"' in str(err.value)
    # the closed loop (thrusters off) stops the same way; a batch records the status by name
    loop = s.with_overrides({"thrusters.enabled": False, "simulation.duration_s": 150.0})
    b = middeck.simulate(loop, runs=2)
    assert list(b.status.values) == [FAULT_LEFT_FIELD] * 2 and STATUS[3] == "left the air field"
    assert 3 in b.status.attrs["flag_values"]
    assert "left_the_air_field" in b.status.attrs["flag_meanings"].split()
    assert "left the air field's extent" in str(b.fault.values[0])
    # the CLI: one error line, exit 3, nothing written
    out = tmp_path / "out"
    argv = ["survey", "--preset", "iss-freeflyer", "--out", str(out)]
    for key, value in s.to_dict()["disturbances"]["air_field"].items():
        if key in ("enabled", "file", "outside"):
            argv += ["--set", f"{AF}{key}={json.dumps(value)}"]
    argv += ["--set", "freeflyer.cm_offset_D_m=[0, 0, 0]", "--set", 'survey.trajectory="drift"']
    argv += [f"--set=disturbances.{n}.enabled=false" for n in src.NAMES if n != "air_field"]
    capsys.readouterr()
    assert cli.main(argv) == 3
    err_text = capsys.readouterr().err
    assert err_text.startswith("error: run 0 stopped at t = ") and len(err_text.splitlines()) == 1
    assert "air field" in err_text and not out.exists()
    # `middeck run` the same: exit 3, one line, no folder (the thrusters off, so it drifts out)
    argv[0] = "run"
    argv += ["--set", "thrusters.enabled=false", "--duration", "150"]
    assert cli.main(argv) == 3
    err_text = capsys.readouterr().err
    assert err_text.startswith("error: run 0 stopped at t = ") and len(err_text.splitlines()) == 1
    assert "air field" in err_text and not out.exists()


# --------------------------------------------------------------------------- replace and add
def test_replace_and_add_switch_the_right_sources(iss_field):
    base = middeck.preset("iss-freeflyer")
    on = {n: bool(x) for n, x in zip(src.NAMES, params.enabled_sources(base), strict=True)}
    assert on["air_jets"] and on["cabin_drag"] and not on["air_field"]
    assert params.air_field_supersedes(base) == ()
    home = {"survey.trajectory": "home", "survey.duration_s": 10.0}
    results = {}
    for mode, gone in (("replace", {"air_jets", "cabin_drag"}), ("add", {"cabin_drag"})):
        s = _field_on(iss_field, {AF + "combine": mode, **home})
        assert set(params.air_field_supersedes(s)) == gone
        mask = dict(zip(src.NAMES, params.enabled_sources(s), strict=True))
        assert {n for n, x in mask.items() if x == 0.0} == gone
        assert all(mask[n] == 1.0 for n in src.NAMES if n not in gone)  # the rest as toggled
        p = params.flyer_params(s)
        vent = np.asarray(s.cabin.ventilation_C_m_s)
        assert_allclose(p.air_field.v_base_C, vent if mode == "add" else 0.0)
        assert p.jet_origin_C.shape[0] == (0 if mode == "replace" else 2)  # replaced jets: not run
        jets, _ = jets_at((1.55, 0.02, 0.0), (0.0, 0.0, 0.0, 1.0), p)  # 0.95 m under a diffuser
        assert (np.linalg.norm(jets) == 0.0) if mode == "replace" else (jets[2] > 1e-4)
        ds = middeck.survey(s)
        assert np.all(ds.force_cabin_drag.values == 0.0)
        results[mode] = ds.force_air_field.values
    # add mode: the field's wind plus the ventilation, at home and at rest
    s = _field_on(iss_field, {AF + "combine": "add", **home})
    p = params.flyer_params(s).air_field
    f, _, _ = air_field_wrench_C(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), 0.0, p)
    assert_allclose(results["add"][0], f, rtol=1e-12)
    assert np.linalg.norm(results["add"][0] - results["replace"][0]) > 0.1 * np.linalg.norm(f)


# --------------------------------------------------------------------------- every command
SCENARIO = """
extends = "iss-freeflyer"

[simulation]
duration_s = 20.0

[survey]
duration_s = 20.0

[disturbances.air_field]
enabled = true
file = "field.nc"
time_mode = "loop"
"""

SWEEP = """
base = "scenario.toml"
runs = 2
seed = 3
block_size = 2
record = ["position", "force_air_field"]
record_every = 10

[grid]
"disturbances.air_field.scale" = [0.5, 1.5]

[random]
"disturbances.air_field.time_offset_s" = {dist = "uniform", low = 0.0, high = 60.0}
"""


@pytest.mark.slow
def test_every_command_works_with_a_field(iss_field, tmp_path, monkeypatch, capsys):
    # A scenario file names its field relative to its own folder; the commands run elsewhere.
    case = tmp_path / "case"
    case.mkdir()
    (case / "field.nc").write_bytes(iss_field.read_bytes())
    (case / "scenario.toml").write_text(SCENARIO)
    (case / "sweep.toml").write_text(SWEEP)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    scen = str(case / "scenario.toml")
    loaded = middeck.load_scenario(scen)
    assert loaded.disturbances.air_field.file == str((case / "field.nc").resolve())

    assert cli.main(["survey", scen, "--out", "survey"]) == 0
    with xr.open_dataset(work / "survey" / "survey.nc") as ds:
        assert float(np.abs(ds.force_air_field).max()) > 1e-4
    summary = json.loads((work / "survey" / "summary.json").read_text())
    assert summary["air_field_outside_s"] == 0.0
    assert summary["peak_force_N"]["air_field"] > 1e-4

    assert cli.main(["run", scen, "--out", "run"]) == 0
    assert "0 s outside the field" in capsys.readouterr().out
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["air_field_outside_s"] == 0.0

    # the README's command: a preset, the field relative to the working directory
    (work / "iss_field.nc").write_bytes(iss_field.read_bytes())
    argv = ["run", "--preset", "iss-freeflyer", "--set", "simulation.duration_s=10"]
    argv += ["--set", f"{AF}enabled=true", "--set", f'{AF}file="iss_field.nc"', "--out", "r2"]
    assert cli.main(argv) == 0
    assert json.loads((work / "r2" / "summary.json").read_text())["air_field_outside_s"] == 0.0

    assert cli.main(["report", scen, "--out", "report", "--quiet"]) == 0
    page = (work / "report" / "index.html").read_text()
    assert 'id="air-field"' in page and 'alt="air field speed slice"' in page
    assert "cabin air field (CFD or measured)" in page
    assert "of the peak total disturbance force" in page

    sweep = str(case / "sweep.toml")
    assert cli.main(["sweep", sweep, "--out", "store.zarr", "--quiet", "--workers", "1"]) == 0
    st = xr.open_zarr(work / "store.zarr", consolidated=False)
    assert np.all(st.status.values == 0) and np.all(st.air_field_outside_s.values == 0.0)
    scale = np.array([json.loads(p)[AF + "scale"] for p in st.params.values])
    assert sorted(scale) == [0.5, 0.5, 1.5, 1.5]
    peak = np.abs(st.force_air_field.values).max(axis=(1, 2))
    # quadratic drag at rest: three times the wind, nine times the force (within 10 %)
    ratio = peak[scale == 1.5].mean() / peak[scale == 0.5].mean()
    assert ratio == pytest.approx(9.0, rel=0.1)
    assert math.isfinite(float(st.air_field_outside_s.values[0]))
    assert cli.main(["sweep", "--summary", "store.zarr"]) == 0


def test_a_missing_field_is_one_error_line_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SCENARIO.replace('"field.nc"', '"absent.nc"'))
    errs = []
    for argv in (
        ["check", str(tmp_path / "s.toml")],
        ["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")],
        ["survey", "--preset", "iss-freeflyer", "--set", f"{AF}enabled=true", "--out", "x"],
    ):
        capsys.readouterr()
        assert cli.main(argv) == 2
        errs.append(capsys.readouterr().err)
        assert len(errs[-1].splitlines()) == 1
        assert errs[-1].startswith("error: disturbances.air_field.file: ")
    # the path is the scenario folder's; an enabled field without a file says so
    assert str(tmp_path / "absent.nc") in errs[0] and "no such file" in errs[1]
    assert "needs a file" in errs[2]
    assert not (tmp_path / "out").exists() and not (tmp_path / "x").exists()

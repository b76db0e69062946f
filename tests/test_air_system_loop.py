"""The plenum model in the closed loop (issue 14 phase B): kernels pinned to numpy, the coupled
authority and runaway against bounds that follow from the physics, the cooling-flow requirement,
and every command with ``thrusters.model = "plenum"``."""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

import middeck
from middeck import params
from middeck.cli import main
from middeck.core import air_system as air
from middeck.core.allocation import authority_along, runaway_force
from middeck.engine import closed_loop as cl
from middeck.scenario import ScenarioError
from middeck.sim import requirements as rq

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DICE_AIR = EXAMPLES / "dice-air-system.toml"
ISS_AIR = EXAMPLES / "iss-air-system.toml"
RHO = 1.2


@pytest.fixture(scope="module")
def plenum():
    """The calibrated DICE air system driving the closed loop."""
    return middeck.load_scenario(DICE_AIR).with_overrides({"thrusters.model": "plenum"})


@pytest.fixture(scope="module")
def fixed_speed(plenum):
    """The same without the motor line: the fans turn at their set speed whatever the load."""
    from middeck.scenario.loader import validate

    d = plenum.to_dict()
    d["thrusters"]["air_system"]["fan"].pop("motor")
    return validate(d)


def _params(path):
    return params.air_system_params(middeck.load_scenario(path))


def _least_open_bounds(p, rho):
    """Each thruster's force range at the highest plenum pressure the valves allow (every valve
    least open): the uncoupled bounds, which no valve set can beat on a single plenum."""
    least, _ = air.extreme_area_positions(p)
    op = air.operating_point(air.nozzle_areas(least, p), rho, p)
    ca, cb = air.full_open_forces(op.cluster_pressure, p)
    a0, a1 = float(air.open_fraction(0.0, p)), float(air.open_fraction(p.travel, p))
    hi = np.maximum(ca * a0 - cb * a1, 0.0)
    lo = np.where(p.single, 0.0, np.minimum(ca * a1 - cb * a0, 0.0))
    return lo, hi


# --------------------------------------------------------------------------- kernels vs numpy
@pytest.mark.parametrize("path", [DICE_AIR, ISS_AIR])
def test_loop_operating_point_kernel_is_pinned_to_numpy(path, rng):
    # the closed loop's per-step evaluation (cl._plenum_nozzles) against the scipy-brentq
    # reference operating point, over random valve sets, at 14.7 and 10.2 psi densities
    p = _params(path)
    m = p.single.size
    fan, mod = air.pack_kernel_arrays(p)
    nz, nm, nc = 2 * m, p.n_parallel.size, p.cluster_duct_k.size
    for rho in (RHO, RHO * 10.2 / 14.7):
        for _ in range(8):
            x = rng.uniform(0.0, p.travel, m)
            out, c_open = np.empty((2, m)), np.empty((2, m))
            cl._plenum_nozzles(
                x, rho, p.valve_law, p.valve_params, p.travel, p.valve_breaks, p.valve_coef,
                p.nozzle_area, p.single, fan, p.fan_breaks, p.fan_coef, mod, p.cluster_module,
                p.cluster_duct_k, p.nozzle_cluster, p.nozzle_cd, np.empty(nz),
                np.empty((nm, 8)), np.empty(nc), np.empty(nz), np.empty(nz), out, c_open,
            )  # fmt: skip
            op = air.operating_point(air.nozzle_areas(x, p), rho, p)
            scale = np.max(op.nozzle_thrust)
            assert_allclose(out[0], op.nozzle_thrust[0::2], rtol=1e-10, atol=1e-12 * scale)
            assert_allclose(out[1], op.nozzle_thrust[1::2], rtol=1e-10, atol=1e-12 * scale)
            ca, cb = air.full_open_forces(op.cluster_pressure, p)
            assert_allclose(c_open[0], ca, rtol=1e-10)
            assert_allclose(c_open[1], cb, rtol=1e-10)


@pytest.mark.parametrize("path", [DICE_AIR, ISS_AIR])
def test_batch_kernel_is_pinned_to_numpy(path, rng):
    p = _params(path)
    xs = rng.uniform(0.0, p.travel, (12, p.single.size))
    f, flows = air.corner_forces(p, RHO, xs)
    op = air.operating_point(air.nozzle_areas(xs, p), RHO, p)
    assert_allclose(f, air.unit_forces(op.nozzle_thrust, p), rtol=1e-10, atol=1e-14)
    assert_allclose(flows, op.flow, rtol=1e-10)


@pytest.mark.parametrize("path", [DICE_AIR, ISS_AIR])
def test_servo_inverse_against_brentq_on_the_numpy_valve_law(path, rng):
    # valve_for_force solves ca a(x) - cb a(travel - x) = f; the oracle is brentq on the numpy
    # valve law (open_fraction), to 1e-10 of the travel
    p = _params(path)
    for j in range(p.single.size):
        ca, cb = 0.02, (0.0 if p.single[j] else 0.015)

        def net(x, ca=ca, cb=cb, j=j):
            a = float(air.open_fraction(x, p))
            b = 0.0 if p.single[j] else float(air.open_fraction(p.travel - x, p))
            return ca * a - cb * b

        top, bottom = net(0.0), net(p.travel)
        for f in rng.uniform(bottom, top, 3):
            x = air._frozen_inverse(f, ca, cb, p, rng.uniform(0.0, p.travel))
            x_ref = brentq(lambda x, f=f: net(x) - f, 0.0, p.travel, xtol=1e-15)
            assert abs(x - x_ref) <= 1e-10 * p.travel
        # beyond the ends the servo saturates at the stops
        assert air._frozen_inverse(top + 1.0, ca, cb, p) == 0.0
        assert air._frozen_inverse(bottom - 1.0, ca, cb, p) == p.travel


def test_coupled_inverse_meets_every_force_at_once(rng):
    # forces drawn inside the guaranteed box: the compiled fixed-point search finds valves at
    # which the numpy operating point gives all of them together
    p = _params(DICE_AIR)
    lo, hi, _, _ = air.guaranteed_bounds(p, RHO)
    neutral = np.full(p.single.size, 0.5 * p.travel)
    for _ in range(5):
        f = rng.uniform(lo, hi)
        x = air._coupled_inverse(p, RHO, f, np.full(f.size, np.nan), neutral)
        assert x is not None
        assert_allclose(air.thruster_forces(x, RHO, p), f, rtol=0, atol=1e-10 * np.max(hi))


# --------------------------------------------------------------------------- closed loop
def test_plenum_run_holds_station_like_the_calibrated_table(plenum):
    # noise off: the servo inverts the plenum model at the present pressures, so the loop holds
    # the same station as with the force table the model is calibrated to. State tolerance: the
    # RMS and max position errors agree within 0.02 mm and 0.05 mm (measured 0.121 vs 0.120 mm
    # and 0.566 vs 0.561 mm over 120 s)
    s = plenum.with_overrides({"thrusters.noise.enabled": False})
    out = {}
    for model in ("table", "plenum"):
        ds = middeck.simulate(s.with_overrides({"thrusters.model": model}), duration_s=120.0)
        out[model] = json.loads(ds.attrs["summary_json"])
    a, b = out["table"], out["plenum"]
    assert b["status"] == "ok"
    assert b["rms_position_error_m"] < s.requirements.hold_rms_error_m
    assert abs(b["rms_position_error_m"] - a["rms_position_error_m"]) < 0.02e-3
    assert abs(b["max_position_error_m"] - a["max_position_error_m"]) < 0.05e-3
    # the disturbance is the same; the thrust that holds against it too (1 % of the peak)
    assert_allclose(b["peak_disturbance"]["force_N"][0], a["peak_disturbance"]["force_N"][0], 1e-3)
    assert abs(b["peak_thrust_N"] - a["peak_thrust_N"]) < 0.01 * a["peak_thrust_N"]
    assert "air_system" in b and "air_system" not in a


def test_a_failed_valve_stays_stuck_and_its_force_acts(plenum):
    # F1 failed open: its valve sits at 0 (nozzle A fully open) the whole run, its force enters
    # the runaway corner and the loop still holds against it
    s = plenum.with_overrides(
        {
            "thrusters.failed": ["F1"],
            "thrusters.air_system.failed_valve": "open",
            "thrusters.noise.enabled": False,
        }
    )
    lim = params.plenum_limits(s)
    assert lim["fixed"][0] == 0.0 and np.isnan(lim["fixed"][1:]).all()
    assert lim["lo"][0] == 0.0 and lim["hi"][0] == 0.0 and lim["stuck"][0] > 0.0
    r = rq.runaway(s)
    assert r["worst_valves_m"][0] == 0.0
    ds = middeck.simulate(s, duration_s=30.0, record=["valve_position"], record_every=10)
    assert json.loads(ds.attrs["summary_json"])["status"] == "ok"
    assert np.all(ds.valve_position.values[..., 0] == 0.0)


# --------------------------------------------------------------------------- density invariant
def test_at_fixed_fan_speed_the_plenum_scales_with_density_exactly_like_the_table(fixed_speed):
    # fan laws at a fixed speed with quadratic losses: the flow is unchanged and every pressure
    # and force goes as rho, the table model's scaling. Bounds, coupled authority and runaway
    # at 10.2 psi over 14.7 psi equal the density ratio, rel 1e-9 (the NLP's tolerance)
    ratio = 10.2 / 14.7
    for model in ("table", "plenum"):
        s = fixed_speed.with_overrides({"thrusters.model": model})
        s10 = s.with_overrides({"cabin.pressure_psi": 10.2})
        ratio = s10.cabin.density / s.cabin.density
        assert ratio == pytest.approx(10.2 / 14.7, rel=1e-12)
        assert_allclose(params.thruster_bounds(s10)[1] / params.thruster_bounds(s)[1], ratio, 1e-12)
        assert_allclose(params.axis_authority(s10) / params.axis_authority(s), ratio, rtol=1e-9)
        f10, f = rq.runaway(s10)["max_net_force_N"], rq.runaway(s)["max_net_force_N"]
        assert f10 / f == pytest.approx(ratio, rel=1e-12)
    # the motor line breaks it: the fans unload in the thinner air and speed up (measured 0.774
    # of the 14.7 psi thrust instead of 0.694, docs/air_system.md)
    s = middeck.load_scenario(DICE_AIR).with_overrides({"thrusters.model": "plenum"})
    s10 = s.with_overrides({"cabin.pressure_psi": 10.2})
    gain = params.thruster_bounds(s10)[1] / params.thruster_bounds(s)[1]
    assert np.all(gain > ratio * 1.05)


# --------------------------------------------------------------------------- coupled authority
def test_coupled_authority_lies_between_its_linear_bounds_and_is_attained(plenum):
    # a single plenum: at any valve set every pressure lies between that of the floor state
    # (every valve most open) and that of every valve least open, and a thruster's range scales
    # with its pressure. So per axis LP(guaranteed box) <= coupled <= LP(least-open box)
    lim = params.plenum_limits(plenum)
    p, rho = lim["params"], lim["rho"]
    _, _, _, b = params.thruster_geometry(plenum)
    dirs = np.vstack([np.eye(6), -np.eye(6)])
    s, x, ok = air.coupled_authority(p, rho, b, dirs)
    assert ok.all()
    lo_u, hi_u = _least_open_bounds(p, rho)
    for k, d in enumerate(dirs):
        s_low = authority_along(b, lim["hi"], lim["lo"], d)[0]
        s_high = authority_along(b, hi_u, lo_u, d)[0]
        assert s_low * (1 - 1e-9) <= s[k] <= s_high * (1 + 1e-9)
        # attained: the numpy model at the returned valves gives s d
        w = b @ air.thruster_forces(x[k], rho, p)
        assert_allclose(w, s[k] * d, rtol=0, atol=1e-8 * s[k])
    # coupling costs authority against the uncoupled box on every axis (at least 1 %)
    s_u = np.array([authority_along(b, hi_u, lo_u, d)[0] for d in dirs])
    assert np.all(s < 0.99 * s_u)
    # and what the scenario reports is the per-axis minimum over both signs
    assert_allclose(params.axis_authority(plenum), np.minimum(s[:6], s[6:]), rtol=1e-12)


def test_coupled_authority_closed_form_two_opposed_single_nozzles():
    # two single nozzles pushing +x and -x from one plenum on a linear fan curve. Along +x the
    # best is nozzle 1 fully open and nozzle 2 shut: one orifice on a linear fan, the quadratic
    # R Q^2 + (p0/Q0) Q - p0 = 0 with R = rho / (2 (Cd A)^2), thrust 2 Cd^2 A p. The guaranteed
    # box (both open at once) gives less
    p0, q0, cd, area, travel = 40.0, 0.03, 0.8, 1.2e-3, 0.05
    fan = air.FanCurve.table([0.0, q0], [p0, 0.0])
    p = air.make_params(
        fan,
        nozzle_cd=[cd] * 4,
        nozzle_area=[area] * 4,
        valve=("table", [0.0, travel], [1.0, 0.0]),  # open at 0, shut at the full travel
        single=[True, True],
    )
    b = np.zeros((6, 2))
    b[0, 0], b[0, 1] = 1.0, -1.0
    s, x, ok = air.coupled_authority(p, RHO, b, [[1, 0, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0]])
    assert ok.all()
    r = RHO / (2 * (cd * area) ** 2)
    q = (-p0 / q0 + math.sqrt((p0 / q0) ** 2 + 4 * r * p0)) / (2 * r)
    thrust = 2 * cd * cd * area * RHO * q * q / (2 * (cd * area) ** 2)
    assert_allclose(s, [thrust, thrust], rtol=1e-9)
    assert_allclose(x[0], [0.0, travel], atol=1e-6 * travel)
    lo, hi, _, _ = air.guaranteed_bounds(p, RHO)
    assert hi[0] < 0.9 * thrust  # both open share the fan: the box under-promises


def test_guaranteed_box_is_met_at_the_floor_state_when_the_valve_never_opens_fully():
    # a table valve law with a(0) = 0.8: nozzle A is never fully open, so the box's upper end
    # is c_A a(0) - c_B a(travel) at the floor state, and the floor state's own forces give it
    p0, q0, cd, area, travel = 40.0, 0.03, 0.8, 1.2e-3, 0.05
    fan = air.FanCurve.table([0.0, q0], [p0, 0.0])
    p = air.make_params(
        fan,
        nozzle_cd=[cd] * 4,
        nozzle_area=[area] * 4,
        valve=("table", [0.0, travel], [0.8, 0.0]),
        single=[True, True],
    )
    lo, hi, op, x = air.guaranteed_bounds(p, RHO)
    at_floor = air.thruster_forces(x, RHO, p)
    assert_allclose(hi, at_floor, rtol=1e-12)  # N: the corner is attained, not promised
    assert_allclose(lo, 0.0, atol=0.0)  # single nozzles push one way
    b = np.zeros((6, 2))
    b[0, 0], b[0, 1] = 1.0, -1.0
    s, xs, ok = air.coupled_authority(p, RHO, b, [[1, 0, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0]])
    # the reported authority is given by its valve positions (the numpy model at them)
    assert ok.all()
    f = air.thruster_forces(np.asarray(xs[0]), RHO, p)
    assert_allclose(f[0] - f[1], s[0], rtol=1e-6)


def test_coupled_authority_without_convergence_gives_valves_that_give_it_or_says_so(
    plenum, monkeypatch
):
    # the searches stopped short. With no SLSQP iteration and one fixed-point pass the value
    # is the guaranteed box's, which holds (Brouwer), and its valves come from the Gauss-Newton
    # fallback; with one SLSQP iteration that step (pulled back onto B F = s d) beats the box
    # (measured 1.56-1.76 times it). Either way the numpy model at the returned valves gives
    # the reported wrench, as a converged row does. With no iteration at all no valve set is
    # known: the value is the box's and every row says so (attained False, NaN valves)
    # instead of reporting the neutral valves, which give nothing along any axis.
    lim = params.plenum_limits(plenum)
    p, rho = lim["params"], lim["rho"]
    _, _, _, b = params.thruster_geometry(plenum)
    dirs = np.vstack([np.eye(6), -np.eye(6)])
    box = np.array([authority_along(b, lim["hi"], lim["lo"], d)[0] for d in dirs])
    for maxiter in (0, 1):
        s, x, ok = air.coupled_authority(p, rho, b, dirs, maxiter=maxiter, inverse_iterations=1)
        assert ok.all() and np.all(s >= box * (1 - 1e-12))
        if maxiter == 0:
            assert_allclose(s, box, rtol=1e-12)
        else:
            assert np.all(s > 1.5 * box)
        for k, d in enumerate(dirs):
            w = b @ air.thruster_forces(x[k], rho, p)
            assert_allclose(w, s[k] * d, rtol=0, atol=1e-8 * s[k])
    stop = {"maxiter": 0, "inverse_iterations": 0, "restore_iterations": 0}
    s0, x0, ok0 = air.coupled_authority(p, rho, b, dirs, **stop)
    assert not ok0.any() and np.isnan(x0).all()
    assert_allclose(s0, box, rtol=1e-12)
    # the neutral valves (what was reported before) do not give it
    neutral = b @ air.thruster_forces(lim["neutral_x"], rho, p)
    assert np.all(np.abs(dirs @ neutral) < 0.01 * box)
    # the summary and the report say so
    import functools

    from middeck.reporting.air_system import air_system_part

    stopped = functools.partial(air.coupled_authority, **stop)
    monkeypatch.setattr(air, "coupled_authority", stopped)
    params.clear()  # the memo forgets the authority, which the stopped solver recomputes
    assert_allclose(params.axis_authority(plenum), np.minimum(box[:6], box[6:]), rtol=1e-12)
    assert rq.air_system(plenum)["authority_attained"] == [False] * 6
    part = air_system_part(plenum, {}, lambda fig: "")
    assert part["not_attained"][0] == "force x" and len(part["not_attained"]) == 6
    monkeypatch.undo()
    params.clear()
    assert rq.air_system(plenum)["authority_attained"] == [True] * 6


# --------------------------------------------------------------------------- runaway
def test_runaway_over_valve_corners_brute_force_and_bracket(plenum):
    # every valve fully one way, each corner with its own operating point: the compiled
    # enumeration equals a numpy brute force over the 2^6 corners; on a single plenum each
    # corner's forces are the zonotope vertex's scaled by p_corner / p_floor, so the runaway lies
    # between the zonotope of the guaranteed box and that of the least-open box
    lim = params.plenum_limits(plenum)
    p, rho = lim["params"], lim["rho"]
    _, dirs, _, _ = params.thruster_geometry(plenum)
    f, x = air.runaway_corner(p, rho, dirs)
    corners = np.array(list(itertools.product([0.0, p.travel], repeat=p.single.size)))
    forces = air.thruster_forces(corners, rho, p)
    t = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    brute = np.linalg.norm(forces @ t, axis=-1)
    assert f == pytest.approx(brute.max(), rel=1e-10)
    assert np.linalg.norm(air.thruster_forces(x, rho, p) @ t) == pytest.approx(f, rel=1e-10)
    lo_u, hi_u = _least_open_bounds(p, rho)
    assert runaway_force(dirs, lim["hi"], lim["lo"]) <= f * (1 + 1e-12)
    assert f <= runaway_force(dirs, hi_u, lo_u) * (1 + 1e-12)
    # against the table the model is calibrated to: with every valve at a stop the nozzles
    # draw the plenum down, so the plenum runaway is below the table's (0.0308 vs 0.0348 N)
    table = plenum.with_overrides({"thrusters.model": "table"})
    assert f < rq.runaway(table)["max_net_force_N"]
    assert rq.runaway(plenum)["impact_energy_J"] < rq.runaway(table)["impact_energy_J"]


# --------------------------------------------------------------------------- cooling flow
def test_cooling_floor_is_the_least_flow_over_the_valves(plenum, rng):
    lim = params.plenum_limits(plenum)
    p, rho = lim["params"], lim["rho"]
    q_min = float(np.min(lim["cooling"].flow))
    xs = np.vstack([rng.uniform(0.0, p.travel, (64, 6)), air.valve_corners(p)])
    _, flows = air.corner_forces(p, rho, xs)
    assert np.all(flows >= q_min * (1 - 1e-12))
    assert rq.air_system(plenum)["min_cooling_flow_m3_s"] == q_min


def test_cooling_requirement_fails_above_the_model_flow_and_passes_below(plenum, tmp_path, capsys):
    q = rq.air_system(plenum)["min_cooling_flow_m3_s"]
    argv = ["run", str(DICE_AIR), "--set", 'thrusters.model="plenum"', "--duration", "5"]
    for factor, code in ((1.1, 1), (0.9, 0)):
        out = tmp_path / f"r{factor}"
        limit = f"requirements.min_cooling_flow_m3_s={q * factor!r}"
        assert main([*argv, "--set", limit, "--out", str(out), "--strict"]) == code
        text = capsys.readouterr().out
        assert ("FAIL" in text) == (code == 1)
        summary = json.loads((out / "summary.json").read_text())
        assert summary["air_system"]["ok"] is (code == 0)
        assert summary["air_system"]["limit_m3_s"] == pytest.approx(q * factor, rel=1e-12)


@pytest.mark.parametrize(
    "sets, key",
    [
        (["requirements.min_cooling_flow_m3_s=0.01"], "requirements.min_cooling_flow_m3_s"),
        (['thrusters.model="plenum"', "thrusters.air_system.internal_k_factor=0"], "internal_k"),
        (['thrusters.model="plenum"', "thrusters.air_system.nozzle_cd_factor=3"], "nozzle_cd"),
        (['thrusters.model="plenum"', 'thrusters.air_system.failed_valve="ajar"'], "failed_valve"),
    ],
)
def test_bad_plenum_input_exits_2_with_one_error_line(sets, key, tmp_path, capsys):
    # the cooling limit needs the plenum model (the table has no flow); the uncertainty factors
    # and the stuck-valve state are range-checked; nothing is written
    out = tmp_path / "bad"
    argv = ["run", str(DICE_AIR), "--duration", "1", "--out", str(out)]
    assert main([*argv, *sum((["--set", v] for v in sets), [])]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1 and key in err
    assert not out.exists()


def test_plenum_model_needs_an_air_system(capsys):
    code = main(["check", "--preset", "dice-shuttle-1997", "--set", 'thrusters.model="plenum"'])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "thrusters.air_system" in err
    with pytest.raises(ScenarioError):
        middeck.preset("dice-shuttle-1997").with_overrides({"thrusters.model": "plenum"})


# --------------------------------------------------------------------------- every command
PLENUM = ["--set", 'thrusters.model="plenum"']


def _iss_with_extra_thrusters(tmp_path, extra):
    """The ISS air-system example with ``extra`` more thrusters on PM2 (copies of PM2-1.. with
    new names, a centimetre further out each), written as a scenario file without the
    preset's envelope."""
    from middeck.scenario.loader import dump_toml

    d = middeck.load_scenario(ISS_AIR).to_dict()
    d.pop("envelope", None)  # its points include the design with no thruster failed
    units = d["thrusters"]["units"]
    pm2 = d["thrusters"]["air_system"]["modules"][1]
    for i in range(extra):
        u = dict(units[6 + i % 6])
        u["name"] = f"PM2-x{i + 1}"
        u["position_D_cm"] = [c + (1.0 if c >= 0 else -1.0) for c in u["position_D_cm"]]
        units.append(u)
        pm2["units"].append(u["name"])
        pm2["open_area_m2"].append(pm2["open_area_m2"][i % 6])
        pm2["nozzle_cd"].append(pm2["nozzle_cd"][i % 6])
    d["thrusters"]["plenum_readings_g"] = list(d["thrusters"]["plenum_readings_g"]) + [1.0] * (
        2 * extra
    )
    path = tmp_path / f"iss-{len(units)}.toml"
    path.write_text(dump_toml(d))
    return path, [u["name"] for u in units]


def test_plenum_model_refuses_more_working_thrusters_than_its_corner_enumeration(tmp_path, capsys):
    # the runaway enumerates the 2^W valve corners of the W working thrusters, up to
    # air.MAX_CORNER_THRUSTERS = 16: a 17-thruster design with the plenum model is bad input
    # (exit 2, one error line naming thrusters.model and the limit, nothing written); with one
    # thruster failed (16 working) it is accepted, and so is the table model with all 17
    assert air.MAX_CORNER_THRUSTERS == 16
    path, names = _iss_with_extra_thrusters(tmp_path, 5)
    assert len(names) == 17
    out = tmp_path / "r"
    argv = ["run", str(path), *PLENUM, "--duration", "1", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1
    assert "thrusters.model" in err and "at most 16 working thrusters" in err and "17" in err
    assert not out.exists()
    assert main(["check", str(path)]) == 0  # the table model takes them
    one_failed = f'thrusters.failed=["{names[-1]}"]'
    assert main(["check", str(path), *PLENUM, "--set", one_failed]) == 0
    capsys.readouterr()
    # the core refuses the enumeration itself too, naming the limit
    p = params.air_system_params(middeck.load_scenario(path))
    with pytest.raises(ValueError, match="limited to 16"):
        air.valve_corners(p)


def test_survey_with_the_plenum_model(tmp_path):
    out = tmp_path / "s"
    assert main(["survey", str(DICE_AIR), *PLENUM, "--duration", "60", "--out", str(out)]) == 0
    assert any(out.iterdir())


def test_verify_with_the_plenum_model_ranges_over_the_air_system(tmp_path, capsys):
    # the envelope ranges over the calibration's uncertain resistance: the worst authority
    # margin is no better than the nominal one
    env = tmp_path / "env.toml"
    env.write_text(
        '[envelope]\nseeds = 1\nconfirm = 1\npopsize = 4\nmaxiter = 2\nstep = ""\n'
        '"thrusters.air_system.internal_k_factor" = {low = 0.2, high = 2.0}\n'
    )
    out = tmp_path / "v"
    argv = ["verify", str(DICE_AIR), *PLENUM, "--envelope", str(env), "--workers", "1"]
    argv += ["--set", "simulation.duration_s=30", "--out", str(out), "--quiet"]
    assert main(argv) in (0, 1)
    d = json.loads((out / "verify.json").read_text())
    q = next(r for r in d["requirements"] if r["key"] == "margin_force_x")
    # more loss inside the bus leaves the plenum less pressure, so less authority: the worst
    # point lies towards the high end of the resistance, strictly below the nominal margin
    k = next(v for key, v in q["point"].items() if "internal_k_factor" in key)
    assert k > 1.0, q["point"]
    assert q["value"] < q["nominal"] * (1 - 1e-3), q


@pytest.mark.slow
def test_report_with_the_plenum_model(tmp_path):
    out = tmp_path / "r"
    argv = ["report", str(DICE_AIR), *PLENUM, "--no-envelope", "--quiet", "--out", str(out)]
    argv += ["--set", "simulation.duration_s=60", "--set", "survey.duration_s=60"]
    argv += ["--set", "requirements.min_cooling_flow_m3_s=0.01"]
    assert main(argv) == 0
    html = (out / "index.html").read_text()
    # the air-system part: curves at 14.7 and 10.2 psi, model beside table, power and flow
    assert 'id="air-system"' in html and "plenum model: every nozzle force" in html
    part = html[html.index('id="air-system-table"') :]
    part = part[: part.index("</table>")]
    assert "14.7 psi" in part and "10.2 psi" in part
    assert 'alt="fan and system curves"' in html and "model and table" in html
    verdict = json.loads((out / "verdict.json").read_text())
    cool = [c for c in verdict["nominal"] if c["key"] == "cooling_flow"]
    assert len(cool) == 1 and cool[0]["ok"] and cool[0]["value"] > 0.01
    assert "at least 10 L/s" in html


@pytest.mark.slow  # moved to the slow tier: the everyday one stays within its budget
def test_sweep_with_the_plenum_model(tmp_path, capsys):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "{DICE_AIR.as_posix()}"\nruns = 2\nseed = 3\nblock_size = 2\n'
        'record = ["position"]\nrecord_every = 50\n\n[set]\n"simulation.duration_s" = 20.0\n'
        '"thrusters.model" = "plenum"\n"requirements.min_cooling_flow_m3_s" = 0.01\n\n[random]\n'
        '"cabin.pressure_psi" = {dist = "uniform", low = 10.2, high = 14.7}\n'
    )
    out = tmp_path / "s.zarr"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    import xarray as xr

    ds = xr.open_zarr(out)
    q = ds.min_cooling_flow_m3_s.values
    assert q.shape == (2,) and np.all(q > 0.01)

"""Reaction wheels in the closed loop (issue 17, phase B; docs/wheels.md).

The compiled closed-loop kernel flies the wheels: closed forms and invariants of the gyrostat in
the loop, the compiled run against an independent numpy oracle (the inertial-rate form of
``middeck.core.wheels``, RK4 by hand), momentum dumping as a pure torque, the dump time from the
allocation's pure-torque authority, and the command line (exit codes, run.nc, verify, report).
Runs are short (30 to 300 s at 0.1 s, a few at 0.01 s).
"""

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import middeck
from middeck import cli, params
from middeck.core import wheels as wh
from middeck.core.sources import all_off
from middeck.scenario.loader import load_scenario
from middeck.sim.run import simulate, summary_of

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dice-wheels.toml"

NO_NOISE = {
    "thrusters.noise.enabled": False,
    "sensor.position_noise_m": 0.0,
    "sensor.attitude_noise_rad": 0.0,
}

# The cabin held inertially and every environment source off except the free-flyer's own Euler
# term (omega x I omega): C is an inertial frame and the flyer is torque-free (as in
# test_closed_loop's torque-free precession).
TORQUE_FREE = {
    **all_off(),
    "host.attitude.mode": "inertial",
    "host.rotation": "ideal_hold",
    "disturbances.orbital_offset.enabled": True,
    "disturbances.flyer_gyroscopic.enabled": True,
    "orbit.mean_motion_rad_s": 1e-9,
}

# ... and no thrusters, no controller: only the wheels act, on the body's inside.
NO_THRUSTERS = {**TORQUE_FREE, "thrusters.enabled": False, "control.enabled": False}


def _momentum_C(s, ds):
    """Total angular momentum ``R_CD (I omega + h)`` [N m s] in C from a run's records (I with
    the rotors locked, omega the rate of D relative to the inertial C)."""
    p = params.wheel_params(s)
    inertia = s.freeflyer.inertia_matrix
    dcm_CD = Rotation.from_rotvec(ds.attitude.values).as_matrix()
    h_D = ds.angular_velocity.values @ inertia.T
    h_D = h_D + wh.wheel_momentum(p.axes_D, p.spin_inertia, ds.wheel_speed.values)
    return np.einsum("tij,tj->ti", dcm_CD, h_D)


# --------------------------------------------------------------------------- torque-free flyer
@pytest.fixture(scope="module")
def spin_up():
    """RWx spinning at 200 rad/s at release; the example's step on RWz, sine on RWx and chirp on
    RWy spin the others up and down through their friction: the body tumbles about all three
    axes and the x wheel's momentum is carried round (the gyroscopic coupling)."""
    s = load_scenario(
        EXAMPLE,
        {
            **NO_THRUSTERS,
            "wheels.management.form": "off",
            "simulation.duration_s": 30.0,
            "simulation.dt_s": 0.01,  # RWz's spin-up turns the body at 0.2 rad/s
            "wheels.units[0].initial_speed_rad_s": 200.0,
            "wheels.experiment.terms[0].start_s": 1.0,
            "wheels.experiment.terms[0].stop_s": 20.0,
            "wheels.experiment.terms[1].start_s": 0.0,
            "wheels.experiment.terms[1].stop_s": 25.0,
            "wheels.experiment.terms[2].start_s": 5.0,
            "wheels.experiment.terms[2].stop_s": 28.0,
        },
    )
    rec = ["attitude", "angular_velocity", "wheel_speed", "wheel_momentum", "position"]
    return s, simulate(s, record=rec)


def test_wheels_spun_up_in_a_torque_free_flyer_conserve_total_momentum(spin_up):
    # Closed form: no external torque, so H = I omega + h is constant in the inertial C. RK4 at
    # 0.01 s with body rates up to 0.21 rad/s keeps it to 7e-13 relative over 30 s (1e-12).
    s, ds = spin_up
    h_C = _momentum_C(s, ds)
    assert np.abs(h_C - h_C[0]).max() <= 1e-12 * np.abs(h_C[0]).max()
    # not trivial: the body turns, the wheels change speed, the momentum moves between them
    assert np.abs(ds.angular_velocity.values).max() > 0.1
    assert np.ptp(ds.wheel_speed.values, axis=0).min() > 10.0
    assert np.ptp(ds.wheel_momentum.values, axis=0).min() > 1e-4
    # the wheels add no force: the CM stays at home (no source acts on it)
    assert np.abs(ds.position.values).max() < 1e-12


def test_compiled_loop_matches_the_numpy_inertial_form(spin_up):
    # Kernel pinned to the numpy reference: the loop integrates the relative-rate form
    # (flyer_wheel_rhs); the oracle integrates the inertial form (wheels.body_derivatives) with
    # the numpy control period (wheels.wheel_control, every control period) and friction
    # (wheels.friction_torque), RK4 written out here.
    s, ds = spin_up
    p = params.wheel_params(s)
    inertia = s.freeflyer.inertia_matrix
    dt = s.simulation.dt_s
    ts = 1.0 / s.control.rate_hz
    ratio = round(ts / dt)
    omega = np.zeros(3)
    speed = p.initial_speed.copy()
    mstate = wh.initial_management_state()
    u = np.zeros(speed.size)

    def rates(om, sp):
        u_net = u + wh.friction_torque(sp, p.viscous, p.coulomb, p.smoothing)
        return wh.body_derivatives(inertia, p.axes_D, p.spin_inertia, om, sp, u_net, np.zeros(3))

    om_ref, sp_ref = [omega], [speed]
    for k in range(s.simulation.steps):
        if k % ratio == 0:
            u, _, _, mstate = wh.wheel_control(p, k, ts, np.zeros(3), speed, mstate)
        a1 = rates(omega, speed)
        a2 = rates(omega + 0.5 * dt * a1[0], speed + 0.5 * dt * a1[1])
        a3 = rates(omega + 0.5 * dt * a2[0], speed + 0.5 * dt * a2[1])
        a4 = rates(omega + dt * a3[0], speed + dt * a3[1])
        omega = omega + dt / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
        speed = speed + dt / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
        om_ref.append(omega)
        sp_ref.append(speed)
    om_ref, sp_ref = np.array(om_ref), np.array(sp_ref)
    assert_allclose(ds.angular_velocity.values, om_ref, rtol=0, atol=1e-12 * np.abs(om_ref).max())
    assert_allclose(ds.wheel_speed.values, sp_ref, rtol=0, atol=1e-12 * np.abs(sp_ref).max())
    assert_allclose(
        ds.wheel_momentum.values, wh.wheel_momentum(p.axes_D, p.spin_inertia, sp_ref), atol=1e-15
    )


def test_constant_wheel_torque_gives_the_linear_rate_ramp_in_the_loop():
    # Closed form (frictionless RWz, 0.4 mN m from 1 s to 20 s, body at rest about a principal
    # axis): omega_z = -u (t - t0) / (I_z - J) and Omega = u (t - t0) I_z / (J (I_z - J)), then
    # both constant. RK4 is exact on a ramp: 1e-12 relative.
    u, t0, t1 = 4e-4, 1.0, 20.0
    s = load_scenario(
        EXAMPLE,
        {
            **NO_THRUSTERS,
            "wheels.management.form": "off",
            "simulation.duration_s": 30.0,
            "wheels.units[2].coulomb_friction_Nm": 0.0,
            "wheels.units[2].viscous_friction_Nms": 0.0,
            "wheels.experiment.terms": [
                {"kind": "step", "wheel": "RWz", "amplitude_Nm": u, "start_s": t0, "stop_s": t1}
            ],
        },
    )
    ds = simulate(s, record=["angular_velocity", "wheel_speed", "wheel_torque"])
    t = ds.time.values
    iz = s.freeflyer.inertia_matrix[2, 2]
    j = s.wheels.units[2].spin_inertia_kg_m2
    tau = np.clip(t, t0, t1) - t0
    w = ds.angular_velocity.values
    assert_allclose(w[:, 2], -u * tau / (iz - j), rtol=0, atol=1e-12 * u * (t1 - t0) / (iz - j))
    omega_max = u * (t1 - t0) * iz / (j * (iz - j))
    assert_allclose(
        ds.wheel_speed.values[:, 2], u * tau * iz / (j * (iz - j)), atol=1e-12 * omega_max
    )
    assert np.abs(w[:, :2]).max() == 0.0 and np.abs(ds.wheel_speed.values[:, :2]).max() == 0.0
    on = (t >= t0) & (t < t1)
    held = ds.wheel_torque.values[:, 2]
    assert (held[on] == u).all() and (held[~on] == 0).all()


# --------------------------------------------------------------------------- dumping
def test_dumping_is_a_pure_torque_that_leaves_station_keeping_unchanged():
    # Invariant: the thrusters add the dumping torque with zero net force. A 0.2 mN m step on
    # RWz for 60 s stores 8.5 mN m s without dumping (12 less the bearings' friction; 56 % of
    # the wheel: never saturated, so the body feels the same experiment torque in both runs).
    # With noise off the two runs' positions differ only through the valves' lag behind the
    # torque change: measured 14 um under the worst-case environment, against a hold
    # requirement of 5 mm; the bound is 0.1 mm.
    over = {
        **NO_NOISE,
        "simulation.duration_s": 120.0,
        "wheels.experiment.terms[0].amplitude_Nm": 2e-4,
        "wheels.experiment.terms[0].stop_s": 80.0,
    }
    rec = ["position", "wheel_momentum", "dumping_torque"]
    on = simulate(load_scenario(EXAMPLE, over), record=rec)
    off = simulate(load_scenario(EXAMPLE, {**over, "wheels.management.form": "off"}), record=rec)
    assert np.abs(on.position.values - off.position.values).max() <= 1e-4  # [m]
    # dumping did work: it held RWz near its 5 mN m s threshold, well below the undumped peak
    h_on = np.abs(on.wheel_momentum.values[:, 2]).max()
    h_off = np.abs(off.wheel_momentum.values[:, 2]).max()
    assert h_off > 8e-3 and h_on < 0.7 * h_off and np.abs(off.dumping_torque.values).max() == 0
    assert np.abs(on.dumping_torque.values[:, 2]).max() > 2e-4
    assert summary_of(on)["rms_position_error_m"] <= 5e-3


def test_total_momentum_balance_with_the_thrusters_torque():
    # Invariant: with the environment off, the total momentum (body + wheels) changes only by
    # the thrusters' torque, H(t) - H(0) = int R_CD tau_thr dt, tau_thr = B[3:] thrust. RWz at
    # 400 rad/s (9.5 mN m s) is dumped to the release level; the recorded thrust is sampled at
    # t_k, so the trapezoid rule carries an O(dt^2) error: measured 2.8e-4 of the dumped
    # momentum at 0.1 s (7.7e-6 at 0.02 s); the bound is 1e-3.
    s = load_scenario(
        EXAMPLE,
        {
            **TORQUE_FREE,
            **NO_NOISE,
            "simulation.duration_s": 60.0,
            "wheels.units[2].initial_speed_rad_s": 400.0,
            "wheels.experiment.terms": [],
        },
    )
    rec = ["attitude", "angular_velocity", "wheel_speed", "wheel_momentum", "thrust", "position"]
    ds = simulate(s, record=rec)
    h_C = _momentum_C(s, ds)
    dcm_CD = Rotation.from_rotvec(ds.attitude.values).as_matrix()
    tau_C = np.einsum("tij,tj->ti", dcm_CD, ds.thrust.values @ params.allocation_map(s)[3:].T)
    dt = np.diff(ds.time.values)[:, None]
    impulse = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (tau_C[1:] + tau_C[:-1]) * dt, 0)])
    dh = h_C - h_C[0]
    assert np.abs(dh - impulse).max() <= 1e-3 * np.abs(dh).max()
    # the wheel's momentum went out through the thrusters, not into the body
    h0 = 400.0 * s.wheels.units[2].spin_inertia_kg_m2
    assert abs(dh[-1, 2] + h0) < s.wheels.management.release_Nms
    assert np.abs(ds.wheel_momentum.values[-1]).max() < s.wheels.management.release_Nms
    assert np.abs(ds.position.values).max() < 1e-4  # [m] station held


@pytest.mark.parametrize("fraction", [1.0, 0.5])
def test_time_to_dump_a_full_wheel_from_the_pure_torque_authority(fraction):
    # Reference: a full, frictionless RWz (J Omega_max = 15 mN m s) emptied by a stiff law
    # (K = 10 1/s: the cap decides until 0.25 mN m s is left) whose cap is `fraction` of the
    # allocation's pure-torque authority about z, 2.494 mN m (MODEL.md 14: 2.49e-3 N m). Closed
    # form t = h_max / (fraction tau_authority): 6.01 s and 12.03 s; measured 6.0 and 12.0 s,
    # the first record below the release level. Bound: one control period (0.1 s).
    s = load_scenario(
        EXAMPLE,
        {
            **all_off(),
            **NO_NOISE,
            "disturbances.flyer_gyroscopic.enabled": True,  # a body with wheels needs it
            "simulation.duration_s": 30.0,
            "wheels.experiment.terms": [],
            "wheels.units[2].initial_speed_rad_s": 628.3,
            "wheels.units[2].torque_limit_Nm": 5e-3,  # the motor can take the full authority
            "wheels.units[2].coulomb_friction_Nm": 0.0,
            "wheels.units[2].viscous_friction_Nms": 0.0,
            "wheels.management.gain_per_s": 10.0,
            "wheels.management.threshold_Nms": 1e-3,
            "wheels.management.release_Nms": 1e-4,
            "wheels.management.max_torque_fraction": fraction,
        },
    )
    authority = params.axis_authority(s)[5]
    assert authority == pytest.approx(2.49e-3, rel=2e-3)
    ds = simulate(s, record=["wheel_momentum", "dumping_torque", "position"])
    h = np.abs(ds.wheel_momentum.values[:, 2])
    h_max = s.wheels.units[2].spin_inertia_kg_m2 * s.wheels.units[2].speed_limit_rad_s
    assert h[0] == pytest.approx(h_max, rel=1e-12)
    t_dump = ds.time.values[np.argmax(h <= 1e-4)]
    closed = h_max / (fraction * authority)
    assert abs(t_dump - closed) <= 1.0 / s.control.rate_hz
    law = wh.dump_time_proportional(h_max, 1e-4, 10.0, fraction * authority)
    assert abs(t_dump - law) <= 1.0 / s.control.rate_hz
    # the dumping torque sat on its cap, exactly
    assert np.abs(ds.dumping_torque.values[:, 2]).max() == pytest.approx(fraction * authority)
    if fraction == 1.0:  # the summary's full-wheel dump time is the same closed form
        w = summary_of(ds)["wheels"]
        assert abs(w["full_dump_time_s"][2] - t_dump) <= 1.0 / s.control.rate_hz


def test_impulse_form_spreads_the_dump_under_its_on_fraction_cap():
    # Basilisk's impulse form (thrMomentumManagement + thrMomentumDumping) in the loop. A
    # frictionless RWz at 300 rad/s (h0 = 7.16 mN m s > the 5 mN m s threshold) asks at t = 0
    # for Delta H = -(h0 - release); it is delivered at the cap c = 0.5 tau_authority_z =
    # 1.247 mN m held over a control period T_c = 0.1 s, then off_periods = 1 at rest (on-fraction
    # 1/2). Closed form: n = ceil((h0 - release) / (c T_c)) = 38 firing periods, at
    # 0, 2, 4, ... T_c; |h| is below the threshold after m = floor((h0 - thr) / (c T_c)) + 1 = 18
    # firings, at t = (2 (m - 1) + 1) T_c = 3.5 s, and at the release level at
    # (2 (n - 1) + 1) T_c = 7.5 s. The wheel's relative momentum also moves by J Delta omega_z
    # as the body's rate wanders while the valves lag (measured: |Delta h| per period up to
    # c T_c + 3.2e-7 N m s, |h| within 3.6e-7 N m s of the release level after 7.5 s): state
    # tolerance 1e-6 N m s (0.8 % of c T_c).
    s = load_scenario(
        EXAMPLE,
        {
            **all_off(),
            **NO_NOISE,
            "disturbances.flyer_gyroscopic.enabled": True,  # a body with wheels needs it
            "simulation.duration_s": 12.0,
            "wheels.experiment.terms": [],
            "wheels.units[2].initial_speed_rad_s": 300.0,
            "wheels.units[2].torque_limit_Nm": 5e-3,  # the motor takes the whole cap
            "wheels.units[2].coulomb_friction_Nm": 0.0,
            "wheels.units[2].viscous_friction_Nms": 0.0,
            "wheels.management.form": "impulse",
            "wheels.management.off_periods": 1,
            "wheels.management.max_torque_fraction": 0.5,
        },
    )
    rec = ["position", "wheel_momentum", "dumping_torque"]
    ds = simulate(s, record=rec)
    m_ = s.wheels.management
    ts, off = 1.0 / s.control.rate_hz, m_.off_periods
    assert s.simulation.dt_s == ts  # one record per control period
    cap = m_.max_torque_fraction * params.axis_authority(s)[5]
    t, h = ds.time.values, ds.wheel_momentum.values[:, 2]
    tau = ds.dumping_torque.values
    h0, tol = h[0], 1e-6  # [N m s]
    assert h0 == pytest.approx(300.0 * s.wheels.units[2].spin_inertia_kg_m2, rel=1e-12)
    # the management torque: on its cap exactly when firing, zero at rest, never beyond
    n = int(np.ceil((h0 - m_.release_Nms) / (cap * ts)))
    fired = np.flatnonzero(tau[:, 2] != 0.0)
    assert_allclose(fired[:-1], np.arange(n - 1) * (1 + off))
    assert fired.size == n and fired[-1] == (n - 1) * (1 + off)
    assert np.abs(tau[:, :2]).max() == 0.0
    assert np.abs(tau[:, 2]).max() <= cap * (1 + 1e-12)
    assert_allclose(tau[fired[:-1], 2], -cap, rtol=1e-12)
    # the momentum the wheel gave up: per period at most c T_c, per (1 + off) periods at most
    # c T_c (the on-fraction cap: a mean rate c / (1 + off)), within the state tolerance
    dh = np.diff(h)
    assert np.abs(dh).max() <= cap * ts + tol
    w = 1 + off
    window = h[w:] - h[:-w]
    assert np.abs(window).max() <= cap * ts + tol
    assert_allclose(dh, tau[:-1, 2] * ts, rtol=0, atol=tol)
    # |h - h_target| below the threshold, and at the release level, when the closed form says
    k_thr = int(np.floor((h0 - m_.threshold_Nms) / (cap * ts))) + 1
    t_thr, t_done = ((k_thr - 1) * w + 1) * ts, ((n - 1) * w + 1) * ts
    assert t_thr == pytest.approx(3.5) and t_done == pytest.approx(7.5)
    assert t[np.argmax(np.abs(h) < m_.threshold_Nms)] == pytest.approx(t_thr, abs=1e-9)
    after = t >= t_done - 1e-9
    assert np.abs(np.abs(h[after]) - m_.release_Nms).max() <= tol
    last = h0 - m_.release_Nms - (n - 1) * cap * ts  # the last firing's remainder
    assert np.abs(h[t < t_done - 1e-9] - m_.release_Nms).min() >= last - tol
    # a pure torque: position as without dumping (noise off) within 0.1 mm (measured 20 um)
    ref = simulate(s.with_overrides({"wheels.management.form": "off"}), record=rec)
    assert np.abs(ds.position.values - ref.position.values).max() <= 1e-4  # [m]
    print(
        f"impulse: |dh|max/(c T_c) {np.abs(dh).max() / (cap * ts):.6f}, window "
        f"{np.abs(window).max() / (cap * ts):.6f}, |h - release| after {t_done} s "
        f"{np.abs(np.abs(h[after]) - m_.release_Nms).max():.3g}, dh vs tau "
        f"{np.abs(dh - tau[:-1, 2] * ts).max():.3g}, position "
        f"{np.abs(ds.position.values - ref.position.values).max():.3g} m"
    )


def test_attitude_control_mode_gives_the_attitude_torque_to_the_wheels():
    # Mode (b): the attitude channels command the wheels, u = -A^+ tau_att (A = A^+ = 1 for the
    # example's three orthogonal wheels), exactly while within the 1 mN m torque limit; the
    # thrusters hold position (the 5 mm requirement) and the wheels hold attitude.
    s = load_scenario(
        EXAMPLE,
        {
            "wheels.mode": "attitude_control",
            "simulation.duration_s": 60.0,
            "wheels.experiment.terms": [],
            "wheels.management.form": "off",
        },
    )
    ds = simulate(s, record=["wheel_torque", "torque_command", "attitude"])
    tau_att = ds.torque_command.values
    assert 1e-5 < np.abs(tau_att).max() < s.wheels.units[0].torque_limit_Nm
    assert_allclose(ds.wheel_torque.values, -tau_att, rtol=0, atol=1e-18)
    assert summary_of(ds)["rms_position_error_m"] <= 5e-3
    assert np.abs(ds.attitude.values).max() < 0.02  # [rad]


def test_chunked_run_is_the_unchunked_run():
    # the wheel speeds and the management state carry across time chunks (137 steps here)
    s = load_scenario(EXAMPLE, {"simulation.duration_s": 60.0})
    a = simulate(s, record=["wheel_speed", "dumping_torque", "position"])
    b = simulate(s, record=["wheel_speed", "dumping_torque", "position"], chunk_steps=137)
    for name in ("wheel_speed", "dumping_torque", "position"):
        assert np.array_equal(a[name].values, b[name].values)
    assert summary_of(a)["wheels"] == summary_of(b)["wheels"]


def test_batch_run_zero_is_the_run_alone_and_checks_the_wheels():
    from middeck.sim.requirements import batch_checks

    s = load_scenario(EXAMPLE, {"simulation.duration_s": 60.0})
    batch = simulate(s, runs=2, record=["wheel_speed"])
    one = simulate(s, record=["wheel_speed"])
    assert batch.wheel_speed.dims == ("run", "time", "wheel")
    assert np.array_equal(batch.wheel_speed.isel(run=0).values, one.wheel_speed.values)
    for name in ("wheel_peak_speed_fraction", "dumping_margin"):
        assert np.array_equal(batch[name].isel(run=0).values, one[name].values)
    met = batch_checks(batch, s)
    assert met["wheel speed within its limit"].all()
    assert met["dumping margin >= 1 on every axis"].all()


# --------------------------------------------------------------------------- command line
def _run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# One wheel given on the command line, on the preset itself (issue 17's "Done when"): 0.4 mN m
# on RWz for 120 s stores 48 mN m s, three times the wheel.
ONE_WHEEL = [
    "--set",
    "wheels.enabled=true",
    "--set",
    'wheels.units=[{name = "RWz", axis_D = [0.0, 0.0, 1.0], spin_inertia_kg_m2 = 2.387e-5, '
    "torque_limit_Nm = 1e-3, speed_limit_rad_s = 628.3, coulomb_friction_Nm = 5e-5}]",
    "--set",
    'wheels.experiment.terms=[{kind = "step", wheel = "RWz", amplitude_Nm = 4e-4, '
    "start_s = 20.0, stop_s = 140.0}]",
    "--set",
    "simulation.duration_s=200",
]


def test_preset_run_saturates_the_wheel_without_dumping_and_holds_with_it(capsys, tmp_path):
    base = ["run", "--preset", "dice-shuttle-1997", *ONE_WHEEL, "--strict"]
    code, out, err = _run(capsys, *base, "--out", tmp_path / "dump")
    assert code == 0, out + err
    s = json.loads((tmp_path / "dump" / "summary.json").read_text())
    assert s["status"] == "ok" and s["rms_position_error_m"] <= 5e-3
    assert s["wheels"]["peak_speed_fraction"][0] < 0.6 and s["wheels"]["dump_events"] >= 1
    assert "wheels            experiment: peak" in out
    off = [*base, "--set", "wheels.management.form=off"]
    code, out, err = _run(capsys, *off, "--out", tmp_path / "nodump")
    assert code == 1, out + err  # a requirement failed
    assert "FAIL: wheel speed within its limit" in out
    s = json.loads((tmp_path / "nodump" / "summary.json").read_text())
    assert s["wheels"]["peak_speed_fraction"][0] >= 1.0 and s["status"] == "ok"
    # at the limit the motor stops pushing: past it by at most u_max T_c / J (0.7 %)
    assert s["wheels"]["peak_speed_fraction"][0] <= 1.0 + 1e-3 * 0.1 / 2.387e-5 / 628.3


def test_example_run_writes_the_wheel_series_and_requirements(capsys, tmp_path):
    code, out, err = _run(capsys, "run", EXAMPLE, "--strict", "--out", tmp_path / "r")
    assert code == 0, out + err
    with xr.open_dataset(tmp_path / "r" / "run.nc") as ds:
        assert ds.wheel_speed.dims == ("time", "wheel") and ds.wheel_speed.attrs["units"] == "rad/s"
        assert list(ds.wheel.values) == ["RWx", "RWy", "RWz"]
        assert ds.wheel_torque.attrs["units"] == "N m"
        assert ds.wheel_momentum.dims == ("time", "axis")
        assert ds.wheel_momentum.attrs["units"] == "N m s"
        assert np.isfinite(ds.wheel_speed.values).all()
        keys = list(ds.requirement.values)
        for k in ("wheel_speed", "dumping_margin_x", "dumping_margin_z", "wheel_dump_time"):
            assert k in keys
        assert bool(ds.requirements_passed)
        peak = float(ds.wheel_peak_speed_fraction.sel(wheel="RWz"))
    assert 0.3 < peak < 0.6  # 44.8 % measured (docs/wheels.md)


@pytest.mark.parametrize(
    "setting, key",
    [
        ("wheels.units[0].torque_limit_Nm=-1", "wheels.units[0].torque_limit_Nm"),
        ("wheels.units[1].initial_speed_rad_s=700", "wheels.units[1].initial_speed_rad_s"),
        ('wheels.experiment.terms[0].wheel="RWq"', "wheels.experiment.terms[0].wheel"),
        ("wheels.management.gain_per_s=0", "wheels.management.gain_per_s"),
    ],
)
def test_bad_wheel_input_is_one_error_line_and_exit_2(capsys, tmp_path, setting, key):
    out_dir = tmp_path / "r"
    code, out, err = _run(capsys, "run", EXAMPLE, "--set", setting, "--out", out_dir)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {key}"), err
    assert "Traceback" not in err and not out_dir.exists()


def test_verify_of_the_example_includes_the_wheel_requirements(capsys, tmp_path):
    env = tmp_path / "env.toml"
    env.write_text(
        '[envelope]\nseeds = 1\nconfirm = 1\npopsize = 4\nmaxiter = 2\nstep = ""\n'
        '"orbit.altitude_km" = {low = 400.0, high = 450.0}\n'
    )
    argv = ["verify", EXAMPLE, "--envelope", env, "--workers", "1", "--quiet"]
    argv += ["--set", "simulation.duration_s=120", "--out", tmp_path / "v"]
    code, out, err = _run(capsys, *argv)
    assert code in (0, 1), err
    d = json.loads((tmp_path / "v" / "verify.json").read_text())
    keys = {r["key"]: r for r in d["requirements"]}
    for k in ("wheel_speed", "dumping_margin_x", "dumping_margin_y", "dumping_margin_z"):
        assert k in keys
    assert "wheel_dump_time" in keys
    assert 0.3 < keys["wheel_speed"]["value"] < 0.6
    assert "wheel speed within its limit" in out


@pytest.mark.slow
def test_report_has_the_wheel_section(tmp_path):
    s = load_scenario(EXAMPLE, {"simulation.duration_s": 60.0, "survey.duration_s": 30.0})
    html = Path(middeck.report(s, tmp_path / "rep", envelope=False)).read_text()
    assert '<section id="wheels">' in html and 'href="#wheels"' in html
    assert "Reaction wheels and momentum dumping" in html
    assert 'id="wheel-table"' in html and 'id="dumping-margin"' in html
    assert 'alt="reaction wheels over the hold"' in html
    assert "time to dump a full wheel" in html


def test_a_sweep_carries_the_wheel_requirements(tmp_path, capsys):
    """A sweep's store holds each run's wheel values, and its verdict fails the run whose wheel
    saturates (management off) and passes the one that dumps."""
    sweep = tmp_path / "wheels-sweep.toml"
    sweep.write_text(
        f"base = {json.dumps(str(EXAMPLE))}\nruns = 1\nblock_size = 1\n"
        '[set]\n"simulation.duration_s" = 80.0\n'
        '[grid]\n"wheels.management.form" = ["off", "proportional"]\n'
    )
    out = tmp_path / "w.zarr"
    code, _, err = _run(capsys, "sweep", sweep, "--out", out, "--quiet", "--workers", "1")
    assert code == 0, err
    ds = xr.open_zarr(out, consolidated=False)
    frac = ds.wheel_peak_speed_fraction.values
    assert frac[0] > 1.0 - 1e-9 and frac[1] < 0.9  # saturated (at the limit) / within it
    assert ds.dumping_margin.dims == ("run", "axis")
    assert not np.isnan(ds.dumping_margin.values).any()  # inf where no dumping is needed
    from middeck.sim.requirements import batch_checks

    met = batch_checks(ds, load_scenario(EXAMPLE))
    assert list(met["wheel speed within its limit"]) == [False, True]
    code, text, _ = _run(capsys, "sweep", "--summary", out)
    assert code == 0 and "wheel speed within its limit" in text


def test_wheels_in_a_turning_cabin_conserve_the_inertial_momentum():
    # Invariant in a cabin that turns: the host holds LVLH ideally at n = 3e-3 rad/s (C turns
    # about a fixed axis at omega_CI, constant in C), no thrusters, no torque on the flyer about
    # its CM. H_I = R_IC(t) R_CD (I (omega_DC + R_DC omega_CI) + h) is constant, R_IC(t) the
    # rotation by omega_CI t. Exercises the loop's host rate in the wheels' equations.
    n = 3e-3
    over = {
        **all_off(),
        "host.attitude.mode": "lvlh",
        "host.rotation": "ideal_hold",
        "disturbances.orbital_offset.enabled": True,
        "disturbances.host_rotation.enabled": True,
        "disturbances.flyer_gyroscopic.enabled": True,
        "orbit.mean_motion_rad_s": n,
        "thrusters.enabled": False,
        "control.enabled": False,
        "wheels.management.form": "off",
        "simulation.duration_s": 30.0,
        "simulation.dt_s": 0.01,
        "wheels.units[0].initial_speed_rad_s": 200.0,
        "wheels.experiment.terms[0].start_s": 1.0,
        "wheels.experiment.terms[0].stop_s": 20.0,
    }
    s = load_scenario(EXAMPLE, over)
    ds = simulate(s, record=["attitude", "angular_velocity", "wheel_speed"])
    w_CI_C = params.host_config(s).dcm_BO0 @ np.array([0.0, -n, 0.0])  # C is parallel to B
    p = params.wheel_params(s)
    dcm_CD = Rotation.from_rotvec(ds.attitude.values).as_matrix()
    w_DI_D = ds.angular_velocity.values + np.einsum("tji,j->ti", dcm_CD, w_CI_C)
    h_D = w_DI_D @ s.freeflyer.inertia_matrix.T
    h_D = h_D + wh.wheel_momentum(p.axes_D, p.spin_inertia, ds.wheel_speed.values)
    t = ds.time.values
    dcm_IC = Rotation.from_rotvec(np.outer(t, w_CI_C)).as_matrix()
    h_I = np.einsum("tij,tjk,tk->ti", dcm_IC, dcm_CD, h_D)
    # relative; measured 3.4e-13 (leaving omega_CI or R_IC out gives 2e-2 and 9e-2)
    assert np.abs(h_I - h_I[0]).max() <= 1e-11 * np.abs(h_I[0]).max()
    # not trivial: the body turns relative to C, and in C the momentum does not stay put
    h_C = np.einsum("tjk,tk->tj", dcm_CD, h_D)
    assert np.abs(ds.angular_velocity.values).max() > 0.05
    assert np.abs(h_C - h_C[0]).max() > 1e-3 * np.abs(h_C[0]).max()


# --------------------------------------------------------------------------- the dead band
def test_deadband_bound_is_the_zonotopes_extent_over_every_corner(rng):
    # sum_i |(B J)_ji| e_i is the largest (B J dx)_j over the box |dx_i| <= e_i: its extent
    # along j is reached at a corner, so a brute force over all 2^6 corners gives it exactly.
    from middeck.core.thruster import deadband_wrench_bound

    b = rng.normal(size=(6, 6))
    jac = np.array([np.diag(rng.uniform(0.1, 1.0, 6)), rng.normal(size=(6, 6))])
    e = rng.uniform(1e-4, 1e-3, 6)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T * e
    brute = np.max([np.abs(corners @ (b @ j).T).max(axis=0) for j in jac], axis=0)
    assert_allclose(deadband_wrench_bound(b, jac, e), brute, rtol=1e-12)


DUMP_ONLY = {
    **{k: v for k, v in all_off().items()},
    "disturbances.flyer_gyroscopic.enabled": True,
    "thrusters.noise.enabled": False,
    "wheels.units[2].initial_speed_rad_s": 500.0,
    "wheels.experiment.terms": [],
}


@pytest.mark.parametrize("form", ["proportional", "impulse"])
def test_dumping_arrives_with_a_stray_force_within_the_deadband_bound(form):
    # Dumping asks the thrusters for a pure torque; the valves stop anywhere within their servo's
    # dead band, e = deadband_v / servo_gain = 0.5 V / 1500 V/m = 0.33 mm, so a stray net force
    # arrives. With the environment and the noise off the position command is ~0, and the stray
    # force must stay within the dead band's bound plus the valves' lag share (the same run
    # without a dead band); without the dead band it nearly vanishes.
    base = load_scenario(EXAMPLE).with_overrides({**DUMP_ONLY, "wheels.management.form": form})
    got = {}
    for db in (0.5, 0.0):
        s = base.with_overrides({"thrusters.motor.deadband_v": db})
        got[db] = summary_of(simulate(s))["wheels"]
        assert got[db]["dump_periods"] > 10
    bound = np.array(got[0.5]["deadband_force_bound_N"])
    lag = np.array(got[0.0]["peak_stray_force_N"])
    stray = np.array(got[0.5]["peak_stray_force_N"])
    assert np.all(stray <= bound + lag + 1e-9)  # [N]
    assert got[0.0]["deadband_force_bound_N"] == [0.0] * 3
    if form == "proportional":  # the dead band's share is real: 0.30 mN against 0.036 mN
        assert stray.max() > 0.2e-3 and lag.max() < 0.2 * stray.max()
    else:  # the held torque steps: the valves' lag sets the peak (0.62 mN) with or without it
        assert stray.max() > 0.5e-3
    # closed form of the bound for the table model: one thruster along y at its largest slope
    s = base.with_overrides({"thrusters.motor.deadband_v": 0.5})
    curve = params.force_curve(s.thrusters.force_curve)
    x = np.linspace(0.0, curve.travel, 401)
    slope = np.abs(np.gradient(curve.net(x), x)).max()  # [N/m]
    b = params.allocation_map(s)
    e = 0.5 / s.control.servo_gain_v_per_m  # [m]
    assert_allclose(bound, np.abs(b[:3]) @ np.full(b.shape[1], slope * e), rtol=1e-12)


def test_the_dumping_margin_counts_the_torque_the_deadband_withholds():
    # margin = (authority - peak disturbance - withheld) / need: the dead band's torque bound
    # lowers it; without a dead band it is the pure-torque margin.
    s = load_scenario(EXAMPLE)
    peak = np.array([1.6e-4, 1.6e-4, 1.6e-4])  # [N m] MODEL.md 17's real peak torque
    with_db = params.wheel_budget(s, peak)
    without = params.wheel_budget(s.with_overrides({"thrusters.motor.deadband_v": 0.0}), peak)
    withheld = with_db["deadband_D"][3:]
    assert np.all(withheld > 0)
    need = with_db["need_D"]
    assert_allclose(with_db["margin_D"], (with_db["authority_D"] - peak - withheld) / need)
    assert_allclose(without["margin_D"], (without["authority_D"] - peak) / need)

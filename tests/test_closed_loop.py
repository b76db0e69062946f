"""The closed-loop 6-DOF simulation and what it must achieve (issue: stationkeeping)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import middeck
from middeck import params
from middeck.core.sources import all_off
from middeck.engine.flyer import allocate_records, drift_kernel
from middeck.engine.host import propagate_host
from middeck.sim.run import bang_bang_time, simulate, summary_of, without_pid
from middeck.sim.survey import SimulationFault

QUIET = all_off()


@pytest.fixture(scope="module")
def step_run():
    return simulate(middeck.preset("dice-shuttle-1997"), step="x=0.5")


@pytest.fixture(scope="module")
def hold_run():
    return simulate(middeck.preset("dice-shuttle-1997"))


def test_step_meets_the_requirement(step_run, dice):
    # 0.5 m along x: settled within 2 cm by 1.5 x the bang-bang limit, overshoot <= 5 %,
    # peak speed <= 0.21 m/s, in the worst-case environment (all fans, momentum jets, noise).
    s = summary_of(step_run)
    limit = bang_bang_time(0.5, 14.6e-3, 22.7)
    assert abs(limit - 56.0) < 0.5  # MODEL.md section 15
    assert s["settling_time_s"] is not None and s["settling_time_s"] <= 1.5 * limit
    assert s["overshoot_m"] <= 0.05 * 0.5
    assert s["peak_speed_m_s"] <= 0.21
    assert abs(step_run.position.sel(axis="x").values[-1] - 0.5) < 0.005


def test_hold_meets_the_requirement(hold_run):
    s = summary_of(hold_run)
    assert s["rms_position_error_m"] <= 0.005
    for name in ("position", "velocity", "attitude", "thrust", "force_total"):
        assert np.isfinite(hold_run[name].values).all()
    # noise is on: the thrusters really work and really jitter
    assert hold_run.thrust.std("time").max() > 1e-4


def test_run_dataset_layout(hold_run):
    ds = hold_run
    assert ds.thrust.dims == ("time", "thruster") and list(ds.thruster.values) == [
        "F1",
        "F2",
        "F3",
        "F4",
        "F5",
        "F6",
    ]
    assert ds.valve_position.attrs["units"] == "m" and ds.voltage.attrs["units"] == "V"
    for name in ("force_command", "torque_command", "force_air_jets", "torque_total"):
        assert ds[name].dims == ("time", "axis")
    s = summary_of(ds)
    for key in (
        "peak_speed_m_s",
        "rms_position_error_m",
        "max_position_error_m",
        "authority",
        "peak_disturbance",
        "margin",
        "runaway",
    ):
        assert key in s
    assert s["runaway"]["limit_J"] == 0.5 and s["runaway"]["ok"]
    assert set(s["runaway"]) >= {"max_net_force_N", "impact_speed_m_s", "impact_energy_J"}


def test_margin_is_authority_over_peak_disturbance(hold_run):
    s = summary_of(hold_run)
    for a, p, m in zip(
        s["authority"]["force_N"],
        s["peak_disturbance"]["force_N"],
        s["margin"]["force"],
        strict=True,
    ):
        assert_allclose(m, a / p, rtol=1e-12)
    # the jets push DICE along +x with most of the x authority: a real but thin margin
    assert 1.0 < s["margin"]["force"][0] < 3.0


def test_same_seed_is_bit_identical_and_seeds_differ(dice):
    s = dice.with_overrides({"simulation.duration_s": 30.0})
    a = simulate(s, seed=3)
    b = simulate(s, seed=3)
    c = simulate(s, seed=4)
    for name in ("position", "thrust", "attitude", "force_total"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert not np.array_equal(a.thrust.values, c.thrust.values)


def test_closed_loop_converges_with_the_step(dice):
    # Invariant: with the controller at a fixed 10 Hz, halving dt converges the trajectory. The
    # motor's friction dead band is a discontinuity that no step size resolves, so it is off here.
    s = dice.with_overrides(
        {
            **QUIET,
            "thrusters.noise.enabled": False,
            "simulation.duration_s": 60.0,
            "thrusters.motor.deadband_v": 0.0,
        }
    )
    finals = {}
    for dt in (0.1, 0.05, 0.025, 0.0125, 0.00625):
        ds = simulate(s, dt_s=dt, step="y=0.2")
        finals[dt] = np.concatenate([ds.position.values[-1], ds.velocity.values[-1] * 10])
    e = [np.linalg.norm(finals[d] - finals[0.00625]) for d in (0.1, 0.05, 0.025)]
    assert e[0] / e[1] > 2 and e[1] / e[2] > 2
    assert e[2] < 1e-6  # [m]


def test_open_loop_drift_matches_the_survey(dice):
    # control.enabled = false: the valves idle at neutral; without noise the drift is the survey's.
    s = dice.with_overrides(
        {
            "control.enabled": False,
            "thrusters.noise.enabled": False,
            "simulation.duration_s": 30.0,
            "survey.duration_s": 30.0,
            "survey.dt_s": 0.1,
            "simulation.jet_update": "stage",
        }
    )
    run = simulate(s)
    drift = middeck.survey(s)
    assert_allclose(run.position.values, drift.position.values, rtol=0, atol=1e-12)


def test_flyer_torque_free_precession_conserves_momentum_and_energy(dice):
    # Host held inertially (C is inertial): the free-flyer's Euler equations conserve its angular
    # momentum in C and its energy.
    s = dice.with_overrides(
        {
            **QUIET,
            "host.attitude.mode": "inertial",
            "host.rotation": "ideal_hold",
            "disturbances.orbital_offset.enabled": True,
            "disturbances.flyer_gyroscopic.enabled": True,  # the Euler term under test
            "orbit.mean_motion_rad_s": 1e-9,
        }
    )
    hs, _ = propagate_host(params.host_config(s), 2000, 0.05)
    p = params.flyer_params(s)
    state = np.zeros(13)
    state[9] = 1.0
    state[10:13] = [0.3, 0.05, -0.02]  # spin about a non-principal axis
    rec = allocate_records(2001)
    fault = np.array([0, 0, -1])
    drift_kernel(state, 0, 2000, 0.05, hs, p, 1, rec, fault, False, False)
    from middeck.core.rotations import dcm_from_quat

    w = rec.omega_DC_D
    i = p.inertia_D
    h_C = np.einsum("tji,tj->ti", dcm_from_quat(rec.quat_DC), w @ i)  # dcm_CD @ (I w)
    energy = 0.5 * np.einsum("ti,ij,tj->t", w, i, w)
    assert_allclose(h_C, np.broadcast_to(h_C[0], h_C.shape), atol=1e-9 * np.abs(h_C[0]).max())
    assert_allclose(energy, energy[0], rtol=1e-7)  # RK4 at 0.05 s over 100 s: drift ~1e-8
    assert np.ptp(w[:, 1]) > 0.01


def test_thesis_drive_is_slow_and_lightly_damped(dice):
    # MODEL.md section 15: without PID "barely stable"; with PID overshoot "just over 0.1 m" and
    # "over a minute" to reach 0.5 m. The thesis's one-axis test: no disturbances, no noise, no
    # friction dead band (see docs/control.md).
    base = dice.with_overrides(
        {
            **QUIET,
            "thrusters.noise.enabled": False,
            "thrusters.motor.deadband_v": 0.0,
            "control.drive": "thesis_voltage",
            "control.reference": "step",
            "simulation.duration_s": 600.0,
        }
    )
    with_pid = simulate(base, step="x=0.5")
    x = with_pid.position.sel(axis="x").values
    t_reach = with_pid.time.values[np.argmax(x >= 0.5)]
    assert 0.05 < x.max() - 0.5 < 0.2  # overshoot of 10-40 %
    assert t_reach > 50.0
    assert abs(x[-1] - 0.5) < 0.02
    bare = simulate(without_pid(base), step="x=0.5", on_fault="truncate")
    xb = bare.position.sel(axis="x").values
    # an oscillation that grows: not damped
    assert (
        "fault" in bare.attrs or np.abs(xb[-1000:] - 0.5).max() > np.abs(xb[1000:2000] - 0.5).max()
    )


def test_unstable_gain_stops_with_time_and_state(dice):
    s = dice.with_overrides(
        {
            "control.tuning.method": "manual",
            "control.position": {"kp": [1e4] * 3, "ki": [0.0] * 3, "kd": [0.0] * 3},
            "control.attitude": {"kp": [1e3] * 3, "ki": [0.0] * 3, "kd": [0.0] * 3},
        }
    )
    with pytest.raises(SimulationFault) as e:
        simulate(s)
    assert "stopped at t =" in str(e.value) and "position_m" in str(e.value)
    assert "left the cabin" in str(e.value) and "unstable" in str(e.value)
    assert 0 < e.value.time_s < 420


def test_numerical_blow_up_stops_with_time_and_state(dice):
    # A stiff cabin drag (a 10 g free-flyer in a 1 m/s draught) is beyond explicit RK4 at 0.1 s.
    s = dice.with_overrides(
        {
            "freeflyer.mass_kg": 0.01,
            "freeflyer.drag_area_m2": 5.0,
            "cabin.ventilation_C_m_s": [1.0, 0.0, 0.0],
            "control.enabled": False,
            "cabin.box_min_C_m": [-1e308] * 3,
            "cabin.box_max_C_m": [1e308] * 3,
        }
    )
    with pytest.raises(SimulationFault) as e:
        simulate(s)
    assert "non-finite" in str(e.value) and e.value.code == 1
    assert e.value.time_s < 10


def test_a_numerical_blow_up_exits_3_from_the_cli_and_writes_nothing(tmp_path, capsys):
    from middeck import cli

    out = tmp_path / "out"
    argv = ["run", "--preset", "dice-shuttle-1997", "--out", str(out), "--duration", "20"]
    for kv in (
        "freeflyer.mass_kg=0.01",
        "freeflyer.drag_area_m2=5.0",
        "cabin.ventilation_C_m_s=[1.0, 0.0, 0.0]",
        "control.enabled=false",
        "cabin.box_min_C_m=[-1e308, -1e308, -1e308]",
        "cabin.box_max_C_m=[1e308, 1e308, 1e308]",
    ):
        argv += ["--set", kv]
    assert cli.main(argv) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "non-finite" in err[0]
    assert not out.exists()


def test_sensor_latency_and_noise_degrade_the_hold(dice, hold_run):
    base = summary_of(hold_run)["rms_position_error_m"]
    # 0.5 mm of sensor noise raises the RMS error about 25-fold, robustly over seeds; at 2 mm
    # the loop is marginal and half of the seeds leave the cabin box
    noisy = summary_of(simulate(dice.with_overrides({"sensor.position_noise_m": 0.0005})))
    late = summary_of(simulate(dice.with_overrides({"sensor.latency_s": 0.2})))
    assert noisy["rms_position_error_m"] > base
    assert late["rms_position_error_m"] > base


def test_waypoints(dice):
    s = dice.with_overrides(
        {
            "control.waypoints": [
                {"time_s": 0.0, "position_C_m": [0.2, 0.0, 0.0]},
                {"time_s": 150.0, "position_C_m": [0.4, 0.0, 0.0]},
            ]
        }
    )
    ds = simulate(s)
    assert abs(ds.position.sel(axis="x").values[1400] - 0.2) < 0.005
    assert abs(ds.position.sel(axis="x").values[-1] - 0.4) < 0.005


def test_controller_rate_faster_than_dt_is_rejected(dice):
    with pytest.raises(middeck.ScenarioError, match="faster than the step"):
        dice.with_overrides({"control.rate_hz": 20.0})


def test_jet_extrapolation_matches_stage_evaluation(dice, hold_run):
    # The default extrapolates the jets from one evaluation per step (second order); evaluating
    # them at every RK4 stage gives the same summaries to well under 1 %.
    stage = summary_of(simulate(dice.with_overrides({"simulation.jet_update": "stage"})))
    step = summary_of(hold_run)
    assert abs(stage["rms_position_error_m"] / step["rms_position_error_m"] - 1) < 0.01
    for a, b in zip(stage["margin"]["force"], step["margin"]["force"], strict=True):
        assert abs(a / b - 1) < 1e-3

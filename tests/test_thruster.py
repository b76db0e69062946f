"""The air-thruster actuator chain (MODEL.md section 13)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import PchipInterpolator

import middeck
from middeck import params
from middeck.core import thruster as th
from middeck.core.constants import CM
from middeck.core.sources import all_off
from middeck.io.tables import force_table_from_csv
from middeck.sim.run import simulate

CURVE = th.ForceCurve.thesis()
QUIET = all_off()
NO_BOX = {"cabin.box_min_C_m": [-1e6, -1e6, -1e6], "cabin.box_max_C_m": [1e6, 1e6, 1e6]}


def test_full_on_force_reference():
    # MODEL.md section 13: +-9.31e-3 N full on ("0.0094 N"): (1.9 g - 0) * 1e-3 * 9.8 / 2.
    assert abs(CURVE.full_on - 9.31e-3) < 0.005e-3
    assert abs(CURVE.net(CURVE.travel) + 9.31e-3) < 0.005e-3


def test_zero_at_neutral_and_odd_symmetry():
    assert CURVE.net(0.025) == 0.0
    x = np.linspace(0, CURVE.travel, 101)
    assert_allclose(CURVE.net(x), -CURVE.net(CURVE.travel - x), atol=1e-18)


def test_slope_reference():
    # thesis 5.4.1: a single nozzle's slope is close to 0.002 N/cm; the net doubles it.
    x = np.linspace(0, CURVE.travel, 201)
    nozzle_slope = np.polyfit(x, CURVE.nozzle_forces(x)[0], 1)[0] * CM
    assert abs(nozzle_slope + 0.002) < 0.0003  # [N/cm]
    fit = CURVE.fit()
    assert abs(fit["slope_N_per_cm"] - 2 * nozzle_slope) < 1e-12


def test_pchip_passes_through_the_table_and_is_monotone():
    fa, _ = CURVE.nozzle_forces(np.asarray(th.TABLE_D10_CM) * CM)
    assert_allclose(fa, th.reading_to_newton(th.TABLE_D10_G), rtol=1e-13, atol=1e-18)
    x = np.linspace(0, CURVE.travel, 2001)
    assert np.all(np.diff(CURVE.nozzle_forces(x)[0]) <= 1e-18)
    assert np.all(np.diff(CURVE.net(x)) < 0)


def test_inverse_curve_round_trip():
    f = np.linspace(-0.99, 0.99, 51) * CURVE.full_on
    assert_allclose(CURVE.net(CURVE.inverse()(f)), f, atol=2e-7)  # [N], 0.02 % of full on


def test_compiled_pchip_matches_scipy():
    b, c = th.pchip_arrays(CURVE.pchip)
    x = np.linspace(-0.01, 0.06, 301)
    got = np.array([th.ppoly_eval(b, c, xi) for xi in x])
    assert_allclose(got, CURVE.pchip(np.clip(x, 0, CURVE.travel)), rtol=1e-14, atol=1e-18)


@pytest.mark.parametrize("which", ["curve", "inverse", "inverse_single", "random"])
def test_indexed_pchip_is_identical_to_bisection(which, rng):
    # The uniform-grid index only narrows the search: every value, at the breakpoints, between
    # them, at the ends and beyond, is bit-identical to ppoly_eval's bisection.
    if which == "random":  # strongly non-uniform breakpoints, as a user table may have
        x = np.cumsum(np.exp(rng.normal(0.0, 2.0, 300)))
        p = PchipInterpolator(x, np.sin(x / x[-1] * 9.0))
    else:
        p = {"curve": CURVE.pchip, "inverse": CURVE.inverse(), "inverse_single": None}[which]
        p = p if p is not None else CURVE.inverse_single()
    b, c = th.pchip_arrays(p)
    look = th.ppoly_lookup(b)
    span = b[-1] - b[0]
    xs = np.concatenate(
        [
            b,
            np.nextafter(b, -np.inf),
            np.nextafter(b, np.inf),
            rng.uniform(b[0] - 0.1 * span, b[-1] + 0.1 * span, 5000),
            b[0] + span * np.arange(look.size - 1) / (look.size - 1),  # the cell edges
        ]
    )
    for xi in xs:
        assert th.ppoly_eval_lookup(b, c, look, xi) == th.ppoly_eval(b, c, xi)
    if which == "curve":  # Table D.10 is uniform: one interval per cell
        assert look.size == b.size and np.array_equal(look[:-1], np.arange(b.size - 1))


def test_non_monotone_table_is_rejected():
    with pytest.raises(ValueError, match="fall strictly"):
        th.ForceCurve(np.array([0.0, 0.025, 0.05]), np.array([0.0, 1e-3, 0.0]))


def test_csv_table_and_fit(tmp_path):
    p = tmp_path / "table.csv"
    rows = "\n".join(f"{x},{g}" for x, g in zip(th.TABLE_D10_CM, th.TABLE_D10_G, strict=True))
    p.write_text("valve_position_cm,reading_g\n" + rows + "\n")
    curve = _read_force_csv(p)
    assert_allclose(curve.force_a_N, CURVE.force_a_N, rtol=1e-15)
    fit = curve.fit()
    assert abs(fit["full_on_N"] - 9.31e-3) < 5e-6 and fit["slope_N_per_cm"] < 0


def test_csv_table_in_a_scenario(tmp_path):
    p = tmp_path / "table.csv"
    p.write_text("valve_position_m,force_N\n0.0,0.012\n0.02,0.006\n0.04,0.0\n")
    s = tmp_path / "s.toml"
    s.write_text('extends = "dice-shuttle-1997"\n[thrusters.force_curve]\ncsv = "table.csv"\n')
    sc = middeck.load_scenario(s)
    assert sc.thrusters.force_curve.source == "CSV table.csv"
    assert abs(params.force_curve(sc.thrusters.force_curve).full_on - 0.012) < 1e-15
    assert middeck.load_scenario  # the dumped scenario is self-contained:
    (tmp_path / "copy.toml").write_text(sc.to_toml())
    assert middeck.load_scenario(tmp_path / "copy.toml") == sc


def test_motor_dead_band_and_saturation():
    v = np.array([-20.0, -12.0, -0.4, 0.0, 0.49, 0.5, 6.0, 30.0])
    w = th.motor_rate(v, 1.05, 12.0, 0.5)
    assert_allclose(w, [-12.6, -12.6, 0, 0, 0, 0.525, 6.3, 12.6], rtol=1e-15)


def test_valve_hard_stops_do_not_wind_up():
    assert th.valve_after(0.049, 0.01, 10.0, 0.05) == 0.05
    # after sitting on the stop, reversing moves it off at once
    assert th.valve_after(0.05, -0.01, 0.1, 0.05) == pytest.approx(0.049)
    assert th.valve_after(0.001, -0.01, 1.0, 0.05) == 0.0


def test_lag_weights_solve_the_lag_exactly_for_a_quadratic_target():
    # Closed form: tau f' = u - f with u = c0 + c1 t + c2 t^2, f(0) = f0.
    tau, dt = 0.05, 0.1
    c0, c1, c2, f0 = 0.3, -2.0, 5.0, 0.1
    w = th.lag_weights(dt, tau)

    def exact(t):
        # particular solution u_p = A + B t + C t^2 with C = c2, B = c1 - 2 tau c2,
        # A = c0 - tau B
        cc = c2
        bb = c1 - 2 * tau * cc
        aa = c0 - tau * bb
        return aa + bb * t + cc * t * t + (f0 - aa) * np.exp(-t / tau)

    u = lambda t: c0 + c1 * t + c2 * t * t  # noqa: E731
    f1 = w[0] * f0 + w[1] * u(0) + w[2] * u(dt / 2) + w[3] * u(dt)
    fm = w[4] * f0 + w[5] * u(0) + w[6] * u(dt / 2) + w[7] * u(dt)
    assert_allclose(f1, exact(dt), rtol=1e-12)
    assert_allclose(fm, exact(dt / 2), rtol=1e-12)


@pytest.mark.parametrize("tau", [0.0, 1e-9, 1e3])
def test_lag_limits(tau):
    # tau -> 0: the force follows the target; tau -> infinity: the force stays put.
    w = th.lag_weights(0.1, tau)
    f = w[0] * 1.0 + (w[1] + w[2] + w[3]) * 2.0
    assert_allclose(f, 2.0 if tau < 1 else 1.0, rtol=1e-4)


def test_plenum_gains_average_to_one():
    g = th.plenum_gains()
    assert g.shape == (12,) and abs(g.mean() - 1.0) < 1e-15
    assert_allclose(g[0], 0.9 / np.mean(th.TABLE_D7_G), rtol=1e-15)


def _idle_thrust(seed, **ov):
    s = middeck.preset("dice-shuttle-1997").with_overrides(
        {
            **QUIET,
            **NO_BOX,
            "control.enabled": False,
            "simulation.duration_s": 20000.0,
            "simulation.dt_s": 0.5,
            "control.rate_hz": 2.0,
            **ov,
        }
    )
    return simulate(s, seed=seed).thrust.values


def test_noise_statistics_recovered_from_a_long_seeded_run():
    # Reference: MODEL.md 13: 10 % of each nozzle's force, correlation time 1/(2 pi 0.06 Hz).
    thrust = _idle_thrust(7, **{"thrusters.noise.jitter_n": 0.0})
    f0 = CURVE.nozzle_forces(0.025)[0]  # both nozzles at neutral
    expected_std = 0.10 * f0 * np.sqrt(2.0)
    std = thrust.std(axis=0)
    assert_allclose(std, expected_std, rtol=0.06)  # 6 %: ~700 correlation times per thruster
    x = thrust - thrust.mean(axis=0)
    lag = int(round(2.65 / 0.5))
    rho = np.mean(x[lag:] * x[:-lag]) / np.mean(x * x)
    assert abs(rho - np.exp(-lag * 0.5 / 2.6526)) < 0.05
    tau_est = -lag * 0.5 / np.log(rho)
    assert abs(tau_est - 1 / (2 * np.pi * 0.06)) < 0.4  # [s]


def test_white_jitter_statistics():
    thrust = _idle_thrust(8, **{"thrusters.noise.fraction": 0.0})
    assert_allclose(thrust.std(axis=0), 2e-4 * np.sqrt(2.0), rtol=0.03)
    x = thrust - thrust.mean(axis=0)
    assert abs(np.mean(x[1:] * x[:-1]) / np.mean(x * x)) < 0.03  # uncorrelated step to step


def test_cabin_pressure_scales_the_thrust():
    lo = middeck.preset("dice-shuttle-1997", {"cabin.pressure_psi": 10.2})
    from middeck import params

    f_lo, f_hi = params.thruster_bounds(lo)
    assert_allclose(f_hi, 9.31e-3 * 10.2 / 14.7, rtol=1e-3)
    assert_allclose(f_lo, -f_hi, rtol=0)  # T-nozzles push both ways


def _read_force_csv(path):
    """A ForceCurve from a CSV file (the table read as arrays by middeck.io.tables)."""
    with open(path, newline="", encoding="utf-8") as f:
        return th.ForceCurve(*force_table_from_csv(f))

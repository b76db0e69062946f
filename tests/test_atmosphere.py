"""Thesis density model and NRLMSIS (MODEL.md section 5)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import middeck
from middeck.core import atmosphere as atm


@pytest.mark.parametrize(
    "altitude_km, rho_night",
    [(200.0, 7.8e-10), (300.0, 2.6e-11), (400.0, 1.05e-12), (450.0, 2.2e-13)],
)
def test_density_reference_table(altitude_km, rho_night):
    # MODEL.md section 5 check values, given to two significant figures: rtol 3 %.
    assert_allclose(atm.heald_density(altitude_km), rho_night, rtol=0.03)


def test_nominal_temperature_reference():
    assert abs(atm.heald_nominal_temperature(200.0) - 850.0) < 0.5  # [K]


def test_density_closed_form_at_200km():
    # rho = 2.5e-8 exp(-(35 + 110/81)/850 * 81) evaluated by hand.
    t_nom = 110 * np.log(8100.0) - 140
    expected = 2.5e-8 * np.exp(-(9.8 / 0.28 + 110.0 / 81.0) / t_nom * 81.0)
    assert_allclose(atm.heald_density(200.0), expected, rtol=1e-14)


def test_diurnal_on_density_is_a_plain_factor():
    base = atm.heald_density(300.0)
    assert_allclose(atm.heald_density(300.0, 1.2, "density"), 1.2 * base, rtol=1e-14)


def test_diurnal_on_temperature_raises_density_by_day():
    night = atm.heald_density(300.0, 1.037)
    day = atm.heald_density(300.0, 1.266)
    assert day > night


def test_diurnal_does_not_compound():
    # The thesis code multiplies T in its time loop; here repeated evaluation is identical.
    h = np.full(100, 13.5)
    rho = atm.heald_density(250.0, atm.diurnal_factor(h, interpolation="stepped"))
    assert np.all(rho == rho[0])


def test_stepped_diurnal_follows_the_table():
    h = np.arange(24) + 0.5
    assert_allclose(atm.diurnal_factor(h, interpolation="stepped"), atm.DIURNAL_TABLE_30DEG)
    assert atm.diurnal_factor(23.999, interpolation="stepped") == 1.087
    assert atm.diurnal_factor(24.0, interpolation="stepped") == 1.068


def test_smooth_diurnal_interpolates_and_is_periodic():
    h = np.arange(24.0)
    assert_allclose(atm.diurnal_factor(h), atm.DIURNAL_TABLE_30DEG, rtol=1e-12)
    assert_allclose(atm.diurnal_factor(-1e-9), atm.diurnal_factor(24 - 1e-9), rtol=1e-12)
    # continuity: no step larger than the table's own hour-to-hour change
    fine = np.linspace(0, 24, 24001)
    assert np.max(np.abs(np.diff(atm.diurnal_factor(fine)))) < 1e-4


def test_density_decreases_with_altitude():
    a = np.linspace(125.0, 1000.0, 500)
    assert np.all(np.diff(atm.heald_density(a)) < 0)


def test_density_broadcasts():
    a = np.array([[200.0], [300.0]])
    f = np.array([1.0, 1.1, 1.2])
    assert atm.heald_density(a, f).shape == (2, 3)
    assert np.ndim(atm.heald_density(200.0)) == 0


def test_nrlmsis_density_is_plausible_and_needs_no_download(monkeypatch):
    import pymsis.utils

    def refuse(*args, **kwargs):
        raise AssertionError("NRLMSIS tried to fetch space weather")

    monkeypatch.setattr(pymsis.utils, "download_f107_ap", refuse)
    monkeypatch.setattr(pymsis.utils, "get_f107_ap", refuse)
    t = np.array([0.0, 3600.0])
    rho_noon = atm.nrlmsis_density("2000-03-20T12:00", t[:1], 0.0, 14.0, 400.0, 150, 150, 15)
    rho_night = atm.nrlmsis_density("2000-03-20T12:00", t[:1], 0.0, 3.0, 400.0, 150, 150, 15)
    # NRLMSIS at 400 km for F10.7 = 150 is a few 1e-12 kg/m^3, higher by day than by night.
    assert 5e-13 < rho_night[0] < rho_noon[0] < 2e-11
    low = atm.nrlmsis_density("2000-03-20T12:00", t, 0.0, 14.0, 200.0, 150, 150, 15)
    assert np.all(low > 30 * rho_noon[0])


def test_nrlmsis_grid_interpolation_is_within_msis_noise_and_chunk_free():
    # The 10 s grid with 4-point Lagrange interpolation in log density against NRLMSIS at every
    # half-step: within NRLMSIS's own step-to-step numerical noise (about 4e-5 relative, from
    # its single-precision internals), and exact on the grid points.
    from middeck import params
    from middeck.engine.host import environment, propagate_host

    s = middeck.preset("iss-freeflyer")
    t = np.arange(0, 8401) * 0.05
    full = environment(
        params.host_config(s.with_overrides({"disturbances.atmosphere.nrlmsis_sample_s": 0.0})), t
    )[0]
    cfg = params.host_config(s)
    grid = environment(cfg, t)[0]
    assert np.max(np.abs(grid / full - 1.0)) < 1e-4
    on_grid = t % 10.0 == 0.0
    assert np.max(np.abs(grid[on_grid] / full[on_grid] - 1.0)) < 1e-12
    # chunked propagation sees exactly the same density
    whole, _ = propagate_host(cfg, 400, 0.1)
    first, state = propagate_host(cfg, 150, 0.1)
    second, _ = propagate_host(cfg, 250, 0.1, start_step=150, state=state)
    np.testing.assert_array_equal(
        np.concatenate([first.density[:-1], second.density]), whole.density
    )

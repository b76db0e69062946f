"""Cabin air jets and the offset-disc intercept (MODEL.md section 11)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import integrate
from scipy.special import erf, erfc

from middeck.core import airjets as aj
from middeck.core.constants import INCH_THESIS

R_DICE = 0.1515


def test_momentum_flux_reference():
    # MODEL.md section 11: J0 = rho (pi D^2 / 4) v_d^2 = 9.42e-3 N for the thesis fan.
    assert_allclose(aj.momentum_flux(1.2, 0.05, 2.0), 9.42e-3, rtol=1e-3)  # 3 figures given


def test_heald_single_forward_fan_reference():
    # MODEL.md section 11: 1.2 * 1.963e-3 * 0.545^2 = 7.0e-4 N at a = 3.3, 24 thesis inches away.
    vc = aj.centreline_speed(24 * INCH_THESIS, 0.05, 2.0, 3.3)
    assert abs(vc - 0.545) < 1e-3  # [m/s]
    force = aj.momentum_flux(1.2, 0.05, vc)
    assert abs(force - 7.0e-4) < 0.05e-4  # [N]
    assert abs(0.87 * force - 6.1e-4) < 0.05e-4  # 'about 0.0006 N' with the 0.87 weight


def test_heald_gain_table_is_erf_at_bin_edges():
    # MODEL.md: the thesis gains are erf(U / sqrt 2) at the upper edge of each bin (2 decimals).
    edges = aj.HEALD_GAIN_EDGES
    assert_allclose(aj.HEALD_GAINS[:-1], erf(edges / np.sqrt(2)), atol=6e-3)
    assert aj.heald_gain(0.05) == 0.08 and aj.heald_gain(1.2) == 0.87 and aj.heald_gain(2.0) == 1.0
    # stepped gains round up: never below the smooth weight
    u = np.linspace(0, 3, 3001)
    assert np.all(aj.heald_gain(u) >= aj.heald_gain(u, stepped=False) - 6e-3)


def test_centreline_speed_closed_form():
    assert aj.centreline_speed(0.2, 0.05, 2.0, 10.0) == 2.0  # inside the core a D = 0.5 m
    assert_allclose(aj.centreline_speed(1.0, 0.05, 2.0, 10.0), 2.0 * 0.5 / 1.0, rtol=1e-15)


def test_momentum_is_conserved_along_the_jet():
    # Invariant: int rho u^2 dA over any cross-section equals J0 in the momentum model.
    rho, d, vd, a = 1.2, 0.05, 2.0, 6.0
    j0 = aj.momentum_flux(rho, d, vd)
    for y in (0.05, 0.3, 1.0, 3.0):
        s = aj.velocity_sigma(y, d, a)
        vc = vd * min(1.0, a * d / y)
        flux, _ = integrate.quad(
            lambda r, vc=vc, s=s: rho * (vc * np.exp(-r * r / (2 * s * s))) ** 2 * 2 * np.pi * r,
            0,
            20 * s,
        )
        assert_allclose(flux, j0, rtol=1e-10)


def test_intercept_centred_disc_closed_form():
    s = np.array([0.01, 0.05, 0.2])
    assert_allclose(
        aj.intercept_fraction(0.0, R_DICE, s), 1 - np.exp(-(R_DICE**2) / (2 * s**2)), rtol=1e-12
    )


def test_intercept_fraction_limits_and_bounds():
    d = np.linspace(0, 1, 201)
    f = aj.intercept_fraction(d, R_DICE, 0.03)
    assert np.all((f >= 0) & (f <= 1))
    assert np.all(np.diff(f) <= 1e-15)  # farther from the axis, less flux
    # a disc much wider than the jet catches all of it
    assert_allclose(aj.intercept_fraction(0.1, 50.0, 0.03), 1.0, atol=1e-15)


def _quad_moment(d, r, s):
    # direct 2-D integration in polar coordinates about the disc centre
    def phi(rr, th):
        x = rr * np.cos(th) - d
        y = rr * np.sin(th)
        return np.exp(-(x * x + y * y) / (2 * s * s)) / (2 * np.pi * s * s) * rr

    f, _ = integrate.dblquad(phi, 0, 2 * np.pi, 0, r, epsabs=1e-13, epsrel=1e-12)
    m, _ = integrate.dblquad(
        lambda rr, th: phi(rr, th) * rr * np.cos(th), 0, 2 * np.pi, 0, r, epsabs=1e-14, epsrel=1e-12
    )
    return f, m


@pytest.mark.parametrize("d, s", [(0.05, 0.04), (0.1515, 0.0216), (0.2, 0.05), (0.3, 0.2)])
def test_intercept_moment_against_direct_integration(d, s):
    f, m = _quad_moment(d, R_DICE, s)
    assert_allclose(aj.intercept_fraction(d, R_DICE, s), f, rtol=1e-8, atol=1e-12)
    assert_allclose(aj.intercept_moment(d, R_DICE, s), m, rtol=1e-7, atol=1e-12)


def test_kernel_matches_scipy_noncentral_chi2():
    # The engine's ring quadrature against scipy.stats.ncx2 and the closed-form moment.
    worst_f = worst_m = 0.0
    for d in np.linspace(0.0, 0.5, 101):
        for s in (0.003, 0.0216, 0.05, 0.1, 0.3):
            f, m = aj.disc_intercept_kernel(d, R_DICE, s)
            worst_f = max(worst_f, abs(f - aj.intercept_fraction(d, R_DICE, s)))
            worst_m = max(worst_m, abs(m - aj.intercept_moment(d, R_DICE, s)))
    assert worst_f < 1e-11
    assert worst_m < 1e-12  # [m]


def test_half_covered_jet_centroid_sits_inside_the_edge():
    # Disc edge on the jet axis, jet narrow: half the flux, centroid ~0.8 sigma inside the edge.
    s = 0.002
    f = aj.intercept_fraction(R_DICE, R_DICE, s)
    c = aj.intercept_moment(R_DICE, R_DICE, s) / f
    assert abs(f - 0.5) < 0.01
    assert abs((R_DICE - c) - np.sqrt(2 / np.pi) * s) < 0.02 * s


def _one_jet(y=0.6):
    return aj.Jets(
        origin_C=[[-y, 0.0, 0.0]], axis_C=[[1.0, 0.0, 0.0]], diameter=[0.05], exit_speed=[2.0]
    )


def test_whole_jet_on_the_disc_gives_J0_and_no_torque():
    f, t = aj.jet_wrench_C([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], _one_jet(), 1.2, R_DICE, 10.0)
    # R / sigma_m = 7.1 here, so 1 - f = exp(-25) = 1e-11
    assert_allclose(f, [aj.momentum_flux(1.2, 0.05, 2.0), 0, 0], rtol=1e-10)
    assert_allclose(t, 0.0, atol=1e-18)


def test_offset_jet_torque_sign_and_arm():
    # Jet hitting above the CM (+z) and pushing +x: torque about +y; arm shorter than the offset.
    pos = [0.0, 0.0, -0.1]
    f, t = aj.jet_wrench_C(pos, pos, _one_jet(), 1.2, R_DICE, 10.0)
    assert t[1] > 0 and abs(t[0]) < 1e-18 and abs(t[2]) < 1e-18
    arm = t[1] / f[0]
    assert 0 < arm < 0.1
    fh, th = aj.jet_wrench_C(pos, pos, _one_jet(), 1.2, R_DICE, 10.0, model="heald1997")
    assert_allclose(th[1] / fh[0], 0.1, rtol=1e-12)  # thesis arm: the jet-axis offset


def test_no_force_behind_the_nozzle():
    f, t = aj.jet_wrench_C([-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], _one_jet(), 1.2, R_DICE, 10.0)
    assert np.all(f == 0) and np.all(t == 0)


def test_momentum_model_exceeds_heald_model():
    # MODEL.md section 11: the momentum model gives up to 9.4e-3 N where the thesis gives ~6e-4.
    fm, _ = aj.jet_wrench_C([0, 0, 0], [0, 0, 0], _one_jet(0.606), 1.2, R_DICE, 3.3)
    fh, _ = aj.jet_wrench_C([0, 0, 0], [0, 0, 0], _one_jet(0.606), 1.2, R_DICE, 3.3, "heald1997")
    assert fm[0] > 10 * fh[0]


def test_jet_wrench_broadcasts_over_run_and_time():
    pos = np.zeros((4, 5, 3))
    f, t = aj.jet_wrench_C(pos, pos, _one_jet(), np.full((4, 5), 1.2), R_DICE, 10.0)
    assert f.shape == (4, 5, 3) and t.shape == (4, 5, 3)
    f1, _ = aj.jet_wrench_C(np.zeros(3), np.zeros(3), _one_jet(), 1.2, R_DICE, 10.0)
    assert f1.shape == (3,)


# --- the tabulated intercept (accuracy = "fast") ----------------------------------------------
def _table_eval(d, r, s):
    table = aj.intercept_table().ravel()
    out = np.array(
        [aj.tabulated_intercept_kernel(a, b, c, table) for a, b, c in zip(d, r, s, strict=True)]
    )
    return out[:, 0], out[:, 1]


def _dense_sample(n, rng):
    # rim distance w = (d - R)/sigma over and beyond the table; disc sizes R/sigma from 1e-3 to
    # 1e4 (log-uniform) and, densely, the 0..12 band where f changes most; physical d >= 0
    w = rng.uniform(-10.0, 8.0, n)
    v = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n))
    v[: n // 3] = rng.uniform(0.0, 12.0, n // 3)
    u = np.maximum(w + v, 0.0)
    sigma = np.exp(rng.uniform(np.log(1e-3), np.log(1.0), n))  # [m]
    return u * sigma, v * sigma, sigma


def test_intercept_table_matches_scipy_on_a_dense_sample(rng):
    # The table against scipy.stats.ncx2 and the closed-form moment: 1e-9 of the jet's flux in
    # f, 1e-9 (d + R) in m1, over the whole domain (the stated accuracy of the fast path).
    d, r, s = _dense_sample(60_000, rng)
    f, m1 = _table_eval(d, r, s)
    err_f = np.abs(f - aj.intercept_fraction(d, r, s))
    err_m = np.abs(m1 - aj.intercept_moment(d, r, s)) / (d + r)
    assert err_f.max() < aj.INTERCEPT_TABLE_ERROR
    assert err_m.max() < aj.INTERCEPT_TABLE_ERROR
    assert err_f.max() > 1e-14  # it is an approximation, not the quadrature in disguise


def test_intercept_table_against_the_ring_quadrature(rng):
    # An oracle that shares nothing with the table's construction: the exact kernel's quadrature.
    d, r, s = _dense_sample(20_000, rng)
    f, m1 = _table_eval(d, r, s)
    exact = np.array([aj.disc_intercept_kernel(a, b, c) for a, b, c in zip(d, r, s, strict=True)])
    assert np.abs(f - exact[:, 0]).max() < aj.INTERCEPT_TABLE_ERROR
    assert (np.abs(m1 - exact[:, 1]) / (d + r)).max() < aj.INTERCEPT_TABLE_ERROR


def test_intercept_table_centred_disc_closed_form():
    v = np.linspace(0.0, 40.0, 2001)
    f, m1 = _table_eval(np.zeros_like(v), v * 0.02, np.full_like(v, 0.02))
    assert_allclose(f, -np.expm1(-0.5 * v**2), rtol=0, atol=aj.INTERCEPT_TABLE_ERROR)
    assert np.all(np.abs(m1) <= aj.INTERCEPT_TABLE_ERROR * v * 0.02)  # [m]: centroid at the centre


def test_intercept_table_limits_and_skip_bound():
    sigma = 0.02
    r = np.array([0.001, 0.05, 0.1515, 3.0])  # [m]
    # beyond INTERCEPT_W_SKIP the jet is skipped: zero, and the truth is below Q(6.5) = 4.0e-11
    d = r + (aj.INTERCEPT_W_SKIP + 1e-9) * sigma
    f, m1 = _table_eval(d, r, np.full(4, sigma))
    assert np.all(f == 0.0) and np.all(m1 == 0.0)
    truth = aj.intercept_fraction(d, r, sigma)
    assert np.all(truth < 0.5 * erfc(6.5 / np.sqrt(2)) * (1 + 1e-6))
    assert np.all(np.abs(aj.intercept_moment(d, r, sigma)) <= r * truth)
    # deep inside the rim: f = 1, m1 = d; the truth is within exp(-32) = 1.3e-14 of that
    sigma = 0.01
    r = np.array([0.1515, 0.5, 3.0])  # [m], wider than 8 sigma
    d = r + (aj.INTERCEPT_W_INSIDE - 1e-9) * sigma
    f, m1 = _table_eval(d, r, np.full(3, sigma))
    assert np.all(f == 1.0) and np.all(m1 == d)
    for a, b in zip(d, r, strict=True):
        f_q, m_q = aj.disc_intercept_kernel(a, b, sigma)  # ncx2 is good to ~1e-13 only here
        assert 1.0 - f_q < np.exp(-32.0) + 1e-15 and abs(m_q - a) < 1e-13 * (a + b)


def test_intercept_table_is_continuous_across_panels():
    # Invariant: Chebyshev-Lobatto panels interpolate the same values on their common edges, so
    # the table has no steps (a step would upset the convergence of the integrator). Panels on
    # first-kind Chebyshev points would step by up to 5e-11 here.
    sigma = 1.0
    eps = 1e-13  # [sigma]: the slope alone moves f by < 1e-13
    for w_edge in np.arange(aj.INTERCEPT_W_INSIDE + 0.5, aj.INTERCEPT_W_SKIP, 0.5):
        for v in (0.01, 0.7, 3.0, 11.0, 300.0):
            d = np.array([v + w_edge - eps, v + w_edge + eps])
            if d[0] < 0:
                continue  # the edge lies on the other side of the axis: not a physical offset
            f, m1 = _table_eval(d, np.full(2, v), np.full(2, sigma))
            assert abs(f[1] - f[0]) < 1e-12 and abs(m1[1] - m1[0]) < 1e-12 * (1 + v)
    for s_edge in np.arange(1, 40) / 40.0:
        v = 6.0 * s_edge / (1.0 - s_edge)
        for w in (-3.3, -0.2, 0.4, 2.9):
            vv = np.array([v * (1 - 1e-13), v * (1 + 1e-13)])
            f, _ = _table_eval(np.maximum(vv + w, 0), vv, np.ones(2))
            assert abs(f[1] - f[0]) < 1e-12


def test_intercept_table_is_built_once_and_read_only():
    a = aj.intercept_table()
    assert a is aj.intercept_table() and not a.flags.writeable
    assert a.shape[-1] == 2 and np.all(np.isfinite(a))


def test_fast_jet_kernel_within_the_stated_bound_of_numpy(dice, rng):
    # The engine's fast jets against the numpy jet model (scipy ncx2) for DICE near home with
    # all 15 fans: every jet within 1e-9 of its flux, so the sum within 1e-9 of the total flux.
    from middeck import params
    from middeck.core.rotations import dcm_from_quat
    from middeck.engine.flyer import jets_at

    s = dice.with_overrides({"freeflyer.cm_offset_D_m": [0.01, -0.02, 0.005]})
    p = params.flyer_params(s)
    assert p.jet_fast
    jets = aj.Jets(p.jet_origin_C, p.jet_axis_C, p.jet_core / p.jet_a, np.full(len(p.jet_a), 2.0))
    total = float(np.sum(p.jet_flux))
    for _ in range(50):
        r = rng.normal(size=3) * 0.1
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        f, t = jets_at(tuple(r), tuple(q), p)
        center = r - dcm_from_quat(q).T @ p.cm_offset_D
        f_ref, t_ref = aj.jet_wrench_C(center, r, jets, p.air_density, p.radius, p.jet_a[0])
        reach = np.max(np.linalg.norm(p.jet_origin_C - center, axis=-1)) + p.radius  # [m]
        assert np.all(np.abs(np.array(f) - f_ref) <= aj.INTERCEPT_TABLE_ERROR * total)
        assert np.all(np.abs(np.array(t) - t_ref) <= 2 * aj.INTERCEPT_TABLE_ERROR * total * reach)

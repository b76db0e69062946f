"""Thruster geometry and allocation under saturation (MODEL.md section 14)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from middeck.core import allocation as al

POS, DIRS, NAMES = al.thesis_geometry()
B = al.wrench_matrix(POS, DIRS)
FMAX = np.full(6, 9.31e-3)


def test_thesis_map_reference():
    # MODEL.md section 14: the distribution equations with tangential horizontal thrusters.
    expected = np.array(
        [
            [0.0, -0.786, 0.786, 0.0, 0.0, 0.0],
            [1.0, -0.618, -0.618, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0, 0.0, 0.084, -0.084],
            [0.0, 0.0, 0.0, -0.095, 0.066, 0.066],
            [0.095, 0.1068, 0.1068, 0.0, 0.0, 0.0],
        ]
    )
    assert_allclose(B, expected, atol=6e-4)


def test_authority_reference():
    # MODEL.md section 14: about 14.6 mN along x; all of the thesis's axes by linear programming.
    auth = al.authority(B, FMAX)
    assert abs(auth[0] - 14.6e-3) < 0.05e-3
    # closed form for a square map: s_max = f_max / max|B^-1 e_k|
    closed = 9.31e-3 / np.max(np.abs(np.linalg.inv(B)), axis=0)
    assert_allclose(auth, closed, rtol=1e-7)


def test_round_trip_when_nothing_saturates(rng):
    for _ in range(15):  # 15 random wrenches (50 took 17 s: the bounded least squares)
        f = rng.uniform(-1, 1, 6) * 0.5 * FMAX
        w = B @ f
        for method in (al.allocate_pinv, al.allocate_scale, al.allocate_redistribute):
            got = method(B, w, FMAX) if method is not al.allocate_pinv else method(B, w)
            assert_allclose(B @ got, w, rtol=1e-10, atol=1e-16)
        assert_allclose(al.allocate_bounded_lsq(B, w, FMAX), f, rtol=1e-6, atol=1e-10)


def test_scaling_keeps_the_direction_under_saturation():
    w = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 1e-3])  # three times the x authority
    f = al.allocate_scale(B, w, FMAX)
    assert np.max(np.abs(f)) <= 9.31e-3 * (1 + 1e-12)
    achieved = B @ f
    assert_allclose(np.cross(achieved[:3], w[:3]), 0.0, atol=1e-15)
    s = achieved[0] / w[0]
    assert_allclose(achieved, s * w, rtol=1e-10, atol=1e-16)  # one common scale factor
    assert 0 < s < 1


def test_clamping_alone_distorts_the_wrench():
    # The Astrobee gap: clamping each thruster changes the wrench's direction.
    w = np.array([0.03, 0.0, 0.0, 0.0, 0.0, 0.004])
    clamped = np.clip(al.allocate_pinv(B, w), -FMAX, FMAX)
    a = B @ clamped
    scaled = B @ al.allocate_scale(B, w, FMAX)
    angle = lambda u, v: np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v))  # noqa: E731
    wn = w / np.abs(w).max()
    assert angle(a / np.abs(a).max(), wn) > 0.05
    assert angle(scaled / np.abs(scaled).max(), wn) < 1e-9


def test_bounded_lsq_is_the_best_fit_within_the_limits(rng):
    for _ in range(10):
        w = rng.normal(size=6) * np.array([0.02, 0.02, 0.03, 2e-3, 2e-3, 3e-3])
        f = al.allocate_bounded_lsq(B, w, FMAX)
        assert np.all(np.abs(f) <= FMAX * (1 + 1e-9))
        best = np.linalg.norm(B @ f - w)
        assert best <= np.linalg.norm(B @ al.allocate_scale(B, w, FMAX) - w) + 1e-12


def test_rank_deficient_geometry_is_rejected():
    with pytest.raises(al.RankDeficientGeometry, match="rank"):
        al.wrench_matrix(POS[:5], DIRS[:5])
    bad = DIRS.copy()
    bad[3:] = [1.0, 0.0, 0.0]  # all vertical thrusters turned horizontal
    with pytest.raises(al.RankDeficientGeometry):
        al.wrench_matrix(POS, bad)


def test_cm_offset_adds_torque():
    b0 = al.wrench_matrix(POS, DIRS)
    b1 = al.wrench_matrix(POS, DIRS, [0.0, 0.0, 0.02])
    assert_allclose(b1[:3], b0[:3])
    assert np.abs(b1[3:] - b0[3:]).max() > 1e-3


def test_redistribution_uses_the_null_space_of_a_redundant_set():
    # 12 thrusters: the DICE set twice. Redistribution reaches wrenches scaling cannot.
    pos = np.concatenate([POS, POS])
    dirs = np.concatenate([DIRS, DIRS])
    b = al.wrench_matrix(pos, dirs)
    fmax = np.full(12, 9.31e-3)
    fmax[0] = 1e-3  # one weak thruster
    w = np.array([0.0, 0.015, 0.0, 0.0, 0.0, 0.0])  # authority along y is 0.016 N
    assert np.abs(np.linalg.pinv(b) @ w).max() > 2 * fmax[0]  # the pseudo-inverse saturates
    f = al.allocate_redistribute(b, w, fmax)
    assert np.all(np.abs(f) <= fmax * (1 + 1e-9))
    assert_allclose(b @ f, w, rtol=1e-9, atol=1e-14)
    scaled = b @ al.allocate_scale(b, w, fmax)
    assert np.linalg.norm(scaled - w) > 1e-3


def test_runaway_force():
    # every thruster stuck full on in the worst combination
    f = al.runaway_force(DIRS, FMAX)
    assert 0.03 < f < 0.04
    assert f <= 6 * 9.31e-3


def test_runaway_search_matches_every_vertex(rng):
    # Reference: all 2^M vertices. Random axes, including parallel and coplanar ones (rounded),
    # with one-sided, two-sided and asymmetric bounds.
    for k in range(200):
        m = int(rng.integers(1, 13))
        d = rng.normal(size=(m, 3))
        if k % 3 == 0:
            d = np.round(d)
        d[np.linalg.norm(d, axis=1) == 0] = [1.0, 0.0, 0.0]
        hi = rng.uniform(0.1, 1.0, m)
        lo = np.where(rng.random(m) < 0.5, 0.0, -hi * rng.uniform(0.0, 1.0, m))
        assert al.runaway_force(d, hi, lo) == pytest.approx(
            al.runaway_force_brute(d, hi, lo), rel=1e-12
        )


def test_runaway_scales_with_copies_of_the_set():
    # Invariant: k copies of a set, stuck in the same worst pattern, give k times the force;
    # 24 thrusters are beyond any vertex enumeration.
    f1 = al.runaway_force(DIRS, FMAX)
    f4 = al.runaway_force(np.tile(DIRS, (4, 1)), np.tile(FMAX, 4))
    assert f4 == pytest.approx(4 * f1, rel=1e-12)

"""Cabin air from a velocity field (issue 15): interpolation, shell drag, the file format, import.

Oracles: scipy's RegularGridInterpolator (trilinear) and Rotation (frames), fields given in
closed form, the momentum jets of :mod:`middeck.core.airjets`, and the shell sum evaluated with
the exact velocities.
"""

from __future__ import annotations

import math
import sys
import tracemalloc

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import RegularGridInterpolator
from scipy.spatial.transform import Rotation

from middeck import cli
from middeck.airflow import (
    AirflowError,
    field_attrs,
    import_points,
    load_for_run,
    open_field,
    write_field,
)
from middeck.core import airfield as af
from middeck.core.airjets import Jets, centreline_speed, jet_wrench_C, velocity_sigma

RHO = 1.2
CD_AREA = 1.05 * 0.0929  # Astrobee's C_D A [m^2]
RADIUS = 0.172  # [m]
CM_OFFSET = np.array([0.003713818, -0.000326347, -0.002532192])  # Astrobee, [m] in D


def _nodes(lo, hi, n):
    axes = [np.linspace(lo[a], hi[a], n[a]) for a in range(3)]
    return axes, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _field_from(
    u_C,
    shell,
    *,
    times=(0.0,),
    rot=None,
    r_GC_C=(0, 0, 0),
    scale=1.0,
    base=(0, 0, 0),
    lo=(-1.0, -0.8, -0.7),
    hi=(1.2, 0.9, 0.6),
    n=(9, 8, 7),
    **kw,
):
    """A bundle sampling u_C(r_C, t) (the total air velocity in C) on a grid of G."""
    rot = Rotation.identity() if rot is None else rot
    dcm_CG = rot.as_matrix()
    axes, g = _nodes(lo, hi, n)
    r_C = g @ dcm_CG.T + np.asarray(r_GC_C, dtype=float)
    vel = np.stack([((u_C(r_C, t) - np.asarray(base)) / scale) @ dcm_CG for t in times])
    dt = times[1] - times[0] if len(times) > 1 else 0.0
    return af.grid_air_field(
        vel,
        [a[0] for a in axes],
        [a[1] - a[0] for a in axes],
        shell[0],
        shell[1],
        RHO,
        dcm_GC=dcm_CG.T,
        r_GC_C=r_GC_C,
        scale=scale,
        v_base_C=base,
        t_first=times[0],
        dt=dt,
        **kw,
    )


def _shell_sum(u_C, r, v, dcm_CD, omega_D, t, shell):
    """The shell-point sum with exact velocities, point by point."""
    pts, cda = shell
    f = np.zeros(3)
    tq = np.zeros(3)
    omega_C = dcm_CD @ omega_D
    for p, c in zip(pts, cda, strict=True):
        arm = dcm_CD @ p
        rel = u_C(r + arm, t) - (v + np.cross(omega_C, arm))
        d_f = 0.5 * RHO * c * np.linalg.norm(rel) * rel
        f += d_f
        tq += np.cross(arm, d_f)
    return f, tq


def _kernel(r, v, dcm_CD, omega_D, t, p):
    q = Rotation.from_matrix(dcm_CD).as_quat()
    f, tq, n = af.air_field_wrench_kernel(tuple(r), tuple(v), tuple(q), tuple(omega_D), t, p)
    return np.array(f), np.array(tq), n


SHELLS = {n: af.sphere_shell(n, RADIUS, CD_AREA, CM_OFFSET) for n in (1, 6, 12, 20)}


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("n", [1, 6, 12, 20])
def test_uniform_flow_gives_the_closed_form(n, rng):
    u0 = np.array([0.12, -0.05, 0.03])
    shell = SHELLS[n]
    p = _field_from(
        lambda r, t: np.broadcast_to(u0, r.shape),
        shell,
        rot=Rotation.random(random_state=1),
        r_GC_C=(0.1, -0.2, 0.05),
    )
    dcm_CD = Rotation.random(random_state=2).as_matrix()
    r = np.array([0.1, 0.05, -0.1])
    closed = 0.5 * RHO * CD_AREA * np.linalg.norm(u0) * u0
    centre_minus_cm = -dcm_CD @ CM_OFFSET
    for f, tq, n_out in (
        af.air_field_wrench_C(r, np.zeros(3), dcm_CD, np.zeros(3), 0.0, p),
        _kernel(r, np.zeros(3), dcm_CD, np.zeros(3), 0.0, p),
    ):
        assert_allclose(f, closed, rtol=1e-12, atol=0)
        assert_allclose(
            tq,
            np.cross(centre_minus_cm, closed),
            rtol=0,
            atol=1e-12 * np.abs(closed).max() * RADIUS,
        )
        assert n_out == 0


EXACT_FIELDS = {
    "uniform": lambda r, t: np.broadcast_to(np.array([0.1, 0.02, -0.04]), r.shape),
    "linear shear": lambda r, t: (
        np.array([0.1, 0.0, 0.02])
        + r @ np.array([[0.02, 0.15, -0.05], [0.0, 0.01, 0.08], [0.1, -0.03, 0.0]]).T
    ),
    "solid-body rotation": lambda r, t: np.cross(np.array([0.05, -0.1, 0.2]), r - [0.3, 0.1, 0.0]),
    "linear in time": lambda r, t: (
        np.array([0.1, 0.0, 0.0]) * (1 + 0.01 * t) + 0.001 * t * r[..., [2, 0, 1]]
    ),
}


@pytest.mark.parametrize("name", list(EXACT_FIELDS))
@pytest.mark.parametrize("n", [6, 12])
def test_trilinear_exact_fields_match_the_exact_shell_sum(name, n, rng):
    u_C = EXACT_FIELDS[name]
    shell = SHELLS[n]
    p = _field_from(
        u_C,
        shell,
        times=(0.0, 2.0, 4.0, 6.0),
        rot=Rotation.random(random_state=3),
        r_GC_C=(0.05, 0.0, -0.02),
        scale=1.7,
        base=(0.01, 0.0, 0.005),
        lo=(-1.5, -1.2, -1.1),
        hi=(1.4, 1.3, 1.2),
    )
    for _ in range(10):
        r = rng.uniform(-0.4, 0.4, 3)
        v = rng.normal(size=3) * 0.05
        omega = rng.normal(size=3) * 0.2
        dcm_CD = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        t = rng.uniform(0.0, 6.0)
        f_ex, t_ex = _shell_sum(u_C, r, v, dcm_CD, omega, t, shell)
        scale = np.abs(f_ex).max()
        for f, tq, n_out in (
            af.air_field_wrench_C(r, v, dcm_CD, omega, t, p),
            _kernel(r, v, dcm_CD, omega, t, p),
        ):
            assert n_out == 0
            assert_allclose(f, f_ex, rtol=0, atol=1e-12 * scale)
            assert_allclose(tq, t_ex, rtol=0, atol=1e-12 * scale * RADIUS)


def test_zero_relative_wind_gives_zero_drag():
    # the air turns as a rigid body; the free-flyer moves and turns with it
    omega = np.array([0.05, -0.1, 0.2])
    c = np.array([0.3, 0.1, 0.0])
    u_C = EXACT_FIELDS["solid-body rotation"]
    p = _field_from(u_C, SHELLS[12])
    dcm_CD = Rotation.random(random_state=4).as_matrix()
    r = np.array([0.2, -0.1, 0.1])
    v = np.cross(omega, r - c)
    f, tq, _ = af.air_field_wrench_C(r, v, dcm_CD, dcm_CD.T @ omega, 0.0, p)
    fk, tk, _ = _kernel(r, v, dcm_CD, dcm_CD.T @ omega, 0.0, p)
    # relative wind is round-off (1e-17 m/s), drag its square: far below any physical force
    assert np.abs(f).max() < 1e-30 and np.abs(fk).max() < 1e-30
    assert np.abs(tq).max() < 1e-30 and np.abs(tk).max() < 1e-30
    # still air, free-flyer at rest: exactly zero
    p0 = _field_from(lambda r, t: np.zeros(r.shape), SHELLS[6])
    assert np.all(af.air_field_wrench_C(r, np.zeros(3), dcm_CD, np.zeros(3), 0.0, p0)[0] == 0.0)


@pytest.mark.parametrize("n", [6, 12])
def test_isotropic_shell_equals_the_facing_disc_in_linear_shear(n):
    # radius sqrt(3)/2 R: an isotropic 3-design integrates the quadratic |u| u of a linear shear
    # across the flow exactly as the disc facing the flow does (the jets' model)
    u_C = lambda r, t: np.stack(  # noqa: E731
        [0.1 + 0.12 * r[..., 1] - 0.07 * r[..., 2], 0 * r[..., 0], 0 * r[..., 0]], axis=-1
    )
    sphere = af.sphere_shell(n, RADIUS, CD_AREA)
    disc = af.disc_shell(8, 16, RADIUS, (1.0, 0.0, 0.0), CD_AREA)
    args = (np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), 0.0)
    fs, ts = _shell_sum(u_C, *args, sphere)
    fd, td = _shell_sum(u_C, *args, disc)
    assert_allclose(fs, fd, rtol=1e-12)
    assert_allclose(ts, td, rtol=1e-12, atol=1e-18)
    assert np.abs(ts).max() > 1e-6 * np.abs(fs).max()  # shear gives a torque


def test_shell_designs():
    for n in (6, 12, 20, 64):
        d = af.shell_directions(n)
        assert d.shape == (n, 3)
        assert_allclose(np.linalg.norm(d, axis=-1), 1.0, rtol=1e-15)
        assert_allclose(d[: n // 2], -d[n // 2 :], rtol=0, atol=0)  # antipodal pairs
    for n in (6, 12):  # exact 3-designs: isotropic second moment
        d = af.shell_directions(n)
        assert_allclose(d.T @ d / n, np.eye(3) / 3, atol=1e-15)
    pts, cda = af.sphere_shell(12, RADIUS, CD_AREA, CM_OFFSET)
    assert_allclose(np.linalg.norm(pts + CM_OFFSET, axis=-1), math.sqrt(3) / 2 * RADIUS)
    assert_allclose(cda.sum(), CD_AREA, rtol=1e-15)
    _, w = af.disc_shell(5, 7, RADIUS, (0, 0, 1), 1.0)
    assert_allclose(w.sum(), 1.0, rtol=1e-14)
    for bad in (0, 2, 4, 7):
        with pytest.raises(ValueError, match="shell points"):
            af.shell_directions(bad)


# --------------------------------------------------------------------------- interpolation
def test_trilinear_matches_scipy(rng):
    axes, _ = _nodes((-1, -0.5, 0), (1, 0.5, 0.8), (7, 5, 6))
    vel = rng.normal(size=(7, 5, 6, 3))
    p = af.grid_air_field(
        vel, [a[0] for a in axes], [a[1] - a[0] for a in axes], np.zeros((0, 3)), np.zeros(0), RHO
    )
    pts = rng.uniform([-1, -0.5, 0], [1, 0.5, 0.8], (500, 3))
    want = RegularGridInterpolator(axes, vel)(pts)
    got, out = af.air_velocity_C(pts, 0.0, p)
    assert_allclose(got, want, rtol=0, atol=1e-12)
    assert not out.any()
    for i in range(0, 500, 50):
        uk, ok = af.air_velocity_kernel(tuple(pts[i]), 0.0, p)
        assert_allclose(uk, want[i], rtol=0, atol=1e-12) and not ok


def _vortex(r, t):
    """A smooth, divergence-free Taylor-Green cell (m/s)."""
    k = 2.0
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    amp = 0.15 * np.cos(0.5 * z)
    return np.stack(
        [
            amp * np.sin(k * x) * np.cos(k * y),
            -amp * np.cos(k * x) * np.sin(k * y),
            0.02 * np.sin(z + 0 * x),
        ],
        axis=-1,
    )


def test_smooth_vortex_converges_at_second_order(rng):
    pts = rng.uniform(-0.6, 0.6, (400, 3))
    exact = _vortex(pts, 0.0)
    shell = SHELLS[12]
    r, dcm = np.array([0.1, -0.2, 0.05]), Rotation.random(random_state=5).as_matrix()
    f_ex, t_ex = _shell_sum(_vortex, r, np.zeros(3), dcm, np.zeros(3), 0.0, shell)
    err_u, err_f = [], []
    for n in (9, 17, 33, 65):
        p = _field_from(_vortex, shell, lo=(-1, -1, -1), hi=(1, 1, 1), n=(n, n, n))
        err_u.append(np.abs(af.air_velocity_C(pts, 0.0, p)[0] - exact).max())
        f, tq, _ = af.air_field_wrench_C(r, np.zeros(3), dcm, np.zeros(3), 0.0, p)
        err_f.append(np.abs(f - f_ex).max())
    # the overall order over three halvings (velocity 1.99, force 1.97), and every halving helps
    for err in (err_u, err_f):
        assert 1.85 < np.log2(err[0] / err[-1]) / 3 < 2.15, err
        assert np.all(np.log2(np.array(err[:-1]) / err[1:]) > 1.6), err


def test_time_hold_and_loop():
    u_t = lambda r, t: np.broadcast_to(np.array([0.1 + 0.01 * t, 0.0, 0.0]), r.shape)  # noqa: E731
    times = (10.0, 12.0, 14.0, 16.0)
    hold = _field_from(u_t, SHELLS[6], times=times, time_offset=11.0)
    loop = _field_from(u_t, SHELLS[6], times=times, time_offset=11.0, loop=True)
    ux = lambda p, t: af.air_velocity_C(np.zeros(3), t, p)[0][0]  # noqa: E731
    uk = lambda p, t: af.air_velocity_kernel((0.0, 0.0, 0.0), t, p)[0][0]  # noqa: E731
    for f in (ux, uk):
        assert f(hold, 0.0) == pytest.approx(0.1 + 0.11, rel=1e-14)  # field time 11 s
        assert f(hold, 3.5) == pytest.approx(0.1 + 0.145, rel=1e-14)
        assert f(hold, 100.0) == pytest.approx(0.1 + 0.16, rel=1e-14)  # held at the end
        assert f(hold, -50.0) == pytest.approx(0.1 + 0.10, rel=1e-14)  # held at the start
        # the loop's period is the span, 6 s; before the start it wraps too
        for t in (0.0, 1.3, 4.9):
            assert f(loop, t + 6.0) == pytest.approx(f(loop, t), rel=1e-12)
            assert f(loop, t - 12.0) == pytest.approx(f(loop, t), rel=1e-12)
        assert f(loop, 5.0) == pytest.approx(0.1 + 0.10, rel=1e-12)  # 16 s wraps to 10 s
    k, w = af.field_time_index(np.array([0.0, 3.5, 100.0]), hold)
    assert list(k) == [0, 2, 2]
    assert_allclose(w, [0.5, 0.25, 1.0], rtol=1e-14)


def test_outside_policies():
    u0 = np.array([0.1, 0.0, 0.0])
    u_C = lambda r, t: np.broadcast_to(u0, r.shape) + 0.05 * r  # noqa: E731
    pts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, -3.0, 0.2]])
    clamp = np.clip(pts, [-1.0, -0.8, -0.7], [1.2, 0.9, 0.6])
    for policy in ("zero", "nearest", "stop"):
        p = _field_from(u_C, SHELLS[6], outside=policy, base=(0.01, 0, 0))
        u, out = af.air_velocity_C(pts, 0.0, p)
        assert list(out) == [False, True, True]
        inside = u_C(clamp, 0.0)
        want = inside.copy()
        if policy == "zero":
            want[1:] = [0.01, 0, 0]  # only the uniform base flow remains
        assert_allclose(u, want, atol=1e-15)
        for i in range(3):
            uk, ok = af.air_velocity_kernel(tuple(pts[i]), 0.0, p)
            assert ok == out[i]
            assert_allclose(uk, want[i], atol=1e-15)
    # a free-flyer astride the edge: some shell points out
    p = _field_from(u_C, SHELLS[6])
    for res in (
        af.air_field_wrench_C([1.15, 0, 0], np.zeros(3), np.eye(3), np.zeros(3), 0.0, p),
        _kernel(np.array([1.15, 0, 0]), np.zeros(3), np.eye(3), np.zeros(3), 0.0, p),
    ):
        assert res[2] == 1  # the +x point


def _random_bundle(rng, **kw):
    vel = rng.normal(size=(5, 6, 5, 7, 3)) * 0.1
    shell = af.sphere_shell(12, RADIUS, CD_AREA, CM_OFFSET)
    return af.grid_air_field(
        vel,
        (-0.6, -0.5, -0.4),
        (0.25, 0.2, 0.15),
        shell[0],
        shell[1],
        RHO,
        lo_G=(-0.6, -0.5, -0.4),
        hi_G=(0.4, 0.5, 0.5),
        dcm_GC=Rotation.random(random_state=7).as_matrix(),
        r_GC_C=(0.05, -0.03, 0.02),
        scale=1.3,
        v_base_C=(0.02, 0.0, -0.01),
        time_offset=0.7,
        t_first=-1.0,
        dt=0.8,
        t0_loaded=-0.2,
        t_last=3.0,
        **kw,
    )


@pytest.mark.parametrize("loop", [False, True])
@pytest.mark.parametrize("outside", ["zero", "nearest", "stop"])
def test_kernel_matches_numpy(rng, loop, outside):
    p = _random_bundle(rng, loop=loop, outside=outside)
    for _ in range(40):
        r = rng.uniform(-0.8, 0.8, 3)
        v = rng.normal(size=3) * 0.05
        om = rng.normal(size=3) * 0.3
        q = rng.normal(size=4)
        q *= rng.uniform(0.95, 1.05) / np.linalg.norm(q)  # RK4 stages are not exactly unit
        t = rng.uniform(-5.0, 12.0)
        fk, tk, nk = af.air_field_wrench_kernel(tuple(r), tuple(v), tuple(q), tuple(om), t, p)
        x, y, z, w = q
        dcm = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        f, tq, n = af.air_field_wrench_C(r, v, dcm, om, t, p)
        s = max(np.abs(f).max(), 1e-20)
        assert_allclose(fk, f, rtol=0, atol=1e-12 * s)
        assert_allclose(tk, tq, rtol=0, atol=1e-12 * s * RADIUS)
        assert nk == n


def test_batch_shapes(rng):
    p = _random_bundle(rng, loop=True)
    R, T = 3, 4
    r = rng.uniform(-0.5, 0.5, (R, T, 3))
    v = rng.normal(size=(R, T, 3)) * 0.05
    dcm = Rotation.random(R * T, random_state=8).as_matrix().reshape(R, T, 3, 3)
    om = rng.normal(size=(R, T, 3)) * 0.1
    t = rng.uniform(0, 5, (R, T))
    f, tq, n = af.air_field_wrench_C(r, v, dcm, om, t, p)
    assert f.shape == tq.shape == (R, T, 3) and n.shape == (R, T)
    f1, t1, n1 = af.air_field_wrench_C(r[0], v[0], dcm[0], om[0], t[0], p)  # (T,)
    assert f1.shape == (T, 3) and n1.shape == (T,)
    assert_allclose(f1, f[0], rtol=1e-14)
    for i in range(R):
        for j in range(T):
            fs, ts, ns = af.air_field_wrench_C(r[i, j], v[i, j], dcm[i, j], om[i, j], t[i, j], p)
            assert fs.shape == (3,) and np.shape(ns) == ()
            assert_allclose(fs, f[i, j], rtol=1e-14)
            assert_allclose(ts, tq[i, j], rtol=1e-14)
    # one state at many times broadcasts
    fb, _, _ = af.air_field_wrench_C(r[0, 0], v[0, 0], dcm[0, 0], om[0, 0], t[0], p)
    assert fb.shape == (T, 3)
    u, out = af.air_velocity_C(r, t, p)
    assert u.shape == (R, T, 3) and out.shape == (R, T)


def test_inert_bundle_gives_nothing():
    p = af.no_air_field()
    f, tq, n = af.air_field_wrench_kernel(
        (0.1, 0, 0), (0.2, 0, 0), (0, 0, 0, 1.0), (0, 0, 0), 1.0, p
    )
    assert f == (0.0, 0.0, 0.0) and tq == (0.0, 0.0, 0.0) and n == 0


# --------------------------------------------------------------------------- the momentum jets
def test_jet_field_with_full_absorption_reproduces_the_air_jets():
    # the preset's forward diffuser; the free-flyer 0.95 m downstream, 5 cm off the axis
    jets = Jets([[1.5, 0.0, -0.95]], [[0.0, 0.0, 1.0]], [0.1], [1.0])
    a = 3.3
    axis = jets.axis_C[0]

    def jet_u(r, t=0.0):
        rel = r - jets.origin_C[0]
        y = rel @ axis
        d2 = np.sum((rel - y[..., None] * axis) ** 2, axis=-1)
        yy = np.where(y > 0, y, 1.0)
        vc = centreline_speed(yy, 0.1, 1.0, a)
        sig = velocity_sigma(yy, 0.1, a)
        return np.where((y > 0)[..., None], (vc * np.exp(-d2 / (2 * sig**2)))[..., None] * axis, 0)

    r = np.array([1.55, 0.02, 0.0])
    f_jet, t_jet = jet_wrench_C(r - CM_OFFSET, r, jets, RHO, RADIUS, a, "momentum")
    # the disc facing the jet, C_D = 2 (all momentum absorbed), Gauss quadrature over it
    disc = af.disc_shell(12, 48, RADIUS, axis, 2.0 * np.pi * RADIUS**2, centre_D=-CM_OFFSET)
    f_q, t_q = _shell_sum(jet_u, r, np.zeros(3), np.eye(3), np.zeros(3), 0.0, disc)
    assert_allclose(f_q, f_jet, rtol=1e-12)  # exact velocities: the quadrature is converged
    assert_allclose(t_q, t_jet, rtol=1e-10, atol=1e-12 * np.abs(t_jet).max())
    # gridded: trilinear error |e| <= h^2/8 sum_a max|u_aa| ~ (h^2 / 4) u_c / sigma_u^2 across the
    # jet, so the force (u^2) is within 2 (h^2 / 4) / sigma_u^2 relative, falling as h^2
    sigma = float(velocity_sigma(0.95, 0.1, a))
    c = r - CM_OFFSET
    errs = []
    for h in (0.02, 0.01):
        n = int(round(0.5 / h)) + 1
        p = _field_from(jet_u, disc, lo=c - 0.25, hi=c + 0.25, n=(n, n, n))
        f, tq, n_out = af.air_field_wrench_C(r, np.zeros(3), np.eye(3), np.zeros(3), 0.0, p)
        assert n_out == 0
        bound = 2 * (h * h / 4) / sigma**2
        rel_f = np.abs(f - f_jet).max() / np.abs(f_jet).max()
        rel_t = np.abs(tq - t_jet).max() / np.abs(t_jet).max()
        assert rel_f < bound and rel_t < bound, (h, rel_f, rel_t, bound)
        errs.append(rel_f)
    assert 3.0 < errs[0] / errs[1] < 5.0  # second order
    # the default sphere shell (radius sqrt(3)/2 R) with C_D = 2 stands in for the disc: within
    # 3 % of the jet's force from 12 points on (7 % with 6); the centre alone overshoots by 75 %
    for n, tol in ((6, 0.08), (12, 0.03), (20, 0.03), (64, 0.03)):
        sphere = af.sphere_shell(n, RADIUS, 2.0 * np.pi * RADIUS**2, CM_OFFSET)
        f_s, _ = _shell_sum(jet_u, r, np.zeros(3), np.eye(3), np.zeros(3), 0.0, sphere)
        assert abs(f_s[2] / f_jet[2] - 1.0) < tol, (n, f_s[2] / f_jet[2])
    centre = af.sphere_shell(1, RADIUS, 2.0 * np.pi * RADIUS**2, CM_OFFSET)
    f_c, _ = _shell_sum(jet_u, r, np.zeros(3), np.eye(3), np.zeros(3), 0.0, centre)
    assert f_c[2] / f_jet[2] > 1.7


# --------------------------------------------------------------------------- file format
def _write(path, u_fn, x, y, z, times=None, dtype="float64", **attrs):
    nodes = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1)
    steps = [u_fn(nodes, t) for t in ([0.0] if times is None else times)]
    write_field(path, x, y, z, times, steps, field_attrs("test", "tests", True, **attrs), dtype)


def test_field_round_trip_and_run_window(tmp_path):
    x, y, z = np.linspace(-4, 4, 33), np.linspace(-1, 1, 9), np.linspace(-1, 1, 11)
    times = np.arange(0.0, 100.0, 2.0)
    u_fn = EXACT_FIELDS["linear in time"]
    path = tmp_path / "f.nc"
    _write(path, u_fn, x, y, z, times)
    with open_field(path) as info:
        assert info.shape == (33, 9, 11) and info.n_times == 50 and info.dt == 2.0
        assert info.synthetic
    # a 20 s run from field time 31 s in a box of +-0.5 m about home
    f = load_for_run(path, [-0.5] * 3, [0.5] * 3, np.eye(3), np.zeros(3), 31.0, 20.0, False, 1e9)
    assert f.window.times == slice(15, 27)  # 30 .. 52 s
    assert f.window.ix == slice(14, 19) and f.velocity_G.shape == (12, 5, 5, 7, 3)
    assert f.t0_loaded == 30.0 and f.file_shape == (50, 33, 9, 11)
    g = np.stack(np.meshgrid(x[14:19], y[2:7], z[2:9], indexing="ij"), axis=-1)
    assert_allclose(f.velocity_G[3], u_fn(g, 36.0), rtol=1e-15)
    # a loop that wraps loads every step; one that does not, only its window
    assert load_for_run(
        path, [-0.5] * 3, [0.5] * 3, np.eye(3), np.zeros(3), 90.0, 20.0, True, 1e9
    ).window.times == slice(0, 50)
    w = load_for_run(
        path, [-0.5] * 3, [0.5] * 3, np.eye(3), np.zeros(3), 99.0 + 2 * 98.0, 10.0, True, 1e9
    ).window.times
    assert w == slice(0, 7)  # field time 295 s wraps (span 98 s) to 1 .. 11 s: steps 0 .. 12 s
    with pytest.raises(AirflowError, match="more than the 0 MB"):
        load_for_run(path, [-5] * 3, [5] * 3, np.eye(3), np.zeros(3), 0.0, 1e3, False, 1e5)


def test_zarr_field_is_read_like_netcdf(tmp_path):
    import xarray as xr

    x, y, z = np.linspace(0, 1, 4), np.linspace(0, 2, 5), np.linspace(0, 1, 3)
    g = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1)
    u = EXACT_FIELDS["linear shear"](g, 0.0)
    ds = xr.Dataset(
        {n: (("x", "y", "z"), u[..., i], {"units": "m/s"}) for i, n in enumerate("uvw")},
        coords={a: (a, c, {"units": "m"}) for a, c in zip("xyz", (x, y, z), strict=True)},
        attrs={"Conventions": "CF-1.10"},
    )
    ds.to_zarr(tmp_path / "f.zarr", consolidated=False)
    f = load_for_run(tmp_path / "f.zarr", [0] * 3, [1] * 3, np.eye(3), np.zeros(3), 0, 1, 0, 1e9)
    assert_allclose(f.velocity_G[0], u[:, :3])


@pytest.mark.slow
def test_a_million_node_hundred_step_field_loads_only_what_the_run_touches(tmp_path):
    n, nt = 100, 100
    x = np.linspace(-5.0, 5.0, n)
    path = tmp_path / "big.nc"
    times = np.arange(nt) * 1.0

    def steps():
        for k in range(nt):
            s = np.empty((n, n, n, 3), dtype=np.float32)
            s[..., 0] = x[:, None, None]
            s[..., 1] = 0.001 * k
            s[..., 2] = -0.1
            yield s

    write_field(path, x, x, x, times, steps(), field_attrs("big", "tests", True), complevel=1)
    full = 24 * n**3 * nt  # bytes of the whole field in float64: 2.4 GB
    import xarray  # noqa: F401  (its import is not the field's memory)

    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    f = load_for_run(path, [-0.5] * 3, [0.5] * 3, np.eye(3), np.zeros(3), 40.0, 3.0, False, 1e9)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    peak -= base
    # 40 .. 43 s; +-0.5 m at a spacing of 10/99 m: nodes 44 .. 55
    assert f.velocity_G.shape == (4, 12, 12, 12, 3)
    assert_allclose(f.velocity_G[2, :, 0, 0, 0], x[44:56], rtol=1e-6)
    assert_allclose(f.velocity_G[2, ..., 1], 0.042, rtol=1e-6)
    assert peak < 0.001 * full, peak  # under 2.4 MB of Python-side memory for a 2.4 GB field


# malformed fields: each one is one error line naming the file and the fault
def _bad_fields():
    x, y, z = np.linspace(0, 1, 4), np.linspace(0, 1, 3), np.linspace(0, 1, 3)

    def ds(**change):
        import xarray as xr

        coords = {a: (a, c, {"units": "m"}) for a, c in zip("xyz", (x, y, z), strict=True)}
        coords.update({k: v for k, v in change.items() if k in "xyz"})
        u = np.zeros(tuple(len(coords[a][1]) for a in "xyz"))
        data = {n: (("x", "y", "z"), u.copy(), {"units": "m s-1"}) for n in "uvw"}
        data.update({k: v for k, v in change.items() if k in "uvw"})
        return xr.Dataset(data, coords=coords)

    nan = np.zeros((4, 3, 3))
    nan[1, 2, 0] = np.nan
    return {
        "non-monotone x": (
            ds(x=("x", [0, 0.5, 0.4, 1], {"units": "m"})),
            "not strictly increasing",
        ),
        "uneven x": (ds(x=("x", [0, 0.3, 0.6, 1.2], {"units": "m"})), "not evenly spaced"),
        "units cm/s": (ds(u=(("x", "y", "z"), nan * 0, {"units": "cm/s"})), "units 'cm/s'"),
        "no units on y": (ds(y=("y", y, {})), "coordinate y has no units"),
        "units ft": (ds(z=("z", z, {"units": "ft"})), "coordinate z has units 'ft'"),
        "NaN": (
            ds(v=(("x", "y", "z"), nan, {"units": "m/s"})),
            "v[x=1, y=2, z=0] (x 0.3333 m, y 1 m, z 0 m): NaN",
        ),
        "2-D u": (ds(u=(("x", "y"), np.zeros((4, 3)), {"units": "m/s"})), "has dimensions"),
        "integer w": (
            ds(w=(("x", "y", "z"), np.zeros((4, 3, 3), int), {"units": "m/s"})),
            "not floating point",
        ),
        "one node": (ds(z=("z", [0.0], {"units": "m"})), "coordinate z has 1 values (at least 2)"),
    }


@pytest.mark.parametrize("case", list(_bad_fields()))
def test_malformed_field_is_one_error_line(case, tmp_path, capsys):
    ds, words = _bad_fields()[case]
    path = tmp_path / "bad.nc"
    ds.to_netcdf(path)
    code = cli.main(["airflow", "show", str(path)])
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {path}: "), err
    if words:
        assert words in lines[0]


def test_not_a_field_is_one_error_line(tmp_path, capsys):
    p = tmp_path / "junk.nc"
    p.write_bytes(b"\x00garbage" * 10)
    for target in (p, tmp_path / "missing.nc"):
        code = cli.main(["airflow", "show", str(target)])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: ")


def test_show_prints_extent_spacing_time_and_speeds(tmp_path, capsys):
    x, y, z = np.linspace(-1, 1, 5), np.linspace(0, 1, 3), np.linspace(0, 2, 5)
    _write(
        tmp_path / "f.nc",
        lambda r, t: np.broadcast_to([0.3, 0.4, 0.0], r.shape) * (1 + t),
        x,
        y,
        z,
        times=[0.0, 0.5, 1.0],
    )
    assert cli.main(["airflow", "show", str(tmp_path / "f.nc")]) == 0
    out = capsys.readouterr().out
    assert "x -1 .. 1 m, y 0 .. 1 m, z 0 .. 2 m" in out
    assert "5 x 3 x 5 = 75 nodes, spacing 0.5 x 0.5 x 0.5 m" in out
    assert "3 steps, 0 .. 1 s every 0.5 s" in out
    assert "min 0.5, median 0.75, mean 0.75, rms" in out and "max 1 m/s" in out
    assert "SYNTHETIC" in out


# --------------------------------------------------------------------------- import
def _smooth(r):
    return np.stack(
        [
            0.1 + 0.05 * np.sin(r[..., 1]) * r[..., 2],
            0.03 * np.cos(r[..., 0]),
            0.02 * r[..., 0] * r[..., 1],
        ],
        axis=-1,
    )


def _write_xyz(path, pts, vel):
    np.savetxt(path, np.hstack([pts, vel]), header="x y z vx vy vz")


def test_import_recovers_a_known_field(tmp_path, rng):
    # scattered samples of a smooth field (0.1 m/s, gradients 0.05 /s), gridded at 0.2 m
    pts = rng.uniform([-2, -1, -1], [2, 1, 1], (3000, 3))
    _write_xyz(tmp_path / "s.txt", pts, _smooth(pts))
    rep = import_points([tmp_path / "s.txt"], tmp_path / "f.nc", spacing=0.2)
    with open_field(tmp_path / "f.nc") as info:
        g = np.stack(np.meshgrid(info.x, info.y, info.z, indexing="ij"), axis=-1)
        f = load_for_run(tmp_path / "f.nc", info.lo, info.hi, np.eye(3), np.zeros(3), 0, 1, 0, 1e9)
    err = np.linalg.norm(f.velocity_G[0] - _smooth(g), axis=-1)
    # the grid spans the samples' box, whose faces lie outside their hull: 19 x 9 x 9 of the
    # 21 x 11 x 11 nodes are inside, the rest take the nearest sample
    assert (
        rep.coverage_hull == pytest.approx(19 * 9 * 9 / (21 * 11 * 11)) and rep.coverage_near > 0.95
    )
    # stated error: inside the hull the samples' own linear interpolation, below h_s^2/8 |u''|
    # with h_s ~ 0.2 m between samples (1e-3 m/s, 1 % of the flow; 2e-4 found); on the box faces
    # the nearest sample, about |grad u| times the distance to it (1e-2 m/s; 5e-3 found)
    from scipy.spatial import Delaunay

    hull = Delaunay(pts).find_simplex(g.reshape(-1, 3)) >= 0
    err = err.ravel()
    assert np.sqrt(np.mean(err[hull] ** 2)) < 1e-3 and np.sqrt(np.mean(err[~hull] ** 2)) < 1e-2
    # the held-out estimate is honest: within a factor 2 of the grid's true error at random points
    q = rng.uniform(info.lo, info.hi, (4000, 3))
    true = RegularGridInterpolator((info.x, info.y, info.z), f.velocity_G[0])(q) - _smooth(q)
    true_rms = np.sqrt(np.mean(np.sum(true**2, axis=-1)))
    assert 0.5 < rep.holdout_rms / true_rms < 2.0, (rep.holdout_rms, true_rms)
    assert rep.holdout_count == 150 and rep.holdout_steps == [0]
    # a linear field is recovered exactly inside the hull (float32 storage: 1e-7 relative)
    lin = EXACT_FIELDS["linear shear"]
    _write_xyz(tmp_path / "lin.txt", pts, lin(pts, 0))
    import_points([tmp_path / "lin.txt"], tmp_path / "lin.nc", spacing=0.2, holdout=0.0)
    f = load_for_run(tmp_path / "lin.nc", info.lo, info.hi, np.eye(3), np.zeros(3), 0, 1, 0, 1e9)
    assert_allclose(f.velocity_G[0].reshape(-1, 3)[hull], lin(g, 0).reshape(-1, 3)[hull], atol=1e-6)


PCD_HEADER = """# .PCD v.7 - Point Cloud Data file format
VERSION .7
FIELDS x y z vp_x vp_y vp_z
SIZE 4 4 4 4 4 4
TYPE F F F F F F
COUNT 1 1 1 1 1 1
WIDTH 1
HEIGHT {n}
VIEWPOINT 0 0 0 1 0 0 0
POINTS {n}
DATA ascii
"""


def _pcd(path, pts, vel, n=None):
    rows = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in np.hstack([pts, vel]))
    path.write_text(PCD_HEADER.format(n=len(pts) if n is None else n) + rows + "\n")


def test_import_int_ball2_pcd_series(tmp_path, capsys, monkeypatch):
    # the JEM export's layout: ~0.32 m lattice, one file per 0.1 s named by milliseconds
    axes = [np.arange(-1.7, 4.0, 0.32), np.arange(-0.78, 0.8, 0.32), np.arange(-0.78, 0.8, 0.32)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    pcd = tmp_path / "pcd"
    pcd.mkdir()
    for k in range(4):
        _pcd(pcd / f"jpm_airflow_{100 * k:08d}.pcd", pts, _smooth(pts) * (1 + 0.1 * k))
    out = tmp_path / "jem.nc"
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # progress is for a terminal
    code = cli.main(["airflow", "import", str(pcd), "--out", str(out), "--time-from-name", "ms"])
    text, err = capsys.readouterr()
    assert code == 0, text
    assert "imported 4 steps of" in text and "time        0 .. 0.3 s every 0.1 s" in text
    # progress on stderr: the first and the last step at least (silent for a minute before)
    assert "airflow import: gridding step 1 of 4" in err and "gridding step 4 of 4" in err
    assert "coverage    100.0 % of nodes inside" in text and "held out" in text
    with open_field(out) as info:
        assert info.n_times == 4
        assert_allclose(info.spacing, 0.32, rtol=1e-12)
    # refuses to overwrite, then --force
    assert cli.main(["airflow", "import", str(pcd), "--out", str(out), "--dt", "0.1"]) == 2
    assert "use --force" in capsys.readouterr().err
    argv = ["airflow", "import", str(pcd), "--out", str(out), "--time-from-name", "ms"]
    assert cli.main([*argv, "--force"]) == 0  # its own output: replaced
    capsys.readouterr()
    # --force never replaces a file middeck did not write
    mine = tmp_path / "mine.nc"
    mine.write_bytes(b"the user's own data")
    argv = ["airflow", "import", str(pcd), "--out", str(mine), "--time-from-name", "ms"]
    assert cli.main([*argv, "--force"]) == 2
    assert "not written by middeck" in capsys.readouterr().err
    assert mine.read_bytes() == b"the user's own data"


def test_import_csv_with_a_time_column(tmp_path, rng):
    pts = rng.uniform(-1, 1, (400, 3))
    rows = ["time,x,y,z,u,v,w"]
    for t in (0.0, 0.5, 1.0):
        vel = _smooth(pts) + t
        rows += [",".join(f"{v:.9g}" for v in (t, *p, *q)) for p, q in zip(pts, vel, strict=True)]
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    rep = import_points([tmp_path / "s.csv"], tmp_path / "f.nc", spacing=0.25)
    assert rep.n_steps == 3 and list(rep.times) == [0.0, 0.5, 1.0]
    assert rep.holdout_steps == [0, 1, 2]


def _bad_imports(tmp_path):
    pts = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    vel = _smooth(pts)
    good = "\n".join(" ".join(f"{v:.6g}" for v in row) for row in np.hstack([pts, vel]))
    lines = good.splitlines()
    cases = {}

    def add(name, text, words, suffix=".txt", extra=()):
        p = tmp_path / f"{name}{suffix}"
        p.write_text(text)
        cases[name] = ([str(p), *extra], words)

    add(
        "ragged",
        "\n".join(lines[:7] + [lines[7].rsplit(" ", 1)[0]] + lines[8:]),
        "line 8: expected 6 numbers (x y z vx vy vz), found 5",
    )
    add("nan", "\n".join(lines[:3] + ["0 0 0 nan 0 0"] + lines[3:]), "line 4: not a finite number")
    add("word", "\n".join(lines[:2] + ["0 0 0 fast 0 0"] + lines[2:]), "line 3: 'fast' is not a")
    add("empty", "# nothing\n", "0 samples")
    add(
        "plane",
        "\n".join(f"{a} {b} 0 0.1 0 0" for a in range(4) for b in range(4)),
        "do not span the z axis",
    )
    add("flat", "\n".join(f"{a} {b} {a + b} 0.1 0 0" for a in range(4) for b in range(4)), "flat")
    p = tmp_path / "points.pcd"
    _pcd(p, pts, vel, n=49)
    cases["pcd count"] = ([str(p)], "declares POINTS 49 but 50 data lines follow")
    add("pcd binary", PCD_HEADER.format(n=3).replace("ascii", "binary"), "save it as ascii", ".pcd")
    add("csv columns", "x,y,z,speed\n0,0,0,1\n", "no velocity columns", ".csv")
    (tmp_path / "a_0.txt").write_text(good)
    (tmp_path / "a_10.txt").write_text(good)
    (tmp_path / "a_30.txt").write_text(good)
    cases["uneven times"] = (
        [str(tmp_path / f"a_{k}.txt") for k in (0, 10, 30)] + ["--time-from-name", "s"],
        "not evenly spaced",
    )
    cases["no dt"] = ([str(tmp_path / "a_0.txt"), str(tmp_path / "a_10.txt")], "give the time")
    return cases


def test_malformed_import_is_one_error_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out" / "f.nc"
    for name, (argv, words) in _bad_imports(tmp_path).items():
        code = cli.main(["airflow", "import", *argv, "--out", str(out)])
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), (name, err)
        assert words in lines[0], (name, lines[0])
        assert not out.exists() and not list(tmp_path.glob("out/.tmp-*")), name


# --------------------------------------------------------------------------- scenario and builder
def _example(tmp_path, *args):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "make_iss_field.py"
    spec = importlib.util.spec_from_file_location("make_iss_field", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    if args:
        assert mod.main(list(args)) == 0
    return mod


def test_example_field_is_synthetic_divergence_free_and_within_the_requirement(tmp_path, rng):
    mod = _example(tmp_path, "--out", str(tmp_path / "iss.nc"), "--spacing", "0.25", "--steps", "4")
    with open_field(tmp_path / "iss.nc") as info:
        assert info.synthetic and "SYNTHETIC" in info.attrs["title"]
        assert info.attrs["Conventions"] == "CF-1.10" and info.n_times == 4
    # divergence by central differences of the analytic pattern: O(h^2) = 1e-8 of |grad u|
    pts = rng.uniform(mod.BOX_MIN_C, mod.BOX_MAX_C, (200, 3))
    h = 1e-4
    div = sum(
        (mod.velocity(pts + h * e, 7.0)[:, a] - mod.velocity(pts - h * e, 7.0)[:, a]) / (2 * h)
        for a, e in enumerate(np.eye(3))
    )
    grad = np.abs((mod.velocity(pts + h * np.eye(3)[1], 7.0) - mod.velocity(pts, 7.0)) / h).max()
    assert np.abs(div).max() < 1e-6 * max(grad, 0.01)
    # the ventilation requirement, 0.076-0.203 m/s, holds for the median and 95 % of the box
    for t in (0.0, 30.0, 90.0):
        lo, med, hi = np.percentile(mod.box_speeds(t, 120.0), [2.5, 50.0, 97.5])
        assert 0.076 <= lo and hi <= 0.203 and 0.076 <= med <= 0.203
    # the time series is periodic: the last step repeats the first
    f = load_for_run(tmp_path / "iss.nc", [-1] * 3, [1] * 3, np.eye(3), np.zeros(3), 0, 1e3, 0, 1e9)
    assert_allclose(f.velocity_G[-1], f.velocity_G[0], atol=1e-6)


def test_scenario_air_field_section(capsys):
    import middeck

    s = middeck.preset("iss-freeflyer")
    af_cfg = s.disturbances.air_field
    assert not af_cfg.enabled and af_cfg.shell_points == 6 and af_cfg.combine == "replace"
    assert "air_field" in s.to_dict()["disturbances"]
    for setting, key in (
        ("disturbances.air_field.enabled=true", "disturbances.air_field.file"),
        ("disturbances.air_field.shell_points=4", "disturbances.air_field.shell_points"),
        ('disturbances.air_field.outside="wrap"', "disturbances.air_field.outside"),
        ("disturbances.air_field.scale=-1", "disturbances.air_field.scale"),
    ):
        code = cli.main(["check", "--preset", "iss-freeflyer", "--set", setting])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith(f"error: {key}:") and len(err.splitlines()) == 1, err


def test_builder_reads_the_run_window_and_places_the_field(tmp_path):
    import middeck
    from middeck import params
    from middeck.core.rotations import dcm_from_euler321
    from middeck.scenario import ScenarioError

    mod = _example(tmp_path, "--out", str(tmp_path / "iss.nc"), "--spacing", "0.1", "--steps", "7")
    base = middeck.preset("iss-freeflyer")
    assert params.air_field_supersedes(base) == ()
    assert params.air_field_params(base).shell_D.shape == (0, 3)
    s = base.with_overrides(
        {
            "disturbances.air_field.enabled": True,
            "disturbances.air_field.file": str(tmp_path / "iss.nc"),
            "disturbances.air_field.time_offset_s": 25.0,
            "simulation.duration_s": 30.0,
            "survey.duration_s": 30.0,
        }
    )
    assert params.air_field_supersedes(s) == ("air_jets", "cabin_drag")
    p = params.air_field_params(s)
    # times 0, 20, ..., 120 s: the run sees 25 .. 55 s, steps 1 .. 3; the box +-3.5 x 0.8 m
    # grown by the shell's reach (0.153 m) needs x -3.7 .. 3.7 of -4.25 .. 4.25 (76 of 86
    # nodes) and all 22 nodes across
    assert p.velocity_G.shape == (3, 76, 22, 22, 3) and p.t0_loaded == 20.0
    assert p.shell_D.shape == (6, 3)
    pts = np.array([[0.0, 0.0, 0.0], [1.5, 0.3, -0.5], [-2.0, -0.6, 0.7]])
    for t in (0.0, 7.0, 29.0):
        u, out = af.air_velocity_C(pts, t, p)
        assert not out.any()
        assert_allclose(u, mod.velocity(pts, 25.0 + t), atol=2e-3)  # trilinear at h = 0.1 m
    # the field's frame turned by 90 deg about z and moved: the same air, seen from C
    s2 = s.with_overrides(
        {
            "disturbances.air_field.frame.euler321_deg": [90.0, 0.0, 0.0],
            "disturbances.air_field.frame.origin_C_m": [0.2, 0.0, 0.0],
            "disturbances.air_field.combine": "add",
            "disturbances.air_field.scale": 2.0,
        }
    )
    p2 = params.air_field_params(s2)
    assert params.air_field_supersedes(s2) == ("cabin_drag",)
    dcm_GC = dcm_from_euler321(np.pi / 2, 0.0, 0.0)
    pts2 = np.array([[0.1, 0.5, 0.0], [0.9, -0.7, 0.2]])
    g = (pts2 - [0.2, 0.0, 0.0]) @ dcm_GC.T
    want = np.array(s.cabin.ventilation_C_m_s) + 2.0 * mod.velocity(g, 25.0) @ dcm_GC
    assert_allclose(af.air_velocity_C(pts2, 0.0, p2)[0], want, atol=4e-3)
    # turned, the 2.1 m wide field ends at x_C = 0.2 +- 1.05 m: beyond, only the ventilation
    u, out = af.air_velocity_C([2.3, -0.7, 0.2], 0.0, p2)
    assert out
    assert_allclose(u, s.cabin.ventilation_C_m_s, rtol=0, atol=0)
    bad = s.with_overrides({"disturbances.air_field.file": str(tmp_path / "missing.nc")})
    with pytest.raises(ScenarioError, match="disturbances.air_field.file: .*no such file"):
        params.air_field_params(bad)

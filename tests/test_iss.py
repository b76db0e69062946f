"""The ISS case: an Astrobee-class free-flyer with 12 single nozzles in a ventilated module.

Sources of the reference values are in docs/iss_freeflyer.md.
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import middeck
from middeck import cli, params
from middeck.core import allocation as al
from middeck.core.sources import all_off
from middeck.sim.run import simulate, summary_of

OFF = all_off()
AXIS_MAX_N = np.array([0.849, 0.406, 0.486])  # published Astrobee maxima per axis


@pytest.fixture(scope="module")
def iss():
    return middeck.preset("iss-freeflyer")


def _only(s, *sources, **extra):
    ov = {**OFF, **{f"disturbances.{x}.enabled": True for x in sources}}
    ov.update({k.replace("__", "."): v for k, v in extra.items()})
    return s.with_overrides(ov)


def _map(s):
    lo, hi = params.thruster_bounds(s)
    return params.allocation_map(s), lo, hi


# --------------------------------------------------------------------------- the preset
def test_preset_carries_the_published_values(iss):
    assert iss.orbit.altitude_km == 415.0
    assert iss.orbit.inclination_deg == 51.64
    assert iss.host.mass_kg == pytest.approx(4.2e5, rel=0.01)
    eig = np.linalg.eigvalsh(iss.host.inertia_matrix)  # NESC example model, principal moments
    assert_allclose(eig, [8.758e7, 1.049e8, 1.645e8], rtol=1e-3)
    assert iss.freeflyer.mass_kg == pytest.approx(9.58, abs=0.005)
    assert_allclose(np.diag(iss.freeflyer.inertia_matrix), [0.153, 0.143, 0.162], atol=5e-4)
    assert len(iss.thrusters.units) == 12
    assert all(u.kind == "single" for u in iss.thrusters.units)
    assert iss.disturbances.air_jets.fans_on == []
    assert 0.076 <= np.linalg.norm(iss.cabin.ventilation_C_m_s) <= 0.203  # ISS requirement


def test_nozzle_limits_give_back_the_published_axis_maxima(iss):
    # Reference: Astrobee's 0.849, 0.406, 0.486 N per axis. The nozzle limits were derived by
    # sharing each between the two nozzles per axis and direction; the linear programme over the
    # real geometry (with the measured CM offset) must give the maxima back, both ways.
    b, lo, hi = _map(iss)
    auth = al.authority_signed(b, hi, lo)
    assert_allclose(auth[:, :3], np.tile(AXIS_MAX_N, (2, 1)), rtol=1e-6)
    assert np.all(auth[:, 3:] > 0.05)  # [N m] every torque both ways


def test_runaway_force_closed_form(iss):
    # Single nozzles all stuck open in the worst set push along +-x, +-y and +-z at once at the
    # axis maxima: |F| = sqrt(0.849^2 + 0.406^2 + 0.486^2).
    _, dirs, _, _ = params.thruster_geometry(iss)
    lo, hi = params.thruster_bounds(iss)
    assert al.runaway_force(dirs, hi, lo) == pytest.approx(np.linalg.norm(AXIS_MAX_N), rel=1e-9)


def test_single_nozzle_inverse_curve_round_trips(iss):
    curve = params.force_curve(iss.thrusters.force_curve)
    inv = curve.inverse_single()
    f = np.linspace(0.0, curve.single_full_on, 41)
    assert_allclose(curve.pchip(inv(f)), f, rtol=0, atol=1e-6 * curve.single_full_on)
    assert np.all(np.diff(inv(f)) < 0)  # more force, more open (smaller valve position)


# --------------------------------------------------------------------------- allocation
def test_lift_vector_is_in_the_null_space_and_pushes_every_nozzle(iss):
    b, lo, hi = _map(iss)
    n, t = al.lift_vector(b, hi, lo)
    assert t > 0.1
    assert_allclose(b @ n, 0.0, atol=1e-12)
    assert np.all(n >= t - 1e-12)


@pytest.mark.parametrize("method", ["redistribute", "bounded_lsq", "scale"])
def test_allocation_round_trips_within_the_bounds(iss, rng, method):
    b, lo, hi = _map(iss)
    fn = {
        "redistribute": al.allocate_redistribute,
        "bounded_lsq": al.allocate_bounded_lsq,
        "scale": al.allocate_scale,
    }[method]
    for _ in range(200):
        f_true = rng.uniform(0.0, 1.0, 12) * hi * rng.uniform(0.05, 1.0)
        w = b @ f_true
        f = fn(b, w, hi, lo)
        assert np.all(f >= lo) and np.all(f <= hi)
        if method != "scale":  # scale keeps direction only; it may give up magnitude
            assert_allclose(b @ f, w, rtol=0, atol=1e-9 * np.abs(w).max())  # [N], [N m]
    # least squares with the tiny regularisation finds the smallest exact allocation
    w = b @ (0.3 * hi)
    f = al.allocate_bounded_lsq(b, w, hi, lo)
    assert np.linalg.norm(f) <= np.linalg.norm(0.3 * hi) + 1e-12


def test_allocation_respects_the_bounds_beyond_the_authority(iss, rng):
    b, lo, hi = _map(iss)
    weights = al.residual_weights(b)
    for _ in range(200):
        w = rng.normal(size=6) * np.array([2.0, 1.0, 1.0, 0.2, 0.2, 0.2])
        for f in (
            al.allocate_scale(b, w, hi, lo),
            al.allocate_redistribute(b, w, hi, lo, weights),
            al.allocate_bounded_lsq(b, w, hi, lo, weights),
        ):
            assert np.all(f >= 0.0) and np.all(f <= hi * (1 + 1e-12))


def test_compiled_least_squares_matches_scipy(iss, rng):
    # Reference: scipy.optimize.lsq_linear (BVLS) on the same weighted problem.
    b, lo, hi = _map(iss.with_overrides({"thrusters.failed": ["PM1-3"]}))
    weights = al.residual_weights(b, 10.0)

    def cost(f, w):
        return float(np.sum((weights * (b @ f - w)) ** 2))

    for _ in range(100):
        w = rng.normal(size=6) * np.array([0.5, 0.3, 0.3, 0.05, 0.05, 0.05])
        ours = al.allocate_bounded_lsq(b, w, hi, lo, weights)
        ref = al.allocate_bounded_lsq_scipy(b, w, hi, lo, weights)
        assert cost(ours, w) <= cost(ref, w) * (1 + 1e-6) + 1e-18


@pytest.mark.parametrize("failed", [f"PM{m}-{k}" for m in (1, 2) for k in range(1, 7)])
def test_one_failed_nozzle_degrades_gracefully(iss, rng, failed):
    s = iss.with_overrides({"thrusters.failed": [failed]})
    b, lo, hi = _map(s)
    i = [u.name for u in s.thrusters.units].index(failed)
    assert hi[i] == 0.0 and lo[i] == 0.0
    auth = al.authority_signed(b, hi, lo)
    assert np.all(auth > 0.01)  # every force and torque still reachable both ways
    weights = al.residual_weights(b)
    for _ in range(30):
        f_true = rng.uniform(0.0, 0.5, 12) * hi
        w = b @ f_true
        f = al.allocate_redistribute(b, w, hi, lo, weights)
        assert f[i] == 0.0
        assert_allclose(b @ f, w, rtol=0, atol=1e-9 * np.abs(w).max())
    # beyond reach: within the bounds, torque kept ahead of force
    w = np.array([-2.0, 0.0, 0.0, 0.0, 0.0, 0.01])
    f = al.allocate_bounded_lsq(b, w, hi, lo, weights)
    assert np.all(f >= 0.0) and np.all(f <= hi) and f[i] == 0.0
    got = b @ f
    assert got[0] < 0.0  # the force still points the commanded way
    assert abs(got[5] - w[5]) < 0.1 * abs(got[0] - w[0])


def test_holds_station_with_a_failed_nozzle(iss):
    s = iss.with_overrides({"thrusters.failed": ["PM1-1"]})
    ds = simulate(s)
    sm = summary_of(ds)
    assert sm["status"] == "ok"
    assert sm["rms_position_error_m"] <= s.requirements.hold_rms_error_m  # 5 mm
    assert np.all(ds.thrust.sel(thruster="PM1-1").values == 0.0)  # a dead nozzle stays shut
    healthy = summary_of(simulate(iss))
    assert sm["rms_position_error_m"] < 3 * healthy["rms_position_error_m"]


def test_step_with_a_failed_nozzle_settles(iss):
    # The hardest case: -x with one of the two -x nozzles dead; the other's yaw torque must be
    # cancelled by the y nozzles while the step is flown.
    s = iss.with_overrides({"thrusters.failed": ["PM1-1"]})
    sm = summary_of(simulate(s, step={"x": -0.5}))
    assert sm["status"] == "ok"
    auth = params.axis_authority(s)
    bang = 2.0 * np.sqrt(0.5 / (auth[0] / s.freeflyer.mass_kg))
    assert sm["settling_time_s"] is not None
    assert sm["settling_time_s"] < max(3.0 * bang, 30.0)  # [s]
    assert sm["overshoot_m"] < 0.025  # [m] 5 % of the step


# --------------------------------------------------------------------------- environment
def test_ventilation_drag_matches_its_closed_form(iss):
    # F = 1/2 rho C_D A |v| v on a free-flyer at rest in a uniform flow v.
    for speed in (0.076, 0.1, 0.203):
        s = _only(
            iss, "cabin_drag", cabin__ventilation_C_m_s=[speed, 0.0, 0.0], survey__trajectory="home"
        )
        f = middeck.survey(s).force_cabin_drag.values
        expected = 0.5 * 1.2 * 1.05 * 0.0929 * speed**2
        assert_allclose(f[:, 0], expected, rtol=1e-12)
        assert_allclose(f[:, 1:], 0.0, atol=1e-18)
    # invariant: quadratic in speed, along the flow, whatever its direction
    s = _only(iss, "cabin_drag", cabin__ventilation_C_m_s=[0.0, -0.1, 0.1], survey__duration_s=1.0)
    f = middeck.survey(s.with_overrides({"survey.trajectory": "home"})).force_cabin_drag.values[0]
    assert_allclose(f, 0.5 * 1.2 * 1.05 * 0.0929 * np.sqrt(0.02) * np.array([0, -0.1, 0.1]))


def _dcm_OB(s):
    yaw, pitch, roll = np.radians(s.host.attitude.euler321_deg)
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()  # columns: B axes in O


def test_iss_orbital_offset_magnitude(iss):
    # Hill's equations at rest: a_O = n^2 (0, -y, 3 z) for the home point's offset r_O from the
    # CM (z radial, nadir). About 3e-5 N for Destiny's centre 3.2 m from the NESC CM.
    s = _only(iss, "orbital_offset", survey__duration_s=1.0, survey__trajectory="home")
    f = middeck.survey(s).force_orbital_offset.values[0]
    r_B = s.host.point_m("home") - s.host.point_m("cm")
    r_O = _dcm_OB(s) @ r_B
    mu, re = 3.986004418e14, 6378136.3
    n = np.sqrt(mu / (re + 415e3) ** 3)
    expected = s.freeflyer.mass_kg * n**2 * np.hypot(r_O[1], 3.0 * r_O[2])
    assert np.linalg.norm(f) == pytest.approx(expected, rel=1e-6)
    assert 2e-5 < expected < 4e-5  # [N]


def test_iss_gravity_gradient_magnitude(iss):
    # The host's gravity-gradient torque at the TEA, T = 3 n^2 c x (I c) with c the nadir in B,
    # turns the station: the free-flyer at home sees m |alpha_gg x r| under gravity_gradient.
    # The gyroscopic term of the orbital rate, alpha_gyro = -I^-1 (w x I w), is the host's
    # rotation, not its torque: at t = 0 (no departure yet) host_rotation is m |alpha_gyro x r|.
    # Independent of middeck's rotations: scipy's Euler angles.
    s = _only(
        iss, "gravity_gradient", "host_rotation", survey__duration_s=1.0, survey__trajectory="home"
    )
    ds = middeck.survey(s)
    dcm_OB = _dcm_OB(s)
    c_B = dcm_OB.T @ np.array([0.0, 0.0, 1.0])
    n = params.mean_motion(s)
    inertia = s.host.inertia_matrix
    torque = 3 * n**2 * np.cross(c_B, inertia @ c_B)
    omega = dcm_OB.T @ np.array([0.0, -n, 0.0])
    alpha_gg = np.linalg.solve(inertia, torque)
    alpha_gyro = -np.linalg.solve(inertia, np.cross(omega, inertia @ omega))
    r_B = s.host.point_m("home") - s.host.point_m("cm")
    m = s.freeflyer.mass_kg
    f_gg = np.linalg.norm(ds.force_gravity_gradient.values[0])
    f_hr = np.linalg.norm(ds.force_host_rotation.values[0])
    assert f_gg == pytest.approx(m * np.linalg.norm(np.cross(alpha_gg, r_B)), rel=1e-6)
    assert f_hr == pytest.approx(m * np.linalg.norm(np.cross(alpha_gyro, r_B)), rel=1e-6)
    assert 20.0 < np.linalg.norm(torque) < 50.0  # [N m] docs/iss_freeflyer.md: 33 N m


def test_gravity_gradient_small_pitch_closed_form(iss):
    # Principal inertia and a pure pitch theta: T_y = 3 n^2 (I_xx - I_zz) sin(theta) cos(theta)
    # in magnitude (Hughes 1986, section 8.1), the textbook pitch restoring torque.
    from middeck.core.host import dcm_BO_euler, gravity_gradient_torque_B

    theta = np.radians(-3.0)
    n = params.mean_motion(iss)
    inertia = np.diag(np.linalg.eigvalsh(iss.host.inertia_matrix))
    c_B = dcm_BO_euler([0.0, theta, 0.0]) @ np.array([0.0, 0.0, 1.0])
    t = gravity_gradient_torque_B(n, c_B, inertia)
    expected = 3 * n**2 * abs(inertia[0, 0] - inertia[2, 2]) * abs(np.sin(theta) * np.cos(theta))
    assert abs(t[1]) == pytest.approx(expected, rel=1e-12)
    assert_allclose(t[[0, 2]], 0.0, atol=1e-12 * expected)


# --------------------------------------------------------------------------- commands
@pytest.mark.slow  # moved to the slow tier: the everyday one stays within its budget
def test_every_command_works_on_the_preset(tmp_path, capsys):
    assert cli.main(["survey", "--preset", "iss-freeflyer", "--out", str(tmp_path / "s")]) == 0
    out = tmp_path / "r"
    assert cli.main(["run", "--preset", "iss-freeflyer", "--step", "y=0.3", "--out", str(out)]) == 0
    sm = json.loads((out / "summary.json").read_text())
    assert sm["status"] == "ok" and sm["settling_time_s"] is not None
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'base = "iss-freeflyer"\nruns = 4\nseed = 1\nblock_size = 2\n'
        "[set]\n'simulation.duration_s' = 20.0\n"
        "[random]\n'cabin.ventilation_C_m_s' = "
        '{ dist = "choice", values = [[0.076, 0.0, 0.0], [0.203, 0.0, 0.0]] }\n'
    )
    assert (
        cli.main(
            ["sweep", str(sweep), "--out", str(tmp_path / "w.zarr"), "--workers", "1", "--quiet"]
        )
        == 0
    )
    capsys.readouterr()
    assert cli.main(["sweep", "--summary", str(tmp_path / "w.zarr")]) == 0
    assert "4" in capsys.readouterr().out


def _redistribute_with_pinv(b, w, lo, hi):
    """The redistribution cascade written with numpy's SVD pseudo-inverse at every re-solve
    (the engine's algorithm before its QR path); None where it would fall back to the
    bounded least squares."""
    m = b.shape[1]
    f = np.linalg.pinv(b) @ w
    fixed = np.zeros(m, dtype=bool)
    for _ in range(m):
        tol = 1e-12 * (hi - lo)
        if not np.any(~fixed & ((f > hi + tol) | (f < lo - tol))):
            return np.clip(f, lo, hi)
        newly = ~fixed & ((f > hi) | (f < lo))
        f[newly] = np.clip(f[newly], lo[newly], hi[newly])
        fixed |= newly
        free = np.flatnonzero(~fixed)
        residual = w - b[:, fixed] @ f[fixed]
        sol = np.linalg.pinv(b[:, free]) @ residual
        if np.max(np.abs(b[:, free] @ sol - residual)) > 1e-9 * max(1e-12, np.abs(w).max()):
            return None
        f[free] = sol
    return None


@pytest.mark.parametrize("failed", [[], ["PM1-3"], ["PM1-3", "PM2-4", "PM2-6"]])
def test_redistribution_without_svd_equals_the_pseudo_inverse(iss, rng, failed):
    # Item 3 of the speed issue: the free set's least-squares solve of least norm by Householder
    # QR gives the SVD pseudo-inverse's forces, to 1e-12 of the wrench (the pseudo-inverse is
    # still used for rank-deficient free sets).
    b, lo, hi = _map(iss.with_overrides({"thrusters.failed": failed}))
    b = np.where((lo == hi)[None, :], 0.0, b)  # failed columns, as the engine holds them
    pinv = np.ascontiguousarray(np.linalg.pinv(b))
    weights = al.residual_weights(b)
    compared = pinned = 0
    for _ in range(600):
        w = b @ (rng.uniform(-0.1, 1.0, 12) * hi)  # some thrusters asked to pull: pinning
        ref = _redistribute_with_pinv(b, w, lo, hi)
        got = al.redistribute_kernel(b, pinv, w, lo, hi, weights)
        if ref is None:
            continue  # both fall back to the bounded least squares
        compared += 1
        pinned += np.any((pinv @ w < lo - 1e-15) | (pinv @ w > hi + 1e-15))
        scale = np.abs(w).max()
        assert np.abs(b @ got - b @ ref).max() <= 1e-12 * scale  # [N], [N m]
        assert np.abs(got - ref).max() <= 1e-12 * scale / np.abs(b).max()  # [N]
    assert compared > 40 and pinned > 20  # the re-solve itself was exercised


def test_least_norm_solve_of_a_free_set(rng):
    # Householder QR (of A^T for six or more columns, of A for fewer) against numpy's SVD
    # pseudo-inverse, for full-rank and rank-deficient column sets.
    work = np.zeros((15, 12))
    for nc, deficient in [(9, False), (6, False), (4, False), (8, True), (4, True)]:
        for _ in range(10):
            a = rng.normal(size=(6, 12))
            cols = np.sort(rng.choice(12, nc, replace=False)).astype(np.int64)
            if deficient:
                a[:, cols[-1]] = a[:, cols[0]]  # two parallel nozzles
            r = rng.normal(size=6)
            out = np.zeros(12)
            worst = al._min_norm_lstsq(a, cols, nc, r, out, work, np.inf)
            ref = np.linalg.pinv(a[:, cols]) @ r
            assert_allclose(out[:nc], ref, rtol=0, atol=1e-11 * np.abs(ref).max())
            assert_allclose(worst, np.abs(a[:, cols] @ ref - r).max(), rtol=1e-8, atol=1e-12)
            # a rank-deficient set whose span misses r: its residual, without the solve
            if deficient:
                miss = al._min_norm_lstsq(a, cols, nc, r, out, work, 1e-9)
                assert_allclose(miss, np.abs(a[:, cols] @ ref - r).max(), rtol=1e-8, atol=1e-12)

"""Host attitude modes, drag, SRP, gravity gradient and rotation (MODEL.md sections 2, 4, 6-9)."""

import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from middeck import params
from middeck.core import host as hm
from middeck.core import orbit as orb
from middeck.core.rotations import R1, R2, R3, dcm_from_euler321, dcm_from_quat, matvec
from middeck.engine.host import propagate_host

INERTIA = np.diag([1206677.0, 9450050.0, 9829679.0])


def test_nose_forward_pbd_away_from_earth():
    # MODEL.md section 2: forward = 1, Earth = 4 gives dcm_OB = diag(-1, 1, -1).
    assert_allclose(hm.dcm_BO_lvlh(1, 4).T, np.diag([-1.0, 1.0, -1.0]), atol=0)


@pytest.mark.parametrize("fwd, earth", [p for p in itertools.permutations(range(1, 7), 2)])
def test_lvlh_pairs_are_rotations_or_rejected(fwd, earth):
    nf, ne = hm.surface_normal_B(fwd), hm.surface_normal_B(earth)
    if abs(nf @ ne) > 0.5:
        with pytest.raises(ValueError, match="perpendicular"):
            hm.dcm_BO_lvlh(fwd, earth)
        return
    d = hm.dcm_BO_lvlh(fwd, earth)
    assert_allclose(d @ d.T, np.eye(3), atol=1e-15)
    assert abs(np.linalg.det(d) - 1.0) < 1e-15
    # the forward surface faces x_O and the Earth surface faces z_O
    assert_allclose(d.T @ nf, [1, 0, 0], atol=1e-15)
    assert_allclose(d.T @ ne, [0, 0, 1], atol=1e-15)


def test_euler321_is_the_passive_product():
    y, p, r = np.radians([30.0, -20.0, 10.0])
    assert_allclose(dcm_from_euler321(y, p, r), R1(r) @ R2(p) @ R3(y), atol=1e-15)
    assert R3(0.3)[0, 1] == pytest.approx(np.sin(0.3))  # passive: rotates the frame


def test_gravity_gradient_reference_value():
    # MODEL.md section 8: 200 km, body rotated 10 deg about y_B from a principal axis on the
    # vertical: |T_y| = 6.19485 N m, T_x = T_z = 0 (independent astrodynamics library).
    n = orb.mean_motion(orb.orbit_radius(200e3))
    c = R2(np.radians(10.0)) @ np.array([0.0, 0.0, 1.0])
    t = hm.gravity_gradient_torque_B(n, c, INERTIA)
    assert abs(abs(t[1]) - 6.19485) < 5e-5  # [N m]
    assert abs(t[0]) < 1e-12 and abs(t[2]) < 1e-12


def test_gravity_gradient_principal_axis_closed_form(rng):
    n = 1.16e-3
    c = rng.normal(size=(50, 3))
    c /= np.linalg.norm(c, axis=-1, keepdims=True)
    t = hm.gravity_gradient_torque_B(n, c, INERTIA)
    i1, i2, i3 = np.diag(INERTIA)
    k = 3 * n**2
    expected = np.stack(
        [
            k * (i3 - i2) * c[:, 1] * c[:, 2],
            k * (i1 - i3) * c[:, 2] * c[:, 0],
            k * (i2 - i1) * c[:, 0] * c[:, 1],
        ],
        axis=-1,
    )
    assert_allclose(t, expected, rtol=1e-12, atol=1e-15)
    # invariant: no torque about the local vertical
    assert_allclose(np.sum(t * c, axis=-1), 0.0, atol=1e-9)


def test_gravity_gradient_vanishes_on_principal_axes():
    for c in np.eye(3):
        assert_allclose(hm.gravity_gradient_torque_B(1e-3, c, INERTIA), 0.0, atol=0)


def _table():
    normals = hm.SURFACE_NORMALS_B
    area = np.array([64.1, 64.1, 367.0, 367.0, 212.7, 212.7])
    cd = np.array([2.0, 2.2, 2.2, 2.2, 2.2, 2.2])
    k = np.array([1.30, 1.58, 1.40, 1.02, 1.40, 1.40])
    return normals, area, cd, k


def test_drag_nose_first_closed_form():
    normals, area, cd, _ = _table()
    v_hat = np.array([-1.0, 0.0, 0.0])  # nose forward: velocity along -x_B
    f = hm.drag_force_B(7.8e-10, 7784.0, v_hat, normals, area, cd)
    assert_allclose(f, [0.5 * 7.8e-10 * 7784.0**2 * 2.0 * 64.1, 0, 0], rtol=1e-14)


def test_drag_apparent_force_on_dice_reference():
    # MODEL.md section 10: drag at 200 km, nose forward, about 1e-3 N on the 22.7 kg DICE.
    from middeck.core.atmosphere import heald_density

    normals, area, cd, _ = _table()
    r = orb.orbit_radius(200e3)
    f = hm.drag_force_B(
        heald_density(200.0), orb.circular_speed(r), [-1.0, 0, 0], normals, area, cd
    )
    apparent = 22.7 * np.linalg.norm(f) / 68500.0
    assert 0.5e-3 < apparent < 2e-3


def test_drag_opposes_the_flow_and_scales_with_density(rng):
    normals, area, cd, _ = _table()
    v = rng.normal(size=(20, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    f = hm.drag_force_B(1e-11, 7.7e3, v, normals, area, cd)
    assert np.all(np.sum(f * v, axis=-1) < 0)
    assert_allclose(np.cross(f, v), 0.0, atol=1e-15)
    assert_allclose(hm.drag_force_B(2e-11, 7.7e3, v, normals, area, cd), 2 * f, rtol=1e-15)


def test_srp_closed_form_and_umbra():
    normals, area, _, k = _table()
    p = orb.solar_pressure(np.pi)
    s_hat = np.array([0.0, 0.0, 1.0])  # Sun over the cargo bay
    f = hm.srp_force_B(p, s_hat, normals, area, k)
    assert_allclose(f, [0.0, 0.0, -p * 1.40 * 367.0], rtol=1e-14)
    assert_allclose(hm.srp_force_B(p, s_hat, normals, area, k, sunlit=False), 0.0, atol=0)
    # MODEL.md section 10: about 1e-6 N on DICE
    assert 1e-7 < 22.7 * np.linalg.norm(f) / 68500 < 1e-5


def test_flat_plate_srp_limits():
    normals, area, _, _ = _table()
    s_hat = np.array([0.0, 0.0, 1.0])
    zeros = np.zeros(6)
    absorb = hm.srp_force_flat_plate_B(1.0, s_hat, normals, area, zeros, zeros)
    assert_allclose(absorb, [0, 0, -367.0], rtol=1e-14)  # black plate: P A along -s
    mirror = hm.srp_force_flat_plate_B(1.0, s_hat, normals, area, np.ones(6), zeros)
    assert_allclose(mirror, [0, 0, -2 * 367.0], rtol=1e-14)  # mirror at normal incidence: 2 P A


def test_euler_equations_closed_form():
    w = np.array([0.1, 0.2, 0.3])
    i = np.diag([1.0, 2.0, 3.0])
    expected = np.array([(2 - 3) * 0.2 * 0.3 / 1, (3 - 1) * 0.3 * 0.1 / 2, (1 - 2) * 0.1 * 0.2 / 3])
    assert_allclose(hm.euler_angular_acceleration(w, 0.0, i), expected, rtol=1e-14)


def _torque_free_host(dice, w0, steps=4000, dt=0.5):
    s = dice.with_overrides(
        {f"disturbances.{k}.enabled": False for k in ("drag", "srp", "gravity_gradient")}
    )
    cfg = params.host_config(s)
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    hs, _ = propagate_host(cfg, steps, dt, state=np.concatenate([q0, w0]))
    return cfg, hs


def test_host_torque_free_precession_conserves_momentum_and_energy(dice):
    # Invariant: without torques, |H| and the kinetic energy are conserved and H is fixed in I.
    w0 = np.array([0.01, 0.002, -0.003])
    cfg, hs = _torque_free_host(dice, w0)
    i = cfg.inertia_B
    w = hs.omega_B
    h_B = w @ i
    energy = 0.5 * np.einsum("ti,ij,tj->t", w, i, w)
    dcm_IB = np.swapaxes(dcm_from_quat(hs.quat_BI), -1, -2)
    h_I = matvec(dcm_IB, h_B)
    assert_allclose(
        h_I, np.broadcast_to(h_I[0], h_I.shape), rtol=0, atol=1e-9 * np.abs(h_I[0]).max()
    )
    assert_allclose(energy, energy[0], rtol=1e-10)
    assert np.ptp(w, axis=0).max() > 2e-3  # it really precesses


def test_host_rk4_converges_at_fourth_order(dice):
    w0 = np.array([0.01, 0.002, -0.003])
    finals = []
    for dt in (2.0, 1.0, 0.5):
        steps = int(400 / dt)
        _, hs = _torque_free_host(dice, w0, steps, dt)
        finals.append(hs.omega_B[-1])
    e1 = np.linalg.norm(finals[0] - finals[2])
    e2 = np.linalg.norm(finals[1] - finals[2])
    assert 12 < e1 / e2 < 20  # (2^4 - 1) / (1 - 2^-4) * ... ~ 17 for a 4th-order method


def test_host_kernel_matches_numpy_models(dice):
    # The compiled host kernel against the numpy reference models, at 1e-12.
    cfg = params.host_config(dice)
    hs, _ = propagate_host(cfg, 50, 1.0)
    dcm_BO = hs.dcm_BO
    from middeck.engine.host import environment

    t = np.arange(101) * 0.5
    rho, lit, sun_O, vrel_O = environment(cfg, t)
    v_B = matvec(dcm_BO, vrel_O)
    speed = np.linalg.norm(v_B, axis=-1)
    f_drag = hm.drag_force_B(
        rho, speed, v_B / speed[:, None], cfg.normals_B, cfg.areas, cfg.drag_cd
    )
    f_srp = hm.srp_force_B(
        orb.solar_pressure(cfg.phase_of_year),
        matvec(dcm_BO, sun_O),
        cfg.normals_B,
        cfg.areas,
        cfg.solar_k,
        lit,
    )
    nadir = matvec(dcm_BO, [0.0, 0.0, 1.0])
    t_gg = hm.gravity_gradient_torque_B(cfg.mean_motion, nadir, cfg.inertia_B)
    assert_allclose(hs.force_drag, f_drag, rtol=1e-12, atol=1e-12 * np.abs(f_drag).max())
    assert_allclose(hs.force_srp, f_srp, rtol=1e-12, atol=1e-12 * np.abs(f_srp).max())
    assert_allclose(hs.torque_gg, t_gg, rtol=1e-10, atol=1e-12)
    assert_allclose(hs.torque_drag, hm.cp_torque_B(cfg.r_cp_B, f_drag), rtol=1e-12, atol=1e-14)
    assert_allclose(hs.nadir_B, nadir, atol=1e-14)
    alpha = hm.euler_angular_acceleration(
        hs.omega_B, hs.torque_drag + hs.torque_srp + hs.torque_gg, cfg.inertia_B
    )
    total = hs.alpha_drag + hs.alpha_srp + hs.alpha_gg + hs.alpha_gyro
    assert_allclose(total, alpha, rtol=1e-10, atol=1e-20)


def test_ideal_hold_keeps_the_nominal_attitude(dice):
    s = dice.with_overrides({"host.rotation": "ideal_hold"})
    hs, _ = propagate_host(params.host_config(s), 420, 1.0)
    assert_allclose(hs.dcm_BO, np.broadcast_to(hm.dcm_BO_lvlh(1, 4), hs.dcm_BO.shape), atol=1e-12)
    assert np.all(hs.alpha_drag == 0) and np.any(hs.torque_drag != 0)


def test_inertial_hold_turns_at_minus_n_relative_to_O(dice):
    s = dice.with_overrides(
        {
            "host.attitude.mode": "inertial",
            "host.rotation": "ideal_hold",
            "host.attitude.euler321_deg": [10.0, 20.0, 30.0],
        }
    )
    cfg = params.host_config(s)
    hs, _ = propagate_host(cfg, 100, 1.0)
    t = np.arange(201) * 0.5
    expected = cfg.dcm_BO0 @ np.swapaxes(orb.dcm_OI(t, cfg.mean_motion), -1, -2)
    assert_allclose(hs.dcm_BO, expected, atol=1e-12)
    assert_allclose(hs.omega_B, 0.0, atol=0)

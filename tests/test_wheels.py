"""Reaction wheels: dynamics, friction and limits, profiles, momentum management, requirements.

Oracles written from the physics, not from the module: the total angular momentum in I and the
kinetic-energy balance (invariants), the gyrostat's closed forms (spin-up ramp, precession),
friction spin-downs, scipy's chirp and interpolation, Basilisk's published rules for momentum
management, and the thrusters' pure-torque authority from the allocation's own linear programme.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.signal import chirp
from scipy.spatial.transform import Rotation

import middeck
from middeck import params
from middeck.core import wheels as wh
from middeck.core.allocation import authority_signed
from middeck.io.tables import torque_table_from_csv
from middeck.scenario.loader import ScenarioError, list_presets, load_scenario

DICE_I = np.diag([0.0477, 0.00923, 0.00923])  # [kg m^2] MODEL.md section 12 (rotors locked)
J = 2.387e-5  # [kg m^2] 15 mN m s at 6000 rpm (BCT RWP015, Basilisk simIncludeRW)
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dice-wheels.toml"


def _four_wheels(**kw):
    """Three orthogonal wheels and a skewed fourth, with friction, as a kernel bundle."""
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    args = dict(
        viscous=[5e-8, 4e-8, 6e-8, 5e-8],
        coulomb=[5e-5, 4e-5, 3e-5, 2e-5],
        smoothing=[1.0, 0.5, 2.0, 1.5],
        initial_speed=[10.0, -20.0, 5.0, 30.0],
    )
    args.update(kw)
    return wh.make_wheel_params(DICE_I, axes, [J, 1.1 * J, 0.9 * J, 1.3 * J], 1e-3, 628.3, **args)


def _qmul(p, q):
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return np.array(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ]
    )


def _qdot(q, w):
    """Scalar-last kinematics for a body-frame rate: 1/2 q * (w, 0)."""
    return 0.5 * _qmul(q, np.append(w, 0.0))


def _rk4(f, y, t0, t1, n):
    h = (t1 - t0) / n
    for i in range(n):
        t = t0 + i * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


# --------------------------------------------------------------------------- dynamics
def _cabin_rate(t):
    """A cabin (B = C) turning with a time-varying rate: omega_BI and alpha_BI in B."""
    w = np.array([1e-3 * math.sin(0.1 * t), 1.2e-3, 5e-4 + 2e-5 * t])
    a = np.array([1e-4 * math.cos(0.1 * t), 0.0, 2e-5])
    return w, a


def _relative_rhs(p, u_motor):
    """The middeck relative-rate equations with wheels, in a turning cabin, no external torque.

    State: q_BI (4), q_DC (4), omega_DC_D (3), wheel speeds (W). The source torques are the
    flyer kernel's: T = -I alpha_D + I (w_dc x w_bd) - w_di x I w_di (engine/flyer.py).
    """
    nw = p.spin_inertia.size

    def f(t, y):
        q_bi, q_dc, w_dc, om = y[:4], y[4:8], y[8:11], y[11:]
        w_b, a_b = _cabin_rate(t)
        dcm_CD = Rotation.from_quat(q_dc).as_matrix()
        w_bd = dcm_CD.T @ w_b
        a_d = dcm_CD.T @ a_b
        w_di = w_dc + w_bd
        torque = -DICE_I @ a_d + DICE_I @ np.cross(w_dc, w_bd) - np.cross(w_di, DICE_I @ w_di)
        u = u_motor(t) + wh.friction_torque(om, p.viscous, p.coulomb, p.smoothing)
        tau_w, beta = wh.relative_rate_terms(p.axes_D, p.spin_inertia, w_dc, w_bd, a_d, om, u)
        dw = p.inv_inertia_s_D @ (torque + tau_w)
        dom = wh.wheel_accelerations(p.axes_D, p.spin_inertia, u, dw + beta)
        return np.concatenate([_qdot(q_bi, w_b), _qdot(q_dc, w_dc), dw, dom])

    assert nw == p.axes_D.shape[0]
    return f


def _momentum_I(p, y, t):
    q_bi, q_dc, w_dc, om = y[:4], y[4:8], y[8:11], y[11:]
    w_b, _ = _cabin_rate(t)
    dcm_CD = Rotation.from_quat(q_dc / np.linalg.norm(q_dc)).as_matrix()
    dcm_IB = Rotation.from_quat(q_bi / np.linalg.norm(q_bi)).as_matrix()
    w_di = w_dc + dcm_CD.T @ w_b
    return dcm_IB @ dcm_CD @ wh.total_momentum(DICE_I, p.axes_D, p.spin_inertia, w_di, om)


def test_wheel_spun_up_in_a_torque_free_flyer_conserves_momentum_in_a_turning_cabin():
    # Invariant: no external torque on the free-flyer, so H in I is constant, whatever the
    # cabin does and whatever the motors and the friction do (internal torques). Four wheels,
    # one skewed, spun up by sines through the Coulomb zone; the cabin's rate varies in time.
    p = _four_wheels()

    def u_motor(t):
        return 8e-4 * np.sin(np.array([0.3, 0.5, 0.7, 0.2]) * t + np.array([0, 1, 2, 3]))

    rhs = _relative_rhs(p, u_motor)
    q0 = Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_quat()
    y0 = np.concatenate([[0, 0, 0, 1.0], q0, [0.02, -0.01, 0.03], p.initial_speed])
    sol = solve_ivp(rhs, (0.0, 60.0), y0, method="DOP853", rtol=1e-13, atol=1e-15, dense_output=1)
    h0 = _momentum_I(p, y0, 0.0)
    drift = max(np.linalg.norm(_momentum_I(p, sol.sol(t), t) - h0) for t in np.linspace(0, 60, 61))
    assert np.linalg.norm(h0) > 1e-3  # [N m s] the wheels hold most of it
    assert drift <= 1e-12 * np.linalg.norm(h0) + 1e-16, drift
    # the motors did something: the wheel speeds changed by tens of rad/s
    assert np.ptp(sol.y[11:], axis=1).min() > 5.0


def test_kinetic_energy_changes_by_the_motor_power_alone():
    # Invariant: with no external torque, dT/dt = sum_i u_i Omega_i (T = 1/2 w.I_s w +
    # 1/2 sum J (a.w + Omega)^2), at random states, for the inertial form.
    rng = np.random.default_rng(7)
    p = _four_wheels()
    for _ in range(20):
        w = rng.normal(0, 0.05, 3)
        om = rng.normal(0, 100, 4)
        u = rng.normal(0, 1e-3, 4)
        dw, dom = wh.body_derivatives(DICE_I, p.axes_D, p.spin_inertia, w, om, u, np.zeros(3))
        spin = p.axes_D @ w + om  # absolute spin rates
        d_energy = w @ p.inertia_s_D @ dw + np.sum(p.spin_inertia * spin * (p.axes_D @ dw + dom))
        assert abs(d_energy - u @ om) <= 1e-12 * np.sum(np.abs(u * om))


def test_relative_form_is_the_inertial_form():
    # The relative-rate equation (what the kernel integrates) gives the same inertial angular
    # acceleration as the rigid body with wheels, at random states and cabin motions.
    rng = np.random.default_rng(3)
    p = _four_wheels()
    for _ in range(20):
        w_dc, w_bd = rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3)
        alpha = rng.normal(0, 1e-3, 3)
        om, u = rng.normal(0, 100, 4), rng.normal(0, 1e-3, 4)
        tau_ext = rng.normal(0, 1e-4, 3)
        w_di = w_dc + w_bd
        beta = alpha + np.cross(w_bd, w_dc)  # d/dt in D of omega_BI
        torque = tau_ext - DICE_I @ beta - np.cross(w_di, DICE_I @ w_di)
        tau_w, beta_w = wh.relative_rate_terms(p.axes_D, p.spin_inertia, w_dc, w_bd, alpha, om, u)
        dw_dc = np.linalg.solve(p.inertia_s_D, torque + tau_w)
        dw, dom = wh.body_derivatives(DICE_I, p.axes_D, p.spin_inertia, w_di, om, u, tau_ext)
        assert_allclose(beta_w, beta, rtol=0, atol=1e-18)
        assert_allclose(dw_dc + beta, dw, rtol=1e-12, atol=1e-15)
        assert_allclose(
            wh.wheel_accelerations(p.axes_D, p.spin_inertia, u, dw_dc + beta), dom, rtol=1e-12
        )


def test_constant_wheel_torque_gives_the_linear_rate_ramp():
    # Closed form: body at rest, one wheel on the principal axis z, constant motor torque u:
    # omega_z = -u t / (I_z - J), Omega = u t I_z / (J (I_z - J)); H stays zero. The same in a
    # cabin turning steadily about z (omega_DC is then the same ramp).
    u0 = 4e-4
    p = wh.make_wheel_params(DICE_I, [[0, 0, 1.0]], J, 1e-3, 1e9)
    iz = DICE_I[2, 2]
    for w_cabin in (0.0, 1.2e-3):

        def f(t, y, w_cabin=w_cabin):
            w_bd = np.array([0.0, 0.0, w_cabin])
            w_di = y[:3] + w_bd
            torque = DICE_I @ np.cross(y[:3], w_bd) - np.cross(w_di, DICE_I @ w_di)
            u = np.array([u0])
            tau_w, beta = wh.relative_rate_terms(
                p.axes_D, p.spin_inertia, y[:3], w_bd, np.zeros(3), y[3:], u
            )
            dw = p.inv_inertia_s_D @ (torque + tau_w)
            return np.concatenate(
                [dw, wh.wheel_accelerations(p.axes_D, p.spin_inertia, u, dw + beta)]
            )

        t = 30.0
        y = _rk4(f, np.zeros(4), 0.0, t, 30)
        assert_allclose(y[:3], [0, 0, -u0 * t / (iz - J)], rtol=1e-13, atol=1e-17)
        assert_allclose(y[3], u0 * t * iz / (J * (iz - J)), rtol=1e-13)
        assert abs(iz * y[2] + J * y[3]) <= 1e-15  # no momentum from nowhere


def test_spinning_wheel_precesses_under_a_transverse_rate():
    # Closed form (gyrostat, axisymmetric body): DICE is symmetric about x (I_y = I_z), a wheel
    # along x holds h = J Omega, omega_x = 0: the transverse rate turns at lambda = h / I_y,
    # omega_y = w0 cos(lambda t), omega_z = w0 sin(lambda t); Omega and omega_x stay put.
    om0, w0 = 500.0, 0.01
    p = wh.make_wheel_params(DICE_I, [[1.0, 0, 0]], J, 1e-3, 1e9)
    lam = J * om0 / DICE_I[1, 1]

    def f(t, y):
        u = np.zeros(1)
        tau_w, beta = wh.relative_rate_terms(
            p.axes_D, p.spin_inertia, y[:3], np.zeros(3), np.zeros(3), y[3:], u
        )
        dw = p.inv_inertia_s_D @ (-np.cross(y[:3], DICE_I @ y[:3]) + tau_w)
        return np.concatenate([dw, wh.wheel_accelerations(p.axes_D, p.spin_inertia, u, dw + beta)])

    t_end = 3 * 2 * math.pi / lam  # three precession periods (about 14.6 s)
    sol = solve_ivp(f, (0, t_end), [0, w0, 0, om0], method="DOP853", rtol=1e-12, atol=1e-15)
    t = sol.t[-1]
    assert_allclose(sol.y[:3, -1], [0, w0 * math.cos(lam * t), w0 * math.sin(lam * t)], atol=1e-11)
    assert abs(sol.y[3, -1] - om0) < 1e-9


def test_no_wheels_change_nothing():
    p = wh.make_wheel_params(DICE_I, np.zeros((0, 3)), [], [], [])
    assert_allclose(p.inv_inertia_s_D, np.linalg.inv(DICE_I), rtol=1e-15)
    tau, beta = wh.relative_rate_terms_kernel(
        p, (0.1, 0.2, 0.3), (1e-3, 0.0, 0.0), (1e-5, 0.0, 0.0), 1.0, np.zeros(0), np.zeros(0)
    )
    assert tau == (0.0, 0.0, 0.0)


def test_rotors_heavier_than_the_body_are_refused():
    with pytest.raises(ValueError, match="positive definite"):
        wh.make_wheel_params(DICE_I, [[0, 1.0, 0]], 0.01, 1e-3, 600.0)


# --------------------------------------------------------------------------- friction, limits
def test_friction_values():
    b, c, ws = 5e-8, 5e-5, 1.0
    s = np.linspace(-700, 700, 2801)
    f = wh.friction_torque(s, b, c, ws)
    assert_allclose(f, -wh.friction_torque(-s, b, c, ws), atol=1e-20)  # odd
    assert np.all(np.abs(f) <= c + b * np.abs(s) + 1e-18)  # never beyond Coulomb + viscous
    assert np.all(f * s <= 0)  # always opposes the motion
    out = np.abs(s) >= ws
    assert_allclose(f[out], -(b * s[out] + c * np.sign(s[out])), rtol=1e-15)
    eps = 1e-9
    assert abs(wh.friction_torque(ws - eps, b, c, ws) - wh.friction_torque(ws, b, c, ws)) < 1e-12
    assert wh.friction_torque(0.0, b, c, ws) == 0.0
    assert wh.friction_torque(0.0, b, c, 0.0) == 0.0  # exact sign: sign(0) = 0
    assert wh.friction_torque(1e-6, b, c, 0.0) == pytest.approx(-(c + b * 1e-6), rel=1e-15)


def test_friction_spin_down_with_the_body_held():
    # Closed forms with the body held (omega_dot = 0): viscous alone decays as
    # Omega0 exp(-b t / J); Coulomb alone falls linearly at c / J and stops at zero.
    b, c = 2e-7, 5e-5

    def run(visc, coul, om0, t_end):
        def f(t, y):
            u = wh.friction_torque(y, visc, coul, 1.0)
            return wh.wheel_accelerations([[0, 0, 1.0]], [J], u, np.zeros(3))

        return solve_ivp(f, (0, t_end), [om0], method="DOP853", rtol=1e-12, atol=1e-12).y[0, -1]

    assert_allclose(run(b, 0.0, 300.0, 60.0), 300.0 * math.exp(-b * 60.0 / J), rtol=1e-9)
    assert_allclose(run(0.0, c, 300.0, 60.0), 300.0 - c * 60.0 / J, rtol=1e-10)
    t_stop = J * 300.0 / c  # 143 s
    assert abs(run(0.0, c, 300.0, t_stop + 30.0)) < 1e-6  # at rest, inside the linear zone


def test_torque_and_speed_saturation():
    u_max, s_max = 1e-3, 628.3
    assert wh.motor_torque(5e-3, 0.0, u_max, s_max) == u_max
    assert wh.motor_torque(-5e-3, 0.0, u_max, s_max) == -u_max
    assert wh.motor_torque(4e-4, 100.0, u_max, s_max) == 4e-4
    # at the limit: no torque that spins further out, any torque that slows the wheel
    assert wh.motor_torque(4e-4, s_max, u_max, s_max) == 0.0
    assert wh.motor_torque(-4e-4, s_max, u_max, s_max) == -4e-4
    assert wh.motor_torque(-4e-4, -s_max - 1, u_max, s_max) == 0.0
    assert wh.motor_torque(3e-3, -s_max, u_max, s_max) == u_max
    rng = np.random.default_rng(1)
    u = rng.normal(0, 2e-3, 500)
    s = rng.uniform(-700, 700, 500)
    got = np.array([wh.motor_torque_kernel(a, b, u_max, s_max) for a, b in zip(u, s, strict=True)])
    assert_allclose(got, wh.motor_torque(u, s, u_max, s_max), rtol=0, atol=0)
    assert np.all(np.abs(got) <= u_max)


# --------------------------------------------------------------------------- profiles
def test_profile_edges_land_on_integer_steps():
    # 0.3 / 0.1 = 2.9999999999999996 in floating point: the step still starts at k = 3
    dt = 0.1
    prof = wh.TorqueProfile(1, (wh.ProfileComponent("step", 0, 2e-4, start=0.3, stop=0.7),))
    u = wh.profile_torque(prof, np.arange(10), dt)[:, 0]
    assert_allclose(u, [0, 0, 0, 2e-4, 2e-4, 2e-4, 2e-4, 0, 0, 0], rtol=0, atol=0)
    assert wh.first_step(0.3, 0.1) == 3.0 and wh.first_step(0.31, 0.1) == 4.0


def test_profile_sine_and_chirp_closed_forms_at_integer_steps():
    dt = 0.1
    sine = wh.ProfileComponent("sine", 0, 3e-4, start=20.0, frequency=0.05, phase=0.4)
    ch = wh.ProfileComponent(
        "chirp", 1, 2e-4, start=150.0, stop=250.0, frequency=0.02, end_frequency=0.5, phase=0.3
    )
    prof = wh.TorqueProfile(2, (sine, ch))
    k = np.array([200, 1234, 10**7 + 3])
    t = k * dt  # the integer clock: t = k dt, never accumulated
    u = wh.profile_torque(prof, k, dt)
    assert_allclose(u[:, 0], 3e-4 * np.sin(2 * np.pi * 0.05 * (t - 20.0) + 0.4), rtol=1e-12)
    kc = np.arange(1500, 2500, 7)
    uc = wh.profile_torque(prof, kc, dt)[:, 1]
    ref = 2e-4 * chirp(kc * dt - 150.0, 0.02, 100.0, 0.5, method="linear", phi=np.degrees(0.3) - 90)
    assert_allclose(uc, ref, rtol=0, atol=1e-15)  # [N m]
    assert np.all(wh.profile_torque(prof, np.array([1499, 2500]), dt)[:, 1] == 0.0)


def test_profile_table_is_exact_at_knots_linear_between_and_zero_outside(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time_s,RWz,RWx\n1.0,0.0,1e-4\n2.5,4e-4,0.0\n4.0,-2e-4,3e-4\n")
    t, names, u = torque_table_from_csv(path.read_text())
    assert names == ["RWz", "RWx"] and u.shape == (3, 2)
    torque = np.zeros((3, 3))
    torque[:, 2], torque[:, 0] = u[:, 0], u[:, 1]
    dt = 0.1
    for hold in (False, True):
        prof = wh.TorqueProfile(3, table=wh.TorqueTable(t, torque, hold))
        k = np.arange(0, 60)
        got = wh.profile_torque(prof, k, dt)
        at_knots = got[[10, 25, 40]]
        assert_allclose(at_knots, torque, rtol=0, atol=0)  # exact at a knot
        assert np.all(got[k < 10] == 0) and np.all(got[k > 40] == 0)
        if hold:
            assert_allclose(got[30], torque[1], rtol=0, atol=0)
        else:
            assert_allclose(got[:, 2], np.interp(k * dt, t, torque[:, 2], 0, 0), atol=1e-19)


def test_compiled_profile_matches_numpy(tmp_path):
    rng = np.random.default_rng(5)
    comps = (
        wh.ProfileComponent("step", 0, 2e-4, start=0.35, stop=9.95),
        wh.ProfileComponent("sine", 1, -3e-4, start=1.0, frequency=0.7, phase=-1.0),
        wh.ProfileComponent("chirp", 2, 1e-4, start=2.0, stop=8.0, frequency=0.1, end_frequency=3),
        wh.ProfileComponent("step", 2, -1e-4, start=5.0),
    )
    for hold in (False, True):
        table = wh.TorqueTable([0.5, 1.25, 3.0, 7.7], rng.normal(0, 1e-4, (4, 3)), hold)
        prof = wh.TorqueProfile(3, comps, table)
        p = wh.make_wheel_params(DICE_I, np.eye(3), J, 1e-3, 628.3, profile=prof, dt=0.05)
        out = np.empty(3)
        for k in list(range(0, 220)) + [10**6, 10**9]:
            wh.wheel_profile_kernel(p, k, out)
            assert_allclose(out, wh.profile_torque(prof, k, 0.05), rtol=1e-12, atol=1e-18)


# --------------------------------------------------------------------------- management
def test_proportional_law_threshold_and_release():
    cap = np.full(3, np.inf)
    h = np.array([[4e-3, 0, 0], [6e-3, 0, 0], [3e-3, 0, 0], [2e-3, 0, 0]])
    prev = np.array([False, False, True, True])
    tau, on = wh.proportional_management(h, np.zeros(3), prev, 0.05, 5e-3, 2.5e-3, cap)
    assert on.tolist() == [False, True, True, False]  # starts above 5, holds above 2.5
    assert_allclose(tau[1], [-0.05 * 6e-3, 0, 0], rtol=1e-15)
    assert_allclose(tau[2], [-0.05 * 3e-3, 0, 0], rtol=1e-15)
    assert np.all(tau[[0, 3]] == 0)
    target = np.array([1e-3, -2e-3, 0.0])
    tau, on = wh.proportional_management(target + [0, 0, 5.01e-3], target, False, 0.1, 5e-3, 0, cap)
    assert on
    assert_allclose(tau, [0, 0, -0.1 * 5.01e-3], rtol=1e-12)


def test_dumping_cap_keeps_direction_and_stays_in_the_authority_octahedron():
    rng = np.random.default_rng(2)
    cap = np.array([7.8e-4, 7.5e-4, 1.25e-3])
    tau = rng.normal(0, 2e-3, (200, 3))
    got = wh.cap_torque(tau, cap)
    assert np.all(np.sum(np.abs(got) / cap, axis=-1) <= 1 + 1e-12)
    assert_allclose(np.cross(got, tau), 0, atol=1e-20)  # parallel
    assert np.all(np.sum(got * tau, axis=-1) >= 0)  # same sense
    small = tau * 1e-3
    assert_allclose(wh.cap_torque(small, cap), small, rtol=0, atol=0)
    for t_ in tau[:20]:
        assert_allclose(wh.cap_torque_kernel(tuple(t_), cap), wh.cap_torque(t_, cap), rtol=1e-15)


def test_impulse_form_delivers_basilisk_request_over_control_periods():
    # thrMomentumManagement: Delta H = -(|h| - h_min) h_hat above the threshold;
    # thrMomentumDumping: fire for one control period, rest maxCounterValue periods, repeat.
    ts, off = 0.1, 2
    cap = np.array([1e-2, 1e-2, 1e-2])
    h = np.array([9e-3, -6e-3, 2e-3])
    state = wh.initial_management_state()
    taus = []
    for _ in range(200):  # h held fixed: the request is not revised while it is delivered
        tau, state = wh.impulse_management(h, np.zeros(3), state, 5e-3, 2.5e-3, cap, off, ts)
        taus.append(tau)
        if state[wh.MS_ACTIVE] == 0:
            break
    taus = np.array(taus)
    n = np.linalg.norm(h)
    assert_allclose(taus.sum(axis=0) * ts, -(n - 2.5e-3) * h / n, rtol=1e-12)
    firing = np.flatnonzero(np.any(taus != 0, axis=1))
    assert np.all(np.diff(firing) == off + 1)  # on-fraction 1 / (1 + off)
    assert np.all(np.sum(np.abs(taus) / cap, axis=-1) <= 1 + 1e-12)
    # below the threshold nothing is requested
    tau, st = wh.impulse_management(
        h * 0.3, np.zeros(3), wh.initial_management_state(), 5e-3, 2.5e-3, cap, off, ts
    )
    assert np.all(tau == 0) and np.all(st == 0)


@pytest.mark.parametrize("form", ["proportional", "impulse"])
def test_compiled_management_matches_numpy(form):
    rng = np.random.default_rng(11)
    m = wh.Management(form, 0.07, 4e-3, 1e-3, (1e-4, 0, -2e-4), (8e-4, 7e-4, 1.2e-3), 1)
    p = wh.make_wheel_params(DICE_I, np.eye(3), J, 1e-3, 628.3, management=m)
    st_k = wh.initial_management_state()
    st_n = wh.initial_management_state()
    h = np.zeros(3)
    for _ in range(300):
        h = h + rng.normal(0, 1e-3, 3)
        tau_k = wh.management_kernel(p, tuple(h), 0.1, st_k)
        if form == "proportional":
            tau_n, on = wh.proportional_management(
                h, p.target_D, st_n[0] != 0, p.gain, p.threshold, p.release, p.torque_cap_D
            )
            st_n[0] = float(on)
        else:
            tau_n, st_n = wh.impulse_management(
                h, p.target_D, st_n, p.threshold, p.release, p.torque_cap_D, p.off_periods, 0.1
            )
        assert_allclose(tau_k, tau_n, rtol=1e-12, atol=1e-20)
        assert_allclose(st_k, st_n, rtol=1e-12, atol=1e-20)


@pytest.mark.parametrize("mode", ["experiment", "attitude_control"])
def test_compiled_wheel_control_matches_numpy(mode):
    rng = np.random.default_rng(13)
    prof = wh.TorqueProfile(
        4,
        (
            wh.ProfileComponent("step", 3, 6e-4, start=1.0),
            wh.ProfileComponent("sine", 0, 9e-4, frequency=0.3),
        ),
    )
    m = wh.Management("proportional", 0.2, 2e-3, 1e-3, (0, 0, 0), (8e-4, 7e-4, 1.2e-3))
    p = _four_wheels(mode=mode, management=m, profile=prof)
    st_k = wh.initial_management_state()
    st_n = wh.initial_management_state()
    u_k, work = np.empty(4), np.empty(4)
    for k in range(0, 400, 10):
        speed = rng.uniform(-700, 700, 4)
        tau_att = rng.normal(0, 1e-3, 3)
        thr_k, att_k = wh.wheel_control_kernel(p, k, 1.0, tuple(tau_att), speed, st_k, u_k, work)
        u_n, thr_n, att_n, st_n = wh.wheel_control(p, k, 1.0, tau_att, speed, st_n)
        assert_allclose(u_k, u_n, rtol=1e-12, atol=1e-18)
        assert_allclose(thr_k, thr_n, rtol=1e-12, atol=1e-18)
        assert_allclose(att_k, att_n, rtol=1e-12, atol=1e-18)
        assert_allclose(st_k, st_n)


def test_modes_split_the_work():
    # experiment: the thrusters take the attitude torque; attitude_control: the wheels do
    # (A A^+ tau = tau for three independent axes). Management in both: the wheels' momentum
    # change A u_m equals the thrusters' added pure torque, so the body feels nothing from it.
    axes = np.eye(3)[:2]  # two wheels only: z stays with the thrusters
    pinv = np.linalg.pinv(axes.T)
    tau_att = np.array([1e-4, -2e-4, 3e-4])
    tau_m = np.array([-5e-5, 1e-5, 7e-5])
    u, thr = wh.wheel_commands(wh.MODE_EXPERIMENT, axes, pinv, np.zeros(2), tau_att, tau_m)
    assert_allclose(u, tau_m[:2], rtol=1e-15)
    assert_allclose(thr, tau_att + [tau_m[0], tau_m[1], 0], rtol=1e-15)
    u, thr = wh.wheel_commands(wh.MODE_ATTITUDE, axes, pinv, np.zeros(2), tau_att, tau_m)
    assert_allclose(-u @ axes + tau_m * [1, 1, 0], tau_att * [1, 1, 0], rtol=1e-14)
    assert_allclose(thr, [tau_m[0], tau_m[1], tau_att[2]], rtol=1e-14, atol=1e-20)
    # body torque: wheels' reaction -A u plus the thrusters: the attitude torque, exactly
    assert_allclose(-u @ axes + thr, tau_att, rtol=1e-14)


def _momentum_history(p, seconds, ts=0.1):
    """Wheel momentum with the body held ideally (thrusters match every torque), per period."""
    speed = p.initial_speed.copy()
    st = wh.initial_management_state()
    u, work = np.empty(3), np.empty(3)
    ratio = round(ts / p.dt)
    out = []
    for k in range(0, round(seconds / p.dt), ratio):
        wh.wheel_control_kernel(p, k, ts, (0.0, 0.0, 0.0), speed, st, u, work)
        speed = speed + u / p.spin_inertia * ts  # no friction here: exact for the held torque
        out.append(speed.copy())
    return np.array(out)


def test_example_profile_saturates_without_dumping_and_not_with_it():
    s = load_scenario(EXAMPLE)
    p = params.wheel_params(s)
    with_dump = _momentum_history(p, 300.0)
    without = _momentum_history(p._replace(management=wh.MGMT_OFF), 300.0)
    assert wh.peak_speed_fraction(without, p.speed_limit, axis=0)[2] >= 1.0
    frac = wh.peak_speed_fraction(with_dump, p.speed_limit, axis=0)
    assert np.all(frac < 0.7), frac
    # steady state of dh/dt = u - K h during the step: h = u / K = 8 mN m s
    h_z = with_dump[1300, 2] * p.spin_inertia[2]  # t = 130 s, 110 s into the step
    assert abs(h_z - 4e-4 / 0.05) < 1e-4  # [N m s]


# --------------------------------------------------------------------------- requirements
def test_time_to_dump_a_full_wheel_from_the_pure_torque_authority(dice):
    # Reference case: MODEL.md section 14 gives 2.49e-3 N m of pure torque about z for the thesis
    # geometry; a full 15 mN m s wheel on z empties in 15e-3 / 2.49e-3 = 6.0 s. The wheel
    # module's LP along any direction agrees with the allocation's per-axis LP.
    b = params.allocation_map(dice)
    lo, hi = params.thruster_bounds(dice)
    along = wh.pure_torque_authority(b, hi, lo)
    assert_allclose(along, authority_signed(b, hi, lo)[0, 3:], rtol=1e-9)
    assert abs(along[2] - 2.49e-3) < 0.01e-3
    t = wh.full_wheel_dump_time([J], [628.3], [along[2]])
    assert_allclose(t, J * 628.3 / along[2], rtol=1e-15)
    assert 5.9 < t[0] < 6.1
    # convexity: along a diagonal, at least the octahedron through the axis authorities
    d = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    diag = wh.pure_torque_authority(b, hi, lo, d)[0]
    assert diag >= 1 / np.sum(np.abs(d) / along) * (1 - 1e-9)


def test_capped_proportional_dump_time_closed_form():
    # e_dot = -min(K e, tau_max), from a full wheel to the release level, against scipy
    gain, r = 0.05, 2.5e-3
    for h0, tau_max in ((15e-3, 7.8e-4), (15e-3, 3e-4), (4e-3, 1e-3), (2e-3, 1e-3)):
        expect = wh.dump_time_proportional(h0, r, gain, tau_max)
        if h0 <= r:
            assert expect == 0.0
            continue

        def hit(t, y):
            return y[0] - r

        hit.terminal = True
        sol = solve_ivp(
            lambda t, y, tm=tau_max: [-min(gain * y[0], tm)],
            (0, 1e4),
            [h0],
            events=hit,
            rtol=1e-12,
            atol=1e-15,
            max_step=0.5,
        )
        assert_allclose(sol.t_events[0][0], expect, rtol=1e-8)


def test_requirement_helpers():
    cap = wh.momentum_capacity(
        np.array([[1, 0, 0], [0, 1, 0], [1, 1, 0]]) / [[1], [1], [2**0.5]],
        [J, J, 2 * J],
        [600.0, 600.0, 300.0],
    )
    assert_allclose(cap, [J * 600 + 2 * J * 300 / 2**0.5, J * 600 + 2 * J * 300 / 2**0.5, 0])
    assert_allclose(
        wh.dumping_margin([1.5e-3, 1.5e-3, 2.5e-3], [2e-4, -2e-4, 0], [6.5e-4, 1.3e-3, 0]),
        [2.0, 1.0, np.inf],
    )
    speed = np.array([[0, 100, -650], [300, -50, 10]])
    assert_allclose(wh.peak_speed_fraction(speed, [600, 200, 650]), [0.5, 0.5, 1.0])
    assert wh.dump_time(1e-2, 0.0) == np.inf


def test_example_budget(dice):
    s = load_scenario(EXAMPLE)
    budget = params.wheel_budget(s, peak_torque_D=(1.6e-4, 1.6e-4, 1.6e-4))
    assert_allclose(budget["capacity_D"], J * 628.3, rtol=1e-12)
    assert np.all(budget["margin_D"] >= 1.0)  # thesis peak real torque 1.6e-4 N m (MODEL.md 17)
    assert np.all(budget["full_dump_time"] < 15.0)
    # below saturation (x, z) the law's time is ln(h_full / release) / K; on y the cap
    # (half of 1.499 mN m) is just below K h_full = 0.7499 mN m: a short saturated stretch
    law = budget["full_dump_time_law"]
    assert_allclose(law[[0, 2]], math.log(J * 628.3 / 2.5e-3) / 0.05, rtol=1e-9)
    assert law[1] > law[0] and abs(law[1] - law[0]) < 1e-3 * law[0]
    # no thrusters, no dumping: the margin is negative and a full wheel never empties
    off = params.wheel_budget(s.with_overrides({"thrusters.enabled": False}), (1.6e-4,) * 3)
    assert np.all(off["margin_D"] < 0) and np.all(np.isinf(off["full_dump_time"]))


# --------------------------------------------------------------------------- kernels, shapes
def test_compiled_dynamics_match_numpy():
    rng = np.random.default_rng(17)
    p = _four_wheels()
    f_out = np.empty(4)
    a_out = np.empty(4)
    for _ in range(50):
        w_dc, w_bd, alpha = rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3), rng.normal(0, 1e-3, 3)
        om, um = rng.uniform(-700, 700, 4), rng.normal(0, 1e-3, 4)
        om[0] = rng.uniform(-1.5, 1.5)  # inside a friction zone
        oo = float(rng.integers(0, 2))
        wh.rotor_torques_kernel(p, um, om, f_out)
        u = um + wh.friction_torque(om, p.viscous, p.coulomb, p.smoothing)
        assert_allclose(f_out, u, rtol=1e-12, atol=1e-20)
        tau_k, beta_k = wh.relative_rate_terms_kernel(
            p, tuple(w_dc), tuple(w_bd), tuple(alpha), oo, om, u
        )
        tau_n, beta_n = wh.relative_rate_terms(
            p.axes_D, p.spin_inertia, w_dc, w_bd, alpha, om, u, oo
        )
        assert_allclose(tau_k, tau_n, rtol=1e-12, atol=1e-20)
        assert_allclose(beta_k, beta_n, rtol=1e-12, atol=1e-20)
        assert_allclose(
            wh.wheel_momentum_kernel(p, om),
            wh.wheel_momentum(p.axes_D, p.spin_inertia, om),
            rtol=1e-12,
        )
        wdot = rng.normal(0, 1e-2, 3)
        wh.wheel_accelerations_kernel(p, u, tuple(wdot), a_out)
        assert_allclose(
            a_out, wh.wheel_accelerations(p.axes_D, p.spin_inertia, u, wdot), rtol=1e-12
        )
        t = rng.normal(0, 1e-3, 3)
        assert_allclose(
            wh.apply_inverse_inertia_kernel(p, tuple(t)), p.inv_inertia_s_D @ t, rtol=1e-12
        )
        for i in range(4):
            assert wh.friction_torque_kernel(
                om[i], p.viscous[i], p.coulomb[i], p.smoothing[i]
            ) == pytest.approx(
                float(wh.friction_torque(om[i], p.viscous[i], p.coulomb[i], p.smoothing[i])),
                rel=1e-12,
                abs=0,
            )


@pytest.mark.parametrize("batch", [(), (5,), (2, 5)])
def test_batch_shapes(batch):
    rng = np.random.default_rng(19)
    p = _four_wheels()
    w = rng.normal(0, 0.05, batch + (3,))
    om = rng.normal(0, 100, batch + (4,))
    u = rng.normal(0, 1e-3, batch + (4,))
    assert wh.wheel_momentum(p.axes_D, p.spin_inertia, om).shape == batch + (3,)
    assert wh.friction_torque(om, p.viscous, p.coulomb, p.smoothing).shape == batch + (4,)
    assert wh.motor_torque(u, om, p.torque_limit, p.speed_limit).shape == batch + (4,)
    dw, dom = wh.body_derivatives(
        DICE_I, p.axes_D, p.spin_inertia, w, om, u, np.zeros(batch + (3,))
    )
    assert dw.shape == batch + (3,) and dom.shape == batch + (4,)
    tau, beta = wh.relative_rate_terms(p.axes_D, p.spin_inertia, w, w * 0.1, w * 0.01, om, u)
    assert tau.shape == batch + (3,) and beta.shape == batch + (3,)
    # each batch element equals the unbatched call
    flat_w, flat_om, flat_u = w.reshape(-1, 3), om.reshape(-1, 4), u.reshape(-1, 4)
    for n in range(flat_w.shape[0]):
        one, _ = wh.body_derivatives(
            DICE_I, p.axes_D, p.spin_inertia, flat_w[n], flat_om[n], flat_u[n], np.zeros(3)
        )
        assert_allclose(dw.reshape(-1, 3)[n], one, rtol=1e-14)
    h = rng.normal(0, 5e-3, batch + (3,))
    tau_m, on = wh.proportional_management(
        h, np.zeros(3), np.zeros(batch, bool), 0.05, 5e-3, 2e-3, p.torque_cap_D
    )
    assert tau_m.shape == batch + (3,) and on.shape == batch
    tau_i, st = wh.impulse_management(
        h, np.zeros(3), np.zeros(batch + (wh.N_MGMT_STATE,)), 5e-3, 2e-3, np.full(3, 1e-3), 1, 0.1
    )
    assert tau_i.shape == batch + (3,) and st.shape == batch + (wh.N_MGMT_STATE,)
    k = rng.integers(0, 1000, batch)
    prof = wh.TorqueProfile(4, (wh.ProfileComponent("sine", 1, 1e-4, frequency=0.2),))
    assert wh.profile_torque(prof, k, 0.1).shape == batch + (4,)


# --------------------------------------------------------------------------- scenario
def test_presets_carry_no_wheels_and_the_example_builds():
    for name in list_presets():
        assert not middeck.preset(name).wheels.enabled
        assert not middeck.preset(name).wheels.units
    s = load_scenario(EXAMPLE)
    assert [u.name for u in s.wheels.units] == ["RWx", "RWy", "RWz"]
    p = params.wheel_params(s)
    assert p.axes_D.shape == (3, 3) and p.profile_rows.shape == (3, wh.N_PROFILE_COLS)
    assert_allclose(p.torque_cap_D, 0.5 * params.axis_authority(s)[3:], rtol=1e-15)
    assert_allclose(p.inertia_s_D, DICE_I - J * np.eye(3), rtol=1e-15)
    # the TOML dump of the example loads back to the same scenario
    assert s.with_overrides({}) == s


def test_wheel_table_from_csv(tmp_path):
    (tmp_path / "prof.csv").write_text("time_s,RWz\n0,0\n10,5e-4\n20,0\n")
    (tmp_path / "s.toml").write_text(
        f'extends = "{EXAMPLE}"\n'
        '[wheels.experiment.table]\ncsv = "prof.csv"\ninterpolation = "hold"\n'
    )
    s = load_scenario(tmp_path / "s.toml")
    tb = s.wheels.experiment.table
    assert tb.source == "CSV prof.csv" and tb.columns == ["RWz"] and tb.time_s == [0, 10, 20]
    p = params.wheel_params(s)
    out = np.empty(3)
    wh.wheel_profile_kernel(p, 150, out)  # t = 15 s: held at the 10 s row (plus the terms)
    ref = wh.profile_torque(params.wheel_profile(s), 150, 0.1)
    assert_allclose(out, ref, rtol=1e-15)
    assert ref[2] == 5e-4  # the table alone: the RWz step starts at 20 s


@pytest.mark.parametrize(
    "override, key",
    [
        ({"wheels.units": []}, "wheels.units"),
        ({"wheels.experiment.terms[0].wheel": "RWq"}, "wheels.experiment.terms[0].wheel"),
        ({"wheels.management.release_Nms": 0.01}, "wheels.management.release_Nms"),
        ({"wheels.units[1].spin_inertia_kg_m2": 0.01}, "wheels.units[1].spin_inertia_kg_m2"),
        (
            {"wheels.units[0].coulomb_smoothing_rad_s": 0.01},
            "wheels.units[0].coulomb_smoothing_rad_s",
        ),
        ({"wheels.units[2].initial_speed_rad_s": 700.0}, "wheels.units[2].initial_speed_rad_s"),
        ({"wheels.experiment.terms[2].stop_s": 100.0}, "wheels.experiment.terms[2].stop_s"),
    ],
)
def test_bad_wheel_inputs_name_their_key(override, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario(EXAMPLE, override)
    assert err.value.key == key, err.value

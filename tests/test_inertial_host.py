"""Full 6-DOF inertial host propagation (engine/inertial_host.py, benchmark B1)."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from middeck import params
from middeck.core import host as hm
from middeck.core.constants import MU_EARTH
from middeck.core.rotations import dcm_from_quat
from middeck.engine.inertial_host import initial_inertial_state, propagate_inertial_host

ATM = (2.5e-10, 200e3, 40e3)  # rho0 [kg/m^3], h0 [m], H [m]


@pytest.fixture(scope="module")
def config(dice):
    return params.host_config(dice)


def _energy(s):
    """Specific orbital energy [J/kg]."""
    r = np.linalg.norm(s.r_BN_N, axis=-1)
    return 0.5 * np.sum(s.v_BN_N**2, axis=-1) - MU_EARTH / r


def _random_states(config, rng, k):
    """k states near the orbit with random attitudes and rates."""
    x0 = initial_inertial_state(config)
    out = []
    for _ in range(k):
        x = x0.copy()
        x[0:3] = rng.normal(size=3) * 7.0e6
        x[3:6] = rng.normal(size=3) * 5.0e3
        q = rng.normal(size=4)
        x[6:10] = q / np.linalg.norm(q)
        x[10:13] = rng.normal(size=3) * 1e-2
        out.append(x)
    return out


def _core_loads(config, x):
    """Drag force, drag torque and gravity-gradient torque of the numpy reference models."""
    r, v, q = x[0:3], x[3:6], x[6:10]
    dcm_BN = dcm_from_quat(q)
    rmag = np.linalg.norm(r)
    speed = np.linalg.norm(v)
    rho0, h0, scale = ATM
    rho = rho0 * np.exp(-(rmag - config.earth_radius - h0) / scale)
    f = hm.drag_force_B(
        rho, speed, dcm_BN @ v / speed, config.normals_B, config.areas, config.drag_cd
    )
    n = math.sqrt(MU_EARTH / rmag**3)
    t_gg = hm.gravity_gradient_torque_B(n, dcm_BN @ (-r / rmag), config.inertia_B)
    return rho, f, hm.cp_torque_B(config.r_cp_B, f), t_gg


# --------------------------------------------------------------------------- closed form
def test_circular_orbit_stays_circular_with_keplerian_period(config):
    cfg = dataclasses.replace(config, drag_on=False, gg_on=False)
    r0 = cfg.radius
    period = 2.0 * math.pi * math.sqrt(r0**3 / MU_EARTH)  # [s], 5310 s at 200 km
    dt = 1.0
    s = propagate_inertial_host(cfg, int(period / dt) + 2, dt, atmosphere=ATM)
    r = np.linalg.norm(s.r_BN_N, axis=-1)
    assert np.max(np.abs(r / r0 - 1.0)) < 1e-6
    # the orbit lies in the x-z plane of N; time of one full turn by linear interpolation
    angle = np.unwrap(np.arctan2(s.r_BN_N[:, 0], -s.r_BN_N[:, 2]))
    i = int(np.argmax(angle >= 2.0 * math.pi))
    frac = (2.0 * math.pi - angle[i - 1]) / (angle[i] - angle[i - 1])
    t_turn = s.t_s[i - 1] + frac * dt
    assert abs(t_turn - period) < 1e-6  # [s]; RK4 at dt = 1 s gives ~2e-10 s
    assert_allclose(s.r_BN_N[:, 1], 0.0, atol=1e-6)  # [m] stays in the orbit plane


def test_initial_state_is_the_lvlh_attitude_on_a_circular_orbit(config):
    x = initial_inertial_state(config)
    r = config.radius
    assert_allclose(x[0:3], [0.0, 0.0, -r], atol=0)
    assert_allclose(x[3:6], [math.sqrt(MU_EARTH / r), 0.0, 0.0], rtol=1e-15)
    assert_allclose(dcm_from_quat(x[6:10]), config.dcm_BO0, atol=1e-15)
    n = math.sqrt(MU_EARTH / r**3)
    assert_allclose(x[10:13], config.dcm_BO0 @ [0.0, -n, 0.0], atol=1e-18)  # [rad/s]


# --------------------------------------------------------------------------- reference
def test_loads_at_the_initial_state_match_the_numpy_models(config, rng):
    for x in _random_states(config, rng, 5):
        s = propagate_inertial_host(config, 0, 0.1, atmosphere=ATM, state=x)
        rho, f, t_drag, t_gg = _core_loads(config, x)
        assert_allclose(s.density[0], rho, rtol=1e-12)
        assert_allclose(s.force_drag_B[0], f, rtol=0, atol=1e-12 * np.linalg.norm(f))
        assert_allclose(s.torque_drag_B[0], t_drag, rtol=0, atol=1e-12 * np.linalg.norm(t_drag))
        assert_allclose(s.torque_gg_B[0], t_gg, rtol=0, atol=1e-12 * np.linalg.norm(t_gg))


def test_loads_at_state_match_the_numpy_models_along_the_run(config):
    s = propagate_inertial_host(config, 200, 0.5, atmosphere=ATM, record_every=50, loads_at="state")
    assert s.t_s.shape == (5,)
    assert_allclose(s.t_s, [0.0, 25.0, 50.0, 75.0, 100.0], atol=0)
    for i in range(5):
        x = np.concatenate([s.r_BN_N[i], s.v_BN_N[i], s.q_BN[i], s.omega_BN_B[i]])
        rho, f, _, t_gg = _core_loads(config, x)
        assert_allclose(s.density[i], rho, rtol=1e-12)
        assert_allclose(s.force_drag_B[i], f, rtol=0, atol=1e-12 * np.linalg.norm(f))
        # the nominal attitude puts a principal axis on the vertical: |T_gg| grows from 0
        scale = max(np.linalg.norm(t_gg), 1e-6)  # [N m]
        assert_allclose(s.torque_gg_B[i], t_gg, rtol=0, atol=1e-12 * scale)


def test_density_is_held_over_each_step(config):
    """Basilisk's semantics: the density of the state at the start of a step drives the step."""
    s = propagate_inertial_host(config, 20, 0.1, atmosphere=ATM)
    rho0, h0, scale = ATM
    alt = np.linalg.norm(s.r_BN_N, axis=-1) - config.earth_radius
    rho_state = rho0 * np.exp(-(alt - h0) / scale)
    assert_allclose(s.density[0], rho_state[0], rtol=1e-14)
    assert_allclose(s.density[1:], rho_state[:-1], rtol=1e-14)
    # the loads of the last stage are those of a state within O(dt^3) of the step's end
    at_state = propagate_inertial_host(config, 20, 0.1, atmosphere=ATM, loads_at="state")
    assert_allclose(s.torque_gg_B, at_state.torque_gg_B, rtol=0, atol=1e-9)  # [N m]


def test_switches_remove_the_loads(config):
    cfg = dataclasses.replace(config, drag_on=False, gg_on=False)
    x = _random_states(cfg, np.random.default_rng(1), 1)[0]
    s = propagate_inertial_host(cfg, 3, 0.1, atmosphere=ATM, state=x)
    assert np.all(s.force_drag_B == 0.0) and np.all(s.torque_gg_B == 0.0)
    with pytest.raises(ValueError, match="loads_at"):
        propagate_inertial_host(cfg, 3, 0.1, atmosphere=ATM, loads_at="midpoint")


# --------------------------------------------------------------------------- invariants
def test_orbit_energy_and_angular_momentum_are_conserved_without_drag(config):
    cfg = dataclasses.replace(config, drag_on=False)
    s = propagate_inertial_host(cfg, 5400, 1.0, atmosphere=ATM)
    e = _energy(s)
    h = np.cross(s.r_BN_N, s.v_BN_N)
    # relative drift over one orbit at dt = 1 s (measured ~1e-14: round-off, RK4 error ~1e-15)
    assert np.max(np.abs(e / e[0] - 1.0)) < 1e-12
    assert np.max(np.linalg.norm(h - h[0], axis=-1)) / np.linalg.norm(h[0]) < 1e-12


def test_drag_removes_orbital_energy(config):
    s = propagate_inertial_host(config, 1000, 1.0, atmosphere=ATM)
    e = _energy(s)
    assert np.all(np.diff(e) < 0.0)


def test_torque_free_rotation_conserves_energy_and_angular_momentum(config, rng):
    cfg = dataclasses.replace(config, drag_on=False, gg_on=False)
    x = initial_inertial_state(cfg)
    x[10:13] = rng.normal(size=3) * 0.01  # [rad/s] tumbling
    s = propagate_inertial_host(cfg, 2000, 0.1, atmosphere=ATM, state=x)
    inertia = cfg.inertia_B
    w = s.omega_BN_B
    energy = 0.5 * np.einsum("ti,ij,tj->t", w, inertia, w)
    h_N = np.einsum("tji,tj->ti", dcm_from_quat(s.q_BN), w @ inertia.T)
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-12
    assert np.max(np.linalg.norm(h_N - h_N[0], axis=-1)) / np.linalg.norm(h_N[0]) < 1e-12
    assert_allclose(np.linalg.norm(s.q_BN, axis=-1), 1.0, atol=1e-15)


def test_rk4_converges_at_fourth_order(config):
    """Errors shrink by 2^4 per halving of dt: orbit against the closed form, attitude against
    a fine-step run (drag off: the held density would make the drag term first order)."""
    cfg = dataclasses.replace(config, drag_on=False)
    t_end = 4000.0  # [s]
    r0 = cfg.radius
    n = math.sqrt(MU_EARTH / r0**3)
    exact = r0 * np.array([math.sin(n * t_end), 0.0, -math.cos(n * t_end)])
    x = initial_inertial_state(cfg)
    x[10:13] += [1e-4, 2e-3, -5e-4]  # [rad/s] away from the nominal rate: a busy attitude
    ref = propagate_inertial_host(cfg, 16000, 0.25, atmosphere=ATM, state=x).state
    pos_err, att_err = [], []
    for dt in (40.0, 20.0, 10.0):
        end = propagate_inertial_host(cfg, round(t_end / dt), dt, atmosphere=ATM, state=x).state
        pos_err.append(np.linalg.norm(end[0:3] - exact))
        att_err.append(np.linalg.norm(end[10:13] - ref[10:13]))
    for err in (pos_err, att_err):
        order = np.log2(np.array(err[:-1]) / np.array(err[1:]))
        assert np.all((order > 3.7) & (order < 4.3)), (err, order)

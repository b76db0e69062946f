"""Full 6-DOF host propagation in an inertial frame: orbit and attitude together (benchmark B1).

:mod:`middeck.engine.host` rotates the host along a prescribed circular orbit. This module instead
integrates the host's translation and rotation together, as a general-purpose spacecraft
simulator does, so that middeck can be compared step by step with one (Basilisk's ``spacecraft``
with ``GravityGradientEffector``, ``exponentialAtmosphere`` and ``facetDragDynamicEffector``).

Frames: N is inertial and coincides with the orbit frame O at t = 0 (x_N along the initial
velocity, z_N to the initial nadir, y_N = minus the orbit normal), the convention of
:mod:`middeck.core.orbit`. B is the host body frame with its origin at the CM. ``q_BN`` is
scalar-last and maps B components to N: ``v_N = R(q_BN) v_B`` (:func:`middeck.engine.vec.qrotate`).

State ``[r_BN_N (3) [m], v_BN_N (3) [m/s], q_BN (4), omega_BN_B (3) [rad/s]]``, advanced by
classical fixed-step RK4 with the equations

* ``r_dot = v``, ``v_dot = -mu r / |r|^3 + R(q) F_drag_B / m``,
* ``q_dot = 1/2 q * (omega, 0)``, ``omega_dot = I^-1 (T_gg + T_drag - omega x I omega)``,
* ``T_gg = 3 mu / |r|^3 r_hat_B x (I r_hat_B)``, ``r_hat_B = R(q)^T r / |r|``,
* ``F_drag_B = -1/2 rho |v|^2 sum_k C_D,k A_k max(0, n_k . v_hat_B) v_hat_B``,
  ``v_hat_B = R(q)^T v / |v|``, ``T_drag = r_CP x F_drag_B``,
* ``rho = rho0 exp(-(|r| - R_E - h0) / H)``.

Basilisk's semantics, reproduced on purpose (see ``benchmarks/b1_basilisk.py``):

* The density is an environment message that Basilisk's atmosphere module writes once per task
  step from the spacecraft state message of the previous step, and the drag effector reads it
  once per step. So rho is evaluated at the state at the *start* of each step and held over its
  four RK4 stages. Gravity, gravity gradient and the drag geometry (attitude, velocity) are
  evaluated at every stage from the stage state.
* Basilisk's effectors keep the force and torque of the last derivative evaluation, which is the
  fourth RK4 stage (state ``y_n + dt k3`` at ``t_n + dt``), not the state the step ends on; that
  is what its loggers record at ``t_(n+1)``. With ``loads_at="last_stage"`` (default) the recorded
  loads follow that convention; ``loads_at="state"`` re-evaluates them (density included) at the
  recorded state. The sample at t = 0 is the evaluation at the initial state either way.

Assumptions and limitations
---------------------------
* Point-mass Earth (no J2), no third bodies, no solar radiation pressure, no atmosphere rotation
  (the velocity relative to the air is the inertial velocity) and an isothermal exponential
  atmosphere.
* Rigid host of constant mass; the CM is the body origin and the inertia is about the CM.
* Always free drift: ``config.rotation`` (ideal hold) and SRP settings are not used.
* Flat facets with fixed outward normals, no self-shadowing, one centre of pressure for all.
* Gravity gradient to first order in body size / orbit radius.
* Holding the density over a step makes the drag term first order in dt (the density error is
  ``dt d(rho)/dt``); everything else is fourth order. This is Basilisk's choice, kept to compare
  with it; in benchmark B1 (200 km, dt = 0.1 s) the density changes by at most 7e-7 relative
  over one step.
* The quaternion is normalised after each step (Basilisk integrates MRPs instead); the two agree
  to round-off, the RK4 truncation error of either being far below it at these rates.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..bundles.host import InertialHostParams
from ..core import constants as const
from . import vec
from .flyer import _pack

LOADS_AT = ("last_stage", "state")
N_LOADS = 10
"""Columns of the recorded loads: force_drag_B (3), torque_drag_B (3), torque_gg_B (3), rho."""


class InertialHostSeries(NamedTuple):
    """Recorded host history at ``t = i * record_every * dt``, i = 0 .. N - 1.

    ``force_drag_B`` [N], ``torque_drag_B`` and ``torque_gg_B`` [N m] are in B; ``density``
    [kg/m^3] is the density the loads were evaluated with (held over the step that produced the
    sample). ``state`` (13,) is the state after the last step, to continue with.
    """

    t_s: np.ndarray
    r_BN_N: np.ndarray
    v_BN_N: np.ndarray
    q_BN: np.ndarray
    omega_BN_B: np.ndarray
    force_drag_B: np.ndarray
    torque_drag_B: np.ndarray
    torque_gg_B: np.ndarray
    density: np.ndarray
    state: np.ndarray


@nb.njit(cache=True, inline="always")
def _loads(r, v, q, rho, p):
    """Drag force in B [N], drag torque [N m], gravity-gradient torque [N m] at one state."""
    f_drag = (0.0, 0.0, 0.0)
    if p.drag_on:
        v_B = vec.qrotate_inv(q, v)
        speed = vec.norm(v_B)
        if speed > 1e-12:
            v_hat = vec.scale(1.0 / speed, v_B)
            area = 0.0
            nrm = p.normals_B
            for k in range(nrm.shape[0]):
                c = nrm[k, 0] * v_hat[0] + nrm[k, 1] * v_hat[1] + nrm[k, 2] * v_hat[2]
                if c > 0.0:
                    area += p.cd_area[k] * c
            f_drag = vec.scale(-0.5 * rho * speed * speed * area, v_hat)
    t_drag = vec.cross(p.r_cp_B, f_drag)
    t_gg = (0.0, 0.0, 0.0)
    if p.gg_on:
        rmag = vec.norm(r)
        r_hat = vec.qrotate_inv(q, vec.scale(1.0 / rmag, r))
        t_gg = vec.scale(
            3.0 * p.mu / (rmag * rmag * rmag), vec.cross(r_hat, vec.mat(p.inertia_B, r_hat))
        )
    return f_drag, t_drag, t_gg


@nb.njit(cache=True, inline="always")
def _rhs(r, v, q, w, rho, p):
    """State derivatives and the loads at one stage."""
    f_drag, t_drag, t_gg = _loads(r, v, q, rho, p)
    rmag = vec.norm(r)
    g = vec.scale(-p.mu / (rmag * rmag * rmag), r)
    a = vec.add(g, vec.qrotate(q, vec.scale(1.0 / p.mass, f_drag)))
    torque = vec.sub(vec.add(t_gg, t_drag), vec.cross(w, vec.mat(p.inertia_B, w)))
    return v, a, vec.qdot(q, w), vec.mat(p.inv_inertia_B, torque), f_drag, t_drag, t_gg


@nb.njit(cache=True, inline="always")
def _density(r, p):
    # Basilisk's operation order: rho_base * exp(-altitude / H)
    return p.base_density * math.exp(-(vec.norm(r) - p.earth_radius) / p.scale_height)


@nb.njit(cache=True, inline="always")
def _comb3(a, b, c, d, h, y):
    """``y + h (a/6 + b/3 + c/3 + d/6)``, summed in Basilisk's order."""
    s = 1.0 / 6.0
    t = 1.0 / 3.0
    return (
        y[0] + h * (a[0] * s + b[0] * t + c[0] * t + d[0] * s),
        y[1] + h * (a[1] * s + b[1] * t + c[1] * t + d[1] * s),
        y[2] + h * (a[2] * s + b[2] * t + c[2] * t + d[2] * s),
    )


@nb.njit(cache=True, inline="always")
def _comb4(a, b, c, d, h, y):
    s = 1.0 / 6.0
    t = 1.0 / 3.0
    return (
        y[0] + h * (a[0] * s + b[0] * t + c[0] * t + d[0] * s),
        y[1] + h * (a[1] * s + b[1] * t + c[1] * t + d[1] * s),
        y[2] + h * (a[2] * s + b[2] * t + c[2] * t + d[2] * s),
        y[3] + h * (a[3] * s + b[3] * t + c[3] * t + d[3] * s),
    )


@nb.njit(cache=True, inline="always")
def _store_loads(out, i, f, td, tg, rho):
    for c in range(3):
        out[i, c] = f[c]
        out[i, 3 + c] = td[c]
        out[i, 6 + c] = tg[c]
    out[i, 9] = rho


@nb.njit(cache=True)
def inertial_host_kernel(state, n_steps, dt, p, record_every, loads_at_state, out_state, out_loads):
    """Advance ``state`` (13,) by ``n_steps`` RK4 steps of ``dt`` [s], in place.

    ``p`` is an :class:`InertialHostParams`. Sample i (steps ``i * record_every``) goes to
    ``out_state[i]`` (13,) and ``out_loads[i]`` (N_LOADS,); both arrays need
    ``n_steps // record_every + 1`` rows. See the module docstring for which stage the loads
    come from.
    """
    r = (state[0], state[1], state[2])
    v = (state[3], state[4], state[5])
    q = (state[6], state[7], state[8], state[9])
    w = (state[10], state[11], state[12])
    h = dt  # (h / 2) k == h (k / 2) exactly, so the stages match Basilisk's y + h (a k)
    rho = _density(r, p)
    f, td, tg = _loads(r, v, q, rho, p)
    _pack(out_state[0], r, v, q, w)
    _store_loads(out_loads, 0, f, td, tg, rho)
    for step in range(1, n_steps + 1):
        rho = _density(r, p)
        k1r, k1v, k1q, k1w, _, _, _ = _rhs(r, v, q, w, rho, p)
        k2r, k2v, k2q, k2w, _, _, _ = _rhs(
            vec.axpy(0.5 * h, k1r, r),
            vec.axpy(0.5 * h, k1v, v),
            vec.qaxpy(0.5 * h, k1q, q),
            vec.axpy(0.5 * h, k1w, w),
            rho,
            p,
        )
        k3r, k3v, k3q, k3w, _, _, _ = _rhs(
            vec.axpy(0.5 * h, k2r, r),
            vec.axpy(0.5 * h, k2v, v),
            vec.qaxpy(0.5 * h, k2q, q),
            vec.axpy(0.5 * h, k2w, w),
            rho,
            p,
        )
        k4r, k4v, k4q, k4w, f, td, tg = _rhs(
            vec.axpy(h, k3r, r),
            vec.axpy(h, k3v, v),
            vec.qaxpy(h, k3q, q),
            vec.axpy(h, k3w, w),
            rho,
            p,
        )
        r = _comb3(k1r, k2r, k3r, k4r, h, r)
        v = _comb3(k1v, k2v, k3v, k4v, h, v)
        q = vec.qnormalize(_comb4(k1q, k2q, k3q, k4q, h, q))
        w = _comb3(k1w, k2w, k3w, k4w, h, w)
        if step % record_every == 0:
            i = step // record_every
            _pack(out_state[i], r, v, q, w)
            if loads_at_state:
                rho = _density(r, p)
                f, td, tg = _loads(r, v, q, rho, p)
            _store_loads(out_loads, i, f, td, tg, rho)
    _pack(state, r, v, q, w)


def initial_inertial_state(config, mu: float = const.MU_EARTH) -> np.ndarray:
    """Host state (13,) at t = 0 on the circular orbit of radius ``config.radius``.

    N coincides with the orbit frame O at t = 0, so ``r_BN_N = (0, 0, -r)``, ``v_BN_N = (V, 0, 0)``
    with ``V = sqrt(mu / r)``, ``q_BN`` is the quaternion of ``config.dcm_BO0`` and the host turns
    with O: ``omega_BN_B = dcm_BO0 (0, -n, 0)``, ``n = sqrt(mu / r^3)`` (zero rate in the
    ``"inertial"`` attitude mode).

    Parameters
    ----------
    config : :class:`middeck.engine.host.HostConfig` (uses ``radius`` [m] and ``dcm_BO0``).
    mu : [m^3/s^2] gravitational parameter.
    """
    from ..core.rotations import quat_from_dcm

    r = float(config.radius)
    n = math.sqrt(mu / r**3)
    w = np.asarray(config.dcm_BO0, dtype=float) @ np.array([0.0, -n, 0.0])
    if config.attitude_mode == "inertial":
        w = np.zeros(3)
    q = quat_from_dcm(np.asarray(config.dcm_BO0, dtype=float))
    return np.concatenate([[0.0, 0.0, -r], [math.sqrt(mu / r), 0.0, 0.0], q, w])


def propagate_inertial_host(
    config,
    n_steps: int,
    dt: float,
    atmosphere=(2.5e-10, 200e3, 40e3),
    record_every: int = 1,
    *,
    mu: float = const.MU_EARTH,
    state: np.ndarray | None = None,
    loads_at: str = "last_stage",
) -> InertialHostSeries:
    """Propagate the host's orbit and attitude in N with RK4 (see the module docstring).

    Parameters
    ----------
    config : :class:`middeck.engine.host.HostConfig`: mass [kg], ``inertia_B`` [kg m^2] about the
        CM, ``r_cp_B`` [m] from the CM, ``normals_B``, ``areas`` [m^2], ``drag_cd``,
        ``earth_radius`` [m], and the switches ``drag_on`` and ``gg_on``.
    n_steps : number of steps.
    dt : [s] step.
    atmosphere : ``(rho0 [kg/m^3], h0 [m], H [m])``: ``rho = rho0 exp(-(h - h0) / H)`` at the
        altitude ``h = |r| - earth_radius``.
    record_every : record every this many steps (n_steps // record_every + 1 samples).
    mu : [m^3/s^2] gravitational parameter.
    state : initial state (13,), default :func:`initial_inertial_state`.
    loads_at : ``"last_stage"`` (Basilisk's convention: loads of the last RK4 stage of the step
        that ends at the sample) or ``"state"`` (re-evaluated at the sample's state).

    Returns
    -------
    :class:`InertialHostSeries`.
    """
    if loads_at not in LOADS_AT:
        raise ValueError(f"loads_at must be one of {LOADS_AT}, got {loads_at!r}")
    n_steps = int(n_steps)
    record_every = int(record_every)
    if n_steps < 0 or record_every < 1:
        raise ValueError("n_steps must be >= 0 and record_every >= 1")
    rho0, h0, scale_height = (float(x) for x in atmosphere)
    x = initial_inertial_state(config, mu) if state is None else np.array(state, dtype=float)
    n_rec = n_steps // record_every + 1
    out_state = np.empty((n_rec, 13))
    out_loads = np.empty((n_rec, N_LOADS))
    inertia = np.ascontiguousarray(config.inertia_B, dtype=float)
    params = InertialHostParams(
        mu=float(mu),
        mass=float(config.mass),
        inertia_B=inertia,
        inv_inertia_B=np.linalg.inv(inertia),
        r_cp_B=np.asarray(config.r_cp_B, dtype=float),
        normals_B=np.ascontiguousarray(config.normals_B, dtype=float),
        cd_area=np.asarray(config.drag_cd, dtype=float) * np.asarray(config.areas, dtype=float),
        base_density=rho0 * math.exp(h0 / scale_height),
        scale_height=scale_height,
        earth_radius=float(config.earth_radius),
        drag_on=bool(config.drag_on),
        gg_on=bool(config.gg_on),
    )
    inertial_host_kernel(
        x, n_steps, float(dt), params, record_every, loads_at == "state", out_state, out_loads
    )
    return InertialHostSeries(
        t_s=np.arange(n_rec) * (record_every * float(dt)),
        r_BN_N=out_state[:, 0:3],
        v_BN_N=out_state[:, 3:6],
        q_BN=out_state[:, 6:10],
        omega_BN_B=out_state[:, 10:13],
        force_drag_B=out_loads[:, 0:3],
        torque_drag_B=out_loads[:, 3:6],
        torque_gg_B=out_loads[:, 6:9],
        density=out_loads[:, 9],
        state=x,
    )

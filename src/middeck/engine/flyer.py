"""The free-flyer's 6-DOF motion in the cabin: the per-source right-hand side and the RK4 kernel.

State per run (13 floats): ``r_FC_C`` (3) [m] CM position relative to home, ``v_FC_C`` (3) [m/s]
its rate in C, ``q_DC`` (4) the attitude of D relative to C (scalar-last; ``R(q_DC) = dcm_CD``) and
``omega_DC_D`` (3) [rad/s] the rate of D relative to C.

Every disturbance is evaluated at the free-flyer's current position, velocity and attitude, at each
RK4 stage, with the host quantities of :mod:`middeck.engine.host` at the stage's exact time, and
written in the order of the source registry :mod:`middeck.core.sources`.

The rotational equation is written for the relative rate, ``I omega_DC_dot = sum_s tau_s`` in D.
With ``omega_B`` the host's inertial rate, ``omega_n`` its nominal rate and ``d = omega_B -
omega_n`` (all in D), Euler's equation for ``omega_DI = omega_DC + omega_B`` gives

    I omega_DC_dot = tau_real - I alpha_B + I (omega_DC x omega_B) - omega_DI x I omega_DI

and the kinematic part splits exactly into (MODEL.md section 10, docs/model.md):

* ``orbital_offset``: ``L(omega_n)``, with ``L(w) = I (omega_DC x w) - omega_DC x I w - w x I
  omega_DC - w x I w``: the coupling with, and the co-rotation at, the nominal rate;
* ``host_rotation``: ``L(omega_B) - L(omega_n) - I alpha_gyro``, every term in d and the host's
  gyroscopic angular acceleration;
* ``flyer_gyroscopic``: ``-omega_DC x I omega_DC``, the free-flyer's own Euler term;
* ``drag``, ``srp``, ``gravity_gradient``: ``-I alpha_k`` (thesis ``frame.msf``);
* ``flyer_gravity_gradient``: ``3 n^2 c x (I c)``; ``air_jets``: the jet torque;
* ``air_field``: the drag of a gridded air field on the shell points, and its torque about the
  CM (:mod:`middeck.core.airfield`), at the stage's time.

Time. Every stage is evaluated at its own exact time, computed from the integer step k:
``t = k dt`` at the step's start, ``(2 k + 1) dt / 2`` at the two midpoints and ``(k + 1) dt`` at
its end (never accumulated), the instants of the host's half-step series.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..bundles.flyer import NO_JET_TABLE, FlyerParams  # noqa: F401
from ..core import sources as src
from ..core.airfield import (
    OUTSIDE_STOP,
    air_field_wrench_kernel,
    shell_outside_kernel,
)
from ..core.airjets import disc_intercept_kernel, heald_gain_kernel, tabulated_intercept_kernel
from ..core.cabin_drag import cabin_drag_kernel
from ..core.sources import N_SOURCES
from ..core.wheels import (
    relative_rate_terms_arrays,
    rotor_torques_arrays,
    wheel_accelerations_arrays,
    wheel_momentum_arrays,
)
from . import vec

SOURCES = src.NAMES
"""Disturbance source names, in the order of the kernel's per-source outputs."""

N_STATE = 13
JET_MODELS = ("momentum", "heald1997")

FAULT_NONE, FAULT_NONFINITE, FAULT_LEFT_CABIN, FAULT_LEFT_FIELD = 0, 1, 2, 3
"""The kernels' fault codes (a run's status)."""

STATUS = {
    FAULT_NONE: "ok",
    FAULT_NONFINITE: "non-finite",
    FAULT_LEFT_CABIN: "left the cabin",
    FAULT_LEFT_FIELD: "left the air field",
}
"""Every fault code with its name: the one table of a run's status (datasets, stores, the CLI)."""


@nb.njit(cache=True, error_model="numpy")
def jets_wrench(center, arm0, p):
    """Sum of the jet forces (C) and torques about the CM (C) on a disc centred at ``center``.

    ``arm0`` is the disc centre minus the CM, in C. With ``p.jet_fast`` the momentum model takes
    the intercept from the table (:func:`~middeck.core.airjets.tabulated_intercept_kernel`),
    which skips jets whose axis passes more than 6.5 sigma outside the rim.
    """
    # the loop takes the arrays, not p: numba reference-counts a tuple's arrays in a loop
    return _jets_sum(center, arm0, *_jet_arrays(p))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _jet_arrays(p):
    """The jets' arrays and settings of a FlyerParams, in the order the jet loops take them."""
    return (
        p.jet_origin_C,
        p.jet_axis_C,
        p.jet_flux,
        p.jet_core,
        p.jet_a,
        p.radius,
        p.jet_model,
        p.jet_stepped,
        p.jet_fast,
        p.jet_table,
    )


@nb.njit(cache=True, error_model="numpy")
def _jets_sum(center, arm0, origin, axes, flux, core, turb, radius, model, stepped, fast, table):
    f_tot = (0.0, 0.0, 0.0)
    t_tot = (0.0, 0.0, 0.0)
    inv_sqrt2 = 1.0 / math.sqrt(2.0)
    for j in range(origin.shape[0]):
        axis = (axes[j, 0], axes[j, 1], axes[j, 2])
        rel = vec.sub(center, (origin[j, 0], origin[j, 1], origin[j, 2]))
        y = vec.dot(rel, axis)
        if y <= 0.0:
            continue
        lateral = vec.axpy(-y, axis, rel)
        d = vec.norm(lateral)
        toward = (0.0, 0.0, 0.0) if d <= 0.0 else vec.scale(-1.0 / d, lateral)
        sig_u = max(y, core[j]) / (2.0 * turb[j])
        if model == 0:
            if fast:
                f, m1 = tabulated_intercept_kernel(d, radius, sig_u * inv_sqrt2, table)
                if f == 0.0:
                    continue
            else:
                f, m1 = disc_intercept_kernel(d, radius, sig_u / math.sqrt(2.0))
            force = vec.scale(f * flux[j], axis)
            torque = vec.scale(m1 * flux[j], vec.cross(toward, axis))
        else:
            ratio = 1.0 if y <= core[j] else core[j] / y
            w = 0.5 * (
                heald_gain_kernel((radius + d) / sig_u, stepped)
                + np.sign(radius - d) * heald_gain_kernel(abs(radius - d) / sig_u, stepped)
            )
            force = vec.scale(flux[j] * ratio * ratio * w, axis)
            torque = vec.cross(vec.scale(d, toward), force)
        f_tot = vec.add(f_tot, force)
        t_tot = vec.add(t_tot, torque)
    # the lever from the CM to the disc centre acts on the sum
    return f_tot, vec.add(t_tot, vec.cross(arm0, f_tot))


@nb.njit(cache=True, error_model="numpy")
def jets_at(r, q, p):
    """Jet force and torque about the CM, both in C, for the free-flyer at (r, q)."""
    cm = (p.cm_offset_D[0], p.cm_offset_D[1], p.cm_offset_D[2])
    return jets_at_arrays(r, q, cm, *_jet_arrays(p))


@nb.njit(cache=True, inline="always")
def _put(src_force, src_torque, i, on, force, torque, f_sum, t_sum):
    """Store source i's force and torque (scaled by its 0/1 switch) and add them to the sums."""
    fs = vec.scale(on[i], force)
    ts = vec.scale(on[i], torque)
    vec.store(src_force[i], fs)
    vec.store(src_torque[i], ts)
    return vec.add(f_sum, fs), vec.add(t_sum, ts)


@nb.njit(cache=True, error_model="numpy")
def jets_at_arrays(
    r, q, cm_offset, origin, axes, flux, core, turb, radius, model, stepped, fast, table
):
    """:func:`jets_at` with p's jet fields passed one by one, for a caller in a loop (a kernel
    that binds them once avoids numba's per-call reference counting of the tuple's arrays)."""
    arm0 = vec.scale(-1.0, vec.qrotate(q, cm_offset))
    return _jets_sum(
        vec.add(r, arm0), arm0, origin, axes, flux, core, turb, radius, model, stepped, fast, table
    )


@nb.njit(cache=True, inline="always")
def _rotation_coupling(inertia, w_dc, w):
    """``L(w) = I (w_dc x w) - w_dc x I w - w x I w_dc - w x I w``: the kinematic torque of a
    body turning at ``w_dc`` relative to a frame that turns at ``w`` (all in D)."""
    iw = vec.mat(inertia, w)
    return vec.sub(
        vec.sub(vec.mat(inertia, vec.cross(w_dc, w)), vec.cross(w_dc, iw)),
        vec.add(vec.cross(w, vec.mat(inertia, w_dc)), vec.cross(w, iw)),
    )


@nb.njit(cache=True, inline="always")
def _rotation_departure(inertia, w_dc, w_n, d):
    """``L(w_n + d) - L(w_n)``, expanded so that nothing cancels (all in D)."""
    iw_n = vec.mat(inertia, w_n)
    i_d = vec.mat(inertia, d)
    return vec.sub(
        vec.sub(vec.mat(inertia, vec.cross(w_dc, d)), vec.cross(w_dc, i_d)),
        vec.add(
            vec.add(vec.cross(d, vec.mat(inertia, w_dc)), vec.cross(w_n, i_d)),
            vec.add(vec.cross(d, iw_n), vec.cross(d, i_d)),
        ),
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def flyer_rhs(
    r, v, q, w_dc, j, hs, p, f_thr_D, t_thr_D, f_jet_C, t_jet_C, src_force, src_torque, t
):
    """Derivatives of the free-flyer state at host half-step index j, run time t [s].

    ``f_jet_C``, ``t_jet_C`` are the jet wrench at this state (see :func:`jets_at`); ``t`` is the
    stage's time, the instant of half-step j (module notes). Writes the per-source forces in C
    and equivalent torques in D, each ``(N_SOURCES, 3)`` in registry order, into ``src_force``
    and ``src_torque``; returns ``(r_dot, v_dot, q_dot, w_dot)``, ``w_dot = I^-1 sum_s tau_s``
    (:func:`flyer_loads`).
    """
    dr, dv, dq, t_sum = flyer_loads(
        r, v, q, w_dc, j, hs, p, f_thr_D, t_thr_D, f_jet_C, t_jet_C, src_force, src_torque, t
    )
    return dr, dv, dq, vec.mat(p.inv_inertia_D, t_sum)


@nb.njit(cache=True, error_model="numpy")
def flyer_loads(
    r, v, q, w_dc, j, hs, p, f_thr_D, t_thr_D, f_jet_C, t_jet_C, src_force, src_torque, t
):
    """:func:`flyer_rhs` before the inverse inertia: ``(r_dot, v_dot, q_dot, T)`` with
    ``T = t_thr_D + sum_s tau_s`` [N m] in D, the torque the locked-inertia equation
    ``I omega_DC_dot = T`` balances (the wheels' form divides by ``I_s`` instead)."""
    m = p.mass
    en = p.enabled
    inertia = p.inertia_D
    w_b = vec.load(hs.omega_B[j])
    w_n = vec.load(hs.omega_nominal_B[j])
    a_dr = vec.load(hs.alpha_drag[j])
    a_sr = vec.load(hs.alpha_srp[j])
    a_gg = vec.load(hs.alpha_gg[j])
    a_gy = vec.load(hs.alpha_gyro[j])
    z = vec.load(hs.nadir_B[j])
    n = hs.mean_motion
    R = vec.add(vec.load(p.r_home_B), r)
    # forces in B = C axes (MODEL.md 10)
    f_drag = vec.scale(-m, vec.add(vec.load(hs.a_drag[j]), vec.cross(a_dr, R)))
    f_srp = vec.scale(-m, vec.add(vec.load(hs.a_srp[j]), vec.cross(a_sr, R)))
    f_gg = vec.scale(-m, vec.cross(a_gg, R))
    d = vec.sub(w_b, w_n)
    wnxR = vec.cross(w_n, R)
    # -2 d x v - [w x (w x R) - w_n x (w_n x R)] with w = w_n + d, expanded
    centripetal = vec.add(
        vec.add(vec.cross(w_n, vec.cross(d, R)), vec.cross(d, wnxR)),
        vec.cross(d, vec.cross(d, R)),
    )
    f_hr = vec.scale(
        -m, vec.add(vec.add(vec.scale(2.0, vec.cross(d, v)), centripetal), vec.cross(a_gy, R))
    )
    tidal = vec.scale(-n * n, vec.axpy(-3.0 * vec.dot(R, z), z, R))
    nominal = vec.sub(vec.scale(-2.0, vec.cross(w_n, v)), vec.cross(w_n, wnxR))
    f_oo = vec.scale(m, vec.add(tidal, nominal))
    v_rel = vec.sub(v, vec.load(p.v_air_C))
    f_cab = cabin_drag_kernel(v_rel, p.air_density, p.drag_cd_area)
    # torques in D
    w_nd = vec.qrotate_inv(q, w_n)
    d_d = vec.qrotate_inv(q, d)
    t_drag = vec.scale(-1.0, vec.mat(inertia, vec.qrotate_inv(q, a_dr)))
    t_srp = vec.scale(-1.0, vec.mat(inertia, vec.qrotate_inv(q, a_sr)))
    t_gg = vec.scale(-1.0, vec.mat(inertia, vec.qrotate_inv(q, a_gg)))
    t_hr = vec.sub(
        _rotation_departure(inertia, w_dc, w_nd, d_d),
        vec.mat(inertia, vec.qrotate_inv(q, a_gy)),
    )
    t_oo = _rotation_coupling(inertia, w_dc, w_nd)
    c_d = vec.qrotate_inv(q, z)
    t_ffgg = vec.scale(3.0 * n * n, vec.cross(c_d, vec.mat(inertia, c_d)))
    t_gyro = vec.scale(-1.0, vec.cross(w_dc, vec.mat(inertia, w_dc)))
    t_jet = vec.qrotate_inv(q, t_jet_C)
    f_af, t_af_C, _ = air_field_wrench_kernel(r, v, q, w_dc, t, p.air_field)
    t_af = vec.qrotate_inv(q, t_af_C)
    zero = (0.0, 0.0, 0.0)
    sf, st = src_force, src_torque
    f_sum, t_sum = vec.qrotate(q, f_thr_D), t_thr_D
    f_sum, t_sum = _put(sf, st, src.I_DRAG, en, f_drag, t_drag, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_SRP, en, f_srp, t_srp, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_GRAVITY_GRADIENT, en, f_gg, t_gg, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_HOST_ROTATION, en, f_hr, t_hr, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_ORBITAL_OFFSET, en, f_oo, t_oo, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_FLYER_GRAVITY_GRADIENT, en, zero, t_ffgg, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_FLYER_GYROSCOPIC, en, zero, t_gyro, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_AIR_JETS, en, f_jet_C, t_jet, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_CABIN_DRAG, en, f_cab, zero, f_sum, t_sum)
    f_sum, t_sum = _put(sf, st, src.I_AIR_FIELD, en, f_af, t_af, f_sum, t_sum)
    return v, vec.scale(1.0 / m, f_sum), vec.qdot(q, w_dc), t_sum


class WheelStage(NamedTuple):
    """The reaction wheels as the free-flyer's right-hand side sees them (docs/wheels.md), SI.

    Bound once per chunk from a :class:`~middeck.core.wheels.WheelParams` and the run's state
    (W wheels); :func:`rk4_finish` advances ``speed`` in place.
    """

    axes: np.ndarray  # (W, 3) unit spin axes in D
    spin_inertia: np.ndarray  # (W,) [kg m^2] rotor inertia J about its axis
    viscous: np.ndarray  # (W,) [N m s/rad]
    coulomb: np.ndarray  # (W,) [N m]
    smoothing: np.ndarray  # (W,) [rad/s]
    inv_inertia_s: np.ndarray  # (3, 3) (I - sum_i J_i a_i a_i^T)^-1
    motor: np.ndarray  # (W,) [N m] motor torques, held over the step
    speed: np.ndarray  # (W,) [rad/s] speeds relative to the body at the step's start
    work: np.ndarray  # (4, W): a stage's speed rates, the RK4 sum, a stage's speeds, net torques
    held: bool  # speeds held by their motors (a survey): only -omega_DI x h reaches the body


@nb.njit(cache=True, error_model="numpy")
def flyer_wheel_rhs(
    r, v, q, w_dc, speed, j, hs, p, wh, f_thr_D, t_thr_D, f_jet_C, t_jet_C, src_force,
    src_torque, t, speed_dot,
):  # fmt: skip
    """:func:`flyer_rhs` of a free-flyer with reaction wheels at speeds ``speed`` (W,).

    The relative-rate form with wheels (docs/wheels.md, :mod:`middeck.core.wheels`)::

        I_s omega_DC_dot = T + tau_w,   Omega_dot_i = u_i / J_i - a_i . (omega_DC_dot + beta)
        tau_w = -sum_i a_i u_i - omega_DI x h + sum_i J_i a_i (a_i . beta)

    T is :func:`flyer_loads`' torque. The host enters the wheel terms as the enabled sources see
    it: the cabin's rate ``omega_BI = en_oo omega_n + en_hr (omega_B - omega_n)`` and angular
    acceleration ``alpha_BI = en_drag alpha_drag + en_srp alpha_srp + en_gg alpha_gg +
    en_hr alpha_gyro`` (in D), ``beta = alpha_BI + omega_BI x omega_DC`` and ``omega_DI =
    omega_DC + omega_BI``: with every source on these are the host's true rate and acceleration;
    a source switched off takes its wheel terms with it. The rotors' net torques ``u`` are the
    held motor torques ``wh.motor`` plus friction at ``speed``.

    With ``wh.held`` the motors hold the speeds (``Omega_dot = 0``): the body then obeys
    ``I omega_DC_dot = T - omega_DI x h`` with the locked inertia.

    Writes ``Omega_dot`` into ``speed_dot`` (W,) and, like :func:`flyer_rhs`, the per-source
    loads; returns ``(r_dot, v_dot, q_dot, w_dot, tau_w)``.
    """
    en = p.enabled
    w_n = vec.load(hs.omega_nominal_B[j])
    d = vec.sub(vec.load(hs.omega_B[j]), w_n)
    e_hr = en[src.I_HOST_ROTATION]
    w_host = vec.add(vec.scale(en[src.I_ORBITAL_OFFSET], w_n), vec.scale(e_hr, d))
    a_host = vec.add(
        vec.add(
            vec.scale(en[src.I_DRAG], vec.load(hs.alpha_drag[j])),
            vec.scale(en[src.I_SRP], vec.load(hs.alpha_srp[j])),
        ),
        vec.add(
            vec.scale(en[src.I_GRAVITY_GRADIENT], vec.load(hs.alpha_gg[j])),
            vec.scale(e_hr, vec.load(hs.alpha_gyro[j])),
        ),
    )
    w_bd = vec.qrotate_inv(q, w_host)
    if wh.held:
        h = wheel_momentum_arrays(wh.axes, wh.spin_inertia, speed)
        tau_w = vec.scale(-1.0, vec.cross(vec.add(w_dc, w_bd), h))
        dr, dv, dq, t_sum = flyer_loads(
            r, v, q, w_dc, j, hs, p, f_thr_D, vec.add(t_thr_D, tau_w), f_jet_C, t_jet_C,
            src_force, src_torque, t,
        )  # fmt: skip
        for i in range(speed_dot.size):
            speed_dot[i] = 0.0
        return dr, dv, dq, vec.mat(p.inv_inertia_D, t_sum), tau_w
    u_net = wh.work[3]
    rotor_torques_arrays(wh.viscous, wh.coulomb, wh.smoothing, wh.motor, speed, u_net)
    tau_w, beta = relative_rate_terms_arrays(
        wh.axes, wh.spin_inertia, w_dc, w_bd, vec.qrotate_inv(q, a_host), 1.0, speed, u_net
    )
    dr, dv, dq, t_sum = flyer_loads(
        r, v, q, w_dc, j, hs, p, f_thr_D, vec.add(t_thr_D, tau_w), f_jet_C, t_jet_C, src_force,
        src_torque, t,
    )  # fmt: skip
    dw = vec.mat(wh.inv_inertia_s, t_sum)
    wheel_accelerations_arrays(wh.axes, wh.spin_inertia, u_net, vec.add(dw, beta), speed_dot)
    return dr, dv, dq, dw, tau_w


class Records(NamedTuple):
    """Recorded samples (n_rec leading axis) written by :func:`drift_kernel`."""

    position: np.ndarray  # (n_rec, 3)
    velocity: np.ndarray  # (n_rec, 3)
    quat_DC: np.ndarray  # (n_rec, 4)
    omega_DC_D: np.ndarray  # (n_rec, 3)
    src_force: np.ndarray  # (n_rec, N_SOURCES, 3) [N] in C
    src_torque: np.ndarray  # (n_rec, N_SOURCES, 3) [N m] in D


def allocate_records(n_rec: int) -> Records:
    return Records(
        np.full((n_rec, 3), np.nan),
        np.full((n_rec, 3), np.nan),
        np.full((n_rec, 4), np.nan),
        np.full((n_rec, 3), np.nan),
        np.full((n_rec, N_SOURCES, 3), np.nan),
        np.full((n_rec, N_SOURCES, 3), np.nan),
    )


@nb.njit(cache=True, error_model="numpy")
def _finite_state(x):
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


class StageLoads(NamedTuple):
    """The loads that the stages 2-4 of one RK4 step see, by name (3-tuples).

    The thrust wrench (force and torque in D) is given at the two midpoint stages and at the end
    of the step; the jet wrench (in C) is evaluated at each stage, or, with ``extrapolate``,
    taken as ``jet_force + frac * jet_force_step`` (frac 1/2 at the midpoints, 1 at the end).
    """

    thrust_force_mid: tuple
    thrust_torque_mid: tuple
    thrust_force_end: tuple
    thrust_torque_end: tuple
    jet_force: tuple
    jet_torque: tuple
    jet_force_step: tuple
    jet_torque_step: tuple
    extrapolate: bool


@nb.njit(cache=True, error_model="numpy")
def rk4_finish(r, v, q, w, d1, j, h, hs, p, loads, sf, st, k, wheels=None):
    """Stages 2-4 of the free-flyer's RK4 step from the first stage's derivatives, and the step.

    ``d1 = (dr1, dv1, dq1, dw1)`` at half-step index j, global step k (time ``k h``); ``loads``
    is a :class:`StageLoads`; ``sf``, ``st`` are scratch (N_SOURCES, 3). Returns the new
    ``(r, v, q, w)``, the quaternion normalised.

    ``wheels``, a :class:`WheelStage`, adds the wheel speeds to the state: the first stage's
    rates are in ``wheels.work[0]`` (from :func:`flyer_wheel_rhs`, which every stage then uses),
    and ``wheels.speed`` is advanced in place. Without it (None) the function is compiled
    without the wheels (numba prunes the branches), as fast as before they existed.
    """
    dr1, dv1, dq1, dw1 = d1
    t_mid = (2 * k + 1) * (0.5 * h)
    t_end = (k + 1) * h
    f_m, t_m = loads.thrust_force_mid, loads.thrust_torque_mid
    f_1, t_1 = loads.thrust_force_end, loads.thrust_torque_end
    r2, q2 = vec.axpy(0.5 * h, dr1, r), vec.qaxpy(0.5 * h, dq1, q)
    if loads.extrapolate:  # inline, not a helper taking p: see jets_wrench
        fj = vec.axpy(0.5, loads.jet_force_step, loads.jet_force)
        tj = vec.axpy(0.5, loads.jet_torque_step, loads.jet_torque)
    else:
        fj, tj = jets_at(r2, q2, p)
    v2, w2 = vec.axpy(0.5 * h, dv1, v), vec.axpy(0.5 * h, dw1, w)
    if wheels is None:
        dr2, dv2, dq2, dw2 = flyer_rhs(
            r2, v2, q2, w2, j + 1, hs, p, f_m, t_m, fj, tj, sf, st, t_mid
        )
    else:
        ws = wheels.work  # rows: stage rates, RK4 sum, stage speeds (see WheelStage)
        _wheel_stage_speeds(wheels.speed, ws, 0.5 * h, 1.0)
        dr2, dv2, dq2, dw2, _ = flyer_wheel_rhs(
            r2, v2, q2, w2, ws[2], j + 1, hs, p, wheels, f_m, t_m, fj, tj, sf, st, t_mid, ws[0]
        )
    r3, q3 = vec.axpy(0.5 * h, dr2, r), vec.qaxpy(0.5 * h, dq2, q)
    if loads.extrapolate:  # inline, not a helper taking p: see jets_wrench
        fj = vec.axpy(0.5, loads.jet_force_step, loads.jet_force)
        tj = vec.axpy(0.5, loads.jet_torque_step, loads.jet_torque)
    else:
        fj, tj = jets_at(r3, q3, p)
    v3, w3 = vec.axpy(0.5 * h, dv2, v), vec.axpy(0.5 * h, dw2, w)
    if wheels is None:
        dr3, dv3, dq3, dw3 = flyer_rhs(
            r3, v3, q3, w3, j + 1, hs, p, f_m, t_m, fj, tj, sf, st, t_mid
        )
    else:
        ws = wheels.work
        _wheel_stage_speeds(wheels.speed, ws, 0.5 * h, 2.0)
        dr3, dv3, dq3, dw3, _ = flyer_wheel_rhs(
            r3, v3, q3, w3, ws[2], j + 1, hs, p, wheels, f_m, t_m, fj, tj, sf, st, t_mid, ws[0]
        )
    r4, q4 = vec.axpy(h, dr3, r), vec.qaxpy(h, dq3, q)
    if loads.extrapolate:  # inline, not a helper taking p: see jets_wrench
        fj = vec.axpy(1.0, loads.jet_force_step, loads.jet_force)
        tj = vec.axpy(1.0, loads.jet_torque_step, loads.jet_torque)
    else:
        fj, tj = jets_at(r4, q4, p)
    v4, w4 = vec.axpy(h, dv3, v), vec.axpy(h, dw3, w)
    if wheels is None:
        dr4, dv4, dq4, dw4 = flyer_rhs(
            r4, v4, q4, w4, j + 2, hs, p, f_1, t_1, fj, tj, sf, st, t_end
        )
    else:
        ws = wheels.work
        _wheel_stage_speeds(wheels.speed, ws, h, 2.0)
        dr4, dv4, dq4, dw4, _ = flyer_wheel_rhs(
            r4, v4, q4, w4, ws[2], j + 2, hs, p, wheels, f_1, t_1, fj, tj, sf, st, t_end, ws[0]
        )
        sp = wheels.speed
        for i in range(sp.size):
            sp[i] = sp[i] + h / 6.0 * (ws[1, i] + ws[0, i])
    return (
        _rk4(r, dr1, dr2, dr3, dr4, h),
        _rk4(v, dv1, dv2, dv3, dv4, h),
        vec.qnormalize(_rk4q(q, dq1, dq2, dq3, dq4, h)),
        _rk4(w, dw1, dw2, dw3, dw4, h),
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def _wheel_stage_speeds(speed, ws, c, weight):
    """RK4 bookkeeping of the wheel speeds before a stage: add the previous stage's rates
    ``ws[0]`` with ``weight`` to the sum ``ws[1]`` (the first stage sets it) and put the next
    stage's speeds ``speed + c ws[0]`` in ``ws[2]``."""
    for i in range(speed.size):
        d = ws[0, i]
        if weight == 1.0:
            ws[1, i] = d
        else:
            ws[1, i] += weight * d
        ws[2, i] = speed[i] + c * d


@nb.njit(cache=True, error_model="numpy", inline="always")
def check_step(x, r, box_min, box_max, fault, k, stop_on_exit):
    """After the step from k to k + 1: True if the run must stop.

    A non-finite state always stops it; the first step outside the cabin box
    ``[box_min, box_max]`` goes to ``fault[2]`` and stops it if ``stop_on_exit``. ``fault`` is
    ``[code, step, first exit]``. It takes the box rather than p: an inlined helper that takes a
    parameter tuple costs numba two atomic reference-count operations per array in the tuple at
    every call. The air field's stop is :func:`stop_outside_field`, called beside it.
    """
    if not _finite_state(x):
        fault[0] = FAULT_NONFINITE
        fault[1] = k + 1
        return True
    if fault[2] < 0:
        for c in range(3):
            if r[c] < box_min[c] or r[c] > box_max[c]:
                fault[2] = k + 1
                if stop_on_exit:
                    fault[0] = FAULT_LEFT_CABIN
                    fault[1] = k + 1
                    return True
    return False


@nb.njit(cache=True, inline="always")
def outside_field(x, p):
    """True when a shell point of the free-flyer at state x lies outside the air field."""
    return shell_outside_kernel((x[0], x[1], x[2]), (x[6], x[7], x[8], x[9]), p.air_field) > 0


@nb.njit(cache=True, inline="always")
def stop_outside_field(x, p, fault, k):
    """Under the air field's ``outside = "stop"``: True (and the fault set) if the step from k
    to k + 1 ended with a shell point outside the field."""
    if p.air_field.outside == OUTSIDE_STOP and outside_field(x, p):
        fault[0] = FAULT_LEFT_FIELD
        fault[1] = k + 1
        return True
    return False


@nb.njit(cache=True, error_model="numpy")
def drift_kernel(
    state, k0, n_steps, dt, hs, p, record_every, rec, fault, stop_on_exit, hold, wheels=None
):
    """Open-loop drift of one free-flyer for ``n_steps`` from global step ``k0``.

    ``hs`` holds host series at half-steps ``2 k0 .. 2 (k0 + n_steps)``. Samples at global steps
    that are multiples of ``record_every`` go to ``rec`` at index ``k // record_every - first``,
    where ``first`` is the first such index of this chunk. ``fault`` (3,) receives
    ``[code, step, first step outside the cabin box or -1]``; a non-finite state always stops
    the run, leaving the failing state in ``state``; leaving the box stops it if
    ``stop_on_exit``, and leaving the air field stops it under its ``outside = "stop"``
    (``FAULT_LEFT_FIELD``). With ``hold`` the free-flyer is held at its initial state (disturbances
    evaluated at home, at rest). ``wheels``, a :class:`WheelStage` with ``held`` set, adds the
    gyroscopic torque ``-omega_DI x h`` of reaction wheels held at their speeds (a survey has no
    controller to drive them); without it there are none.
    """
    zero = (0.0, 0.0, 0.0)
    no_loads = StageLoads(zero, zero, zero, zero, zero, zero, zero, zero, False)
    sf = np.empty((N_SOURCES, 3))
    st = np.empty((N_SOURCES, 3))
    scratch_f = np.empty((N_SOURCES, 3))
    scratch_t = np.empty((N_SOURCES, 3))
    first = (k0 + record_every - 1) // record_every
    r = (state[0], state[1], state[2])
    v = (state[3], state[4], state[5])
    q = (state[6], state[7], state[8], state[9])
    w = (state[10], state[11], state[12])
    for i in range(n_steps + 1):
        k = k0 + i
        j = 2 * i
        fj, tj = jets_at(r, q, p)
        if wheels is None:
            dr1, dv1, dq1, dw1 = flyer_rhs(r, v, q, w, j, hs, p, zero, zero, fj, tj, sf, st, k * dt)
        else:
            dr1, dv1, dq1, dw1, _ = flyer_wheel_rhs(
                r, v, q, w, wheels.speed, j, hs, p, wheels, zero, zero, fj, tj, sf, st, k * dt,
                wheels.work[0],
            )  # fmt: skip
        if k % record_every == 0:
            ir = k // record_every - first
            vec.store(rec.position[ir], r)
            vec.store(rec.velocity[ir], v)
            for c in range(4):
                rec.quat_DC[ir, c] = q[c]
            vec.store(rec.omega_DC_D[ir], w)
            rec.src_force[ir] = sf
            rec.src_torque[ir] = st
        if i == n_steps:
            break
        if hold:
            if stop_outside_field(state, p, fault, k):
                return
            continue
        d1 = (dr1, dv1, dq1, dw1)
        if wheels is None:
            r, v, q, w = rk4_finish(r, v, q, w, d1, j, dt, hs, p, no_loads, scratch_f, scratch_t, k)
        else:
            r, v, q, w = rk4_finish(
                r, v, q, w, d1, j, dt, hs, p, no_loads, scratch_f, scratch_t, k, wheels
            )
        _pack(state, r, v, q, w)
        if check_step(state, r, p.box_min_C, p.box_max_C, fault, k, stop_on_exit):
            return
        if stop_outside_field(state, p, fault, k):
            return
    _pack(state, r, v, q, w)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _rk4(x, k1, k2, k3, k4, h):
    return (
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def _rk4q(x, k1, k2, k3, k4, h):
    return (
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )


@nb.njit(cache=True, error_model="numpy", inline="always")
def _pack(state, r, v, q, w):
    for c in range(3):
        state[c] = r[c]
        state[3 + c] = v[c]
        state[10 + c] = w[c]
    for c in range(4):
        state[6 + c] = q[c]


def initial_flyer_state() -> np.ndarray:
    """Release at home, at rest in C, D aligned with C (MODEL.md section 10)."""
    s = np.zeros(N_STATE)
    s[9] = 1.0
    return s

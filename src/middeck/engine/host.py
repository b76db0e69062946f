"""Host propagation: the host's rotation and the apparent accelerations it causes.

The host does not feel the free-flyer, so its motion is integrated once per host configuration,
before any free-flyer run, and shared by every run of a batch that has the same host. This is the
thesis's own split into 'precalculated' hub disturbances and 'run-time' ones (Appendix C.9).

The host state ``(q_BI, omega_BI_B)`` is integrated with RK4 at half the free-flyer step, so that
the free-flyer's RK4 finds exact host values at its mid-step stages. Time is ``tau_m = m * h``
with ``h = dt / 2`` and an integer m; the environment (density, Sun, atmosphere velocity) is
tabulated on the quarter-step grid ``m * dt / 4`` that the host's own RK4 stages need.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ..bundles.host import AtmosphereConfig, HostConfig, HostKernelParams  # noqa: F401
from ..core import atmosphere as atm
from ..core import orbit as orb
from . import vec

ATTITUDE_MODES = ("lvlh", "lvlh_euler", "inertial")
ROTATION_MODES = ("free_drift", "ideal_hold")


class HostDiagnostics(NamedTuple):
    """What the host kernel writes at each grid point, by name: arrays ``(N, 3)`` in B.

    ``alpha_*`` [rad/s^2] split the host's angular acceleration by cause; ``a_drag``/``a_srp``
    [m/s^2] are the host CM accelerations; forces [N] and torques [N m] are host-level, for the
    survey.
    """

    omega_B: np.ndarray  # [rad/s] inertial angular velocity
    omega_nominal_B: np.ndarray  # [rad/s] nominal angular velocity of the attitude mode
    alpha_drag: np.ndarray
    alpha_srp: np.ndarray
    alpha_gg: np.ndarray
    alpha_gyro: np.ndarray  # -I^-1 (omega x I omega)
    nadir_B: np.ndarray  # unit
    a_drag: np.ndarray
    a_srp: np.ndarray
    force_drag: np.ndarray
    force_srp: np.ndarray
    torque_gg: np.ndarray
    torque_drag: np.ndarray
    torque_srp: np.ndarray


def allocate_diagnostics(n: int) -> HostDiagnostics:
    """Diagnostics for n grid points, filled with NaN."""
    return HostDiagnostics(*(np.full((n, 3), np.nan) for _ in HostDiagnostics._fields))


HostSeries = NamedTuple(
    "HostSeries",
    [
        *((name, np.ndarray) for name in HostDiagnostics._fields),
        ("dcm_BO", np.ndarray),  # (N, 3, 3)
        ("quat_BI", np.ndarray),  # (N, 4) scalar-last
        ("density", np.ndarray),  # (N,) [kg/m^3]
        ("sunlit", np.ndarray),  # (N,) 0/1
        ("mean_motion", float),  # [rad/s]
    ],
)
HostSeries.__doc__ = """Host quantities on the half-step grid ``t = j dt / 2`` (arrays with
leading axis 2K + 1): the fields of :class:`HostDiagnostics`, then ``dcm_BO`` (N, 3, 3),
``quat_BI`` (N, 4) scalar-last, ``density`` (N,) [kg/m^3], ``sunlit`` (N,) 0/1 and
``mean_motion`` [rad/s]."""


def environment(config: HostConfig, t_s: np.ndarray):
    """Tabulate the time-only environment at times ``t_s`` (N,).

    Returns
    -------
    density (N,) [kg/m^3], sunlit (N,) float 0/1, sun_O (N, 3) unit, vrel_O (N, 3) [m/s] host
    velocity relative to the atmosphere in O.
    """
    t_s = np.asarray(t_s, dtype=float)
    n = config.mean_motion
    u = orb.orbit_phase(t_s, n, config.noon_time)
    r = config.radius
    sun_O = orb.sun_direction_O(u, config.beta)
    lit = orb.sunlit(u, config.beta, r, config.earth_radius).astype(float)
    speed = float(orb.circular_speed(r))
    vrel_O = np.zeros(t_s.shape + (3,))
    vrel_O[..., 0] = speed
    nu = orb.argument_of_latitude(t_s, n, config.arg_latitude0)
    if config.corotating_atmosphere:
        vrel_O = vrel_O - orb.atmosphere_velocity_O(r, config.inclination, nu)
    a = config.atmosphere
    lst = orb.local_solar_time_h(u)
    if a.model == "heald1997":
        factor = atm.diurnal_factor(lst, a.diurnal_factors, a.diurnal)
        rho = atm.heald_density(
            config.altitude_m / 1e3, factor, a.diurnal_applies_to, a.reference_density
        )
    elif a.model == "nrlmsis":

        def msis(tt):
            lat = orb.latitude(
                orb.argument_of_latitude(tt, n, config.arg_latitude0), config.inclination
            )
            lst_ = orb.local_solar_time_h(orb.orbit_phase(tt, n, config.noon_time))
            alt = config.altitude_m / 1e3
            return atm.nrlmsis_density(
                np.datetime64(a.epoch), tt, lat, lst_, alt, a.f107, a.f107a, a.ap
            )

        rho = atm.sampled_log(msis, t_s, a.sample_s)
    else:  # pragma: no cover - the schema rejects other names
        raise ValueError(f"unknown atmosphere model {a.model!r}")
    rho = np.broadcast_to(rho, t_s.shape).astype(float)
    return rho, lit, sun_O, vrel_O


def initial_state(config: HostConfig) -> np.ndarray:
    """Host state ``[q_BI (4, scalar-last), omega_BI_B (3)]`` at t = 0; I coincides with O(0)."""
    from ..core.rotations import quat_from_dcm

    q = quat_from_dcm(config.dcm_BO0)
    if config.attitude_mode == "inertial":
        w = np.zeros(3)
    else:
        w = config.dcm_BO0 @ np.array([0.0, -config.mean_motion, 0.0])
    return np.concatenate([q, w])


@nb.njit(cache=True, inline="always")
def _o_to_i(c, s, v):
    # dcm_IO = R2(n tau): (c v0 - s v2, v1, s v0 + c v2)
    return (c * v[0] - s * v[2], v[1], s * v[0] + c * v[2])


@nb.njit(cache=True, inline="always")
def _mat3(m, v):
    """``m @ v`` for a (3, 3) tuple of tuples m, in :func:`vec.mat`'s order of operations."""
    return (
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    )


@nb.njit(cache=True, inline="always")
def _host_rhs(
    q, w, c, s, rho, lit, sun_O, vrel_O, n, pressure, inertia, inv_inertia, r_cp, surf,
    srp_flat, drag_on, srp_on, gg_on, inertial, free_drift,
):  # fmt: skip
    """Host derivatives at one instant, ``c = cos(n tau)``, ``s = sin(n tau)``.

    Returns ``(q_dot, w_dot, diag)`` with ``diag`` the tuple ``(omega_nominal_B, alpha_drag,
    alpha_srp, alpha_gg, alpha_gyro, nadir_B, force_drag, force_srp, torque_gg, torque_drag,
    torque_srp)`` of 3-tuples (see :class:`HostDiagnostics`). ``inertia`` and ``inv_inertia``
    are (3, 3) tuples, ``r_cp`` a 3-tuple, and ``surf`` the (K, 7) array of the surfaces
    (normal, C_D area, K area, specular, diffuse): one array rather than the parameter bundle,
    because the compiled kernel counts a reference per array argument and call.
    """
    nadir_B = vec.qrotate_inv(q, _o_to_i(c, s, (0.0, 0.0, 1.0)))
    if inertial:
        w_nom = (0.0, 0.0, 0.0)
    else:
        w_nom = vec.qrotate_inv(q, (0.0, -n, 0.0))
    f_drag = (0.0, 0.0, 0.0)
    if drag_on:
        speed = vec.norm(vrel_O)
        v_hat = vec.qrotate_inv(q, _o_to_i(c, s, vec.scale(1.0 / speed, vrel_O)))
        area = 0.0
        for k in range(surf.shape[0]):
            cosk = surf[k, 0] * v_hat[0] + surf[k, 1] * v_hat[1] + surf[k, 2] * v_hat[2]
            if cosk > 0.0:
                area += surf[k, 3] * cosk
        f_drag = vec.scale(-0.5 * rho * speed * speed * area, v_hat)
    f_srp = (0.0, 0.0, 0.0)
    if srp_on and lit > 0.0:
        s_hat = vec.qrotate_inv(q, _o_to_i(c, s, sun_O))
        for k in range(surf.shape[0]):
            nk = (surf[k, 0], surf[k, 1], surf[k, 2])
            cosk = vec.dot(nk, s_hat)
            if cosk > 0.0:
                if srp_flat:
                    a = surf[k, 4] * cosk  # the K area holds plain areas in flat-plate mode
                    f_srp = vec.axpy(-pressure * a * (1.0 - surf[k, 5]), s_hat, f_srp)
                    f_srp = vec.axpy(
                        -pressure * a * 2.0 * (surf[k, 5] * cosk + surf[k, 6] / 3.0),
                        nk,
                        f_srp,
                    )
                else:
                    f_srp = vec.axpy(-pressure * surf[k, 4] * cosk, s_hat, f_srp)
    t_drag = vec.cross(r_cp, f_drag)
    t_srp = vec.cross(r_cp, f_srp)
    t_gg = (0.0, 0.0, 0.0)
    if gg_on:
        t_gg = vec.scale(3.0 * n * n, vec.cross(nadir_B, _mat3(inertia, nadir_B)))
    a_drag = _mat3(inv_inertia, t_drag)
    a_srp = _mat3(inv_inertia, t_srp)
    a_gg = _mat3(inv_inertia, t_gg)
    a_gyro = vec.scale(-1.0, _mat3(inv_inertia, vec.cross(w, _mat3(inertia, w))))
    if free_drift:
        w_dot = vec.add(vec.add(a_drag, a_srp), vec.add(a_gg, a_gyro))
    else:
        w_dot = (0.0, 0.0, 0.0)
        a_drag = (0.0, 0.0, 0.0)
        a_srp = (0.0, 0.0, 0.0)
        a_gg = (0.0, 0.0, 0.0)
        a_gyro = (0.0, 0.0, 0.0)
    diag = (w_nom, a_drag, a_srp, a_gg, a_gyro, nadir_B, f_drag, f_srp, t_gg, t_drag, t_srp)
    return vec.qdot(q, w), w_dot, diag


@nb.njit(cache=True, inline="always")
def _store_row(arr, i, v):
    """``arr[i, :3] = v`` element by element (no row view, so no reference count)."""
    arr[i, 0] = v[0]
    arr[i, 1] = v[1]
    arr[i, 2] = v[2]


@nb.njit(cache=True, inline="always")
def _env(rho, lit, sun_O, vrel_O, j):
    """The tabulated environment at half-step index j: density, sunlit, Sun and flow in O."""
    return (
        rho[j],
        lit[j],
        (sun_O[j, 0], sun_O[j, 1], sun_O[j, 2]),
        (vrel_O[j, 0], vrel_O[j, 1], vrel_O[j, 2]),
    )


@nb.njit(cache=True)
def host_kernel(state, m0, n_steps, h, rho, lit, sun_O, vrel_O, p, diag, quat):
    """Advance the host ``n_steps`` RK4 steps of size h from grid index m0.

    ``rho``, ``lit``, ``sun_O`` and ``vrel_O`` are tabulated at ``tau = (2 m0 + i) h / 2`` for
    ``i = 0 .. 2 n_steps``. ``p`` is a :class:`HostKernelParams`. ``diag`` (a
    :class:`HostDiagnostics` of n_steps + 1 rows) and ``quat`` (n_steps + 1, 4) receive the
    diagnostics and attitude at ``tau = (m0 + i) h``. ``state`` (7,) is updated in place.

    ``cos(n tau)`` and ``sin(n tau)`` are evaluated once per distinct instant (the two
    mid-step stages share theirs), and the stages' diagnostics are not stored.
    """
    # the parameters and outputs the loop uses, bound once (no tuple passed per call)
    n, pressure, mass = p.n, p.pressure, p.mass
    mi, mv = p.inertia_B, p.inv_inertia_B
    inertia = (
        (mi[0, 0], mi[0, 1], mi[0, 2]),
        (mi[1, 0], mi[1, 1], mi[1, 2]),
        (mi[2, 0], mi[2, 1], mi[2, 2]),
    )
    inv_inertia = (
        (mv[0, 0], mv[0, 1], mv[0, 2]),
        (mv[1, 0], mv[1, 1], mv[1, 2]),
        (mv[2, 0], mv[2, 1], mv[2, 2]),
    )
    r_cp = (p.r_cp_B[0], p.r_cp_B[1], p.r_cp_B[2])
    surf = np.empty((p.normals_B.shape[0], 7))
    for k in range(surf.shape[0]):
        for c in range(3):
            surf[k, c] = p.normals_B[k, c]
        surf[k, 3] = p.cd_area[k]
        surf[k, 4] = p.k_area[k]
        surf[k, 5] = p.specular[k]
        surf[k, 6] = p.diffuse[k]
    srp_flat, drag_on, srp_on, gg_on = p.srp_flat, p.drag_on, p.srp_on, p.gg_on
    inertial, free_drift = p.inertial, p.free_drift
    d_omega, d_nom, d_adrag, d_asrp = (
        diag.omega_B,
        diag.omega_nominal_B,
        diag.alpha_drag,
        diag.alpha_srp,
    )
    d_agg, d_agyro, d_nadir = diag.alpha_gg, diag.alpha_gyro, diag.nadir_B
    d_acc_drag, d_acc_srp, d_fdrag, d_fsrp = (
        diag.a_drag,
        diag.a_srp,
        diag.force_drag,
        diag.force_srp,
    )
    d_tgg, d_tdrag, d_tsrp = diag.torque_gg, diag.torque_drag, diag.torque_srp
    q = (state[0], state[1], state[2], state[3])
    w = (state[4], state[5], state[6])
    for i in range(n_steps + 1):
        tau = (m0 + i) * h
        j = 2 * i
        r1, l1, s1, v1 = _env(rho, lit, sun_O, vrel_O, j)
        c1 = np.cos(n * tau)
        sn1 = np.sin(n * tau)
        k1q, k1w, dg = _host_rhs(
            q, w, c1, sn1, r1, l1, s1, v1, n, pressure, inertia, inv_inertia, r_cp, surf,
            srp_flat, drag_on, srp_on, gg_on, inertial, free_drift,
        )  # fmt: skip
        w_nom, a_drag, a_srp, a_gg, a_gyro, nadir_B, f_drag, f_srp, t_gg, t_drag, t_srp = dg
        _store_row(d_omega, i, w)
        _store_row(d_nom, i, w_nom)
        _store_row(d_adrag, i, a_drag)
        _store_row(d_asrp, i, a_srp)
        _store_row(d_agg, i, a_gg)
        _store_row(d_agyro, i, a_gyro)
        _store_row(d_nadir, i, nadir_B)
        _store_row(d_acc_drag, i, vec.scale(1.0 / mass, f_drag))
        _store_row(d_acc_srp, i, vec.scale(1.0 / mass, f_srp))
        _store_row(d_fdrag, i, f_drag)
        _store_row(d_fsrp, i, f_srp)
        _store_row(d_tgg, i, t_gg)
        _store_row(d_tdrag, i, t_drag)
        _store_row(d_tsrp, i, t_srp)
        for c in range(4):
            quat[i, c] = q[c]
        if i == n_steps:
            break
        rm, lm, sm, vm = _env(rho, lit, sun_O, vrel_O, j + 1)
        cm = np.cos(n * (tau + 0.5 * h))
        snm = np.sin(n * (tau + 0.5 * h))
        q2 = vec.qaxpy(0.5 * h, k1q, q)
        w2 = vec.axpy(0.5 * h, k1w, w)
        k2q, k2w, _ = _host_rhs(
            q2, w2, cm, snm, rm, lm, sm, vm, n, pressure, inertia, inv_inertia, r_cp, surf,
            srp_flat, drag_on, srp_on, gg_on, inertial, free_drift,
        )  # fmt: skip
        q3 = vec.qaxpy(0.5 * h, k2q, q)
        w3 = vec.axpy(0.5 * h, k2w, w)
        k3q, k3w, _ = _host_rhs(
            q3, w3, cm, snm, rm, lm, sm, vm, n, pressure, inertia, inv_inertia, r_cp, surf,
            srp_flat, drag_on, srp_on, gg_on, inertial, free_drift,
        )  # fmt: skip
        re, le, se, ve = _env(rho, lit, sun_O, vrel_O, j + 2)
        ce = np.cos(n * (tau + h))
        sne = np.sin(n * (tau + h))
        q4 = vec.qaxpy(h, k3q, q)
        w4 = vec.axpy(h, k3w, w)
        k4q, k4w, _ = _host_rhs(
            q4, w4, ce, sne, re, le, se, ve, n, pressure, inertia, inv_inertia, r_cp, surf,
            srp_flat, drag_on, srp_on, gg_on, inertial, free_drift,
        )  # fmt: skip
        q = vec.qnormalize(
            vec.qaxpy(
                h / 6.0,
                k1q,
                vec.qaxpy(h / 3.0, k2q, vec.qaxpy(h / 3.0, k3q, vec.qaxpy(h / 6.0, k4q, q))),
            )
        )
        w = vec.axpy(
            h / 6.0, k1w, vec.axpy(h / 3.0, k2w, vec.axpy(h / 3.0, k3w, vec.axpy(h / 6.0, k4w, w)))
        )
    for c in range(4):
        state[c] = q[c]
    for c in range(3):
        state[4 + c] = w[c]


def _dcm_BO_from(quat_BI: np.ndarray, t_s: np.ndarray, n: float) -> np.ndarray:
    from ..core.orbit import dcm_OI
    from ..core.rotations import dcm_from_quat

    return np.einsum("...ij,...kj->...ik", dcm_from_quat(quat_BI), dcm_OI(t_s, n))


def propagate_host(
    config: HostConfig,
    n_steps: int,
    dt: float,
    start_step: int = 0,
    state: np.ndarray | None = None,
) -> tuple[HostSeries, np.ndarray]:
    """Propagate the host over free-flyer steps ``start_step .. start_step + n_steps``.

    Parameters
    ----------
    config : the host.
    n_steps : number of free-flyer steps of size dt.
    dt : [s] free-flyer step.
    start_step : integer step of the first sample; with ``state`` this continues a chunked run.
    state : host state at ``start_step`` (from a previous call), or None for the initial state.

    Returns
    -------
    series : :class:`HostSeries` at ``t = j dt / 2``, j = 2 start_step .. 2 (start_step + n_steps).
    state : host state at the end, to continue with.
    """
    if state is None:
        if start_step != 0:
            raise ValueError("a chunk that does not start at step 0 needs the host state")
        state = initial_state(config)
    state = np.array(state, dtype=float)
    h = 0.5 * dt
    m0 = 2 * start_step
    n_half = 2 * n_steps
    quarter = (2 * m0 + np.arange(2 * n_half + 1)) * (0.5 * h)
    rho, lit, sun_O, vrel_O = environment(config, quarter)
    pressure = float(orb.solar_pressure(config.phase_of_year, config.solar_constant))
    flat = config.srp_model == "flat_plate"
    k_area = config.areas if flat else config.solar_k * config.areas
    diag = allocate_diagnostics(n_half + 1)
    quat = np.empty((n_half + 1, 4))
    inertia = np.ascontiguousarray(config.inertia_B, dtype=float)
    params = HostKernelParams(
        n=float(config.mean_motion),
        pressure=pressure,
        mass=float(config.mass),
        inertia_B=inertia,
        inv_inertia_B=np.linalg.inv(inertia),
        r_cp_B=np.asarray(config.r_cp_B, dtype=float),
        normals_B=np.ascontiguousarray(config.normals_B, dtype=float),
        cd_area=np.asarray(config.drag_cd * config.areas, dtype=float),
        k_area=np.asarray(k_area, dtype=float),
        specular=np.asarray(config.specular, dtype=float),
        diffuse=np.asarray(config.diffuse, dtype=float),
        srp_flat=flat,
        drag_on=bool(config.drag_on),
        srp_on=bool(config.srp_on),
        gg_on=bool(config.gg_on),
        inertial=config.attitude_mode == "inertial",
        free_drift=config.rotation == "free_drift",
    )
    host_kernel(
        state,
        m0,
        n_half,
        h,
        rho,
        lit,
        np.ascontiguousarray(sun_O),
        np.ascontiguousarray(vrel_O),
        params,
        diag,
        quat,
    )
    t_half = (m0 + np.arange(n_half + 1)) * h
    series = HostSeries(
        *diag,
        dcm_BO=_dcm_BO_from(quat, t_half, config.mean_motion),
        quat_BI=quat,
        density=rho[::2].copy(),
        sunlit=lit[::2].copy(),
        mean_motion=config.mean_motion,
    )
    return series, state

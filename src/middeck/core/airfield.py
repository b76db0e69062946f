"""Cabin air from a gridded velocity field, and the free-flyer's drag in it (issue 15).

A field gives the air velocity ``u`` [m/s] on a regular grid of its own frame G (a CFD export or a
ventilation survey, brought in by :mod:`middeck.airflow`), optionally at evenly spaced times.
G sits in the cabin frame C at ``r_GC_C`` (its origin relative to home) and is turned by
``dcm_GC`` (maps C components to G).

Interpolation [standard]
    Trilinear in space and linear in time. With the node index ``s_a = (x_a - x0_a) / h_a``,
    ``i_a = floor(s_a)`` and the fraction ``f_a = s_a - i_a``,

    .. math::

        u(x, t) = \\sum_{c \\in \\{0, 1\\}^3} \\prod_a (f_a^{c_a} (1 - f_a)^{1 - c_a})
                  \\left[(1 - w) u_{k, i + c} + w\\, u_{k + 1, i + c}\\right],

    with ``k = floor((tau - t0) / dt_f)`` and ``w`` the time fraction. The air velocity in C is
    ``u_C = v_base_C + scale dcm_GC^T u_G``. The field time is ``tau = t + time_offset``; past the
    field's last time it is held at the end, or looped back to the first time
    (``tau = t_first + mod(tau - t_first, t_last - t_first)``, so a seamless loop needs a field
    whose last step repeats its first).

Leaving the field's extent [assumption, a scenario choice]
    ``zero``: no field wind outside the extent (the Int-Ball2 simulator's rule); ``nearest``: the
    value at the nearest point of the extent (the clamped interpolation); ``stop``: the nearest
    value, and the caller stops the run. Every function reports the points outside.

Drag over shell points [standard quadratic drag, applied pointwise; assumption]
    The free-flyer is represented by N points p_k fixed in its body frame D, each carrying a share
    ``C_D A_k`` of its drag area (``sum_k A_k = A``). Each point feels the local relative wind
    ``u_rel,k = u(r_k, t) - (v + omega_DC x rho_k)`` (``rho_k`` the point relative to the CM), and

    .. math::

        dF_k = \\tfrac{1}{2} \\rho C_D A_k |u_{rel,k}| u_{rel,k}, \\qquad
        F = \\sum_k dF_k, \\qquad \\tau = \\sum_k \\rho_k \\times dF_k .

    For uniform flow and a body at rest ``F = 1/2 rho C_D A |u| u`` exactly, and a shell
    symmetric about the geometric centre gives ``tau = (centre - CM) x F`` (the cabin-drag model
    with its force at the centre). In shear the points feel different winds, which gives a torque.

Shell points [assumption; :func:`sphere_shell`]
    Equal shares ``A_k = A / N`` on a sphere of radius ``rho_s = (sqrt 3 / 2) R`` about the
    geometric centre, R the free-flyer's disc radius. With an isotropic design (second moment
    ``rho_s^2 / 3`` on every axis: the octahedron for N = 6, the icosahedron for N = 12; the
    antipodal Fibonacci sets for other even N are nearly isotropic) the mean square lever arm
    across any flow direction, ``2 rho_s^2 / 3``, equals the disc's ``R^2 / 2``: for a wind that
    varies smoothly across the body, the shell sum then agrees to second order in the in-plane
    variation with the momentum model's disc facing the flow (MODEL.md section 11). N = 1 is the
    geometric centre (no shear torque). :func:`disc_shell` gives a Gauss quadrature of that disc.

Assumptions and limitations
---------------------------
* The field is a given, one-way wind: the free-flyer does not disturb it, its points do not
  shelter one another, and C_D is constant (Reynolds number about 4e3 at 0.2 m/s and 0.3 m).
* The point model samples the wind over the body; it is not a pressure integration over the
  shell. Rotational damping from ``omega x rho_k`` is pressure-drag-like, not skin friction.
* Trilinear interpolation is exact for fields linear in each coordinate and second-order accurate
  otherwise; it is continuous but has kinks at the grid planes. Linear in time, likewise.
* Outside the part of the field a run loaded (the cabin box plus the shell's reach, see
  :mod:`middeck.airflow`), the wind is that at the nearest loaded node.
"""

from __future__ import annotations

import itertools
import math

import numba as nb
import numpy as np

from ..bundles.air_field import AirFieldParams

OUTSIDE_POLICIES = ("zero", "nearest", "stop")
"""What the wind is outside the field's extent, in the order of :attr:`AirFieldParams.outside`."""
OUTSIDE_ZERO, OUTSIDE_NEAREST, OUTSIDE_STOP = 0, 1, 2

SHELL_RADIUS_FACTOR = math.sqrt(3.0) / 2.0
"""Shell radius over the disc radius: the sphere's mean square lever arm equals the disc's."""


def grid_air_field(
    velocity_G,
    origin_G,
    spacing_G,
    shell_D,
    shell_cd_area,
    air_density,
    *,
    lo_G=None,
    hi_G=None,
    dcm_GC=None,
    r_GC_C=(0.0, 0.0, 0.0),
    scale=1.0,
    v_base_C=(0.0, 0.0, 0.0),
    time_offset=0.0,
    t_first=0.0,
    dt=0.0,
    t0_loaded=None,
    t_last=None,
    loop=False,
    outside="zero",
) -> AirFieldParams:
    """An :class:`AirFieldParams` from a regular-grid field, checked and made contiguous.

    Parameters
    ----------
    velocity_G : (T, NX, NY, NZ, 3) or (NX, NY, NZ, 3) [m/s] samples in G, at least 2 nodes per
        axis; a 4-D array is a steady field.
    origin_G, spacing_G : (3,) [m] the position of node (0, 0, 0) and the node spacing.
    shell_D : (N, 3) [m] shell points relative to the CM, in D (see :func:`sphere_shell`).
    shell_cd_area : (N,) [m^2] each point's C_D A_k.
    air_density : [kg/m^3]
    lo_G, hi_G : (3,) [m] extent of the whole field; default the loaded grid's own.
    dcm_GC : (3, 3) maps C to G; default identity. ``r_GC_C`` : (3,) [m] G's origin in C.
    scale : multiplies the field. ``v_base_C`` : (3,) [m/s] uniform flow added in C.
    time_offset : [s] field time at t = 0. ``t_first``, ``t_last`` : [s] the whole field's time
        span (``t_last`` defaults to the loaded span's end); ``dt`` : [s] its time step;
        ``t0_loaded`` : [s] field time of ``velocity_G[0]`` (default ``t_first``).
    loop : replay the field past ``t_last``; else hold its last values.
    outside : ``"zero"``, ``"nearest"`` or ``"stop"``.
    """
    vel = np.ascontiguousarray(velocity_G, dtype=float)
    if vel.ndim == 4:
        vel = vel[None]
    if vel.ndim != 5 or vel.shape[-1] != 3 or min(vel.shape[1:4]) < 2 or vel.shape[0] < 1:
        raise ValueError(f"velocity_G must be (T, NX, NY, NZ, 3) with NX, NY, NZ >= 2: {vel.shape}")
    spacing = np.asarray(spacing_G, dtype=float).reshape(3)
    if np.any(spacing <= 0.0) or not np.all(np.isfinite(spacing)):
        raise ValueError(f"spacing_G must be finite and > 0: {spacing}")
    origin = np.asarray(origin_G, dtype=float).reshape(3)
    top = origin + spacing * (np.array(vel.shape[1:4]) - 1)
    nt = vel.shape[0]
    if nt > 1 and not dt > 0.0:
        raise ValueError("a field with more than one time step needs dt > 0")
    t0 = float(t_first if t0_loaded is None else t0_loaded)
    end = t0 + (nt - 1) * dt if t_last is None else float(t_last)
    if outside not in OUTSIDE_POLICIES:
        raise ValueError(f"outside must be one of {OUTSIDE_POLICIES}: {outside!r}")
    shell = np.ascontiguousarray(shell_D, dtype=float).reshape(-1, 3)
    cd_area = np.ascontiguousarray(shell_cd_area, dtype=float).reshape(-1)
    if cd_area.shape[0] != shell.shape[0]:
        raise ValueError("shell_D and shell_cd_area must have one entry per point")
    return AirFieldParams(
        velocity_G=vel,
        origin_G=origin,
        inv_spacing_G=1.0 / spacing,
        lo_G=origin.copy() if lo_G is None else np.asarray(lo_G, dtype=float).reshape(3),
        hi_G=top if hi_G is None else np.asarray(hi_G, dtype=float).reshape(3),
        dcm_GC=np.eye(3) if dcm_GC is None else np.ascontiguousarray(dcm_GC, dtype=float),
        r_GC_C=np.asarray(r_GC_C, dtype=float).reshape(3),
        scale=float(scale),
        v_base_C=np.asarray(v_base_C, dtype=float).reshape(3),
        time_offset=float(time_offset),
        t_first=float(t_first),
        t_last=max(float(end), float(t_first)),
        t0_loaded=t0,
        inv_dt=1.0 / dt if dt > 0.0 else 0.0,
        loop=bool(loop),
        outside=OUTSIDE_POLICIES.index(outside),
        shell_D=shell,
        shell_cd_area=cd_area,
        air_density=float(air_density),
    )


def no_air_field(air_density: float = 1.2) -> AirFieldParams:
    """An inert bundle (no shell points, zero field) for runs without the air-field source."""
    return grid_air_field(
        np.zeros((1, 2, 2, 2, 3)),
        np.zeros(3),
        np.ones(3),
        np.zeros((0, 3)),
        np.zeros(0),
        air_density,
    )


# --------------------------------------------------------------------------- shell points
_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def shell_directions(n: int) -> np.ndarray:
    """(n, 3) unit directions of the shell design with n points (zeros for n = 1).

    n = 1: the centre; n = 6: the octahedron (the D axes, both ways); n = 12: the icosahedron;
    any other even n >= 6: n / 2 Fibonacci points on a hemisphere and their antipodes. Every
    design with n > 1 is made of antipodal pairs, so it is symmetric about the centre.
    """
    n = int(n)
    if n == 1:
        return np.zeros((1, 3))
    if n < 6 or n % 2:
        raise ValueError(f"shell points must be 1 or an even number >= 6 (got {n})")
    if n == 6:
        half = np.eye(3)
    elif n == 12:
        phi = 0.5 * (1.0 + math.sqrt(5.0))
        half = np.array(
            [[0, 1, phi], [0, -1, phi], [1, phi, 0], [-1, phi, 0], [phi, 0, 1], [phi, 0, -1]]
        )
        half = half / np.linalg.norm(half, axis=-1, keepdims=True)
    else:
        m = n // 2
        i = np.arange(m)
        z = (i + 0.5) / m
        r = np.sqrt(1.0 - z * z)
        half = np.stack([r * np.cos(i * _GOLDEN_ANGLE), r * np.sin(i * _GOLDEN_ANGLE), z], axis=-1)
    return np.vstack([half, -half])


def sphere_shell(n, radius, cd_area, cm_offset_D=(0.0, 0.0, 0.0), shell_radius=None):
    """The default shell: n points on a sphere about the geometric centre, equal shares of C_D A.

    Parameters
    ----------
    n : 1 or an even number >= 6 of points (:func:`shell_directions`).
    radius : [m] the free-flyer's disc radius R; the sphere's radius is ``sqrt(3)/2 R`` unless
        ``shell_radius`` [m] is given.
    cd_area : [m^2] C_D A of the whole free-flyer.
    cm_offset_D : (3,) [m] CM relative to the geometric centre, in D.

    Returns
    -------
    shell_D : (n, 3) [m] points relative to the CM, in D.
    shell_cd_area : (n,) [m^2] ``C_D A / n`` each.
    """
    rho_s = SHELL_RADIUS_FACTOR * radius if shell_radius is None else shell_radius
    pts = rho_s * shell_directions(n) - np.asarray(cm_offset_D, dtype=float)
    return pts, np.full(pts.shape[0], cd_area / pts.shape[0])


def disc_shell(n_rings, n_spokes, radius, normal_D, cd_area, centre_D=(0.0, 0.0, 0.0)):
    """Gauss quadrature of a disc of radius R with normal ``normal_D``: the jets' facing disc.

    Gauss-Legendre in ``r^2`` (n_rings nodes) times the trapezoidal rule in angle (n_spokes),
    exact for polynomials in r^2 up to degree 2 n_rings - 1 and trigonometric polynomials up to
    degree n_spokes - 1. Returns (points relative to the CM, (n, 3) [m]; ``C_D A_k``, (n,)
    [m^2]) with the shares ``A_k / A`` the quadrature weights (they sum to 1).
    """
    nrm = np.asarray(normal_D, dtype=float)
    nrm = nrm / np.linalg.norm(nrm)
    e1 = np.cross(nrm, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 0.5:
        e1 = np.cross(nrm, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    x, w = np.polynomial.legendre.leggauss(n_rings)
    r = radius * np.sqrt(0.5 * (x + 1.0))
    ang = 2.0 * np.pi * (np.arange(n_spokes) + 0.5) / n_spokes
    rr, aa = np.meshgrid(r, ang, indexing="ij")
    share = np.repeat(0.5 * w, n_spokes) / n_spokes
    pts = (rr * np.cos(aa)).reshape(-1, 1) * e1 + (rr * np.sin(aa)).reshape(-1, 1) * e2
    return pts + np.asarray(centre_D, dtype=float), cd_area * share


# --------------------------------------------------------------------------- numpy reference
def field_time_index(t, p: AirFieldParams):
    """Loaded time sample k and fraction w in [0, 1] for run time t [s] (...).

    Returns ``(k, w)``, each (...): the field value is ``(1 - w) u[k] + w u[k + 1]``.
    """
    t = np.asarray(t, dtype=float)
    nt = p.velocity_G.shape[0]
    if nt == 1 or p.inv_dt == 0.0:
        return np.zeros(t.shape, dtype=np.int64), np.zeros(t.shape)
    tau = t + p.time_offset
    span = p.t_last - p.t_first
    if p.loop and span > 0.0:
        tau = p.t_first + np.mod(tau - p.t_first, span)
    else:
        tau = np.clip(tau, p.t_first, p.t_last)
    s = (tau - p.t0_loaded) * p.inv_dt
    s = np.clip(np.where(np.isnan(s), 0.0, s), 0.0, nt - 1.0)
    k = np.clip(np.floor(s), 0, nt - 2).astype(np.int64)
    return k, np.clip(s - k, 0.0, 1.0)


def air_velocity_C(r_C, t, p: AirFieldParams):
    """Air velocity in C [m/s] at points r_C (..., 3) [m] relative to home and times t (...) [s].

    Returns
    -------
    u_C : (..., 3) [m/s] ``v_base_C + scale dcm_GC^T u_G`` (the field part zero outside the extent
        under the ``zero`` policy).
    outside : (...) bool, the point lies outside the field's extent.
    """
    r_C = np.asarray(r_C, dtype=float)
    t = np.asarray(t, dtype=float)
    shape = np.broadcast_shapes(r_C.shape[:-1], t.shape)
    r_C = np.broadcast_to(r_C, shape + (3,))
    k0, w = field_time_index(np.broadcast_to(t, shape), p)
    vel = p.velocity_G
    k1 = np.minimum(k0 + 1, vel.shape[0] - 1)
    with np.errstate(invalid="ignore", over="ignore"):  # a point at infinity is simply outside
        g = (r_C - p.r_GC_C) @ p.dcm_GC.T
        s = (g - p.origin_G) * p.inv_spacing_G
    # a NaN coordinate compares False both ways: "inside" must be asked, so that it is outside
    outside = ~np.all((g >= p.lo_G) & (g <= p.hi_G), axis=-1)
    n = np.array(vel.shape[1:4])
    s = np.clip(np.where(np.isnan(s), 0.0, s), 0.0, n - 1.0)  # a NaN never becomes an index
    i = np.clip(np.floor(s).astype(np.int64), 0, n - 2)
    f = s - i
    u_G = np.zeros(shape + (3,))
    wt = w[..., None]
    for c in itertools.product((0, 1), repeat=3):
        weight = np.ones(shape)
        for a in range(3):
            weight = weight * (f[..., a] if c[a] else 1.0 - f[..., a])
        idx = (i[..., 0] + c[0], i[..., 1] + c[1], i[..., 2] + c[2])
        u_G += weight[..., None] * ((1.0 - wt) * vel[(k0, *idx)] + wt * vel[(k1, *idx)])
    if p.outside == OUTSIDE_ZERO:
        u_G = np.where(outside[..., None], 0.0, u_G)
    return p.v_base_C + p.scale * (u_G @ p.dcm_GC), outside


def air_field_wrench_C(r_FC_C, v_FC_C, dcm_CD, omega_DC_D, t, p: AirFieldParams):
    """Drag of the field's wind on the shell points: force and torque about the CM, in C.

    Parameters
    ----------
    r_FC_C : (..., 3) [m] CM relative to home. ``v_FC_C`` : (..., 3) [m/s] its velocity in C.
    dcm_CD : (..., 3, 3) maps D to C. ``omega_DC_D`` : (..., 3) [rad/s] rate of D relative to C.
    t : (...) [s] run time.
    p : :class:`AirFieldParams`.

    Returns
    -------
    force_C : (..., 3) [N] ``sum_k 1/2 rho C_D A_k |u_rel,k| u_rel,k``.
    torque_C : (..., 3) [N m] ``sum_k rho_k x dF_k`` about the CM.
    n_outside : (...) int, shell points outside the field's extent.
    """
    r = np.asarray(r_FC_C, dtype=float)
    v = np.asarray(v_FC_C, dtype=float)
    dcm = np.asarray(dcm_CD, dtype=float)
    om = np.asarray(omega_DC_D, dtype=float)
    t = np.asarray(t, dtype=float)
    shape = np.broadcast_shapes(r.shape[:-1], v.shape[:-1], dcm.shape[:-2], om.shape[:-1], t.shape)
    arm = np.einsum("...ij,nj->...ni", dcm, p.shell_D)
    arm = np.broadcast_to(arm, shape + arm.shape[-2:])
    omega_C = np.einsum("...ij,...j->...i", dcm, om)
    r_k = r[..., None, :] + arm
    v_k = v[..., None, :] + np.cross(omega_C[..., None, :], arm)
    u_k, out = air_velocity_C(r_k, t[..., None], p)
    rel = u_k - v_k
    speed = np.linalg.norm(rel, axis=-1, keepdims=True)
    d_f = 0.5 * p.air_density * p.shell_cd_area[:, None] * speed * rel
    return d_f.sum(axis=-2), np.cross(arm, d_f).sum(axis=-2), out.sum(axis=-1)


# --------------------------------------------------------------------------- numba kernels
@nb.njit(cache=True)
def field_time_index_kernel(t, p):
    """Scalar :func:`field_time_index`: ``(k, w)`` for run time t [s]."""
    nt = p.velocity_G.shape[0]
    if nt == 1 or p.inv_dt == 0.0:
        return 0, 0.0
    tau = t + p.time_offset
    span = p.t_last - p.t_first
    if p.loop and span > 0.0:
        tau = p.t_first + (tau - p.t_first) % span
    else:
        tau = min(max(tau, p.t_first), p.t_last)
    s = (tau - p.t0_loaded) * p.inv_dt
    # clamp before int(): int() of a NaN or of a float beyond int64 is undefined in compiled code
    if not s > 0.0:  # also NaN
        s = 0.0
    elif s > nt - 1.0:
        s = nt - 1.0
    k = int(math.floor(s))
    if k > nt - 2:
        k = nt - 2
    return k, min(max(s - k, 0.0), 1.0)


@nb.njit(cache=True, inline="always")
def _in_G(r, p):
    """A point r (C, tuple) [m] in G, and whether it lies outside the field's extent."""
    d0 = r[0] - p.r_GC_C[0]
    d1 = r[1] - p.r_GC_C[1]
    d2 = r[2] - p.r_GC_C[2]
    m = p.dcm_GC
    g0 = m[0, 0] * d0 + m[0, 1] * d1 + m[0, 2] * d2
    g1 = m[1, 0] * d0 + m[1, 1] * d1 + m[1, 2] * d2
    g2 = m[2, 0] * d0 + m[2, 1] * d1 + m[2, 2] * d2
    # asked as "inside", so that a NaN coordinate (which compares False both ways) is outside
    inside = (
        p.lo_G[0] <= g0 <= p.hi_G[0]
        and p.lo_G[1] <= g1 <= p.hi_G[1]
        and p.lo_G[2] <= g2 <= p.hi_G[2]
    )
    return g0, g1, g2, not inside


@nb.njit(cache=True, inline="always")
def _dcm_CD(q):
    """The rows of ``dcm_CD = R(q_DC)`` (scalar-last q, not necessarily unit: the engine's
    ``qrotate`` polynomial)."""
    x, y, z, s = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * s), 2.0 * (x * z + y * s)),
        (2.0 * (x * y + z * s), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * s)),
        (2.0 * (x * z - y * s), 2.0 * (y * z + x * s), 1.0 - 2.0 * (x * x + y * y)),
    )


@nb.njit(cache=True, inline="always")
def _cell(s, n):
    """Cell ``i`` in ``0 .. n - 2`` and fraction in [0, 1] of the node index s (any float).

    s is clamped to ``[0, n - 1]`` before it becomes an integer, and a NaN is taken as 0: in
    compiled code ``int()`` of a NaN or of a float beyond int64 is undefined (on x86 it gives
    -2**63), and an index from it would read outside the array.
    """
    if not s > 0.0:  # also NaN
        s = 0.0
    elif s > n - 1.0:
        s = n - 1.0
    i = int(math.floor(s))
    if i > n - 2:
        i = n - 2
    return i, s - i


@nb.njit(cache=True)
def air_velocity_at_kernel(r, k, w, p):
    """Air velocity in C at r (C, tuple) [m] for time sample k and fraction w (from
    :func:`field_time_index_kernel`); returns ``(u_C, outside)``."""
    m = p.dcm_GC
    g0, g1, g2, outside = _in_G(r, p)
    ux = 0.0
    uy = 0.0
    uz = 0.0
    if not (outside and p.outside == OUTSIDE_ZERO):
        vel = p.velocity_G
        i, fx = _cell((g0 - p.origin_G[0]) * p.inv_spacing_G[0], vel.shape[1])
        j, fy = _cell((g1 - p.origin_G[1]) * p.inv_spacing_G[1], vel.shape[2])
        l, fz = _cell((g2 - p.origin_G[2]) * p.inv_spacing_G[2], vel.shape[3])
        k1 = k + 1 if k + 1 < vel.shape[0] else k
        for cx in range(2):
            wx = fx if cx else 1.0 - fx
            for cy in range(2):
                wy = fy if cy else 1.0 - fy
                for cz in range(2):
                    wxyz = wx * wy * (fz if cz else 1.0 - fz)
                    a = (1.0 - w) * wxyz
                    b = w * wxyz
                    ii, jj, ll = i + cx, j + cy, l + cz
                    ux += a * vel[k, ii, jj, ll, 0] + b * vel[k1, ii, jj, ll, 0]
                    uy += a * vel[k, ii, jj, ll, 1] + b * vel[k1, ii, jj, ll, 1]
                    uz += a * vel[k, ii, jj, ll, 2] + b * vel[k1, ii, jj, ll, 2]
    s = p.scale
    u = (
        p.v_base_C[0] + s * (m[0, 0] * ux + m[1, 0] * uy + m[2, 0] * uz),
        p.v_base_C[1] + s * (m[0, 1] * ux + m[1, 1] * uy + m[2, 1] * uz),
        p.v_base_C[2] + s * (m[0, 2] * ux + m[1, 2] * uy + m[2, 2] * uz),
    )
    return u, outside


@nb.njit(cache=True)
def air_velocity_kernel(r, t, p):
    """Scalar :func:`air_velocity_C`: ``(u_C, outside)`` at r (C, tuple) [m] and time t [s]."""
    k, w = field_time_index_kernel(t, p)
    return air_velocity_at_kernel(r, k, w, p)


@nb.njit(cache=True)
def air_field_wrench_kernel(r, v, q, omega_DC_D, t, p):
    """Scalar :func:`air_field_wrench_C` for the 6-DOF kernel.

    Parameters
    ----------
    r, v : 3-tuples [m, m/s] CM position relative to home and velocity, in C.
    q : 4-tuple, ``q_DC`` scalar-last (``R(q) = dcm_CD``; need not be exactly unit, as at RK4
        stages: the rotation is the same polynomial as the engine's ``qrotate``).
    omega_DC_D : 3-tuple [rad/s] rate of D relative to C, in D.
    t : [s] run time. ``p`` : :class:`AirFieldParams`.

    Returns
    -------
    ``(force_C, torque_C, n_outside)``: 3-tuples [N, N m about the CM] and an int.
    """
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = _dcm_CD(q)
    o0, o1, o2 = omega_DC_D
    w0 = c00 * o0 + c01 * o1 + c02 * o2
    w1 = c10 * o0 + c11 * o1 + c12 * o2
    w2 = c20 * o0 + c21 * o1 + c22 * o2
    k, wt = field_time_index_kernel(t, p)
    half_rho = 0.5 * p.air_density
    f0 = f1 = f2 = 0.0
    t0 = t1 = t2 = 0.0
    n_out = 0
    for n in range(p.shell_D.shape[0]):
        b0, b1, b2 = p.shell_D[n, 0], p.shell_D[n, 1], p.shell_D[n, 2]
        a0 = c00 * b0 + c01 * b1 + c02 * b2
        a1 = c10 * b0 + c11 * b1 + c12 * b2
        a2 = c20 * b0 + c21 * b1 + c22 * b2
        u, out = air_velocity_at_kernel((r[0] + a0, r[1] + a1, r[2] + a2), k, wt, p)
        if out:
            n_out += 1
        e0 = u[0] - (v[0] + w1 * a2 - w2 * a1)
        e1 = u[1] - (v[1] + w2 * a0 - w0 * a2)
        e2 = u[2] - (v[2] + w0 * a1 - w1 * a0)
        g = half_rho * p.shell_cd_area[n] * math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        d0, d1, d2 = g * e0, g * e1, g * e2
        f0 += d0
        f1 += d1
        f2 += d2
        t0 += a1 * d2 - a2 * d1
        t1 += a2 * d0 - a0 * d2
        t2 += a0 * d1 - a1 * d0
    return (f0, f1, f2), (t0, t1, t2), n_out


@nb.njit(cache=True)
def shell_outside_kernel(r, q, p):
    """How many shell points of the free-flyer at (r, q) lie outside the field's extent.

    The geometry of :func:`air_field_wrench_kernel` without the wind: ``r`` 3-tuple [m] CM
    relative to home in C, ``q`` 4-tuple ``q_DC`` (scalar last). Zero for the inert bundle.
    """
    c0, c1, c2 = _dcm_CD(q)
    n_out = 0
    for n in range(p.shell_D.shape[0]):
        b = (p.shell_D[n, 0], p.shell_D[n, 1], p.shell_D[n, 2])
        a0 = c0[0] * b[0] + c0[1] * b[1] + c0[2] * b[2]
        a1 = c1[0] * b[0] + c1[1] * b[1] + c1[2] * b[2]
        a2 = c2[0] * b[0] + c2[1] * b[1] + c2[2] * b[2]
        if _in_G((r[0] + a0, r[1] + a1, r[2] + a2), p)[3]:
            n_out += 1
    return n_out

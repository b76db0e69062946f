"""Cabin air jets acting on the free-flyer (MODEL.md section 11; thesis sections 2.3.1 and 3.2).

A jet leaves a nozzle of diameter D at speed v_d. Its centreline speed decays as
``v_c(y) = v_d min(1, a D / y)`` with a the turbulence factor (3.3 turbulent, 10 laminar in the
thesis; about 6 for real round turbulent jets). The velocity profile is Gaussian,
``u(r, y) = v_c exp(-r^2 / (2 sigma_u^2))``.

Two force models:

``momentum`` (default, standard)
    The momentum flux ``J0 = rho (pi D^2 / 4) v_d^2`` is conserved, which fixes
    ``sigma_u = max(y, a D) / (2 a)``; ``u^2`` is Gaussian with ``sigma_m = sigma_u / sqrt 2``. The
    free-flyer is a disc of radius R facing the jet, its centre at distance d from the jet axis. It
    absorbs the fraction ``f = P[chi'^2_2((d/sigma_m)^2) <= (R/sigma_m)^2]`` of the flux (the
    non-central chi-square CDF), so ``F = f J0`` along the jet axis. The torque arm runs from the CM
    to the centroid of the intercepted flux, whose first moment along the offset is
    ``m1 = d f - R exp(-(d - R)^2 / (2 sigma^2)) i1e(d R / sigma^2)`` (from
    ``d/da Q1(a, b) = b exp(-(a^2 + b^2)/2) I1(a b)``).

``heald1997`` (reconstructed thesis model)
    ``F = rho (pi D^2 / 4) v_c(y)^2 w``: nozzle area times the *decayed* centreline speed squared,
    which does not conserve momentum, times the thesis's stepped Gaussian weight w. The weight is
    the fraction of a 1-D Gaussian (spread sigma_u) centred at d that falls within the disc's
    chord ``[-R, R]``, ``w = (G((R + d)/sigma) + sign(R - d) G(|R - d|/sigma)) / 2``, where G(U) is
    the thesis gain table, exactly ``erf(U / sqrt 2)`` at the upper edge of each bin (the thesis
    rounds up, so it over-estimates). The torque arm is the jet-axis offset, as in the thesis.

Assumptions and limitations
---------------------------
* The free-flyer is a flat disc facing each jet whatever its attitude (thesis); its edge does not
  deflect the jet, and all intercepted momentum is absorbed (final velocity zero).
* Jets are steady and do not interact; no jet reaches a point behind its own nozzle (y <= 0).
* In the momentum model the Gaussian stands in for the top-hat exit profile inside the core
  ``y < a D``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.special import erf, erfc, i1e
from scipy.stats import ncx2

HEALD_GAIN_EDGES = np.array([0.1, 0.25, 0.4, 0.5, 0.75, 1.0, 1.5])
"""Upper edges of the thesis's weight bins, in units of the jet's standard deviation."""

HEALD_GAINS = np.array([0.08, 0.2, 0.31, 0.38, 0.55, 0.68, 0.87, 1.0])
"""Thesis gain per bin ('Fan Force-Torque' block); the last applies above 1.5."""


@dataclass(frozen=True)
class Jets:
    """A set of J steady round jets fixed in the cabin frame C.

    Attributes
    ----------
    origin_C : (J, 3) [m] nozzle exit centres relative to the home point.
    axis_C : (J, 3) unit vectors of the jet directions.
    diameter : (J,) [m] nozzle diameters.
    exit_speed : (J,) [m/s] exit speeds v_d.
    """

    origin_C: np.ndarray
    axis_C: np.ndarray
    diameter: np.ndarray
    exit_speed: np.ndarray

    def __post_init__(self):
        axis = np.asarray(self.axis_C, dtype=float).reshape(-1, 3)
        object.__setattr__(self, "origin_C", np.asarray(self.origin_C, dtype=float).reshape(-1, 3))
        object.__setattr__(self, "axis_C", axis / np.linalg.norm(axis, axis=-1, keepdims=True))
        object.__setattr__(self, "diameter", np.asarray(self.diameter, dtype=float).reshape(-1))
        object.__setattr__(self, "exit_speed", np.asarray(self.exit_speed, dtype=float).reshape(-1))

    @property
    def count(self) -> int:
        return self.origin_C.shape[0]


def centreline_speed(y, diameter, exit_speed, turbulence_factor):
    """Centreline speed ``v_c = v_d min(1, a D / y)`` [m/s] at distance y [m] along the axis."""
    y = np.asarray(y, dtype=float)
    core = np.asarray(turbulence_factor, dtype=float) * np.asarray(diameter, dtype=float)
    with np.errstate(divide="ignore"):
        ratio = np.where(y > core, core / np.where(y > 0, y, 1.0), 1.0)
    return np.asarray(exit_speed, dtype=float) * ratio


def momentum_flux(density, diameter, exit_speed):
    """Jet momentum flux ``J0 = rho (pi D^2 / 4) v_d^2`` [N]."""
    d = np.asarray(diameter, dtype=float)
    return np.asarray(density, dtype=float) * 0.25 * np.pi * d**2 * np.asarray(exit_speed) ** 2


def velocity_sigma(y, diameter, turbulence_factor):
    """Standard deviation of the Gaussian velocity profile ``sigma_u = max(y, a D) / (2 a)`` [m]."""
    a = np.asarray(turbulence_factor, dtype=float)
    return np.maximum(np.asarray(y, dtype=float), a * np.asarray(diameter, dtype=float)) / (2.0 * a)


def intercept_fraction(offset, radius, sigma):
    """Fraction of a 2-D isotropic Gaussian (spread sigma) inside an offset disc.

    ``f = P[chi'^2_2(lambda) <= (R / sigma)^2]``, ``lambda = (d / sigma)^2``, evaluated with
    :data:`scipy.stats.ncx2`.

    Parameters
    ----------
    offset : (...) [m] distance d from the Gaussian's centre to the disc centre.
    radius : (...) [m] disc radius R.
    sigma : (...) [m] standard deviation per axis.
    """
    sigma = np.asarray(sigma, dtype=float)
    lam = (np.asarray(offset, dtype=float) / sigma) ** 2
    return ncx2.cdf((np.asarray(radius, dtype=float) / sigma) ** 2, 2.0, lam)


def intercept_moment(offset, radius, sigma):
    """First moment of the intercepted Gaussian mass along the offset direction [m].

    ``m1 = int_disc x phi dA`` with x measured from the disc centre towards the Gaussian's centre:
    ``m1 = d f - R exp(-(d - R)^2 / (2 sigma^2)) i1e(d R / sigma^2)``. The centroid of the
    intercepted part lies at ``m1 / f`` from the disc centre.
    """
    d = np.asarray(offset, dtype=float)
    r = np.asarray(radius, dtype=float)
    s = np.asarray(sigma, dtype=float)
    f = intercept_fraction(d, r, s)
    return d * f - r * np.exp(-((d - r) ** 2) / (2.0 * s**2)) * i1e(d * r / s**2)


def heald_gain(u, stepped=True):
    """Thesis weight G(U): ``erf(U / sqrt 2)``, or its stepped table (upper bin edge) [-]."""
    u = np.abs(np.asarray(u, dtype=float))
    if not stepped:
        return erf(u / np.sqrt(2.0))
    return HEALD_GAINS[np.searchsorted(HEALD_GAIN_EDGES, u, side="left")]


def heald_weight(offset, radius, sigma, stepped=True):
    """Thesis jet weight: 1-D Gaussian fraction within the disc chord ``[-R, R]`` [-]."""
    d = np.asarray(offset, dtype=float)
    r = np.asarray(radius, dtype=float)
    s = np.asarray(sigma, dtype=float)
    return 0.5 * (
        heald_gain((r + d) / s, stepped) + np.sign(r - d) * heald_gain((r - d) / s, stepped)
    )


def jet_wrench_C(r_center_C, r_cm_C, jets: Jets, *args, **kwargs):
    """Force and torque of every jet on the free-flyer, in C [N, N m]: the sums over the J
    jets of :func:`jet_wrench_per_jet_C`, which takes the same arguments.

    Returns
    -------
    force_C, torque_C : (..., 3); per-jet values are not returned.
    """
    force, torque = jet_wrench_per_jet_C(r_center_C, r_cm_C, jets, *args, **kwargs)
    return force.sum(axis=-2), torque.sum(axis=-2)


def jet_wrench_per_jet_C(
    r_center_C,
    r_cm_C,
    jets: Jets,
    air_density,
    radius,
    turbulence_factor,
    model="momentum",
    stepped=True,
):
    """Force and torque of each jet on the free-flyer, (..., J, 3) in C [N, N m].

    Parameters
    ----------
    r_center_C : (..., 3) [m] centre of the free-flyer's disc, relative to the home point.
    r_cm_C : (..., 3) [m] free-flyer CM (the torque reference point).
    jets : :class:`Jets` with J jets.
    air_density : (...) [kg/m^3] cabin air density.
    radius : [m] disc radius R_ff.
    turbulence_factor : scalar or (J,) a.
    model : ``"momentum"`` or ``"heald1997"``.
    stepped : for ``heald1997``, use the thesis's stepped weight table.
    """
    c = np.asarray(r_center_C, dtype=float)[..., None, :]
    cm = np.asarray(r_cm_C, dtype=float)[..., None, :]
    rel = c - jets.origin_C
    y = np.sum(rel * jets.axis_C, axis=-1)
    lateral = rel - y[..., None] * jets.axis_C
    d = np.linalg.norm(lateral, axis=-1)
    toward_axis = np.where(d[..., None] > 0, -lateral / np.where(d > 0, d, 1.0)[..., None], 0.0)
    a = np.broadcast_to(np.asarray(turbulence_factor, dtype=float), jets.diameter.shape)
    rho = np.asarray(air_density, dtype=float)[..., None]
    sig_u = velocity_sigma(y, jets.diameter, a)
    downstream = y > 0.0
    if model == "momentum":
        sig_m = sig_u / np.sqrt(2.0)
        j0 = momentum_flux(rho, jets.diameter, jets.exit_speed)
        f = np.where(downstream, intercept_fraction(d, radius, sig_m), 0.0)
        m1 = np.where(downstream, intercept_moment(d, radius, sig_m), 0.0)
        force = (f * j0)[..., None] * jets.axis_C
        arm_torque = (m1 * j0)[..., None] * np.cross(toward_axis, jets.axis_C)
    elif model == "heald1997":
        vc = centreline_speed(y, jets.diameter, jets.exit_speed, a)
        w = heald_weight(d, radius, sig_u, stepped)
        mag = np.where(downstream, rho * 0.25 * np.pi * jets.diameter**2 * vc**2 * w, 0.0)
        force = mag[..., None] * jets.axis_C
        arm_torque = np.cross(d[..., None] * toward_axis, force)
    else:
        raise ValueError(f"unknown air-jet model {model!r}")
    torque = np.cross(c - cm, force) + arm_torque
    return force, torque


# --- numba kernel -----------------------------------------------------------------------------
# The engine cannot call scipy, so it integrates the intercept over rings about the jet axis. A
# ring of radius rho lies inside the disc where cos(theta) < kappa = (R^2 - d^2 - rho^2)/(2 d rho);
# its angular fraction is 1 - acos(kappa)/pi and its first moment d A - rho sqrt(1-kappa^2)/pi.
# The partial band |R - d| < rho < R + d is integrated with Gauss-Legendre after the substitution
# rho = lo + span (1 - cos phi)/2, which removes the square-root behaviour at both ends. The band
# holds at most the Gaussian mass beyond lo, exp(-lo^2 / 2 sigma^2); the node count is chosen so
# that the quadrature error stays below about 1e-14 of the jet's flux (32 nodes converge to 1e-12
# relative; 24, 16 and 8 nodes to about 1e-8, 1e-5 and 2e-2).


def _nodes(n):
    x, w = np.polynomial.legendre.leggauss(n)
    phi = 0.5 * np.pi * (x + 1.0)
    return 0.5 * (1.0 - np.cos(phi)), 0.5 * np.sin(phi) * 0.5 * np.pi * w


_G8, _W8 = _nodes(8)
_G16, _W16 = _nodes(16)
_G24, _W24 = _nodes(24)
_G32, _W32 = _nodes(32)
_CUT_SIGMAS = 9.0  # exp(-81/2) = 2.6e-18: the Gaussian beyond 9 sigma is below double precision


@nb.njit(cache=True, error_model="numpy", inline="always")
def _band(d, radius, sigma, lo, span, g, w):
    f = 0.0
    m = 0.0
    inv_s2 = 1.0 / (sigma * sigma)
    for i in range(g.size):
        rho = lo + span * g[i]
        if rho <= 0.0:
            continue
        kappa = (radius * radius - d * d - rho * rho) / (2.0 * d * rho)
        if kappa >= 1.0:
            frac = 1.0
            mom = d
        elif kappa <= -1.0:
            continue
        else:
            frac = 1.0 - math.acos(kappa) / math.pi
            mom = d * frac - rho / math.pi * math.sqrt(1.0 - kappa * kappa)
        weight = rho * inv_s2 * math.exp(-0.5 * rho * rho * inv_s2) * span * w[i]
        f += weight * frac
        m += weight * mom
    return f, m


@nb.njit(cache=True, error_model="numpy")
def disc_intercept_kernel(d, radius, sigma):
    """(fraction, first moment) of a Gaussian in an offset disc; see :func:`intercept_moment`."""
    cut = _CUT_SIGMAS * sigma
    if d <= 0.0:
        return -math.expm1(-0.5 * (radius / sigma) ** 2), 0.0
    lo = abs(radius - d)
    f = 0.0
    m = 0.0
    if d < radius:
        inner = -math.expm1(-0.5 * (lo / sigma) ** 2)
        f += inner
        m += d * inner
    if lo < cut:
        span = min(radius + d, cut) - lo
        mass = math.exp(-0.5 * (lo / sigma) ** 2)
        if mass < 1e-16:
            return f, m
        if mass < 1e-12:
            a, b = _band(d, radius, sigma, lo, span, _G8, _W8)
        elif mass < 1e-9:
            a, b = _band(d, radius, sigma, lo, span, _G16, _W16)
        elif mass < 1e-6:
            a, b = _band(d, radius, sigma, lo, span, _G24, _W24)
        else:
            a, b = _band(d, radius, sigma, lo, span, _G32, _W32)
        f += a
        m += b
    return f, m


@nb.njit(cache=True, error_model="numpy")
def heald_gain_kernel(u, stepped):
    """Scalar :func:`heald_gain` for the engine."""
    u = abs(u)
    if not stepped:
        return math.erf(u / math.sqrt(2.0))
    for i in range(HEALD_GAIN_EDGES.size):
        if u <= HEALD_GAIN_EDGES[i]:
            return HEALD_GAINS[i]
    return HEALD_GAINS[-1]


# --- tabulated intercept (``disturbances.air_jets.accuracy = "fast"``) -------------------------
# In units of sigma, f and the defect ``h = (d f - m1) / R`` depend on u = d/sigma and v = R/sigma
# only. The table is indexed by the signed distance of the jet axis outside the rim,
# ``w = u - v``, and by ``s = v / (c + v)`` in [0, 1], which maps the disc size onto a finite
# interval: f is smooth in v at v = 0 (f ~ v^2/2 exp(-u^2/2)) and in 1/v at v -> infinity (the
# rim becomes a straight edge, f -> Phi(-w)). Each panel holds a tensor-product polynomial of
# degree 7 in both coordinates, interpolating f and h at 8 x 8 Chebyshev-Lobatto points, so that
# neighbouring panels agree on their common edge (the table is continuous). Stored in the local
# power basis for Horner's rule. Beyond the table the limits are used, with the bounds below.

INTERCEPT_W_INSIDE = -8.0
"""[sigma] jet axis farther inside the rim: f = 1 and m1 = d, to ``exp(-w^2/2)`` < 1.3e-14."""

INTERCEPT_W_SKIP = 6.5
"""[sigma] jet axis farther outside the rim: skipped, as f <= Q(6.5) = 4.0e-11 and |m1| <= R f."""

INTERCEPT_TABLE_ERROR = 1e-9
"""Stated bound on the table's error in f and in h (checked on a dense sample in the tests)."""

_TAB_DEG = 7
_TAB_HW = 0.5  # [sigma] panel width in w
_TAB_NW = 29  # panels over [INTERCEPT_W_INSIDE, INTERCEPT_W_SKIP]
_TAB_C = 6.0  # s = v / (c + v)
_TAB_NS = 40  # panels over s in [0, 1]
_TAB_HS = 1.0 / _TAB_NS


def _intercept_f_h(w, s):
    """(f, h) at table coordinates (w, s): f from scipy.stats.ncx2, h in closed form.

    ``h = exp(-(u^2 + v^2)/2) I1(u v)``, evaluated as ``exp(-w^2/2 - x + |x|) i1e(x)`` with
    ``x = u v``; with the signed ``u = w + v`` both f (even in u) and h (odd) continue
    analytically below u = 0, which keeps the panels that straddle the axis smooth. At s = 1
    (an infinite disc) f = Phi(-w) and h = 0.
    """
    w = np.asarray(w, dtype=float)
    s = np.asarray(s, dtype=float)
    edge = s >= 1.0
    v = _TAB_C * s / np.where(edge, 1.0, 1.0 - s)
    u = w + v
    x = u * v
    with np.errstate(over="ignore", invalid="ignore"):
        f = ncx2.cdf(v * v, 2.0, u * u)
        h = np.exp(-0.5 * w * w - x + np.abs(x)) * i1e(x)
    f = np.where(edge, 0.5 * erfc(w / np.sqrt(2.0)), f)
    h = np.where(edge, 0.0, h)
    return f, h


@functools.lru_cache(maxsize=1)
def intercept_table() -> np.ndarray:
    """Panel coefficients of the tabulated intercept, shape (29, 40, 8, 8, 2), read-only.

    ``table[i, k, a, b, 0]`` multiplies ``t_w^a t_s^b`` in f's polynomial on panel (i, k), with
    ``t_w, t_s`` in [-1, 1] across the panel; ``[..., 1]`` is the same for h. Built from
    :data:`scipy.stats.ncx2` and the closed-form moment in about 50 ms, once per process.
    """
    n = _TAB_DEG + 1
    x = np.cos(np.pi * np.arange(n) / _TAB_DEG)  # Chebyshev-Lobatto points, 1 .. -1
    w = INTERCEPT_W_INSIDE + _TAB_HW * (np.arange(_TAB_NW)[:, None] + 0.5 * (x + 1.0))
    s = _TAB_HS * (np.arange(_TAB_NS)[:, None] + 0.5 * (x + 1.0))
    ww = w[:, None, :, None]
    ss = s[None, :, None, :]
    f, h = _intercept_f_h(*np.broadcast_arrays(ww, ss))
    # values (i, k, a-node, b-node) -> power-basis coefficients in both local coordinates
    inv = np.linalg.inv(np.vander(x, n, increasing=True))
    out = np.empty((_TAB_NW, _TAB_NS, n, n, 2))
    out[..., 0] = np.einsum("ap,ikpq,bq->ikab", inv, f, inv)
    out[..., 1] = np.einsum("ap,ikpq,bq->ikab", inv, h, inv)
    out.flags.writeable = False
    return out


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})
def tabulated_intercept_kernel(d, radius, sigma, table):
    """(fraction, first moment) of a Gaussian in an offset disc, from the tabulated intercept.

    The same quantities as :func:`disc_intercept_kernel`, to :data:`INTERCEPT_TABLE_ERROR` in f
    and ``INTERCEPT_TABLE_ERROR * (d + R)`` [m] in m1; ``table`` is ``intercept_table().ravel()``.
    A jet whose axis lies more than :data:`INTERCEPT_W_SKIP` sigma outside the rim gives (0, 0).
    The polynomial is evaluated with fused multiply-adds where the CPU has them (numba's
    ``contract`` flag), so its last bits may differ between CPUs with and without FMA.
    """
    inv_s = 1.0 / sigma
    u = d * inv_s
    v = radius * inv_s
    w = u - v
    if not w < INTERCEPT_W_SKIP:  # also NaN (a non-finite state): never a table index from it
        return 0.0, 0.0
    if w <= INTERCEPT_W_INSIDE:
        return 1.0, d
    xw = (w - INTERCEPT_W_INSIDE) * (1.0 / _TAB_HW)
    iw = min(int(xw), _TAB_NW - 1)
    tw = 2.0 * (xw - iw) - 1.0
    xs = v / (_TAB_C + v) * _TAB_NS
    ks = min(int(xs), _TAB_NS - 1)
    ts = 2.0 * (xs - ks) - 1.0
    n = _TAB_DEG + 1
    base = (iw * _TAB_NS + ks) * (2 * n * n)
    f = 0.0
    h = 0.0
    for a in range(_TAB_DEG, -1, -1):
        o = base + 2 * n * a
        pf = table[o + 2 * _TAB_DEG]
        ph = table[o + 2 * _TAB_DEG + 1]
        for b in range(_TAB_DEG - 1, -1, -1):
            pf = pf * ts + table[o + 2 * b]
            ph = ph * ts + table[o + 2 * b + 1]
        f = f * tw + pf
        h = h * tw + ph
    f = min(max(f, 0.0), 1.0)
    h = max(h, 0.0)
    return f, d * f - radius * h

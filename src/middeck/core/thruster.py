"""The air-thruster actuator (MODEL.md section 13; thesis chapter 5.4, Appendix E).

A thruster is a T-nozzle: two opposed nozzles A and B sharing one wedge valve. The chain is
voltage -> motor -> shaft angle -> gear -> valve position -> nozzle forces -> net force::

    motor     w_m = k_m V,  |V| <= V_sat, no motion for |V| < V_f (Coulomb dead band)
    gear      x = x_neutral + G theta (+ calibration error), hard stops at 0 and the full travel;
              the integrator stops at a hard stop and does not wind up
    nozzles   f_A(x) from the measured table (PCHIP), f_B(x) = f_A(travel - x)
    net       f = g_A f_A(x) - g_B f_B(x), scaled by rho / rho_ref (fan laws)
    lag       tau f_dot = f_target - f
    noise     10 % of each nozzle's force as a Gauss-Markov process (0.06 Hz), plus white jitter

Net force is along the thruster axis, positive when nozzle A's flow dominates (valve below
neutral).

A *single* nozzle (Astrobee's louvred nozzles, for example) is the same chain with nozzle B
blanked off: thrust ``g_A f_A(x)`` from 0 (valve closed at the full travel, its neutral) to
``g_A f_A(0)`` (fully open). It only pushes, so its allocation bounds are ``[0, f_max]``. A
per-thruster ``force_scale`` multiplies the curve for nozzles of another size.

Table D.10 gives nozzle A's force in grams on a scale, converted as
``F = reading * 1e-3 * 9.8 / 2`` (the 1/2 is the thesis's full-reflection assumption).

Assumptions and limitations
---------------------------
* Steady plenum pressure: nozzles do not interact and the fans do not droop with load.
* V_sat = 12 V, V_f = 0.5 V, G = 0.5 cm/rad, tau = 0.05 s and the 2e-4 N jitter are MODEL.md
  assumptions (parameters).
* Within one step of the simulation the voltage is held (zero-order hold); the valve's motion in
  that step is then exact, stops included.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.interpolate import PchipInterpolator

from ..data.thesis import TABLE_D7_G, TABLE_D10_CM, TABLE_D10_G, reading_to_newton  # noqa: F401
from .constants import CM, G0_FORCE_BALANCE


@dataclass(frozen=True)
class ForceCurve:
    """Nozzle force against valve position, monotonically interpolated (PCHIP).

    Attributes
    ----------
    position_m : (N,) [m] valve positions, increasing, from 0 to the full travel.
    force_a_N : (N,) [N] nozzle A's force; nozzle B mirrors it.
    """

    position_m: np.ndarray
    force_a_N: np.ndarray

    def __post_init__(self):
        x = np.asarray(self.position_m, dtype=float)
        f = np.asarray(self.force_a_N, dtype=float)
        if x.ndim != 1 or x.shape != f.shape or x.size < 2:
            raise ValueError("force curve needs matching 1-D position and force arrays (>= 2)")
        if np.any(np.diff(x) <= 0):
            raise ValueError("valve positions must increase strictly")
        if abs(x[0]) > 1e-12:
            raise ValueError("the table must start at valve position 0")
        if np.any(f < 0):
            raise ValueError("nozzle forces must be >= 0")
        object.__setattr__(self, "position_m", x)
        object.__setattr__(self, "force_a_N", f)
        net = self.net(np.linspace(0.0, self.travel, 401))
        if np.any(np.diff(net) >= 0):
            raise ValueError(
                "the net force f_A(x) - f_A(travel - x) must fall strictly with valve position"
            )

    @classmethod
    def thesis(cls, g=G0_FORCE_BALANCE, reflection=0.5) -> ForceCurve:
        """Table D.10 (bus full)."""
        return cls(np.asarray(TABLE_D10_CM) * CM, reading_to_newton(TABLE_D10_G, g, reflection))

    @property
    def travel(self) -> float:
        """[m] full valve travel (the last table position)."""
        return float(self.position_m[-1])

    @functools.cached_property
    def pchip(self) -> PchipInterpolator:
        return PchipInterpolator(self.position_m, self.force_a_N, extrapolate=True)

    def nozzle_forces(self, x):
        """(f_A, f_B) [N] at valve position x [m] (clipped to the travel)."""
        x = np.clip(np.asarray(x, dtype=float), 0.0, self.travel)
        p = self.pchip
        return p(x), p(self.travel - x)

    def net(self, x):
        """Net force ``f_A(x) - f_B(x)`` [N] along the thruster axis."""
        fa, fb = self.nozzle_forces(x)
        return fa - fb

    @property
    def full_on(self) -> float:
        """[N] net force at valve position 0 (nozzle A fully open)."""
        return float(self.net(0.0))

    def inverse(self, n: int = 801) -> PchipInterpolator:
        """Valve position [m] that gives a net force [N]: a PCHIP of the sampled inverse."""
        x = np.linspace(0.0, self.travel, n)
        net = self.net(x)
        return PchipInterpolator(net[::-1], x[::-1], extrapolate=False)

    @property
    def single_full_on(self) -> float:
        """[N] nozzle A's force fully open (valve position 0), for single-nozzle thrusters."""
        return float(self.pchip(0.0))

    def inverse_single(self, n: int = 801) -> PchipInterpolator:
        """Valve position [m] that gives nozzle A's force [N], for single-nozzle thrusters.

        Uses the part of the curve where the force falls strictly (flat tails are dropped).
        """
        x = np.linspace(0.0, self.travel, n)
        f = self.pchip(x)
        keep = [0]
        for i in range(1, n):
            if f[i] < f[keep[-1]] - 1e-12 * max(f[0], 1e-30):
                keep.append(i)
        keep = np.array(keep)
        if keep.size < 2:
            raise ValueError("nozzle A's force must fall with valve position")
        return PchipInterpolator(f[keep][::-1], x[keep][::-1], extrapolate=False)

    def fit(self) -> dict:
        """Least-squares line through the net curve: slope and full-on force (thesis Fig. 5.13)."""
        x = np.linspace(0.0, self.travel, 201)
        slope, intercept = np.polyfit(x, self.net(x), 1)
        return {
            "slope_N_per_m": float(slope),
            "slope_N_per_cm": float(slope * CM),
            "full_on_N": self.full_on,
            "neutral_m": 0.5 * self.travel,
            "net_at_neutral_N": float(self.net(0.5 * self.travel)),
            "intercept_N": float(intercept),
        }


# --------------------------------------------------------------------------- piecewise cubics
def pchip_arrays(p: PchipInterpolator) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints (N,) and cubic coefficients (4, N - 1) for :func:`ppoly_eval`."""
    return np.ascontiguousarray(p.x, dtype=float), np.ascontiguousarray(p.c, dtype=float)


@nb.njit(cache=True, error_model="numpy", inline="always")
def ppoly_interval(breaks, x):
    """``(i, x - breaks[i])``: the interval of sorted breakpoints holding scalar x, found by
    bisection, with x clamped to ``[breaks[0], breaks[-1]]`` (the last interval at the end)."""
    n = breaks.size - 1
    if x <= breaks[0]:
        return 0, 0.0
    if x >= breaks[n]:
        return n - 1, breaks[n] - breaks[n - 1]
    lo, hi = 0, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if breaks[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, x - breaks[lo]


@nb.njit(cache=True, error_model="numpy")
def ppoly_eval(breaks, coef, x):
    """Evaluate a scipy-layout piecewise cubic at scalar x, clamped to its breakpoints."""
    i, dx = ppoly_interval(breaks, x)
    return ((coef[0, i] * dx + coef[1, i]) * dx + coef[2, i]) * dx + coef[3, i]


def ppoly_lookup(breaks, cells: int | None = None) -> np.ndarray:
    """Uniform-grid index of a piecewise cubic's intervals, for :func:`ppoly_eval_lookup`.

    ``breaks`` (N,) increasing is cut into K equal cells (default: N - 1 for uniform breakpoints,
    where the index is the interval itself, else ``min(4 (N - 1), 4096)`` and at least 16);
    entry k is the interval that holds the cell's left edge, and entry K is N - 2.

    Returns
    -------
    (K + 1,) int64
    """
    b = np.asarray(breaks, dtype=float)
    n = b.size - 1
    if cells is None:
        step = np.diff(b)
        uniform = np.all(np.abs(step - step.mean()) <= 1e-9 * step.mean())
        if uniform:
            return np.concatenate([np.arange(n), [n - 1]]).astype(np.int64)
        cells = min(max(4 * n, 16), 4096)
    k = int(cells)
    edges = b[0] + (b[-1] - b[0]) * (np.arange(k + 1) / k)
    return np.clip(np.searchsorted(b, edges, side="right") - 1, 0, n - 1).astype(np.int64)


@nb.njit(cache=True, error_model="numpy")
def ppoly_eval_lookup(breaks, coef, lookup, x):
    """:func:`ppoly_eval` with the interval found from a uniform-grid index (:func:`ppoly_lookup`).

    x's cell bounds the search to the intervals that meet it, widened by one on each side so
    that rounding in the cell index cannot miss (three intervals on a uniform table); bisection
    among them finds the same interval, and so the same value, as ppoly_eval's.
    """
    n = breaks.size - 1
    xc = min(max(x, breaks[0]), breaks[n])
    cells = lookup.size - 1
    k = min(int((xc - breaks[0]) * (cells / (breaks[n] - breaks[0]))), cells - 1)
    lo = max(lookup[k] - 1, 0)
    hi = min(lookup[k + 1] + 2, n)
    while hi - lo > 1:  # breaks[lo] <= xc < breaks[hi], or lo = n - 1 at the end
        mid = (lo + hi) >> 1
        if breaks[mid] <= xc:
            lo = mid
        else:
            hi = mid
    dx = xc - breaks[lo]
    return ((coef[0, lo] * dx + coef[1, lo]) * dx + coef[2, lo]) * dx + coef[3, lo]


# --------------------------------------------------------------------------- valve and lag
def motor_rate(voltage, k_m, v_sat, v_deadband):
    """Motor shaft speed [rad/s]: ``k_m sat(V)``, zero inside the dead band."""
    v = np.clip(np.asarray(voltage, dtype=float), -v_sat, v_sat)
    return np.where(np.abs(v) < v_deadband, 0.0, k_m * v)


@nb.njit(cache=True, error_model="numpy", inline="always")
def valve_after(x0, rate, s, travel):
    """Valve position after time s at a constant rate [m/s], stopped at 0 and the travel."""
    return min(max(x0 + rate * s, 0.0), travel)


def lag_weights(dt, tau):
    """Weights of the exact first-order-lag step for a quadratic target.

    With ``u(s) = u0 + (u1 - u0) s/dt``-type quadratic through u0 = u(0), um = u(dt/2),
    u1 = u(dt), the lag ``tau f' = u - f`` gives ``f(dt) = e f0 + w0 u0 + wm um + w1 u1``.

    Returns
    -------
    (e, w0, wm, w1) for the full step, and the same for the half step.
    """
    return _lag_weights(dt, tau)


@nb.njit(cache=True, error_model="numpy")
def _phi(s, tau):
    """(phi_0, phi_1, phi_2): ``(1/tau) int_0^s exp(-(s - r)/tau) r^m dr`` for m = 0, 1, 2."""
    x = s / tau
    if x < 1e-3:  # series: phi_m = s^m x/(m+1) (1 - x/(m+2) + x^2/((m+2)(m+3)) ...)
        p0 = x * (1.0 - x / 2.0 + x * x / 6.0 - x * x * x / 24.0)
        p1 = s * x * (0.5 - x / 6.0 + x * x / 24.0)
        p2 = s * s * x * (1.0 / 3.0 - x / 12.0 + x * x / 60.0)
        return p0, p1, p2
    em = -np.expm1(-x)  # 1 - exp(-x)
    p0 = em
    p1 = s - tau * em
    p2 = s * s - 2.0 * tau * s + 2.0 * tau * tau * em
    return p0, p1, p2


@nb.njit(cache=True, error_model="numpy")
def _lag_weights(dt, tau):
    # quadratic through (0, u0), (dt/2, um), (dt, u1): u = u0 + b s + c s^2 with
    # b = (-3 u0 + 4 um - u1)/dt, c = (2 u0 - 4 um + 2 u1)/dt^2
    out = np.empty(8)
    for k, s in enumerate((dt, 0.5 * dt)):
        if tau <= 0.0:
            e = 0.0
            p0, p1, p2 = 1.0, s, s * s
        else:
            e = np.exp(-s / tau)
            p0, p1, p2 = _phi(s, tau)
        b0, bm, b1 = -3.0 / dt, 4.0 / dt, -1.0 / dt
        c0, cm, c1 = 2.0 / dt**2, -4.0 / dt**2, 2.0 / dt**2
        out[4 * k + 0] = e
        out[4 * k + 1] = p0 + b0 * p1 + c0 * p2
        out[4 * k + 2] = bm * p1 + cm * p2
        out[4 * k + 3] = b1 * p1 + c1 * p2
    return out


def gauss_markov_coefficients(dt, correlation_time):
    """AR(1) coefficients ``(phi, sqrt(1 - phi^2))`` of a unit-variance Gauss-Markov process."""
    phi = float(np.exp(-dt / correlation_time))
    return phi, float(np.sqrt(1.0 - phi * phi))


def plenum_gains(readings_g=TABLE_D7_G) -> np.ndarray:
    """Per-nozzle gains ``reading / mean`` (Table D.7), ordered A1, B1, A2, B2, ..."""
    r = np.asarray(readings_g, dtype=float)
    return r / r.mean()


def deadband_wrench_bound(b, jacobians, valve_error) -> np.ndarray:
    """(6,) [N, N m] the largest wrench error per axis of valves that stop off their command.

    A position servo with a Coulomb dead band ``V_db`` stops a valve anywhere within
    ``e = V_db / K_servo`` [m] of its target. Thrust errors ``J dx`` with ``|dx_i| <= e_i`` give
    wrench errors ``B J dx``, a zonotope whose extent along axis j is::

        sum_i |(B J)_ji| e_i

    the largest over the valve states sampled by ``jacobians``.

    b : (6, M) the allocation map (force in D, torque about the CM in D per unit thrust).
    jacobians : (K, M, M) [N/m] thrust per valve position, ``d thrust_i / d x_l``, at K states.
    valve_error : (M,) [m] each valve's stopping error.
    """
    b = np.asarray(b, dtype=float)
    jac = np.asarray(jacobians, dtype=float).reshape(-1, b.shape[1], b.shape[1])
    e = np.asarray(valve_error, dtype=float)
    return np.max(np.abs(np.einsum("jm,kml->kjl", b, jac)) @ e, axis=0)

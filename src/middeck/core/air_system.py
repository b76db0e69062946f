r"""The fan-plenum-nozzle air system (thesis chapters 4-5; MODEL.md sections 13-16).

The table model of :mod:`middeck.core.thruster` takes each nozzle's force from a measured curve at
a steady plenum pressure. Here the pressure follows from the air system, so the nozzles and the
fans interact, as the thesis found they do (section 4.3, recommendations 1, 3 and 4)::

    cabin --fans--> internal losses (electronics) --> main plenum p_0 -+- leak --> cabin
                                                                       +- duct r_c --> node p_c
                                                                            node p_c --> nozzles

Fans
    A pressure rise against volume flow at a reference speed, density and size, ``p_ref(Q)``: a
    table (monotone cubic, PCHIP) or a polynomial in a flow coefficient. The fan laws at a fixed
    flow coefficient (Q ~ N D^3, dp ~ rho N^2 D^2) give the curve at another speed ratio ``n``,
    density ratio ``d`` and size ratio ``s``; ``n_p`` identical fans in parallel add their flows
    at one pressure (thesis figure 4.7) and ``n_s`` in series add their pressures at one flow:

    .. math:: \Delta p_{fan}(Q) = n_s\, d\, n^2 s^2\; p_{ref}\!\left(\frac{Q}{n_p\, n\, s^3}\right)

    Beyond the last point of its curve a fan continues along its end slope (it becomes a
    resistance once the pressure rise is negative).
System
    Internal losses (inlet, the electronics in the flow) ``k Q^2 + k_1 Q``: the quadratic part
    scales with density, the laminar part (viscous, ``k_1``) does not. A star network: the main
    plenum feeds a leak (effective area ``A_L``) and one branch per cluster, a duct
    ``dp = r_c Q_c^2`` in series with the cluster's nozzles, each an orifice
    ``Q_i = Cd_i A_i sqrt(2 p_c / rho)``. With every element quadratic, the branch conductances add:

    .. math:: Q = S \sqrt{p_0},\qquad
              S = A_L\sqrt{2/\rho} + \sum_c \frac{A_c}{\sqrt{r_c A_c^2 + \rho/2}},\qquad
              A_c = \sum_{i \in c} Cd_i A_i,\qquad
              p_c = p_0\, \frac{\rho/2}{r_c A_c^2 + \rho/2}

    One plenum is the network without ducts (``r_c = 0``).
Operating point
    The fan flow Q where the fan curve meets the system curve,

    .. math:: g(Q) = \Delta p_{fan}(Q) - k_1 Q - k Q^2 - Q^2 / S^2 = 0,

    a scalar root. On the falling part of the fan curve g falls strictly, so the root is unique;
    a fan whose curve rises to a peak first (a stall hump) is solved on its falling branch when the
    system allows it. With a motor the speed follows the load too: a linear speed-torque line
    ``tau_m = tau_stall (1 - omega / omega_0)`` meets the fan's load ``tau = dp Q / (eta omega)``
    (an outer scalar root; each fan has its own motor and carries its share of the load). A
    governed motor holds the set speed while it has the torque.
Thrust
    From the momentum of each jet, with the jet-contraction coefficient ``Cd_c`` and an empirical
    factor ``f`` (Astrobee's simulator, nasa/astrobee ``gnc/pmc``, uses ``Cd_c = 1``, ``f = 1.25``):

    .. math:: T_i = f\,\frac{\rho Q_i^2}{Cd_c A_i} = f\,\frac{2\, Cd_i^2 A_i\, p_c}{Cd_c}

Outputs
    Nozzle flows and thrusts, cluster and plenum pressures, fan flow (the cooling flow through the
    electronics), fan pressure rise, speed, air power ``dp Q`` and shaft power ``dp Q / eta``.

Valves set the open areas. A T-nozzle's wedge sets ``A_A(x)`` and ``A_B(x) = A_A(travel - x)``;
their sum need not be constant (Table D.10: 1.9 g at either end, 2 x 0.6 g at neutral), so the
load on the fan changes with the valve. A flap nozzle (Astrobee) opens
``A = (h - L cos(theta_min + theta)) 2 w``.

Nozzle order: two per thruster, A then B (``A1, B1, A2, B2, ...``, as ``plenum_readings_g``); a
single nozzle's B has no area.

Two implementations: numpy references (scipy root finding, batch axes leading) and compiled
scalar kernels (:func:`operating_point_kernel`, :func:`unit_forces_kernel`), pinned together at
1e-12 in ``tests/test_air_system.py``.

Assumptions and limitations
---------------------------
* Steady, incompressible flow: the plenum pressures are a few hundred pascals at most against
  101 kPa. The plenum's filling time (:func:`filling_time_constant`) is some 1e-4 s, so the
  operating point follows the valves at once; the fan's own spin-up is not modelled.
* Every element but the laminar loss is quadratic (turbulent orifices and ducts). The network is a
  star: ducts join each cluster to the main plenum, not clusters to each other.
* The jet leaves through the open (metering) area ``A_i``; where a valve meters upstream of a
  larger exit the jet spreads before it leaves and ``rho Q^2 / (Cd_c A_i)`` over-states the thrust.
  A calibration absorbs that into ``Cd`` and the valve law.
* Modules in one scenario share one fan model; each has its own fans, leak, losses and nozzles.
* The fan efficiency is one number over the curve; the motor's speed-torque curve is a line.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np
from scipy.interpolate import PchipInterpolator, PPoly
from scipy.optimize import brentq

from ..bundles.air_system import AirSystemParams
from .allocation import authority_along
from .constants import INCH
from .thruster import ppoly_interval

RPM = 2.0 * math.pi / 60.0
"""[rad/s] one revolution per minute."""

# Astrobee's blower (nasa/astrobee, gnc/pmc and the Simulink parameters of its blower model):
# dp = rho omega^2 D^2 Cp(CQ), CQ = Q / (omega D^2 h), Cp a quintic from "Blair data 2016-03-13".
ASTROBEE_CP_COEFFICIENTS = (0.0825, 0.1278, -2.1758, 11.782, -45.013, 58.72)
"""Cp(CQ) = sum c_k CQ^k, ascending powers (Astrobee impeller, valid for 0 <= CQ <= 0.33319)."""
ASTROBEE_CQ_MAX = 0.33319
"""Largest flow coefficient of the Astrobee impeller data."""
ASTROBEE_IMPELLER_DIAMETER_M = 5.5 * INCH
"""[m] impeller outer diameter D."""
ASTROBEE_IMPELLER_HEIGHT_M = 1.6742 * INCH
"""[m] impeller trailing-edge height h."""
ASTROBEE_SPEEDS_RPM = (2000.0, 2500.0, 2800.0)
"""[rpm] the three impeller speeds of the flight software."""
ASTROBEE_LEAK_AREA_M2 = (0.0044667, 0.0042273)
"""[m^2] effective open area with every nozzle closed (PM1, PM2), from test."""
ASTROBEE_DISCHARGE = (
    (0.914971062, 0.755778254, 0.940762925, 0.792109779, 0.92401881, 0.930319765),
    (0.947114008, 0.764468916, 1.0, 0.90480943, 0.936555627, 0.893794766),
)
"""Nozzle discharge coefficients of PM1 and PM2, nozzles 1-6, from test."""
ASTROBEE_NOZZLE_WIDTHS_M = tuple(w * INCH for w in (5.0, 5.0, 2.8, 2.8, 2.8, 2.8))
"""[m] nozzle widths, nozzles 1-6 of each module."""
ASTROBEE_FLAP = {
    "intake_height_m": 0.5154 * INCH,
    "flap_length_m": 0.5353 * INCH,
    "min_angle_deg": 15.68,
    "max_angle_deg": 79.91,
    "flaps": 2,
}
"""Flap geometry: intake height h, flap length L, closed and (theoretical) open angles, flaps."""
ASTROBEE_THRUST_FACTOR = 1.25
"""Astrobee's empirical ``thrust_error_scale_factor`` on ``2 dp Cd^2 A``."""

LAW_TABLE, LAW_WEDGE, LAW_FLAP = 0, 1, 2
"""Valve-law codes of :class:`AirSystemParams`."""


# --------------------------------------------------------------------------- fan curve
MAX_FAN_PRESSURE_PA = 1e5
"""[Pa] the largest pressure rise a fan curve may reach (one atmosphere; cabin fans give tens to
hundreds of pascals)."""
MAX_FAN_FLOW_M3_S = 100.0
"""[m^3/s] the largest flow a fan curve may cover."""
MIN_FAN_FLOW_STEP_M3_S = 1e-9
"""[m^3/s] the closest two fan-table flows may be."""


class FanCurve:
    """One fan's pressure rise against volume flow at its reference speed, density and size.

    Stored as a piecewise polynomial in scipy's layout (``breaks`` (n+1,) [m^3/s], ``coef`` (k, n)
    [Pa]) from 0 to the last measured flow ``q_end``; beyond it the curve continues along its end
    slope, which must be negative. Build one with :meth:`table`, :meth:`polynomial`,
    :meth:`backward_curved` or :meth:`astrobee`.

    Attributes
    ----------
    q_end, p_end, slope_end : the last point [m^3/s, Pa] and the slope there [Pa s/m^3].
    q_free : [m^3/s] free delivery, where the (extended) curve reaches zero pressure rise.
    q_peak : [m^3/s] the flow of the highest pressure rise (0 if the curve falls from shut-off).
    """

    def __init__(self, breaks, coef, source: str = ""):
        with np.errstate(all="ignore"):  # a curve that overflows is refused below, not warned of
            self._build(breaks, coef, source)

    def _build(self, breaks, coef, source: str) -> None:
        self.breaks = np.ascontiguousarray(breaks, dtype=float)
        self.coef = np.ascontiguousarray(coef, dtype=float)
        self.source = source
        b = self.breaks
        if b.ndim != 1 or b.size < 2 or abs(b[0]) > 0 or np.any(np.diff(b) <= 0):
            raise ValueError("fan-curve flows must start at 0 and increase strictly")
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(self.coef))):
            raise ValueError("the fan curve is not finite (a value overflows a double)")
        if b[-1] > MAX_FAN_FLOW_M3_S or np.diff(b).min() < MIN_FAN_FLOW_STEP_M3_S:
            raise ValueError(
                f"fan-curve flows must lie within 0-{MAX_FAN_FLOW_M3_S:g} m^3/s, at least "
                f"{MIN_FAN_FLOW_STEP_M3_S:g} m^3/s apart"
            )
        self.ppoly = PPoly(self.coef, self.breaks, extrapolate=False)
        top = float(np.abs(self.ppoly(np.linspace(0.0, b[-1], 2001))).max())
        if not top <= MAX_FAN_PRESSURE_PA:
            raise ValueError(
                f"the fan's pressure rise reaches {top:.3g} Pa; a cabin fan gives at most "
                f"{MAX_FAN_PRESSURE_PA:g} Pa (one atmosphere)"
            )
        self.q_end = float(b[-1])
        self.p_end = float(self.ppoly(self.q_end))
        self.slope_end = float(self.ppoly.derivative()(self.q_end))
        p0 = float(self.ppoly(0.0))
        if not p0 > 0:
            raise ValueError("the fan's shut-off pressure (at zero flow) must be > 0")
        if self.p_end < -1e-9 * p0:
            raise ValueError("the fan curve must end at or above zero pressure rise")
        if not self.slope_end < 0:
            raise ValueError("the fan curve must fall at its last point (negative slope)")
        q = np.linspace(0.0, self.q_end, 2001)
        p = self.ppoly(q)
        i = int(np.argmax(p))
        self.q_peak = float(q[i]) if i > 0 else 0.0
        if i > 0:  # refine the peak on the derivative's root
            d = self.ppoly.derivative()
            lo, hi = q[max(i - 1, 0)], q[min(i + 1, q.size - 1)]
            if d(lo) > 0 > d(hi):
                self.q_peak = float(brentq(d, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps))
        if np.any(np.diff(self.ppoly(np.linspace(self.q_peak, self.q_end, 2001))) >= 0):
            raise ValueError("past its peak the fan curve must fall strictly with flow")
        self.q_free = self.q_end + self.p_end / (-self.slope_end)

    @classmethod
    def table(cls, flow_m3_s, pressure_pa, source: str = "") -> FanCurve:
        """A measured fan curve, interpolated monotonically (PCHIP); the first flow must be 0."""
        q = np.asarray(flow_m3_s, dtype=float)
        p = np.asarray(pressure_pa, dtype=float)
        if q.ndim != 1 or q.shape != p.shape or q.size < 2:
            raise ValueError("a fan table needs matching flow and pressure lists (>= 2 points)")
        if np.abs(p).max() > MAX_FAN_PRESSURE_PA:
            raise ValueError(
                f"fan-table pressures must lie within +-{MAX_FAN_PRESSURE_PA:g} Pa (one atmosphere)"
            )
        if q[0] != 0 or np.any(np.diff(q) < MIN_FAN_FLOW_STEP_M3_S) or q[-1] > MAX_FAN_FLOW_M3_S:
            raise ValueError(
                f"fan-table flows must start at 0 and increase by at least "
                f"{MIN_FAN_FLOW_STEP_M3_S:g} m^3/s up to at most {MAX_FAN_FLOW_M3_S:g} m^3/s"
            )
        with np.errstate(all="ignore"):
            pc = PchipInterpolator(q, p)
        return cls(pc.x, pc.c, source)

    @classmethod
    def polynomial(
        cls, coefficients, pressure_scale_pa, flow_scale_m3_s, x_max=1.0, source: str = ""
    ) -> FanCurve:
        """``p = p_s sum_k c_k (Q / Q_s)^k`` for ``0 <= Q <= x_max Q_s`` (ascending powers)."""
        c = np.asarray(coefficients, dtype=float)
        if c.ndim != 1 or c.size < 1:
            raise ValueError("a fan polynomial needs at least one coefficient")
        k = c.size
        with np.errstate(all="ignore"):  # an overflow is refused by the constructor
            scale = pressure_scale_pa * (1.0 / flow_scale_m3_s) ** np.arange(k)
            coef = (c * scale)[::-1].reshape(k, 1)  # descending powers of Q, one piece
        return cls(np.array([0.0, x_max * flow_scale_m3_s]), coef, source)

    @classmethod
    def backward_curved(cls, shutoff_pa, free_flow_m3_s) -> FanCurve:
        """The default small backward-bladed centrifugal fan: ``p = p_0 (1 - (Q/Q_0)^2)``.

        An estimate of the shape of thesis figure 4.4 (falling from shut-off to free delivery,
        without the stall hump); scale it with the fan's shut-off pressure and free delivery.
        """
        return cls.polynomial(
            (1.0, 0.0, -1.0), shutoff_pa, free_flow_m3_s, 1.0, "backward-curved default [estimate]"
        )

    @classmethod
    def astrobee(cls, speed_rpm=2800.0, density=1.2) -> FanCurve:
        """Astrobee's impeller at ``speed_rpm`` and ``density`` (nasa/astrobee ``gnc/pmc``).

        ``dp = rho omega^2 D^2 Cp(CQ)``, ``CQ = Q / (omega D^2 h)``, D = 5.5 in, h = 1.6742 in.
        """
        w = speed_rpm * RPM
        d, h = ASTROBEE_IMPELLER_DIAMETER_M, ASTROBEE_IMPELLER_HEIGHT_M
        return cls.polynomial(
            ASTROBEE_CP_COEFFICIENTS,
            density * w * w * d * d,
            w * d * d * h,
            ASTROBEE_CQ_MAX,
            "Astrobee impeller Cp(CQ), nasa/astrobee gnc/pmc",
        )

    def __call__(self, q):
        """Pressure rise [Pa] at flow q [m^3/s] (>= 0), extended linearly past ``q_end``."""
        q = np.asarray(q, dtype=float)
        inside = self.ppoly(np.clip(q, 0.0, self.q_end))
        return np.where(q > self.q_end, self.p_end + self.slope_end * (q - self.q_end), inside)

    def slope(self, q):
        """dp/dQ [Pa s/m^3] at flow q."""
        q = np.asarray(q, dtype=float)
        inside = self.ppoly.derivative()(np.clip(q, 0.0, self.q_end))
        return np.where(q > self.q_end, self.slope_end, inside)


def fan_pressure(
    q, curve: FanCurve, speed_ratio=1.0, density_ratio=1.0, size_ratio=1.0, n_parallel=1, n_series=1
):
    r"""Pressure rise [Pa] of a set of identical fans at total flow q [m^3/s].

    .. math:: \Delta p = n_s\, d\, n^2 s^2\, p_{ref}\!\left(Q / (n_p\, n\, s^3)\right)

    Fan laws at a fixed flow coefficient (Q ~ N D^3, dp ~ rho N^2 D^2; e.g. Jorgensen, *Fan
    Engineering*); ``n_p`` fans in parallel share the flow at one pressure (thesis figure 4.7),
    ``n_s`` in series add their pressures. Broadcasts over q and the ratios.
    """
    n = np.asarray(speed_ratio, dtype=float)
    s = np.asarray(size_ratio, dtype=float)
    per_fan = np.asarray(q, dtype=float) / (n_parallel * n * s**3)
    return n_series * np.asarray(density_ratio, dtype=float) * n * n * s * s * curve(per_fan)


# --------------------------------------------------------------------------- system
def orifice_flow(cd_area, dp, rho):
    """Volume flow [m^3/s] through an orifice of effective area Cd A [m^2]: Cd A sqrt(2 dp/rho)."""
    return np.asarray(cd_area, dtype=float) * np.sqrt(2.0 * np.maximum(dp, 0.0) / rho)


def nozzle_thrust(cd, area, dp, jet_contraction=1.0, factor=1.0):
    r"""Jet thrust [N] of a nozzle of open area ``area`` [m^2] at pressure ``dp`` [Pa].

    .. math:: T = f\, 2\, Cd^2 A\, \Delta p / Cd_c

    (momentum ``rho Q^2 / (Cd_c A)`` of the orifice flow; Astrobee: ``Cd_c = 1``, ``f = 1.25``).
    """
    cd = np.asarray(cd, dtype=float)
    return factor * 2.0 * cd * cd * np.asarray(area, dtype=float) * np.asarray(dp) / jet_contraction


def momentum_thrust(q, area, rho, jet_contraction=1.0, factor=1.0):
    """Jet thrust [N] from the momentum flux: ``f rho Q^2 / (Cd_c A)`` (0 where A = 0)."""
    a = np.asarray(area, dtype=float)
    q = np.asarray(q, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = factor * rho * q * q / (jet_contraction * a)
    return np.where(a > 0, t, 0.0)


def branch_conductance(cd_area, duct_k, rho):
    """Conductance ``G = A / sqrt(r A^2 + rho/2)`` [m^3/s/Pa^0.5] of a duct then an orifice.

    Flow through the branch at plenum pressure p is ``G sqrt(p)``; ``r`` [Pa s^2/m^6] is the duct's
    quadratic resistance at density rho.
    """
    a = np.asarray(cd_area, dtype=float)
    return a / np.sqrt(duct_k * a * a + 0.5 * rho)


# --------------------------------------------------------------------------- bundle
def make_params(
    fan: FanCurve,
    *,
    nozzle_cd,
    nozzle_area,
    nozzle_cluster=None,
    cluster_module=None,
    cluster_duct_k=None,
    n_parallel=1,
    n_series=1,
    speed_ratio=1.0,
    reference_speed_rpm=3000.0,
    reference_density=1.2,
    size_ratio=1.0,
    fan_efficiency=0.45,
    motor_efficiency=0.7,
    motor=None,
    internal_k=0.0,
    internal_linear=0.0,
    leak_area=0.0,
    jet_contraction=1.0,
    thrust_factor=1.0,
    valve=None,
    single=None,
) -> AirSystemParams:
    """Assemble an :class:`AirSystemParams` (scalars broadcast to every module).

    Parameters
    ----------
    nozzle_cd, nozzle_area : (Nz,) discharge coefficients and fully open areas [m^2].
    nozzle_cluster : (Nz,) int, default all in cluster 0.
    cluster_module : (Nc,) int, default all in module 0; cluster_duct_k : (Nc,) default 0.
    speed_ratio : set speed / reference speed, per module.
    motor : None, or ``(stall_torque_N_m, no_load_speed_rpm, governed)`` (one for all modules) or
        a list of them per module.
    valve : ``("wedge", closed_m, exponent, gap_ratio, travel_m)``,
        ``("flap", intake_height_m, flap_length_m, min_angle_rad, range_rad, rad_per_m)`` or
        ``("table", position_m, open_fraction)``; default a table that is fully open everywhere.
    single : (M,) bool, default all T-nozzles.
    """
    cd = np.asarray(nozzle_cd, dtype=float).reshape(-1)
    area = np.asarray(nozzle_area, dtype=float).reshape(-1)
    nz = cd.size
    ncl = np.zeros(nz, np.int64) if nozzle_cluster is None else np.asarray(nozzle_cluster)
    nc = int(ncl.max()) + 1 if nz else 1
    cmod = np.zeros(nc, np.int64) if cluster_module is None else np.asarray(cluster_module)
    nm = int(cmod.max()) + 1
    duct = np.zeros(nc) if cluster_duct_k is None else np.asarray(cluster_duct_k, dtype=float)

    def per_module(v, dtype=float):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=dtype), (nm,)).copy())

    motors = [None] * nm if motor is None else motor
    if motor is not None and not isinstance(motor, list):
        motors = [motor] * nm
    on = np.array([m is not None for m in motors])
    stall = np.array([m[0] if m is not None else 0.0 for m in motors], dtype=float)
    no_load = np.array([m[1] * RPM if m is not None else 0.0 for m in motors], dtype=float)
    governed = np.array([bool(m[2]) if m is not None else False for m in motors])
    w_ref = reference_speed_rpm * RPM

    law, vp, vb, vc, travel = _valve_arrays(valve)
    m = nz // 2
    single = np.zeros(m, bool) if single is None else np.asarray(single, dtype=bool)
    area = area.copy()
    area[1::2][single] = 0.0  # a single nozzle has no B (the servo and bounds read B's area)
    return AirSystemParams(
        fan_breaks=fan.breaks,
        fan_coef=fan.coef,
        fan_q_end=fan.q_end,
        fan_p_end=fan.p_end,
        fan_slope_end=fan.slope_end,
        fan_q_peak=fan.q_peak,
        fan_q_free=fan.q_free,
        fan_reference_speed=w_ref,
        fan_reference_density=float(reference_density),
        fan_size_ratio=float(size_ratio),
        fan_efficiency=float(fan_efficiency),
        motor_efficiency=float(motor_efficiency),
        n_parallel=per_module(n_parallel),
        n_series=per_module(n_series),
        speed=per_module(speed_ratio) * w_ref,
        motor_on=on,
        motor_governed=governed,
        motor_stall_torque=stall,
        motor_no_load_speed=no_load,
        internal_k=per_module(internal_k),
        internal_linear=per_module(internal_linear),
        leak_area=per_module(leak_area),
        cluster_module=np.ascontiguousarray(cmod, dtype=np.int64),
        cluster_duct_k=np.ascontiguousarray(duct, dtype=float),
        nozzle_cluster=np.ascontiguousarray(ncl, dtype=np.int64),
        nozzle_cd=np.ascontiguousarray(cd),
        nozzle_area=np.ascontiguousarray(area),
        jet_contraction=float(jet_contraction),
        thrust_factor=float(thrust_factor),
        valve_law=law,
        valve_params=vp,
        valve_breaks=vb,
        valve_coef=vc,
        travel=travel,
        single=single,
    )


def _valve_arrays(valve):
    vb, vc = np.array([0.0, 1.0]), np.array([[0.0], [0.0], [0.0], [1.0]])
    if valve is None:
        return LAW_TABLE, np.zeros(4), vb, vc, 1.0
    kind = valve[0]
    if kind == "wedge":
        _, closed, exponent, gap, travel = valve
        return LAW_WEDGE, np.array([closed, exponent, gap, 0.0]), vb, vc, float(travel)
    if kind == "flap":
        _, h, length, tmin, trange, rad_per_m = valve
        vp = np.array([h, length, tmin, trange], dtype=float)
        return LAW_FLAP, vp, vb, vc, float(trange / rad_per_m)
    if kind == "table":
        _, x, frac = valve
        pc = PchipInterpolator(np.asarray(x, float), np.asarray(frac, float))
        return LAW_TABLE, np.zeros(4), pc.x.copy(), pc.c.copy(), float(pc.x[-1])
    raise ValueError(f"unknown valve law {kind!r}")


def fan_curve_of(p: AirSystemParams) -> FanCurve:
    """The :class:`FanCurve` held by a parameter bundle."""
    return FanCurve(p.fan_breaks, p.fan_coef)


# --------------------------------------------------------------------------- valve laws (numpy)
def wedge_open_fraction(x, closed, exponent, gap_ratio):
    r"""Open share of nozzle A behind a wedge at valve position x [m]: 1 at 0, 0 from ``closed``.

    The wedge's gap grows as a power of its travel from closing (``G = beta u^n``,
    ``u = (x_c - x) / x_c``; a V-shaped gap gives n = 2) and meters in series with the nozzle
    exit, so the effective area saturates as the gap opens:

    .. math:: a(x) = \frac{G / \sqrt{1 + G^2}}{\beta / \sqrt{1 + \beta^2}}

    The form is middeck's [reconstructed]; its three numbers are fitted to Table D.10.
    """
    u = np.clip((closed - np.asarray(x, dtype=float)) / closed, 0.0, 1.0)
    g = gap_ratio * u**exponent
    return g / np.sqrt(1.0 + g * g) * math.sqrt(1.0 + gap_ratio**2) / gap_ratio


def flap_open_area(theta, intake_height, flap_length, min_angle, width, flaps=2):
    """Astrobee's flap nozzle: ``A = (h - L cos(theta_min + theta)) n_flaps w`` [m^2].

    ``theta`` [rad] is the flap's opening from its closed angle ``theta_min`` (nasa/astrobee
    ``gnc/pmc``). Clipped at 0.
    """
    a = intake_height - flap_length * np.cos(min_angle + np.asarray(theta, dtype=float))
    return np.maximum(a, 0.0) * flaps * width


def flap_open_fraction(theta, flap_length, min_angle, angle_range):
    """Open share of a flap nozzle opened by theta [rad] from closed, 0 closed and 1 fully open.

    ``(cos theta_min - cos(theta_min + theta)) / (cos theta_min - cos(theta_min + range))``: the
    flap closes exactly at ``theta_min`` (the published h and L leave 2e-5 in open there, 0.005 %
    of the full area, a rounding of their four digits).
    """
    th = np.clip(np.asarray(theta, dtype=float), 0.0, angle_range)
    c0 = math.cos(min_angle)
    return (c0 - np.cos(min_angle + th)) / (c0 - math.cos(min_angle + angle_range))


def open_fraction(x, p: AirSystemParams):
    """Open share of nozzle A at valve position x [m] (clipped to the travel), by the valve law."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, p.travel)
    vp = p.valve_params
    if p.valve_law == LAW_WEDGE:
        return wedge_open_fraction(x, vp[0], vp[1], vp[2])
    if p.valve_law == LAW_FLAP:
        return flap_open_fraction(vp[3] - x * vp[3] / p.travel, vp[1], vp[2], vp[3])
    return PPoly(p.valve_coef, p.valve_breaks, extrapolate=False)(x)


def nozzle_areas(x, p: AirSystemParams):
    """Open areas (..., 2M) [m^2] of nozzles A, B of each thruster at valve positions x (..., M).

    ``A_A = a(x) A_full``, ``A_B = a(travel - x) A_full``; a single nozzle has no B.
    """
    x = np.asarray(x, dtype=float)
    fa = open_fraction(x, p)
    fb = np.where(p.single, 0.0, open_fraction(p.travel - x, p))
    frac = np.stack([fa, fb], axis=-1).reshape(x.shape[:-1] + (2 * x.shape[-1],))
    return frac * p.nozzle_area


# --------------------------------------------------------------------------- operating point
class OperatingPoint(NamedTuple):
    """The air system's state. Batch axes lead; the last axis is the module, cluster or nozzle.

    Attributes
    ----------
    flow : (..., Nm) [m^3/s] fan flow, which is also the cooling flow through the electronics.
    fan_pressure : (..., Nm) [Pa] pressure rise of the fan set.
    plenum_pressure : (..., Nm) [Pa] main-plenum pressure above the cabin.
    speed : (..., Nm) [rad/s] fan speed.
    air_power : (..., Nm) [W] ``dp_fan Q``; shaft_power, electrical_power [W].
    leak_flow : (..., Nm) [m^3/s].
    cluster_pressure : (..., Nc) [Pa].
    nozzle_flow : (..., Nz) [m^3/s]; nozzle_thrust : (..., Nz) [N].
    """

    flow: np.ndarray
    fan_pressure: np.ndarray
    plenum_pressure: np.ndarray
    speed: np.ndarray
    air_power: np.ndarray
    shaft_power: np.ndarray
    electrical_power: np.ndarray
    leak_flow: np.ndarray
    cluster_pressure: np.ndarray
    nozzle_flow: np.ndarray
    nozzle_thrust: np.ndarray

    @property
    def cooling_flow(self) -> np.ndarray:
        """[m^3/s] the flow through the electronics: the fan flow."""
        return self.flow


def _module_conductance(m, areas, rho, p: AirSystemParams):
    """(S, per-cluster effective areas) of module m at nozzle open areas ``areas`` (Nz,)."""
    dr = rho / p.fan_reference_density
    clusters = np.flatnonzero(p.cluster_module == m)
    s = p.leak_area[m] / math.sqrt(0.5 * rho)
    ac = {}
    for c in clusters:
        sel = p.nozzle_cluster == c
        ac[c] = float(np.sum(p.nozzle_cd[sel] * areas[sel]))
        s += float(branch_conductance(ac[c], p.cluster_duct_k[c] * dr, rho))
    return s, ac


def _flow_at_speed(m, omega, s_cond, rho, p: AirSystemParams, curve: FanCurve):
    """Fan flow [m^3/s] of module m at speed omega with system conductance s_cond (scipy)."""
    if s_cond <= 0.0 or omega <= 0.0:
        return 0.0
    n = omega / p.fan_reference_speed
    dr = rho / p.fan_reference_density
    sz = p.fan_size_ratio
    kq = p.internal_k[m] * dr
    kl = p.internal_linear[m]

    def g(q):
        dp = fan_pressure(q, curve, n, dr, sz, p.n_parallel[m], p.n_series[m])
        return float(dp) - kl * q - kq * q * q - (q / s_cond) ** 2

    scale = p.n_parallel[m] * n * sz**3
    lo, hi = 0.0, scale * curve.q_free
    if curve.q_peak > 0.0:
        qp = scale * curve.q_peak
        if g(qp) >= 0.0:
            lo = qp
        else:
            hi = qp
    return brentq(g, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)


def _speed(m, s_cond, rho, p: AirSystemParams, curve: FanCurve):
    """Fan speed [rad/s] of module m: the set speed, or where the motor meets the load."""
    w_set = p.speed[m]
    if not p.motor_on[m]:
        return w_set

    dr = rho / p.fan_reference_density

    def h(w):
        if w <= 0.0:
            return p.motor_stall_torque[m]
        q = _flow_at_speed(m, w, s_cond, rho, p, curve)
        dp = float(
            fan_pressure(
                q,
                curve,
                w / p.fan_reference_speed,
                dr,
                p.fan_size_ratio,
                p.n_parallel[m],
                p.n_series[m],
            )
        )
        fans = p.n_parallel[m] * p.n_series[m]
        load = dp * q / (p.fan_efficiency * w * fans)  # per fan: each has its motor
        return p.motor_stall_torque[m] * (1.0 - w / p.motor_no_load_speed[m]) - load

    top = p.motor_no_load_speed[m]
    if p.motor_governed[m]:
        if w_set <= top and h(w_set) >= 0.0:
            return w_set
        top = min(top, w_set)
    return brentq(h, 0.0, top, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)


def _solve_one(areas, rho, p: AirSystemParams, curve: FanCurve):
    nm, nc, nz = p.n_parallel.size, p.cluster_duct_k.size, p.nozzle_cd.size
    mod = np.zeros((8, nm))
    pc = np.zeros(nc)
    qn = np.zeros(nz)
    tn = np.zeros(nz)
    dr = rho / p.fan_reference_density
    for m in range(nm):
        s_cond, ac = _module_conductance(m, areas, rho, p)
        w = _speed(m, s_cond, rho, p, curve)
        q = _flow_at_speed(m, w, s_cond, rho, p, curve)
        n = w / p.fan_reference_speed
        dp = float(fan_pressure(q, curve, n, dr, p.fan_size_ratio, p.n_parallel[m], p.n_series[m]))
        p0 = (q / s_cond) ** 2 if s_cond > 0 else dp
        air = dp * q
        mod[:, m] = (
            q,
            dp,
            p0,
            w,
            air,
            air / p.fan_efficiency,
            air / (p.fan_efficiency * p.motor_efficiency),
            p.leak_area[m] * math.sqrt(2.0 * p0 / rho),
        )
        for c, a in ac.items():
            r = p.cluster_duct_k[c] * dr
            pc[c] = p0 * (0.5 * rho) / (r * a * a + 0.5 * rho)
    pz = pc[p.nozzle_cluster]
    qn[:] = orifice_flow(p.nozzle_cd * areas, pz, rho)
    tn[:] = nozzle_thrust(p.nozzle_cd, areas, pz, p.jet_contraction, p.thrust_factor)
    return mod, pc, qn, tn


def operating_point(areas, rho, p: AirSystemParams) -> OperatingPoint:
    """The operating point(s) at nozzle open areas (..., Nz) [m^2] and cabin density rho [kg/m^3].

    The numpy reference: scipy's ``brentq`` finds the fan flow (and, with a motor curve, the
    speed) for each batch element. ``rho`` broadcasts against the batch axes.
    """
    areas = np.asarray(areas, dtype=float)
    batch = np.broadcast_shapes(areas.shape[:-1], np.shape(rho))
    areas = np.broadcast_to(areas, batch + areas.shape[-1:])
    rho = np.broadcast_to(np.asarray(rho, dtype=float), batch)
    curve = fan_curve_of(p)
    nm, nc, nz = p.n_parallel.size, p.cluster_duct_k.size, p.nozzle_cd.size
    mod = np.empty(batch + (8, nm))
    pc = np.empty(batch + (nc,))
    qn = np.empty(batch + (nz,))
    tn = np.empty(batch + (nz,))
    for idx in np.ndindex(batch):
        mod[idx], pc[idx], qn[idx], tn[idx] = _solve_one(areas[idx], float(rho[idx]), p, curve)
    cols = [mod[..., i, :] for i in range(8)]
    return OperatingPoint(
        flow=cols[0],
        fan_pressure=cols[1],
        plenum_pressure=cols[2],
        speed=cols[3],
        air_power=cols[4],
        shaft_power=cols[5],
        electrical_power=cols[6],
        leak_flow=cols[7],
        cluster_pressure=pc,
        nozzle_flow=qn,
        nozzle_thrust=tn,
    )


def unit_forces(nozzle_thrust, p: AirSystemParams):
    """Net force (..., M) [N] of each thruster along its axis: ``T_A - T_B`` (``T_A`` if single)."""
    t = np.asarray(nozzle_thrust, dtype=float)
    return t[..., 0::2] - t[..., 1::2]


def thruster_forces(x, rho, p: AirSystemParams):
    """Net thruster forces (..., M) [N] at valve positions x (..., M) [m] and density rho."""
    return unit_forces(operating_point(nozzle_areas(x, p), rho, p).nozzle_thrust, p)


def filling_time_constant(
    op: OperatingPoint, p: AirSystemParams, volume, absolute_pressure, rho, gamma=1.4
):
    r"""First-order time constant [s] of the main plenum's pressure about an operating point.

    The plenum's capacitance ``C = V / (gamma p_abs)`` (isentropic filling) against the slope of
    the net inflow with plenum pressure, ``dQ_out/dp0 = Q / (2 p0)`` for the square-law outlets and
    ``-1 / (dp_fan/dQ - 2 k Q - k_1)`` for the fan through the internal losses:

    .. math:: \tau = \frac{V}{\gamma p_{abs}} \Big/ \left(\frac{Q}{2 p_0} -
              \frac{1}{\Delta p_{fan}'(Q) - 2 k Q - k_1}\right)

    Single module (or the first module); ``op`` without batch axes. Modules with ducts have faster
    cluster nodes behind the main plenum.
    """
    curve = fan_curve_of(p)
    q, p0, w = float(op.flow[0]), float(op.plenum_pressure[0]), float(op.speed[0])
    n = w / p.fan_reference_speed
    dr = rho / p.fan_reference_density
    sz = p.fan_size_ratio
    scale = p.n_parallel[0] * n * sz**3
    dfan = float(p.n_series[0] * dr * n * n * sz * sz * curve.slope(q / scale) / scale)
    dq_out = q / (2.0 * p0) if p0 > 0 else np.inf
    dq_fan = -1.0 / (dfan - 2.0 * p.internal_k[0] * dr * q - p.internal_linear[0])
    return volume / (gamma * absolute_pressure) / (dq_out + dq_fan)


def cd_factors_from_readings(readings_g) -> np.ndarray:
    """Per-nozzle discharge-coefficient factors ``sqrt(reading / mean)`` (Table D.7 spread).

    At a common pressure thrust goes as ``Cd^2``, so these factors give each nozzle the share of
    today's ``plenum_imbalance`` gains (reading / mean); in the coupled model the pressure then
    responds to the changed flows.
    """
    r = np.asarray(readings_g, dtype=float)
    return np.sqrt(r / r.mean())


# --------------------------------------------------------------------------- coupled limits
# What a set of valves can give when every nozzle shares the fans: the allocation's box, the
# runaway over the valve corners and the cooling-flow floor (docs/air_system.md, "Integration").
def thruster_effective_area(x, p: AirSystemParams):
    """Effective open area ``Cd_A A_A + Cd_B A_B`` (..., M) [m^2] of each thruster at x (..., M)."""
    cda = nozzle_areas(x, p) * p.nozzle_cd
    return cda[..., 0::2] + cda[..., 1::2]


def extreme_area_positions(p: AirSystemParams, samples: int = 2001):
    """(x_least (M,), x_most (M,)) [m]: each thruster's valve position of least and of most
    effective open area (a grid over the travel with its ends, refined by a bounded scalar
    search where the extreme is inside). The plenum's pressure falls with the total area, so the
    most open set is where every pressure is lowest and the least open where the fans deliver
    least."""
    from scipy.optimize import minimize_scalar

    m = p.single.size
    grid = np.linspace(0.0, p.travel, samples)
    sig = thruster_effective_area(np.repeat(grid[:, None], m, axis=1), p)  # (samples, M)
    out = []
    for sign in (1.0, -1.0):  # least, then most
        pos = np.empty(m)
        for j in range(m):
            k = int(np.argmin(sign * sig[:, j]))
            pos[j] = grid[k]
            if 0 < k < samples - 1:

                def fun(x, j=j, sign=sign):
                    xs = np.full(m, 0.5 * p.travel)
                    xs[j] = x
                    return sign * float(thruster_effective_area(xs, p)[j])

                res = minimize_scalar(
                    fun, bounds=(grid[k - 1], grid[k + 1]), method="bounded",
                    options={"xatol": 1e-12 * p.travel},
                )  # fmt: skip
                if res.fun < sign * sig[k, j]:
                    pos[j] = float(res.x)
        out.append(pos)
    return out[0], out[1]


def _with_fixed(x, fixed):
    """Valve positions x with the stuck valves (``fixed`` not NaN) in their places."""
    if fixed is None:
        return np.asarray(x, dtype=float)
    fixed = np.asarray(fixed, dtype=float)
    return np.where(np.isnan(fixed), x, fixed)


def full_open_forces(cluster_pressure, p: AirSystemParams):
    """(c_A, c_B) (M,) [N]: nozzle A's and B's force fully open at the given cluster pressures,
    ``f 2 Cd^2 A p_c / Cd_c`` (c_B = 0 for a single nozzle)."""
    pz = np.asarray(cluster_pressure, dtype=float)[..., p.nozzle_cluster]
    c = nozzle_thrust(p.nozzle_cd, p.nozzle_area, pz, p.jet_contraction, p.thrust_factor)
    return c[..., 0::2], c[..., 1::2]


def guaranteed_bounds(p: AirSystemParams, rho, fixed=None):
    r"""The box of net forces every thruster can give whatever the other valves do.

    The floor state opens every working valve where its thruster's area is largest (stuck valves
    stay where they are); there every cluster pressure is at its lowest over the valve box,
    ``p_c^min``. A thruster then spans ``[net(travel), net(0)]`` at those pressures:

    .. math:: hi_i = c_A(p^{min})\,a(0) - c_B(p^{min})\,a(travel),\qquad
              lo_i = c_A(p^{min})\,a(travel) - c_B(p^{min})\,a(0)

    (0 for a single nozzle's lower end). Any force vector f inside the box can be met by all
    valves at once: at any valve positions every pressure is at least ``p^min``, so each
    thruster's frozen-pressure inverse stays within its travel, and that continuous map of the
    valve box into itself has a fixed point (Brouwer), where the forces are f. The box is the
    largest such box: its corner is met at the floor state itself.

    Returns
    -------
    lo, hi : (M,) [N] (0 for stuck thrusters); the floor state's :class:`OperatingPoint`;
    its valve positions (M,) [m].
    """
    _, most = extreme_area_positions(p)
    x = _with_fixed(most, fixed)
    op = operating_point(nozzle_areas(x, p), rho, p)
    ca, cb = full_open_forces(op.cluster_pressure, p)
    a0 = float(open_fraction(0.0, p))  # the valve law need not open a nozzle fully at 0
    a1 = float(open_fraction(p.travel, p))
    hi = np.maximum(ca * a0 - cb * a1, 0.0)
    lo = np.where(p.single, 0.0, np.minimum(ca * a1 - cb * a0, 0.0))
    if fixed is not None:
        stuck = ~np.isnan(np.asarray(fixed, dtype=float))
        hi = np.where(stuck, 0.0, hi)
        lo = np.where(stuck, 0.0, lo)
    return lo, hi, op, x


def stuck_forces(p: AirSystemParams, rho, fixed, x=None):
    """Net forces (M,) [N] of the stuck thrusters (0 for the working ones) with the working valves
    at x (default: the floor state of :func:`guaranteed_bounds`)."""
    fixed = np.asarray(fixed, dtype=float)
    stuck = ~np.isnan(fixed)
    if not stuck.any():
        return np.zeros(fixed.size)
    if x is None:
        _, most = extreme_area_positions(p)
        x = most
    f = thruster_forces(_with_fixed(x, fixed), rho, p)
    return np.where(stuck, f, 0.0)


MAX_CORNER_THRUSTERS = 16
"""Most working thrusters whose valve corners :func:`valve_corners` enumerates (2^16 sets)."""


def valve_corners(p: AirSystemParams, fixed=None) -> np.ndarray:
    """(2^W, M) valve positions [m]: every working valve at 0 or at the travel (W working)."""
    m = p.single.size
    fixed = np.full(m, np.nan) if fixed is None else np.asarray(fixed, dtype=float)
    free = np.flatnonzero(np.isnan(fixed))
    if free.size > MAX_CORNER_THRUSTERS:
        raise ValueError(
            f"{free.size} working thrusters: the corner enumeration is limited to "
            f"{MAX_CORNER_THRUSTERS}"
        )
    bits = (np.arange(2**free.size)[:, None] >> np.arange(free.size)) & 1
    xs = np.tile(np.where(np.isnan(fixed), 0.0, fixed), (bits.shape[0], 1))
    xs[:, free] = bits * p.travel
    return np.ascontiguousarray(xs)


def corner_forces(p: AirSystemParams, rho, xs):
    """Net forces (K, M) [N] and fan flows (K, Nm) [m^3/s] at valve sets xs (K, M), compiled."""
    xs = np.ascontiguousarray(xs, dtype=float)
    out = np.empty(xs.shape)
    flows = np.empty((xs.shape[0], p.n_parallel.size))
    thruster_forces_batch(xs, float(rho), p, out, flows)
    return out, flows


def runaway_corner(p: AirSystemParams, rho, directions_D, fixed=None):
    """(largest |net force| [N], its valve positions (M,)) over the valve corners.

    Every working valve stuck fully one way (and the stuck ones where they are), each corner's
    forces from its own operating point: the nozzles of a corner share the fans, so a thruster
    gives less with the others open than alone, and the zonotope of independent bounds no longer
    applies. Exact over the corners by enumeration (2^W sets).
    """
    t = np.asarray(directions_D, dtype=float)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    xs = valve_corners(p, fixed)
    f, _ = corner_forces(p, rho, xs)
    norms = np.linalg.norm(f @ t, axis=-1)
    k = int(np.argmax(norms))
    return float(norms[k]), xs[k]


def coupled_authority(
    p: AirSystemParams,
    rho,
    b,
    directions,
    fixed=None,
    maxiter=300,
    inverse_iterations=400,
    restore_iterations=30,
):
    r"""Largest wrench ``s`` along each direction ``d`` that the coupled air system can hold.

    .. math:: \max_{x \in [0, travel]^W,\ s \ge 0} s \quad\text{subject to}\quad
              B\, F(x) = s\, d

    with ``F`` every thruster's net force from the operating point at all valve positions x
    (stuck valves fixed; their force acts through B too). A smooth nonlinear programme
    (scipy SLSQP, the Jacobian by forward differences of the compiled model), started from the
    neutral valves and from the linear programme at the neutral pressures carried back to valve
    positions; each solution is pulled back onto ``B F(x) = s d`` by Gauss-Newton steps and kept
    only if its residual is below 1e-9 of the forces' scale. The result is therefore attained by
    actual valve positions: a lower bound on the true maximum (a local optimum in general), and
    never below the linear programme over the box of :func:`guaranteed_bounds` (also attained),
    which it takes when that is larger.

    The box's value holds whatever the search does (Brouwer: :func:`guaranteed_bounds`), but its
    valve positions come from an iteration (:func:`coupled_inverse_kernel`, then Gauss-Newton
    from the neutral and the floor valves) that may stop short. Every returned row is checked at
    the end with the model itself, ``|B F(x) - s d| <= 1e-9`` of the forces' scale; a row that
    fails it (the value stands, its valves are not known) has ``attained = False`` and NaN
    valves rather than valves that do not give it.

    Parameters
    ----------
    b : (6, M) the wrench map about the CM (failed thrusters' columns kept).
    directions : (K, 6) wrench directions (force in D [N], torque [N m]).
    fixed : (M,) stuck valve positions [m] (NaN: working).
    maxiter, inverse_iterations, restore_iterations : iteration limits of the SLSQP search, of
        the fixed-point inverse for the box's optimum and of each Gauss-Newton pull-back.

    Returns
    -------
    s : (K,) [N or N m per unit of d]; x : (K, M) the valve positions that give it (NaN where
    not attained); attained : (K,) bool, x checked to give s d.
    """
    from scipy.optimize import minimize

    b = np.asarray(b, dtype=float)
    dirs = np.atleast_2d(np.asarray(directions, dtype=float))
    m = b.shape[1]
    fixed = np.full(m, np.nan) if fixed is None else np.asarray(fixed, dtype=float)
    free = np.flatnonzero(np.isnan(fixed))
    nw = free.size
    travel = p.travel
    h = 1e-7 * travel

    def full(xw):
        x = np.where(np.isnan(fixed), 0.0, fixed)
        x[free] = xw
        return x

    def forces_and_jacobian(xw):
        base = full(np.clip(xw, 0.0, travel))
        xs = np.tile(base, (nw + 1, 1))
        for k, j in enumerate(free):  # step inward from the stops
            step = h if base[j] + h <= travel else -h
            xs[k + 1, j] += step
        f, _ = corner_forces(p, rho, xs)
        jac = np.empty((m, nw))
        for k, j in enumerate(free):
            jac[:, k] = (f[k + 1] - f[0]) / (xs[k + 1, j] - base[j])
        return f[0], jac

    lo_g, hi_g, floor, floor_x = guaranteed_bounds(p, rho, fixed)
    stuck = stuck_forces(p, rho, fixed)
    offset = b @ stuck
    single = np.asarray(p.single, dtype=bool)
    neutral = np.where(np.isnan(fixed), np.where(single, travel, 0.5 * travel), fixed)
    op_n = operating_point(nozzle_areas(neutral, p), rho, p)
    ca, cb = full_open_forces(op_n.cluster_pressure, p)
    a0, a1 = float(open_fraction(0.0, p)), float(open_fraction(travel, p))
    lo_n = np.where(single, 0.0, np.minimum(ca * a1 - cb * a0, 0.0))
    hi_n = np.maximum(ca * a0 - cb * a1, 0.0)
    working = np.isnan(fixed)
    lo_n, hi_n = np.where(working, lo_n, 0.0), np.where(working, hi_n, 0.0)
    scale = float(np.max(np.abs(b) @ np.maximum(hi_n, -lo_n))) + 1e-300
    tol = 1e-9 * scale

    out_s = np.zeros(dirs.shape[0])
    out_x = np.full((dirs.shape[0], m), np.nan)
    for k, d in enumerate(dirs):
        s_g, f_g = authority_along(b, hi_g, lo_g, d, offset)
        best_s, best_x = s_g, None
        if f_g is not None:  # the guaranteed box's optimum, met by all valves at once
            best_x = _coupled_inverse(p, rho, f_g, fixed, neutral, inverse_iterations)
            for x0 in (neutral, floor_x) if best_x is None else ():
                xw = _restore(
                    b, d, s_g, x0[free], forces_and_jacobian, tol, travel, restore_iterations
                )
                if xw is not None:
                    best_x = full(xw)
                    break
        starts = [neutral[free]]
        s_lp, f_lp = authority_along(b, hi_n, lo_n, d, offset)
        if f_lp is not None:
            xw = np.empty(nw)
            for q, j in enumerate(free):
                xw[q] = _frozen_inverse(f_lp[j], ca[j], cb[j], p, neutral[j])
            starts.append(xw)
        if best_x is not None:
            starts.append(best_x[free])
        # B F(x) - s d lies in the span of [B, d]: impose it on an orthonormal basis of that
        # span, so that a design with fewer than six thrusters has no redundant constraints
        u, sv, _ = np.linalg.svd(np.hstack([b, d[:, None]]), full_matrices=False)
        basis = u[:, : int(np.sum(sv > 1e-12 * sv[0]))].T
        if basis.shape[0] > nw + 1:
            starts = []  # more independent constraints than unknowns: keep the guaranteed box
        for x0 in starts:
            z0 = np.concatenate([x0, [0.0]])
            res = minimize(
                lambda z: -z[-1],
                z0,
                jac=lambda z: np.concatenate([np.zeros(nw), [-1.0]]),
                method="SLSQP",
                bounds=[(0.0, travel)] * nw + [(0.0, None)],
                constraints=[
                    {
                        "type": "eq",
                        "fun": lambda z, d=d, q=basis: (
                            q @ (b @ forces_and_jacobian(z[:-1])[0] - z[-1] * d)
                        ),
                        "jac": lambda z, d=d, q=basis: (
                            q @ np.hstack([b @ forces_and_jacobian(z[:-1])[1], -d[:, None]])
                        ),
                    }
                ],
                options={"maxiter": maxiter, "ftol": 1e-14},
            )
            s_try = float(res.x[-1])
            if not s_try > best_s:
                continue
            x_try = _restore(
                b,
                d,
                s_try,
                np.clip(res.x[:-1], 0.0, travel),
                forces_and_jacobian,
                tol,
                travel,
                restore_iterations,
            )
            if x_try is not None:
                best_s, best_x = s_try, full(x_try)
        out_s[k] = best_s
        if best_x is None and best_s == 0.0:
            best_x = neutral  # nothing to attain: s = 0 needs B F(x) = 0, checked below
        if best_x is not None:
            out_x[k] = best_x
    # the check, with the model itself: the valves give the reported wrench
    attained = np.zeros(dirs.shape[0], dtype=bool)
    rows = np.flatnonzero(~np.isnan(out_x).any(axis=1))
    if rows.size:
        f, _ = corner_forces(p, rho, out_x[rows])
        r = f @ b.T - out_s[rows, None] * dirs[rows]
        attained[rows] = np.max(np.abs(r), axis=1) <= tol
    out_x[~attained] = np.nan
    return out_s, out_x, attained


def _restore(b, d, s, xw, forces_and_jacobian, tol, travel, iterations=30):
    """Gauss-Newton steps of least norm onto ``B F(x) = s d`` within the box; None if the
    residual does not fall below tol."""
    for _ in range(iterations):
        f, jac = forces_and_jacobian(xw)
        r = b @ f - s * d
        if np.max(np.abs(r)) <= tol:
            return xw
        xw = np.clip(xw - np.linalg.pinv(b @ jac) @ r, 0.0, travel)
    f, _ = forces_and_jacobian(xw)
    return xw if np.max(np.abs(b @ f - s * d)) <= tol else None


def _frozen_inverse(f, ca, cb, p: AirSystemParams, x_start=None):
    """Valve position for net force f at frozen nozzle forces ca, cb (compiled
    :func:`valve_for_force`), clipped to the travel."""
    x0 = 0.5 * p.travel if x_start is None else float(x_start)
    return valve_for_force(
        float(f), float(ca), float(cb), x0, p.valve_law, p.valve_params, p.travel,
        p.valve_breaks, p.valve_coef,
    )  # fmt: skip


def _coupled_inverse(p: AirSystemParams, rho, f, fixed, x0, iterations=400):
    """Valve positions (M,) at which the working thrusters give the forces f (stuck valves
    fixed), by the compiled :func:`coupled_inverse_kernel`; None unless it converges."""
    fixed = np.asarray(fixed, dtype=float)
    x = np.ascontiguousarray(np.where(np.isnan(fixed), x0, fixed), dtype=float)
    ok = coupled_inverse_kernel(
        np.ascontiguousarray(f, dtype=float), np.isnan(fixed), float(rho), p, x, iterations
    )
    return x if ok else None


def cooling_floor(p: AirSystemParams, rho, fixed=None) -> OperatingPoint:
    """The operating point with every working valve at its least open position: the smallest
    fan flow (cooling flow through the electronics) over the valve box, module by module.

    On the falling part of the fan curve the flow rises with the system's conductance, which
    rises with every nozzle's open area, so the least open valves give the least flow."""
    least, _ = extreme_area_positions(p)
    return operating_point(nozzle_areas(_with_fixed(least, fixed), p), rho, p)


# --------------------------------------------------------------------------- compiled kernels
# The inner functions take plain arrays and scalars: a numba call that passes the whole bundle
# copies it and counts references to each of its arrays, about 1 us a call.
FAN_Q_END, FAN_P_END, FAN_SLOPE_END, FAN_Q_PEAK, FAN_Q_FREE, FAN_W_REF, FAN_RHO_REF, FAN_SIZE = (
    range(8)
)


@nb.njit(cache=True, error_model="numpy")
def ppoly_value(breaks, coef, x):
    """scipy-layout piecewise polynomial of any degree at scalar x (clamped to its breakpoints)."""
    i, dx = ppoly_interval(breaks, x)
    v = 0.0
    for m in range(coef.shape[0]):
        v = v * dx + coef[m, i]
    return v


@nb.njit(cache=True, error_model="numpy")
def ppoly_value_slope(breaks, coef, x):
    """(value, derivative) of :func:`ppoly_value` at scalar x within the breakpoints."""
    lo, dx = ppoly_interval(breaks, x)
    k = coef.shape[0]
    v = 0.0
    d = 0.0
    for m in range(k):
        if m < k - 1:
            d = d * dx + coef[m, lo] * (k - 1 - m)
        v = v * dx + coef[m, lo]
    return v, d


@nb.njit(cache=True, error_model="numpy")
def _fan_dp(q, n, dr, npar, nser, fan, breaks, coef):
    """(dp, d dp/dQ) of a fan set at flow q, speed ratio n and density ratio dr."""
    s = fan[FAN_SIZE]
    scale = npar * n * s * s * s
    x = q / scale
    gain = nser * dr * n * n * s * s
    if x > fan[FAN_Q_END]:
        dp = gain * (fan[FAN_P_END] + fan[FAN_SLOPE_END] * (x - fan[FAN_Q_END]))
        return dp, gain * fan[FAN_SLOPE_END] / scale
    v, d = ppoly_value_slope(breaks, coef, max(x, 0.0))
    return gain * v, gain * d / scale


@nb.njit(cache=True, error_model="numpy")
def _kernel_flow(omega, s_cond, rho, npar, nser, k_ref, kl, fan, breaks, coef):
    """Fan flow (safeguarded Newton on g(Q), bracketed on the falling branch of the curve)."""
    if s_cond <= 0.0 or omega <= 0.0:
        return 0.0
    n = omega / fan[FAN_W_REF]
    dr = rho / fan[FAN_RHO_REF]
    s = fan[FAN_SIZE]
    kq = k_ref * dr
    inv_s2 = 1.0 / (s_cond * s_cond)
    scale = npar * n * s * s * s
    lo = 0.0
    hi = scale * fan[FAN_Q_FREE]
    if fan[FAN_Q_PEAK] > 0.0:
        qp = scale * fan[FAN_Q_PEAK]
        dp, _ = _fan_dp(qp, n, dr, npar, nser, fan, breaks, coef)
        if dp - kl * qp - (kq + inv_s2) * qp * qp >= 0.0:
            lo = qp
        else:
            hi = qp
    # start from the root of the quadratic through shut-off and free delivery
    dp0, _ = _fan_dp(0.0, n, dr, npar, nser, fan, breaks, coef)
    a = dp0 / (hi * hi) if fan[FAN_Q_PEAK] <= 0.0 else 0.0
    a += kq + inv_s2
    q = (-kl + math.sqrt(kl * kl + 4.0 * a * dp0)) / (2.0 * a)
    if not (lo < q < hi):
        q = 0.5 * (lo + hi)
    for _ in range(200):
        dp, ddp = _fan_dp(q, n, dr, npar, nser, fan, breaks, coef)
        g = dp - kl * q - (kq + inv_s2) * q * q
        if g == 0.0:
            return q
        if g > 0.0:
            lo = q
        else:
            hi = q
        dg = ddp - kl - 2.0 * (kq + inv_s2) * q
        qn = 0.5 * (lo + hi)
        if dg < 0.0:
            step = g / dg
            if abs(step) <= 1e-9 * q:
                return q - step  # Newton converges quadratically: now ~1e-18 relative
            if lo < q - step < hi:
                qn = q - step
        if hi - lo <= 4.0e-16 * hi:
            return qn
        q = qn
    return q


@nb.njit(cache=True, error_model="numpy")
def _kernel_torque_gap(
    w, s_cond, rho, npar, nser, k_ref, kl, eta, stall, no_load, fan, breaks, coef
):
    """Motor torque minus one fan's load torque [N m] at speed w."""
    if w <= 0.0:
        return stall
    q = _kernel_flow(w, s_cond, rho, npar, nser, k_ref, kl, fan, breaks, coef)
    dp, _ = _fan_dp(q, w / fan[FAN_W_REF], rho / fan[FAN_RHO_REF], npar, nser, fan, breaks, coef)
    return stall * (1.0 - w / no_load) - dp * q / (eta * w * npar * nser)


@nb.njit(cache=True, error_model="numpy")
def _kernel_speed(
    w_set, on, governed, s_cond, rho, npar, nser, k_ref, kl, eta, stall, no_load, fan, breaks, coef
):
    """Fan speed: the set speed, or where the motor line meets the load (Illinois steps)."""
    if not on:
        return w_set
    top = no_load
    if governed:
        gap = _kernel_torque_gap(
            w_set, s_cond, rho, npar, nser, k_ref, kl, eta, stall, no_load, fan, breaks, coef
        )
        if w_set <= top and gap >= 0.0:
            return w_set
        top = min(top, w_set)
    a, b = 0.0, top
    fa = stall
    fb = _kernel_torque_gap(
        b, s_cond, rho, npar, nser, k_ref, kl, eta, stall, no_load, fan, breaks, coef
    )
    if fb >= 0.0:
        return b
    side = 0
    c = b
    for _ in range(300):
        last = c
        c = (a * fb - b * fa) / (fb - fa)
        if not (a < c < b):
            c = 0.5 * (a + b)
        fc = _kernel_torque_gap(
            c, s_cond, rho, npar, nser, k_ref, kl, eta, stall, no_load, fan, breaks, coef
        )
        if fc == 0.0 or (b - a) <= 4.0e-16 * b or abs(c - last) <= 1e-15 * c:
            return c
        if fc > 0.0:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
    return c


FAN_ETA, FAN_ETA_MOTOR, FAN_THRUST_FACTOR, FAN_JET_CONTRACTION = range(8, 12)
"""Indices of the scalars :func:`pack_kernel_arrays` adds to the fan array."""
MOD_NPAR, MOD_NSER, MOD_SPEED, MOD_ON, MOD_GOVERNED, MOD_STALL, MOD_NO_LOAD = range(7)
MOD_K, MOD_K1, MOD_LEAK = range(7, 10)
"""Columns of the per-module array of :func:`pack_kernel_arrays`."""


@nb.njit(cache=True, error_model="numpy")
def pack_kernel_arrays(P):
    """The bundle's scalars and per-module numbers as two arrays (:func:`operating_point_arrays`).

    Returns ``fan`` (12,): the curve's end, peak and free delivery, reference speed, density and
    size (``FAN_*``), then the fan and motor efficiencies, the thrust factor and ``Cd_c``; and
    ``mod`` (Nm, 10): fans in parallel and in series, set speed, motor on, governed, stall torque,
    no-load speed, internal k, laminar k_1, leak area (``MOD_*``).
    """
    fan = np.empty(12)
    fan[FAN_Q_END] = P.fan_q_end
    fan[FAN_P_END] = P.fan_p_end
    fan[FAN_SLOPE_END] = P.fan_slope_end
    fan[FAN_Q_PEAK] = P.fan_q_peak
    fan[FAN_Q_FREE] = P.fan_q_free
    fan[FAN_W_REF] = P.fan_reference_speed
    fan[FAN_RHO_REF] = P.fan_reference_density
    fan[FAN_SIZE] = P.fan_size_ratio
    fan[FAN_ETA] = P.fan_efficiency
    fan[FAN_ETA_MOTOR] = P.motor_efficiency
    fan[FAN_THRUST_FACTOR] = P.thrust_factor
    fan[FAN_JET_CONTRACTION] = P.jet_contraction
    nm = P.n_parallel.size
    mod = np.empty((nm, 10))
    for m in range(nm):
        mod[m, MOD_NPAR] = P.n_parallel[m]
        mod[m, MOD_NSER] = P.n_series[m]
        mod[m, MOD_SPEED] = P.speed[m]
        mod[m, MOD_ON] = 1.0 if P.motor_on[m] else 0.0
        mod[m, MOD_GOVERNED] = 1.0 if P.motor_governed[m] else 0.0
        mod[m, MOD_STALL] = P.motor_stall_torque[m]
        mod[m, MOD_NO_LOAD] = P.motor_no_load_speed[m]
        mod[m, MOD_K] = P.internal_k[m]
        mod[m, MOD_K1] = P.internal_linear[m]
        mod[m, MOD_LEAK] = P.leak_area[m]
    return fan, mod


@nb.njit(cache=True, error_model="numpy")
def operating_point_arrays(
    areas, rho, fan, breaks, coef, mod, cl_module, cl_duct, nz_cluster, nz_cd, module_out,
    cluster_out, nozzle_flow, nozzle_thrust,
):  # fmt: skip
    """:func:`operating_point_kernel` on plain arrays (``fan``, ``mod`` from
    :func:`pack_kernel_arrays`, the rest the bundle's own), for callers that bind them once."""
    eta, eta_motor = fan[FAN_ETA], fan[FAN_ETA_MOTOR]
    nm = mod.shape[0]
    nc = cl_duct.size
    nz = nz_cd.size
    dr = rho / fan[FAN_RHO_REF]
    half_rho = 0.5 * rho
    for c in range(nc):
        cluster_out[c] = 0.0  # effective area, then pressure
    for i in range(nz):
        cluster_out[nz_cluster[i]] += nz_cd[i] * areas[i]
    for m in range(nm):
        leak = mod[m, MOD_LEAK]
        s_cond = leak / math.sqrt(half_rho)
        for c in range(nc):
            if cl_module[c] == m:
                a = cluster_out[c]
                s_cond += a / math.sqrt(cl_duct[c] * dr * a * a + half_rho)
        npar, nser = mod[m, MOD_NPAR], mod[m, MOD_NSER]
        k_ref, kl = mod[m, MOD_K], mod[m, MOD_K1]
        w = _kernel_speed(
            mod[m, MOD_SPEED],
            mod[m, MOD_ON] > 0.5,
            mod[m, MOD_GOVERNED] > 0.5,
            s_cond,
            rho,
            npar,
            nser,
            k_ref,
            kl,
            eta,
            mod[m, MOD_STALL],
            mod[m, MOD_NO_LOAD],
            fan,
            breaks,
            coef,
        )
        q = _kernel_flow(w, s_cond, rho, npar, nser, k_ref, kl, fan, breaks, coef)
        dp, _ = _fan_dp(q, w / fan[FAN_W_REF], dr, npar, nser, fan, breaks, coef)
        p0 = (q / s_cond) ** 2 if s_cond > 0.0 else dp
        air = dp * q
        module_out[m, 0] = q
        module_out[m, 1] = dp
        module_out[m, 2] = p0
        module_out[m, 3] = w
        module_out[m, 4] = air
        module_out[m, 5] = air / eta
        module_out[m, 6] = air / (eta * eta_motor)
        module_out[m, 7] = leak * math.sqrt(2.0 * p0 / rho)
        for c in range(nc):
            if cl_module[c] == m:
                a = cluster_out[c]
                cluster_out[c] = p0 * half_rho / (cl_duct[c] * dr * a * a + half_rho)
    gain = fan[FAN_THRUST_FACTOR] * 2.0 / fan[FAN_JET_CONTRACTION]
    for i in range(nz):
        pz = cluster_out[nz_cluster[i]]
        cd = nz_cd[i]
        nozzle_flow[i] = cd * areas[i] * math.sqrt(2.0 * pz / rho)
        nozzle_thrust[i] = gain * cd * cd * areas[i] * pz


@nb.njit(cache=True, error_model="numpy")
def operating_point_kernel(areas, rho, P, module_out, cluster_out, nozzle_flow, nozzle_thrust):
    """Compiled operating point at nozzle open areas (Nz,) [m^2] and density rho [kg/m^3].

    Fills ``module_out`` (Nm, 8): flow, fan pressure, plenum pressure, speed, air power, shaft
    power, electrical power, leak flow (the :class:`OperatingPoint` fields); ``cluster_out`` (Nc,)
    [Pa]; ``nozzle_flow`` and ``nozzle_thrust`` (Nz,). Pinned to :func:`operating_point`.
    """
    fan, mod = pack_kernel_arrays(P)
    operating_point_arrays(
        areas, rho, fan, P.fan_breaks, P.fan_coef, mod, P.cluster_module, P.cluster_duct_k,
        P.nozzle_cluster, P.nozzle_cd, module_out, cluster_out, nozzle_flow, nozzle_thrust,
    )  # fmt: skip


@nb.njit(cache=True, error_model="numpy")
def _open_fraction(x, law, vp, travel, breaks, coef):
    x = min(max(x, 0.0), travel)
    if law == LAW_WEDGE:
        u = min(max((vp[0] - x) / vp[0], 0.0), 1.0)
        g = vp[2] * u ** vp[1]
        return g / math.sqrt(1.0 + g * g) * math.sqrt(1.0 + vp[2] * vp[2]) / vp[2]
    if law == LAW_FLAP:
        th = min(max(vp[3] - x * vp[3] / travel, 0.0), vp[3])
        c0 = math.cos(vp[2])
        return (c0 - math.cos(vp[2] + th)) / (c0 - math.cos(vp[2] + vp[3]))
    return ppoly_value(breaks, coef, x)


open_fraction_value = _open_fraction
"""``open_fraction_value(x, law, valve_params, travel, valve_breaks, valve_coef)``: the compiled
open share of nozzle A on plain arrays (:func:`open_fraction`)."""


@nb.njit(cache=True, error_model="numpy")
def _open_fraction_slope(x, law, vp, travel, breaks, coef):
    """(open share, its derivative [1/m]) of nozzle A at valve position x (0 outside the travel)."""
    if x < 0.0 or x > travel:
        return _open_fraction(x, law, vp, travel, breaks, coef), 0.0
    if law == LAW_WEDGE:
        u = (vp[0] - x) / vp[0]
        if u <= 0.0:
            return 0.0, 0.0
        u = min(u, 1.0)
        n, beta = vp[1], vp[2]
        g = beta * u**n
        c = math.sqrt(1.0 + beta * beta) / beta
        s = 1.0 + g * g
        dg_dx = -beta * n * u ** (n - 1.0) / vp[0]
        return c * g / math.sqrt(s), c * dg_dx / (s * math.sqrt(s))
    if law == LAW_FLAP:
        th = vp[3] - x * vp[3] / travel
        c0 = math.cos(vp[2])
        den = c0 - math.cos(vp[2] + vp[3])
        return (c0 - math.cos(vp[2] + th)) / den, -math.sin(vp[2] + th) / den * vp[3] / travel
    return ppoly_value_slope(breaks, coef, x)


@nb.njit(cache=True, error_model="numpy")
def valve_for_force(f, ca, cb, x_start, law, vp, travel, breaks, coef):
    r"""Valve position x [m] at which a thruster gives the net force f [N] at frozen pressures.

    Solves ``ca a(x) - cb a(travel - x) = f``, where ``ca`` and ``cb`` [N] are nozzle A's and B's
    forces fully open at their present pressures (``f 2 Cd^2 A p / Cd_c``; ``cb = 0`` for a single
    nozzle) and ``a`` the open share of the valve law. The left side falls with x, so the root is
    bracketed on the travel; a Newton step from ``x_start`` (the valve's present position) is
    taken wherever it stays inside the bracket, bisection otherwise. A force beyond the ends gives
    the end (the servo's saturation); with no force to give (``ca = cb = 0``) the valve stays.
    """
    a0, _ = _open_fraction_slope(0.0, law, vp, travel, breaks, coef)
    a1, _ = _open_fraction_slope(travel, law, vp, travel, breaks, coef)
    top = ca * a0 - cb * a1
    bottom = ca * a1 - cb * a0
    if not top > bottom:
        return min(max(x_start, 0.0), travel)
    if f >= top:
        return 0.0
    if f <= bottom:
        return travel
    lo, hi = 0.0, travel
    x = min(max(x_start, 0.0), travel)
    if not lo < x < hi:
        x = 0.5 * travel
    tol = 1e-13 * travel
    for _ in range(200):
        va, da = _open_fraction_slope(x, law, vp, travel, breaks, coef)
        vb, db = _open_fraction_slope(travel - x, law, vp, travel, breaks, coef)
        h = ca * va - cb * vb - f
        if h == 0.0:
            return x
        if h > 0.0:
            lo = x
        else:
            hi = x
        dh = ca * da + cb * db
        xn = 0.5 * (lo + hi)
        if dh < 0.0:
            cand = x - h / dh
            if lo < cand < hi:
                xn = cand
                if abs(cand - x) <= tol:
                    return cand
        if hi - lo <= tol:
            return xn
        x = xn
    return x


@nb.njit(cache=True, error_model="numpy")
def nozzle_areas_arrays(x, law, vp, travel, vb, vc, full, single, areas):
    """Open areas (2M,) [m^2] of nozzles A, B at valve positions x (M,) (compiled
    :func:`nozzle_areas`, on plain arrays)."""
    for j in range(x.size):
        areas[2 * j] = _open_fraction(x[j], law, vp, travel, vb, vc) * full[2 * j]
        if single[j]:
            areas[2 * j + 1] = 0.0
        else:
            fb = _open_fraction(travel - x[j], law, vp, travel, vb, vc)
            areas[2 * j + 1] = fb * full[2 * j + 1]


@nb.njit(cache=True, error_model="numpy")
def open_fraction_kernel(x, P):
    """Open share of nozzle A at valve position x [m] (compiled :func:`open_fraction`)."""
    return _open_fraction(x, P.valve_law, P.valve_params, P.travel, P.valve_breaks, P.valve_coef)


@nb.njit(cache=True, error_model="numpy")
def unit_forces_kernel(
    x, rho, P, areas, module_out, cluster_out, nozzle_flow, nozzle_thrust, force_out
):
    """Net thruster forces (M,) [N] at valve positions x (M,) [m]: areas, operating point, net.

    The work arrays ``areas``, ``nozzle_flow``, ``nozzle_thrust`` (2M,), ``module_out`` (Nm, 8) and
    ``cluster_out`` (Nc,) are filled too, so the caller can read the state of the air system.
    """
    nozzle_areas_arrays(
        x, P.valve_law, P.valve_params, P.travel, P.valve_breaks, P.valve_coef, P.nozzle_area,
        P.single, areas,
    )  # fmt: skip
    operating_point_kernel(areas, rho, P, module_out, cluster_out, nozzle_flow, nozzle_thrust)
    for j in range(x.size):
        force_out[j] = nozzle_thrust[2 * j] - nozzle_thrust[2 * j + 1]


@nb.njit(cache=True, error_model="numpy")
def thruster_forces_batch(xs, rho, P, out, flows):
    """Net thruster forces ``out`` (K, M) [N] and fan flows ``flows`` (K, Nm) [m^3/s] at K sets
    of valve positions ``xs`` (K, M) [m] (the compiled :func:`thruster_forces`, for corner
    enumerations and samples)."""
    m = xs.shape[1]
    nm, nc = P.n_parallel.size, P.cluster_duct_k.size
    fan, mod = pack_kernel_arrays(P)
    areas = np.empty(2 * m)
    mo = np.empty((nm, 8))
    co = np.empty(nc)
    qn = np.empty(2 * m)
    tn = np.empty(2 * m)
    for k in range(xs.shape[0]):
        nozzle_areas_arrays(
            xs[k], P.valve_law, P.valve_params, P.travel, P.valve_breaks, P.valve_coef,
            P.nozzle_area, P.single, areas,
        )  # fmt: skip
        operating_point_arrays(
            areas, rho, fan, P.fan_breaks, P.fan_coef, mod, P.cluster_module, P.cluster_duct_k,
            P.nozzle_cluster, P.nozzle_cd, mo, co, qn, tn,
        )  # fmt: skip
        for j in range(m):
            out[k, j] = tn[2 * j] - tn[2 * j + 1]
        for i in range(nm):
            flows[k, i] = mo[i, 0]


@nb.njit(cache=True, error_model="numpy")
def coupled_inverse_kernel(f, working, rho, P, x, iterations):
    """Valve positions x (M,) [m], in place, at which the working thrusters give the net forces
    f (M,) [N] together; True when the forces agree to 1e-12 of their scale.

    Each pass solves the operating point at x and moves every working valve half-way to its
    frozen-pressure inverse (:func:`valve_for_force`) at the pressures found, as the servo loop
    does; the pressures follow the valves, so the passes converge on the valves that give every
    force at once (for forces inside :func:`guaranteed_bounds`, such valves exist).
    """
    m = x.size
    nm, nc = P.n_parallel.size, P.cluster_duct_k.size
    fan, mod = pack_kernel_arrays(P)
    areas = np.empty(2 * m)
    mo = np.empty((nm, 8))
    co = np.empty(nc)
    qn = np.empty(2 * m)
    tn = np.empty(2 * m)
    law, vp, travel, vb, vc = P.valve_law, P.valve_params, P.travel, P.valve_breaks, P.valve_coef
    gain = fan[FAN_THRUST_FACTOR] * 2.0 / fan[FAN_JET_CONTRACTION]
    scale = 1e-300
    for j in range(m):
        if working[j]:
            scale = max(scale, abs(f[j]))
    for _ in range(iterations):
        nozzle_areas_arrays(x, law, vp, travel, vb, vc, P.nozzle_area, P.single, areas)
        operating_point_arrays(
            areas, rho, fan, P.fan_breaks, P.fan_coef, mod, P.cluster_module, P.cluster_duct_k,
            P.nozzle_cluster, P.nozzle_cd, mo, co, qn, tn,
        )  # fmt: skip
        worst = 0.0
        for j in range(m):
            if working[j]:
                worst = max(worst, abs(tn[2 * j] - tn[2 * j + 1] - f[j]))
        if worst <= 1e-12 * scale:
            return True
        for j in range(m):
            if not working[j]:
                continue
            ia, ib = 2 * j, 2 * j + 1
            ca = gain * P.nozzle_cd[ia] ** 2 * P.nozzle_area[ia] * co[P.nozzle_cluster[ia]]
            cb = gain * P.nozzle_cd[ib] ** 2 * P.nozzle_area[ib] * co[P.nozzle_cluster[ib]]
            target = valve_for_force(f[j], ca, cb, x[j], law, vp, travel, vb, vc)
            x[j] = 0.5 * (x[j] + target)
    return False

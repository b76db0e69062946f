"""Atmospheric density at the host: the thesis model and NRLMSIS 2 (MODEL.md section 5).

The thesis model (``density.msf``, reconstructed) with altitude a in km::

    T_nom(a)  = 110 ln(100 (a - 119)) - 140            [K]
    T         = T_nom * diurnal(hour)                  (code; or rho * diurnal, thesis eq. 2.19)
    dT/da     = 110 / (a - 119)                        [K/km]
    beta_atm  = (g/R + dT/da) / T,   g/R = 9.8 / 0.28  [1/km]
    rho       = 2.5e-8 exp(-beta_atm (a - 119))        [kg/m^3]

Assumptions and limitations
---------------------------
* Valid only above 119 km; callers must reject lower altitudes.
* The thesis code multiplies T by the diurnal factor *inside its time loop*, so the factor
  compounds from one step to the next. That is a bug; here the factor is applied to T_nom once per
  evaluation.
* The diurnal table is the thesis's Table 2.2 for 30 deg latitude, used at every latitude.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.interpolate import CubicSpline

from ..data.thesis import DIURNAL_TABLE_30DEG  # noqa: E402, F401  (Thesis Table 2.2)

HEALD_REFERENCE_DENSITY = 2.5e-8
"""[kg/m^3] reference density at the reference altitude (thesis code)."""

HEALD_REFERENCE_ALTITUDE_KM = 119.0
"""[km] reference altitude of the thesis model; the model is valid only above it."""

HEALD_G_OVER_R = 9.8 / 0.28
"""[K/km] g / R_air as the thesis uses it (R_air = 0.28 kJ/(kg K))."""


def heald_nominal_temperature(altitude_km):
    """``T_nom = 110 ln(100 (a - 119)) - 140`` [K] for altitude a [km] > 119."""
    a = np.asarray(altitude_km, dtype=float)
    return 110.0 * np.log(100.0 * (a - HEALD_REFERENCE_ALTITUDE_KM)) - 140.0


def diurnal_factor(local_time_h, table=DIURNAL_TABLE_30DEG, interpolation="smooth"):
    """Diurnal factor at local solar time [h].

    Parameters
    ----------
    local_time_h : (...) float [h], any real value (wrapped modulo 24).
    table : (24,) factors at local solar hours 0, 1, ..., 23.
    interpolation : ``"stepped"`` holds ``table[floor(h)]`` over each hour, as the thesis code does
        (the steps in its drag figures); ``"smooth"`` is the periodic cubic spline through the
        table values placed at the whole hours.
    """
    table = np.asarray(table, dtype=float)
    if table.shape != (24,):
        raise ValueError("diurnal table must have 24 entries, one per local solar hour")
    h = np.mod(np.asarray(local_time_h, dtype=float), 24.0)
    if interpolation == "stepped":
        return table[np.floor(h).astype(int) % 24]
    if interpolation == "smooth":
        return _periodic_spline(tuple(table.tolist()))(h)
    raise ValueError(f"unknown diurnal interpolation {interpolation!r}")


@functools.lru_cache(maxsize=64)
def _periodic_spline(table: tuple) -> CubicSpline:
    """The periodic cubic spline through a diurnal table (built once per table)."""
    return CubicSpline(np.arange(25.0), np.append(table, table[0]), bc_type="periodic")


def heald_density(
    altitude_km,
    diurnal=1.0,
    applies_to="temperature",
    reference_density=HEALD_REFERENCE_DENSITY,
    g_over_r=HEALD_G_OVER_R,
):
    """Thesis density model (reconstructed from ``density.msf``) [kg/m^3].

    Parameters
    ----------
    altitude_km : (...) float [km], > 119.
    diurnal : (...) float, diurnal factor (1 gives the night-time nominal value).
    applies_to : ``"temperature"`` (thesis code, default) multiplies T_nom by the factor;
        ``"density"`` (thesis eq. 2.19) multiplies the nominal density by it.
    reference_density : [kg/m^3] density at 119 km.
    g_over_r : [K/km] g / R of the scale-height term.

    Returns
    -------
    (...) float density [kg/m^3].
    """
    a = np.asarray(altitude_km, dtype=float)
    diurnal = np.asarray(diurnal, dtype=float)
    dz = a - HEALD_REFERENCE_ALTITUDE_KM
    t_nom = heald_nominal_temperature(a)
    grad_t = 110.0 / dz
    if applies_to == "temperature":
        beta = (g_over_r + grad_t) / (t_nom * diurnal)
        return reference_density * np.exp(-beta * dz)
    if applies_to == "density":
        beta = (g_over_r + grad_t) / t_nom
        return diurnal * reference_density * np.exp(-beta * dz)
    raise ValueError(f"unknown diurnal target {applies_to!r}")


def sampled_log(fun, t_s, sample_s: float):
    """``fun(t)`` (positive) on the grid ``k * sample_s``, interpolated in log between grid points.

    Four-point Lagrange interpolation of ``log fun`` on the grid points around each t: local,
    so a time window gives the same values whichever chunk it is evaluated in, and exact at the
    grid points. Fourth-order: for a density varying on the orbit's time scale (~900 s) and a
    10 s grid the relative error is below 1e-8. ``sample_s <= 0`` evaluates ``fun`` everywhere.
    """
    t = np.asarray(t_s, dtype=float)
    if sample_s <= 0 or t.size < 8:
        return fun(t)
    h = float(sample_s)
    cell = np.floor(t / h)
    k0 = int(cell.min()) - 1
    k1 = int(cell.max()) + 2
    grid = np.arange(k0, k1 + 1, dtype=float) * h
    log_f = np.log(fun(grid))
    i = (cell - k0).astype(np.int64)
    s = t / h - cell
    w = (
        -s * (s - 1.0) * (s - 2.0) / 6.0,
        (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0,
        -(s + 1.0) * s * (s - 2.0) / 2.0,
        (s + 1.0) * s * (s - 1.0) / 6.0,
    )
    out = w[0] * log_f[i - 1] + w[1] * log_f[i] + w[2] * log_f[i + 1] + w[3] * log_f[i + 2]
    return np.exp(out)


def nrlmsis_density(epoch, t_s, latitude_rad, local_time_h, altitude_km, f107, f107a, ap):
    """Total mass density from NRLMSIS 2.1 through :mod:`pymsis` [kg/m^3].

    Space weather is given explicitly, so nothing is downloaded.

    Parameters
    ----------
    epoch : numpy.datetime64, the UTC date and time at t = 0.
    t_s : (T,) float [s] times since epoch.
    latitude_rad : (T,) or scalar geocentric latitude of the sub-host point [rad].
    local_time_h : (T,) local solar time of the sub-host point [h]; the geographic longitude is
        chosen so that NRLMSIS sees this local time (``lon = 15 (LST - UT)``).
    altitude_km : scalar or (T,) [km].
    f107, f107a : [sfu] daily and 81-day mean F10.7 flux.
    ap : daily Ap index.
    """
    from pymsis import msis

    t_s = np.atleast_1d(np.asarray(t_s, dtype=float))
    dates = np.datetime64(epoch, "ns") + (t_s * 1e9).astype("timedelta64[ns]")
    day = dates.astype("datetime64[D]")
    ut_h = (dates - day).astype("timedelta64[ns]").astype(float) / 3.6e12
    lon = np.mod(15.0 * (np.asarray(local_time_h, dtype=float) - ut_h) + 180.0, 360.0) - 180.0
    lat = np.degrees(np.broadcast_to(np.asarray(latitude_rad, dtype=float), t_s.shape))
    alt = np.broadcast_to(np.asarray(altitude_km, dtype=float), t_s.shape)
    n = t_s.size
    out = msis.calculate(
        dates,
        lon,
        lat,
        alt,
        f107s=np.full(n, float(f107)),
        f107as=np.full(n, float(f107a)),
        aps=np.full((n, 7), float(ap)),
        version=2.1,
    )
    return np.asarray(out[..., 0], dtype=float).reshape(t_s.shape)

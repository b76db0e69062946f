"""Requirement formulas (MODEL.md sections 15-16; thesis section 4.1).

Pure functions of numbers or arrays (and of a :class:`~middeck.bundles.thrusters.ThrusterSet`:
:func:`runaway`); :mod:`middeck.sim.requirements` applies them to a scenario
and a run and turns them into pass/fail checks.

Assumptions and limitations
---------------------------
* Runaway: the free-flyer starts at rest and accelerates under a constant net force over the
  whole runaway distance, with no drag (conservative).
* The bang-bang time assumes the full pure-force authority along the move is available both to
  accelerate and to brake, and ignores the disturbances.
"""

from __future__ import annotations

import numpy as np


def authority_margin(authority, peak_disturbance):
    """Authority margin ``authority / peak`` per axis (MODEL.md 16); ``inf`` where peak is 0.

    Parameters
    ----------
    authority : (..., k) [N or N m] largest pure force or torque per axis.
    peak_disturbance : (..., k) same unit, peak |total disturbance| per axis.
    """
    a = np.asarray(authority, dtype=float)
    p = np.asarray(peak_disturbance, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0, a / np.where(p > 0, p, 1.0), np.inf)


def impact_energy(net_force_N, distance_m):
    """[J] kinetic energy after a runaway of ``distance_m`` under ``net_force_N``: ``F d``."""
    return np.asarray(net_force_N, dtype=float) * np.asarray(distance_m, dtype=float)


def impact_speed(energy_J, mass_kg):
    """[m/s] the speed of that kinetic energy, ``sqrt(2 E / m)``."""
    return np.sqrt(2.0 * np.asarray(energy_J, dtype=float) / np.asarray(mass_kg, dtype=float))


def bang_bang_time(distance_m, authority_N, mass_kg):
    """[s] rest-to-rest time at full thrust (MODEL.md section 15): ``2 sqrt(L / a)``, a = F / m.

    For 0.5 m along x of DICE (14.6 mN, 22.7 kg) this is 56 s.
    """
    L = np.abs(np.asarray(distance_m, dtype=float))
    return 2.0 * np.sqrt(
        L * np.asarray(mass_kg, dtype=float) / np.asarray(authority_N, dtype=float)
    )


def runaway(ts, directions_D, distance_m: float, limit_J: float, mass_kg: float) -> dict:
    """Runaway safety: every working thruster stuck full on in the worst combination.

    Table model: the farthest vertex of the zonotope of the thrusters' bounds
    (:func:`middeck.core.allocation.runaway_force`). Plenum model: the largest net force over
    the valve corners (every working valve fully one way, a failed one where it stuck), each
    corner with its own operating point, by enumeration
    (:func:`middeck.core.air_system.runaway_corner`); ``worst_valves_m`` gives that corner.

    ts : the :class:`~middeck.bundles.thrusters.ThrusterSet`; directions_D : (M, 3) the
    thrusters' unit directions; distance_m [m], limit_J [J], mass_kg [kg].
    """
    from ..core.air_system import runaway_corner
    from ..core.allocation import runaway_force

    extra = {}
    if ts.plenum:
        f, x = runaway_corner(ts.air, ts.rho, directions_D, ts.fixed)
        extra["worst_valves_m"] = x.tolist()
    else:
        f = runaway_force(directions_D, ts.hi, ts.lo)
    energy = float(impact_energy(f, distance_m))
    return {
        "max_net_force_N": f,
        "impact_speed_m_s": float(impact_speed(energy, mass_kg)),
        "impact_energy_J": energy,
        "limit_J": limit_J,
        "distance_m": distance_m,
        "ok": bool(energy <= limit_J),
        **extra,
    }

"""Authority: the largest pure force, torque or wrench the thrusters can give (MODEL.md 14).

Table model: linear programmes over the thrusters' force box (:mod:`middeck.core.allocation`).
Plenum model: the nonlinear programme over the valve box with the coupled forces
(:func:`middeck.core.air_system.coupled_authority`, attained by actual valve positions), and the
box every thruster can give whatever the other valves do (:func:`plenum_limits`).
"""

from __future__ import annotations

import numpy as np

from ..bundles.thrusters import ThrusterSet
from ..core import air_system as air


def plenum_limits(p, rho: float, fixed: np.ndarray, single: np.ndarray) -> dict:
    """What the coupled air system allows at density ``rho`` [kg/m^3].

    Keys: ``params`` (the :class:`~middeck.bundles.air_system.AirSystemParams` ``p``), ``rho``;
    ``fixed`` (M,) stuck valve positions (NaN: working); ``lo``, ``hi`` (M,) [N] the allocation
    box of :func:`middeck.core.air_system.guaranteed_bounds`; ``floor`` its operating point and
    ``floor_x`` its valves; ``stuck`` (M,) [N] the stuck thrusters' forces there; ``neutral``
    the operating point with every valve at neutral (stuck ones stuck); ``cooling`` the least
    cooling flow's operating point (:func:`~middeck.core.air_system.cooling_floor`). The arrays
    are read-only (the dict is shared).
    """
    lo, hi, floor, floor_x = air.guaranteed_bounds(p, rho, fixed)
    neutral_x = np.where(np.isnan(fixed), np.where(single, p.travel, 0.5 * p.travel), fixed)
    out = {
        "params": p,
        "rho": rho,
        "fixed": fixed,
        "lo": lo,
        "hi": hi,
        "floor": floor,
        "floor_x": floor_x,
        "stuck": air.stuck_forces(p, rho, fixed, floor_x),
        "neutral": air.operating_point(air.nozzle_areas(neutral_x, p), rho, p),
        "neutral_x": neutral_x,
        "cooling": air.cooling_floor(p, rho, fixed),
    }
    for name in ("fixed", "lo", "hi", "floor_x", "stuck", "neutral_x"):
        out[name].setflags(write=False)  # shared: read-only
    return out


def plenum_authority(ts: ThrusterSet, d) -> tuple[np.ndarray, np.ndarray]:
    """(K,) coupled authority and (K,) attained flags along directions d (K, 6), plenum model."""
    out, _, ok = air.coupled_authority(ts.air, ts.rho, ts.wrench_D, d, ts.fixed)
    return out, ok


def axis_authority(ts: ThrusterSet) -> tuple[np.ndarray, np.ndarray]:
    """((6,), (6,) bool): the largest pure force [N] along x, y, z and torque [N m] about x, y,
    z, in D, both ways (the smaller of + and -), and whether the plenum model attained each
    with checked valve positions (always True for the table model's linear programmes)."""
    from ..core.allocation import authority

    if ts.plenum:
        both, ok = plenum_authority(ts, np.vstack([np.eye(6), -np.eye(6)]))
        return np.minimum(both[:6], both[6:]), ok[:6] & ok[6:]
    return authority(ts.alloc_D, ts.hi, ts.lo), np.ones(6, dtype=bool)


def authority_along(ts: ThrusterSet, directions) -> np.ndarray:
    """(K,) largest wrench ``s`` along each direction d (K, 6) (force in D, torque about the CM).

    Table model: the linear programme over the thrusters' bounds. Plenum model: the nonlinear
    programme over the valve box with the coupled forces.
    """
    from ..core.allocation import authority_along as lp_along

    d = np.atleast_2d(np.asarray(directions, dtype=float))
    if ts.plenum:
        return plenum_authority(ts, d)[0]
    return np.array([lp_along(ts.alloc_D, ts.hi, ts.lo, row)[0] for row in d])


def pure_torque_along(ts: ThrusterSet, axes_D) -> np.ndarray:
    """(W,) [N m] the pure-torque authority along each unit axis (W, 3) in D, both ways (the
    smaller of +a_i and -a_i; :func:`~middeck.core.wheels.pure_torque_authority`)."""
    from ..core.wheels import pure_torque_authority

    axes = np.asarray(axes_D, dtype=float).reshape(-1, 3)
    both = pure_torque_authority(ts.alloc_D, ts.hi, ts.lo, np.concatenate([axes, -axes]))
    return np.minimum(both[: len(axes)], both[len(axes) :])

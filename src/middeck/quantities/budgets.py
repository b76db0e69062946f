"""Budgets: what the wheels need of the thrusters, and what the valves' dead band withholds.

The wheels' budget (docs/wheels.md, Requirements): their momentum capacity, the dumping torque
the management law asks for, the pure-torque authority left after the disturbances, the dumping
margins and the time to empty a full wheel. The dead band's budget
(:func:`middeck.core.thruster.deadband_wrench_bound`): the wrench the valves may leave off a
command when each stops anywhere within its servo's dead band.
"""

from __future__ import annotations

import numpy as np

from ..core import wheels as wh

DEADBAND_SAMPLES = 9
"""Valve states at which :func:`plenum_jacobians` takes the thrusters' slopes (every valve at the
same position, evenly over the travel, both ends included)."""


def table_jacobians(curve, single, force_scale, density_ratio: float) -> np.ndarray:
    """(1, M, M) [N/m] the force table's thrust slopes: diagonal, each thruster's largest over
    the travel (nozzle A alone for a single nozzle), times its scale and the density ratio."""
    x = np.linspace(0.0, curve.travel, 401)
    net = np.abs(np.gradient(curve.net(x), x)).max()
    one = np.abs(np.gradient(curve.nozzle_forces(x)[0], x)).max()
    slope = np.where(np.asarray(single, bool), one, net) * np.asarray(force_scale, float)
    return np.diag(slope * density_ratio)[None]


def plenum_jacobians(p, rho: float, samples: int = DEADBAND_SAMPLES) -> np.ndarray:
    """(K, M, M) [N/m] the coupled thrusts' Jacobian on the valves at K valve states (every
    valve at one position, evenly over the travel), by central differences."""
    from ..core import air_system as air

    m = p.single.size
    h = 1e-6 * p.travel
    out = []
    for xc in np.linspace(0.0, p.travel, samples):
        x0 = np.full(m, min(max(xc, h), p.travel - h))
        cols = []
        for i in range(m):
            up, dn = x0.copy(), x0.copy()
            up[i] += h
            dn[i] -= h
            diff = air.thruster_forces(up, rho, p) - air.thruster_forces(dn, rho, p)
            cols.append(diff / (2 * h))
        out.append(np.array(cols).T)
    return np.array(out)


def wheel_budget(
    p, torque_authority_D, authority_along, deadband, peak_torque_D=(0.0, 0.0, 0.0)
) -> dict:
    """The wheels' sizing numbers (docs/wheels.md), SI.

    Parameters
    ----------
    p : the wheels' :class:`~middeck.bundles.wheels.WheelParams`.
    torque_authority_D : (3,) [N m] the thrusters' pure-torque authority per D axis.
    authority_along : (W,) [N m] their pure-torque authority along each wheel axis.
    deadband : (6,) [N, N m] the wrench the valves' dead band may leave off a command.
    peak_torque_D : (3,) [N m] peak disturbance torque per D axis the thrusters must also hold.

    Returns
    -------
    dict with ``capacity_D`` (3,) [N m s] largest wheel momentum per axis; ``authority_D`` (3,)
    [N m] pure-torque authority per axis; ``cap_D`` (3,) [N m] dumping caps; ``need_D`` (3,)
    [N m] the largest dumping request (proportional: ``K`` times a full wheel, uncapped; impulse:
    the caps); ``deadband_D`` (6,) [N, N m] the dead band's wrench (dumping's pure torque arrives
    with up to its force part as a stray net force, and short of up to its torque part);
    ``margin_D`` (3,) dumping margins, which count the torque the dead band may withhold;
    ``authority_along`` (W,) [N m] pure-torque authority along each wheel axis (both ways);
    ``full_dump_time`` (W,) [s] time to empty each full wheel with the pure torque left along its
    axis; ``full_dump_time_law`` (W,) [s] the same under the capped proportional law down to the
    release level (inf without management or with the impulse form).
    """
    form = wh.MANAGEMENT_FORMS[p.management]
    peak = np.abs(np.asarray(peak_torque_D, dtype=float))
    capacity = wh.momentum_capacity(p.axes_D, p.spin_inertia, p.speed_limit)
    authority = np.asarray(torque_authority_D, dtype=float)
    deadband = np.asarray(deadband, dtype=float)
    if form == "proportional":
        need = wh.dumping_torque_need(p.gain, capacity, p.target_D)
    elif form == "impulse":
        need = np.where(capacity > 0, p.torque_cap_D, 0.0)
    else:
        need = np.zeros(3)
    along = np.asarray(authority_along, dtype=float)
    dist_along = np.abs(p.axes_D) @ peak if p.axes_D.size else np.zeros(0)  # the worst signs
    h_full = p.spin_inertia * p.speed_limit
    law = np.full(h_full.shape, np.inf)
    if form == "proportional" and h_full.size and p.release > 0:
        with np.errstate(divide="ignore", invalid="ignore"):  # the caps' octahedron along a_i
            w = np.where(p.axes_D != 0.0, np.abs(p.axes_D) / p.torque_cap_D, 0.0)
            cap_along = 1.0 / np.sum(w, axis=-1)
        top = np.minimum(cap_along, along - dist_along)
        ok = top > 0
        law[ok] = wh.dump_time_proportional(h_full[ok], p.release, p.gain, top[ok])
    return {
        "capacity_D": capacity,
        "authority_D": authority,
        "cap_D": p.torque_cap_D.copy(),
        "need_D": need,
        "deadband_D": deadband,
        "margin_D": wh.dumping_margin(authority - deadband[3:], peak, need),
        "authority_along": along,
        "full_dump_time": wh.full_wheel_dump_time(p.spin_inertia, p.speed_limit, along, dist_along),
        "full_dump_time_law": law,
    }

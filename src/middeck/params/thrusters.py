"""The thrusters' builder: geometry, force table or air system, actuators, and what they can do.

The kernels' bundle :class:`~middeck.bundles.thrusters.ActuatorParams` (:func:`actuator_params`)
and the design layer's :class:`~middeck.bundles.thrusters.ThrusterSet` (:func:`thruster_set`),
from which the scenario-level design quantities here are taken (axis authority, authority along
a wrench or a wheel axis, the air system's limits, the dead band's wrench), each memoised by
what it reads.
"""

from __future__ import annotations

import numpy as np

from ..bundles.thrusters import ActuatorParams, ThrusterSet
from ..core import constants as const
from ..quantities import authority as auth
from ..quantities import budgets
from ..scenario.errors import ScenarioError
from ..scenario.schema import Scenario
from .cabin import density_ratio
from .memo import builder

THRUSTER_READS = ("thrusters", "freeflyer", "cabin.density")
"""What the thrusters can do reads: the thrusters, the free-flyer's CM, the air's density."""


# --------------------------------------------------------------------------- physics of settings
def force_curve(fc):
    """The :class:`~middeck.core.thruster.ForceCurve` of ``thrusters.force_curve`` settings."""
    from ..core.thruster import ForceCurve, reading_to_newton

    if fc.force_a_N is not None:
        force = np.asarray(fc.force_a_N, dtype=float)
    else:
        force = reading_to_newton(fc.reading_g, fc.g_m_s2, fc.reflection_factor)
    return ForceCurve(np.asarray(fc.valve_position_cm) * 0.01, force)


def fan_curve(f):
    """The :class:`~middeck.core.air_system.FanCurve` of ``thrusters.air_system.fan`` settings
    (ScenarioError keyed within the fan's table when it is not one)."""
    from ..core.air_system import FanCurve

    if f.curve == "table":
        if f.flow_m3_s is None or f.pressure_Pa is None:
            raise ScenarioError("flow_m3_s", "a table curve needs flow_m3_s and pressure_Pa")
        return FanCurve.table(f.flow_m3_s, f.pressure_Pa, f.source)
    if f.pressure_scale_Pa is None or f.flow_scale_m3_s is None:
        raise ScenarioError(
            "pressure_scale_Pa", "a polynomial curve needs pressure_scale_Pa and flow_scale_m3_s"
        )
    return FanCurve.polynomial(
        f.coefficients, f.pressure_scale_Pa, f.flow_scale_m3_s, f.x_max, f.source
    )


def valve_law(v) -> tuple:
    """The ``valve`` argument of :func:`middeck.core.air_system.make_params` (SI) of
    ``thrusters.air_system.valve`` settings."""
    import math

    if v.kind == "wedge":
        closed = (v.closed_cm if v.closed_cm is not None else v.travel_cm) * 0.01
        return ("wedge", closed, v.exponent, v.gap_ratio, v.travel_m)
    if v.kind == "flap":
        tmin, tmax = math.radians(v.min_angle_deg), math.radians(v.max_angle_deg)
        return (
            "flap",
            v.intake_height_m,
            v.flap_length_m,
            tmin,
            tmax - tmin,
            v.radians_per_cm * 100.0,
        )
    return ("table", np.asarray(v.valve_position_cm) * 0.01, v.open_fraction)


# --------------------------------------------------------------------------- geometry
@builder("thrusters", "freeflyer", memo=False)
def thruster_geometry(s: Scenario):
    """Positions (M, 3) [m], directions (M, 3), names and the (6, M) wrench map about the CM."""
    from ..core.allocation import wrench_matrix

    units = s.thrusters.units
    pos = np.array([u.position_D_cm for u in units], dtype=float) * const.CM
    dirs = np.array([u.direction_D for u in units], dtype=float)
    b = wrench_matrix(pos, dirs, s.freeflyer.cm_offset_D_m)
    return pos, dirs, [u.name for u in units], b


# --------------------------------------------------------------------------- air system
@builder("thrusters")
def air_system_params(s: Scenario):
    """The fan-plenum-nozzle model of a scenario as a frozen parameter bundle (SI).

    Returns an :class:`middeck.core.air_system.AirSystemParams` for the numpy functions of
    :mod:`middeck.core.air_system` and its compiled kernels. Nozzles are ordered A1, B1, A2, B2,
    ...; a single nozzle's B has no area. With ``thrusters.plenum_imbalance`` each nozzle's Cd is
    scaled by ``sqrt(reading / mean)`` of ``plenum_readings_g`` (Table D.7). The uncertainty
    factors of ``[thrusters.air_system]`` (``internal_k_factor``, ``leak_area_factor``,
    ``nozzle_cd_factor``) multiply the modules' values.
    """
    from ..core import air_system as air

    th = s.thrusters
    a = th.air_system
    if a is None:
        raise ScenarioError("thrusters.air_system", "this scenario describes no air system")
    names = [u.name for u in th.units]
    m_units = len(names)
    cd = np.zeros(2 * m_units)
    area = np.zeros(2 * m_units)
    cluster = np.zeros(2 * m_units, dtype=np.int64)
    cluster_module, duct = [], []
    for mi, mod in enumerate(a.modules):
        mine = names if mod.units is None else list(mod.units)
        groups = [(c.units, c.duct_k_Pa_s2_m6) for c in mod.clusters] or [(mine, 0.0)]
        where = {}
        for units, k in groups:
            for n in units:
                where[n] = len(duct)
            cluster_module.append(mi)
            duct.append(k)
        for j, n in enumerate(mine):
            i = names.index(n)
            single = th.units[i].kind == "single"
            cd[2 * i : 2 * i + 2] = mod.nozzle_cd[j if len(mod.nozzle_cd) > 1 else 0]
            full = mod.open_area_m2[j if len(mod.open_area_m2) > 1 else 0]
            area[2 * i : 2 * i + 2] = (full, 0.0 if single else full)
            cluster[2 * i : 2 * i + 2] = where[n]
    if th.plenum_imbalance:
        cd = cd * air.cd_factors_from_readings(th.plenum_readings_g)
    cd = cd * a.nozzle_cd_factor
    f = a.fan
    motor = None
    if f.motor is not None:
        motor = (f.motor.stall_torque_N_m, f.motor.no_load_speed_rpm, f.motor.governed)
    speed = f.speed_rpm if f.speed_rpm is not None else f.reference_speed_rpm
    return air.make_params(
        fan_curve(f),
        nozzle_cd=cd,
        nozzle_area=area,
        nozzle_cluster=cluster,
        cluster_module=np.array(cluster_module, dtype=np.int64),
        cluster_duct_k=np.array(duct, dtype=float),
        n_parallel=f.count if f.arrangement == "parallel" else 1,
        n_series=f.count if f.arrangement == "series" else 1,
        speed_ratio=speed / f.reference_speed_rpm,
        reference_speed_rpm=f.reference_speed_rpm,
        reference_density=f.reference_density_kg_m3,
        size_ratio=f.diameter_scale,
        fan_efficiency=f.efficiency,
        motor_efficiency=f.motor.efficiency if f.motor is not None else 1.0,
        motor=motor,
        internal_k=np.array([m.internal_k_Pa_s2_m6 for m in a.modules]) * a.internal_k_factor,
        internal_linear=np.array([m.internal_linear_Pa_s_m3 for m in a.modules]),
        leak_area=np.array([m.leak_area_m2 for m in a.modules]) * a.leak_area_factor,
        jet_contraction=a.jet_contraction,
        thrust_factor=a.thrust_factor,
        valve=valve_law(a.valve),
        single=np.array([u.kind == "single" for u in th.units]),
    )


@builder("thrusters", memo=False)
def failed_valve_positions(s: Scenario) -> np.ndarray:
    """(M,) [m] where each failed thruster's valve is stuck (NaN for a working one).

    ``thrusters.air_system.failed_valve``: ``neutral`` is the thruster's neutral (a T-nozzle's
    middle, a single nozzle shut at the full travel), ``open`` valve position 0 and ``closed``
    the full travel. The table model keeps a failed valve at its neutral.
    """
    th = s.thrusters
    travel = th.force_curve.travel_m
    where = th.air_system.failed_valve if th.air_system is not None else "neutral"
    failed = set(th.failed)
    out = np.full(len(th.units), np.nan)
    for i, u in enumerate(th.units):
        if u.name in failed:
            if where == "open":
                out[i] = 0.0
            elif where == "closed" or u.kind == "single":
                out[i] = travel
            else:
                out[i] = 0.5 * travel
    return out


def inert_air_system(m: int):
    """An air system of the kernels' types that the table model carries and never uses."""
    from ..core import air_system as air

    return air.make_params(
        air.FanCurve.backward_curved(1.0, 1.0),
        nozzle_cd=np.ones(2 * m),
        nozzle_area=np.zeros(2 * m),
        single=np.zeros(m, dtype=bool),
    )


@builder("thrusters", "cabin.density")
def plenum_limits(s: Scenario) -> dict:
    """What the coupled air system allows at the cabin density (plenum model), memoised
    (:func:`middeck.quantities.authority.plenum_limits`; its arrays are read-only)."""
    single = np.array([u.kind == "single" for u in s.thrusters.units])
    lim = auth.plenum_limits(
        air_system_params(s), s.cabin.density, failed_valve_positions(s), single
    )
    return lim


def _table_bounds(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    curve = force_curve(s.thrusters.force_curve)
    scale = density_ratio(s)
    failed = set(s.thrusters.failed)
    lo, hi = [], []
    for u in s.thrusters.units:
        top = (curve.single_full_on if u.kind == "single" else curve.full_on) * scale
        top = 0.0 if u.name in failed else top * u.force_scale
        hi.append(top)
        lo.append(0.0 if u.kind == "single" else -top)
    return np.array(lo), np.array(hi)


@builder(*THRUSTER_READS)
def thruster_set(s: Scenario) -> ThrusterSet:
    """What the thrusters can do at the cabin density: their map and force box (the table
    model's, or the plenum model's guaranteed box) and, with the plenum model, the air system."""
    _, _, names, b = thruster_geometry(s)
    failed = set(s.thrusters.failed)
    alloc = b.copy()
    for i, n in enumerate(names):
        if n in failed:
            alloc[:, i] = 0.0
    single = np.array([u.kind == "single" for u in s.thrusters.units])
    plenum = s.thrusters.model == "plenum"
    if plenum:
        lim = plenum_limits(s)
        lo, hi, p, fixed = lim["lo"].copy(), lim["hi"].copy(), lim["params"], lim["fixed"]
    else:
        lo, hi = _table_bounds(s)
        p, fixed = None, np.full(len(names), np.nan)
    return ThrusterSet(
        names=tuple(names),
        wrench_D=b,
        alloc_D=alloc,
        lo=lo,
        hi=hi,
        single=single,
        plenum=plenum,
        air=p,
        rho=s.cabin.density,
        fixed=fixed,
    )


def thruster_bounds(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (M,) [N]: the force range of every thruster at the cabin density.

    Table model: a T-nozzle ranges over +-(full-on net force), a single nozzle over [0, fully
    open force], both times its ``force_scale``; a failed thruster over [0, 0]. Plenum model: the
    box every thruster can give whatever the other valves do, with every working valve where its
    thruster is most open (:func:`middeck.core.air_system.guaranteed_bounds`; any force vector
    in it can be met by all valves at once).
    """
    ts = thruster_set(s)
    return ts.lo.copy(), ts.hi.copy()


def allocation_map(s: Scenario) -> np.ndarray:
    """The wrench map the allocator uses: failed thrusters' columns are zero."""
    return thruster_set(s).alloc_D.copy()


@builder(*THRUSTER_READS)
def _axis_authority(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    return auth.axis_authority(thruster_set(s))


def axis_authority(s: Scenario) -> np.ndarray:
    """(6,) largest pure force [N] along x, y, z and torque [N m] about x, y, z, in D.

    Available both ways along each axis (the smaller of + and -). A linear programme per axis
    and sign (:func:`middeck.quantities.authority.axis_authority`); memoised.
    """
    return _axis_authority(s)[0].copy()


def authority_attained(s: Scenario) -> np.ndarray:
    """(6,) bool: the plenum model's :func:`axis_authority` along each axis, both signs, came with
    valve positions checked to give it (:func:`middeck.core.air_system.coupled_authority`).
    False: the value is the guaranteed box's, which holds, but no valve set for it was found.
    Always True with the table model (a linear programme over fixed bounds)."""
    return _axis_authority(s)[1].copy()


def authority_along(s: Scenario, directions) -> np.ndarray:
    """(K,) largest wrench ``s`` along each direction d (K, 6) (force in D, torque about the CM);
    :func:`middeck.quantities.authority.authority_along`."""
    return auth.authority_along(thruster_set(s), directions)


@builder(*THRUSTER_READS, "wheels.units")
def _wheel_authority_along(s: Scenario) -> np.ndarray:
    axes = np.array([u.axis_D for u in s.wheels.units], dtype=float)
    return auth.pure_torque_along(thruster_set(s), axes)


def wheel_authority_along(s: Scenario) -> np.ndarray:
    """(W,) [N m] the thrusters' pure-torque authority along each wheel axis, both ways (the
    smaller of +a_i and -a_i; :func:`~middeck.core.wheels.pure_torque_authority`); zeros with
    the thrusters off. Memoised by the thruster, cabin, free-flyer and wheel settings."""
    units = s.wheels.units
    if not (len(units) and s.thrusters.enabled):
        return np.zeros(len(units))
    return _wheel_authority_along(s).copy()


@builder(*THRUSTER_READS, "control.drive", "control.servo_gain_v_per_m", memo=False)
def deadband_wrench(s: Scenario) -> np.ndarray:
    """(6,) [N, N m] the largest wrench error, per D axis, of valves stopped by the servo's dead
    band (:func:`middeck.core.thruster.deadband_wrench_bound`), at the cabin density.

    Each valve stops within ``thrusters.motor.deadband_v / control.servo_gain_v_per_m`` of its
    target; the thrust slopes are those of the force table (per thruster, its largest over the
    travel) or, with the plenum model, the coupled Jacobian of every thrust on every valve at
    :data:`~middeck.quantities.budgets.DEADBAND_SAMPLES` valve states. Zero without thrusters,
    a dead band or the valve servo (the thesis's voltage drive has no position loop to stop
    within).
    """
    from ..core.thruster import deadband_wrench_bound

    th = s.thrusters
    if not th.enabled or th.motor.deadband_v == 0.0 or s.control.drive != "valve_servo":
        return np.zeros(6)
    m = len(th.units)
    err = np.full(m, th.motor.deadband_v / s.control.servo_gain_v_per_m)
    failed = np.array([u.name in set(th.failed) for u in th.units])
    err[failed] = 0.0  # a failed valve does not move
    if th.model == "plenum":
        jac = budgets.plenum_jacobians(air_system_params(s), s.cabin.density)
    else:
        jac = budgets.table_jacobians(
            force_curve(th.force_curve),
            [u.kind == "single" for u in th.units],
            [u.force_scale for u in th.units],
            density_ratio(s),
        )
    return deadband_wrench_bound(allocation_map(s), jac, err)


# --------------------------------------------------------------------------- the kernels' bundle
@builder("thrusters", "freeflyer", "cabin", "simulation.dt_s", memo=False)
def actuator_params(s: Scenario) -> ActuatorParams:
    """The thrusters' kernel bundle of a scenario (the table's PCHIPs and their inverses, the
    valve motors, the noise, the failures, the bounds and, with the plenum model, the air
    system)."""
    from ..core.thruster import (
        gauss_markov_coefficients,
        lag_weights,
        pchip_arrays,
        plenum_gains,
        ppoly_lookup,
    )

    th = s.thrusters
    dt = s.simulation.dt_s
    pos, dirs, names, b = thruster_geometry(s)
    m_thr = len(names)
    curve = force_curve(th.force_curve)
    breaks, coef = pchip_arrays(curve.pchip)
    inv_breaks, inv_coef = pchip_arrays(curve.inverse())
    single = np.array([u.kind == "single" for u in th.units])
    if single.any():
        inv1_breaks, inv1_coef = pchip_arrays(curve.inverse_single())
    else:
        inv1_breaks, inv1_coef = inv_breaks, inv_coef
    failed = np.array([n in set(th.failed) for n in names])
    gains = plenum_gains(th.plenum_readings_g) if th.plenum_imbalance else np.ones(2 * m_thr)
    size = np.array([u.force_scale for u in th.units])
    f_lo, f_hi = thruster_bounds(s)
    neutral = np.where(single, curve.travel, 0.5 * curve.travel)
    plenum = th.model == "plenum"
    if plenum:
        air = air_system_params(s)
        stuck = failed_valve_positions(s)
        neutral = np.where(np.isnan(stuck), neutral, stuck)  # a failed valve stays where it stuck
    else:
        air = inert_air_system(m_thr)
    phi, sig = gauss_markov_coefficients(dt, 1.0 / (2.0 * np.pi * th.noise.frequency_hz))
    return ActuatorParams(
        positions_D=pos,
        directions_D=dirs,
        wrench=np.ascontiguousarray(b),
        breaks=breaks,
        coef=coef,
        inv_breaks=inv_breaks,
        inv_coef=inv_coef,
        inv1_breaks=inv1_breaks,
        inv1_coef=inv1_coef,
        single=single,
        travel=curve.travel,
        neutral=neutral,
        calibration=np.array([u.calibration_cm for u in th.units]) * const.CM,
        size=size,
        gain_a=np.ascontiguousarray(gains[0::2] * size),
        gain_b=np.ascontiguousarray(np.where(single, 0.0, gains[1::2] * size)),
        scale=density_ratio(s),
        k_m=th.motor.k_m_rad_s_per_v,
        gear=th.motor.gear_cm_per_rad * const.CM,
        v_sat=th.motor.voltage_limit_v,
        v_deadband=th.motor.deadband_v,
        lag_weights=lag_weights(dt, th.lag_time_constant_s),
        noise_on=th.noise.enabled and th.enabled,
        noise_fraction=th.noise.fraction,
        gm_phi=phi,
        gm_sigma=sig,
        jitter=th.noise.jitter_n,
        failed=failed,
        f_min=f_lo,
        f_max=f_hi,
        enabled=th.enabled,
        lookup=ppoly_lookup(breaks),
        inv_lookup=ppoly_lookup(inv_breaks),
        inv1_lookup=ppoly_lookup(inv1_breaks),
        plenum=plenum,
        rho=s.cabin.density,
        air=air,
    )

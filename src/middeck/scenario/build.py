"""Translate a validated :class:`~middeck.scenario.schema.Scenario` into engine parameters (SI)."""

from __future__ import annotations

import math

import numpy as np

from ..core import constants as const
from ..core import orbit as orb
from ..core.airjets import intercept_table, momentum_flux
from ..core.host import dcm_BO_euler, dcm_BO_lvlh
from ..core.sources import NAMES as SOURCES
from ..engine.flyer import NO_JET_TABLE, FlyerParams
from ..engine.host import AtmosphereConfig, HostConfig
from .schema import Scenario


def mean_motion(s: Scenario) -> float:
    """[rad/s] the scenario's mean motion: the override if given, else sqrt(mu / r^3)."""
    if s.orbit.mean_motion_rad_s is not None:
        return float(s.orbit.mean_motion_rad_s)
    r = orb.orbit_radius(s.orbit.altitude_km * 1e3, s.orbit.earth_radius_km * 1e3)
    return float(orb.mean_motion(r))


def dcm_BO0(s: Scenario) -> np.ndarray:
    """``dcm_BO`` at t = 0 for the scenario's attitude mode."""
    att = s.host.attitude
    if att.mode == "lvlh":
        return dcm_BO_lvlh(att.forward_surface, att.earth_surface)
    return dcm_BO_euler(np.radians(att.euler321_deg))


def host_config(s: Scenario) -> HostConfig:
    """The host propagation settings of a scenario."""
    d = s.disturbances
    a = d.atmosphere
    surfaces = s.host.surfaces
    return HostConfig(
        altitude_m=s.orbit.altitude_km * 1e3,
        mean_motion=mean_motion(s),
        earth_radius=s.orbit.earth_radius_km * 1e3,
        beta=math.radians(s.orbit.beta_deg),
        noon_time=s.orbit.noon_time_s,
        phase_of_year=s.orbit.phase_of_year_rad,
        inclination=math.radians(s.orbit.inclination_deg),
        arg_latitude0=math.radians(s.orbit.argument_of_latitude_deg),
        corotating_atmosphere=d.drag.corotating_atmosphere,
        atmosphere=AtmosphereConfig(
            model=a.model,
            diurnal=a.diurnal,
            diurnal_applies_to=a.diurnal_applies_to,
            diurnal_factors=tuple(a.diurnal_factors),
            reference_density=a.reference_density_kg_m3,
            epoch=a.epoch,
            f107=a.f107_sfu,
            f107a=a.f107a_sfu,
            ap=a.ap,
            sample_s=a.nrlmsis_sample_s,
        ),
        attitude_mode=s.host.attitude.mode,
        dcm_BO0=dcm_BO0(s),
        rotation=s.host.rotation,
        mass=s.host.mass_kg,
        inertia_B=s.host.inertia_matrix,
        r_cp_B=s.host.point_m("cp") - s.host.point_m("cm"),
        normals_B=np.array([f.normal_B for f in surfaces], dtype=float),
        areas=np.array([f.area_m2 for f in surfaces], dtype=float),
        drag_cd=np.array([f.drag_cd for f in surfaces], dtype=float),
        solar_k=np.array([f.solar_k for f in surfaces], dtype=float),
        specular=np.array([f.specular for f in surfaces], dtype=float),
        diffuse=np.array([f.diffuse for f in surfaces], dtype=float),
        srp_model=d.srp.model,
        drag_on=d.drag.enabled,
        srp_on=d.srp.enabled,
        gg_on=d.gravity_gradient.enabled,
        solar_constant=const.SOLAR_CONSTANT_THESIS,
    )


def enabled_sources(s: Scenario) -> np.ndarray:
    """(N_SOURCES,) float 0/1 per source, in registry order (:mod:`middeck.core.sources`).

    A source is on when its ``disturbances.<name>.enabled`` is true and no enabled source
    supersedes it (:func:`air_field_supersedes`).
    """
    d = s.disturbances
    off = air_field_supersedes(s)
    return np.array([float(getattr(d, name).enabled and name not in off) for name in SOURCES])


def flyer_params(s: Scenario, duration_s: float | None = None) -> FlyerParams:
    """The free-flyer and cabin parameters of a scenario.

    ``duration_s`` [s] is the run's length, for the block of an air field a run loads (default:
    see :func:`air_field_params`). Jets of a source that is off (or superseded) are left out.
    """
    ff = s.freeflyer
    jets_cfg = s.disturbances.air_jets
    jets_on = jets_cfg.enabled and "air_jets" not in air_field_supersedes(s)
    active = jets_cfg.active_jets() if jets_on else []
    rho = s.cabin.density
    diam = np.array([j.diameter_m for j in active], dtype=float)
    speed = np.array([j.exit_speed_m_s for j in active], dtype=float)
    a = jets_cfg.turbulence_factor
    inertia = ff.inertia_matrix
    fast = jets_cfg.model == "momentum" and jets_cfg.accuracy == "fast" and len(active) > 0
    return FlyerParams(
        mass=ff.mass_kg,
        inertia=inertia,
        inv_inertia=np.linalg.inv(inertia),
        r_home_B=s.host.point_m("home") - s.host.point_m("cm"),
        cm_offset_D=np.asarray(ff.cm_offset_D_m, dtype=float),
        radius=ff.radius_m,
        air_density=rho,
        drag_cd_area=ff.drag_cd * ff.cabin_drag_area,
        v_air_C=np.asarray(s.cabin.ventilation_C_m_s, dtype=float),
        jet_origin=np.array([j.position_m for j in active], dtype=float).reshape(-1, 3),
        jet_axis=np.array([j.direction_C for j in active], dtype=float).reshape(-1, 3),
        jet_flux=np.asarray(momentum_flux(rho, diam, speed), dtype=float).reshape(-1),
        jet_core=a * diam,
        jet_a=np.full(diam.shape, a),
        jet_model=0 if jets_cfg.model == "momentum" else 1,
        jet_stepped=jets_cfg.weight == "stepped",
        enabled=enabled_sources(s),
        box_min=np.asarray(s.cabin.box_min_C_m, dtype=float),
        box_max=np.asarray(s.cabin.box_max_C_m, dtype=float),
        air_field=air_field_params(s, duration_s),
        jet_update=0 if s.simulation.jet_update == "stage" else 1,
        jet_fast=fast,
        jet_table=intercept_table().ravel() if fast else NO_JET_TABLE,
    )


def jet_names(s: Scenario) -> list[str]:
    """Names of the jets that act in this scenario."""
    j = s.disturbances.air_jets
    on = j.enabled and "air_jets" not in air_field_supersedes(s)
    return [x.name for x in j.active_jets()] if on else []


# --------------------------------------------------------------------------- closed loop
def thruster_geometry(s: Scenario):
    """Positions (M, 3) [m], directions (M, 3), names and the (6, M) wrench map about the CM."""
    from ..core.allocation import wrench_matrix

    units = s.thrusters.units
    pos = np.array([u.position_D_cm for u in units], dtype=float) * const.CM
    dirs = np.array([u.direction_D for u in units], dtype=float)
    b = wrench_matrix(pos, dirs, s.freeflyer.cm_offset_D_m)
    return pos, dirs, [u.name for u in units], b


def thruster_bounds(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (M,) [N]: the force range of every thruster at the cabin density.

    Table model: a T-nozzle ranges over +-(full-on net force), a single nozzle over [0, fully
    open force], both times its ``force_scale``; a failed thruster over [0, 0]. Plenum model: the
    box every thruster can give whatever the other valves do, with every working valve where its
    thruster is most open (:func:`middeck.core.air_system.guaranteed_bounds`; any force vector
    in it can be met by all valves at once).
    """
    if s.thrusters.model == "plenum":
        lim = plenum_limits(s)
        return lim["lo"].copy(), lim["hi"].copy()
    curve = s.thrusters.force_curve.curve()
    scale = s.cabin.density / s.cabin.reference_density_kg_m3
    failed = set(s.thrusters.failed)
    lo, hi = [], []
    for u in s.thrusters.units:
        top = (curve.single_full_on if u.kind == "single" else curve.full_on) * scale
        top = 0.0 if u.name in failed else top * u.force_scale
        hi.append(top)
        lo.append(0.0 if u.kind == "single" else -top)
    return np.array(lo), np.array(hi)


def allocation_map(s: Scenario) -> np.ndarray:
    """The wrench map the allocator uses: failed thrusters' columns are zero."""
    _, _, names, b = thruster_geometry(s)
    failed = set(s.thrusters.failed)
    b = b.copy()
    for i, n in enumerate(names):
        if n in failed:
            b[:, i] = 0.0
    return b


_AUTHORITY_CACHE: dict[str, tuple[np.ndarray, np.ndarray]] = {}
"""Per thruster, cabin and free-flyer settings: the (6,) axis authority, its (6,) attained flags."""


def _axis_authority_entry(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(authority, attained) of :func:`axis_authority` and :func:`authority_attained`, cached."""
    import json

    from ..core.allocation import authority

    d = s.to_dict()
    key = json.dumps([d["thrusters"], d["cabin"], d["freeflyer"]], sort_keys=True)
    if key not in _AUTHORITY_CACHE:
        if len(_AUTHORITY_CACHE) > 256:
            _AUTHORITY_CACHE.clear()
        if s.thrusters.model == "plenum":
            both, ok = _plenum_authority(s, np.vstack([np.eye(6), -np.eye(6)]))
            entry = (np.minimum(both[:6], both[6:]), ok[:6] & ok[6:])
        else:
            lo, hi = thruster_bounds(s)
            entry = (authority(allocation_map(s), hi, lo), np.ones(6, dtype=bool))
        _AUTHORITY_CACHE[key] = entry
    return _AUTHORITY_CACHE[key]


def axis_authority(s: Scenario) -> np.ndarray:
    """(6,) largest pure force [N] along x, y, z and torque [N m] about x, y, z, in D.

    Available both ways along each axis (the smaller of + and -). A linear programme per axis
    and sign; cached by the thruster, cabin and free-flyer settings.
    """
    return _axis_authority_entry(s)[0].copy()


def authority_attained(s: Scenario) -> np.ndarray:
    """(6,) bool: the plenum model's :func:`axis_authority` along each axis, both signs, came with
    valve positions checked to give it (:func:`middeck.core.air_system.coupled_authority`).
    False: the value is the guaranteed box's, which holds, but no valve set for it was found.
    Always True with the table model (a linear programme over fixed bounds)."""
    return _axis_authority_entry(s)[1].copy()


def _plenum_authority(s: Scenario, d) -> tuple[np.ndarray, np.ndarray]:
    """(K,) coupled authority and (K,) attained flags along directions d (K, 6), plenum model."""
    from ..core.air_system import coupled_authority

    _, _, _, b_full = thruster_geometry(s)
    lim = plenum_limits(s)
    out, _, ok = coupled_authority(lim["params"], lim["rho"], b_full, d, lim["fixed"])
    return out, ok


def authority_along(s: Scenario, directions) -> np.ndarray:
    """(K,) largest wrench ``s`` along each direction d (K, 6) (force in D, torque about the CM).

    Table model: the linear programme over the thrusters' bounds. Plenum model: the nonlinear
    programme over the valve box with the coupled forces
    (:func:`middeck.core.air_system.coupled_authority`; attained by actual valve positions).
    """
    from ..core.allocation import authority_along as lp_along

    d = np.atleast_2d(np.asarray(directions, dtype=float))
    if s.thrusters.model == "plenum":
        return _plenum_authority(s, d)[0]
    lo, hi = thruster_bounds(s)
    b = allocation_map(s)
    return np.array([lp_along(b, hi, lo, row)[0] for row in d])


def servo_bandwidth(s: Scenario) -> float:
    """[rad/s] bandwidth of the valve servo's position loop: K_v G k_m."""
    m = s.thrusters.motor
    return s.control.servo_gain_v_per_m * m.gear_cm_per_rad * const.CM * m.k_m_rad_s_per_v


def channel_plants(s: Scenario) -> list:
    """The six linearised channel plants (python-control), force or torque command to output."""
    from ..core.control import axis_plant, thesis_plant

    c = s.control
    ts = 1.0 / c.rate_hz
    inertia = np.diag(s.freeflyer.inertia_matrix)
    lag = s.thrusters.lag_time_constant_s
    js = [s.freeflyer.mass_kg] * 3 + list(inertia)
    if c.drive == "thesis_voltage":
        fit = s.thrusters.force_curve.curve().fit()
        m = s.thrusters.motor
        valve_gain = m.gear_cm_per_rad * const.CM * m.k_m_rad_s_per_v
        return [
            thesis_plant(
                j, c.thesis.gain, c.thesis.a1, c.thesis.a0, valve_gain, -fit["slope_N_per_m"], lag
            )
            for j in js
        ]
    return [
        axis_plant(j, lag, servo_bandwidth(s), delay_s=0.5 * ts + s.sensor.latency_s) for j in js
    ]


def pid_gains(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kp, ki, kd), each (6,), for the channels x, y, z, rx, ry, rz."""
    from ..core.control import NoUltimatePoint, pole_placement, ultimate_point, ziegler_nichols
    from .loader import ScenarioError

    c = s.control
    t = c.tuning
    if t.method == "manual":
        kp = np.array([*c.position.kp, *c.attitude.kp])
        ki = np.array([*c.position.ki, *c.attitude.ki])
        kd = np.array([*c.position.kd, *c.attitude.kd])
        return kp, ki, kd
    if t.method == "pole_placement":
        js = np.array([s.freeflyer.mass_kg] * 3 + list(np.diag(s.freeflyer.inertia_matrix)))
        if c.drive == "thesis_voltage":
            # the thesis loop behaves at low frequency as c / (a0 s^2), c = K G k_m |slope| / J
            th = c.thesis
            m = s.thrusters.motor
            slope = abs(s.thrusters.force_curve.curve().fit()["slope_N_per_m"])
            rate = th.gain * m.gear_cm_per_rad * const.CM * m.k_m_rad_s_per_v * slope
            gains = [
                pole_placement(th.a0 * j / rate, th.bandwidth_rad_s, th.damping) for j in js[:3]
            ]
            gains += [
                pole_placement(th.a0 * j / rate, th.attitude_bandwidth_rad_s, th.damping)
                for j in js[3:]
            ]
        else:
            gains = [pole_placement(j, t.position_bandwidth_rad_s, t.damping) for j in js[:3]]
            gains += [pole_placement(j, t.attitude_bandwidth_rad_s, t.damping) for j in js[3:]]
    else:
        rule = t.method[3:]
        gains = []
        for axis, plant in zip(("x", "y", "z", "rx", "ry", "rz"), channel_plants(s), strict=True):
            try:
                ku, tu = ultimate_point(plant)
            except NoUltimatePoint as exc:
                raise ScenarioError(
                    "control.tuning.method",
                    f"Ziegler-Nichols cannot tune channel {axis}: {exc}; use "
                    "'pole_placement' or 'manual'",
                ) from None
            gains.append(ziegler_nichols(ku, tu, rule))
    return (
        np.array([g.kp for g in gains]),
        np.array([g.ki for g in gains]),
        np.array([g.kd for g in gains]),
    )


def thesis_filter(s: Scenario):
    """Zero-order-hold discretisation of T(s) = K s / (s^2 + a1 s + a0) at the controller period."""
    from scipy.signal import cont2discrete, tf2ss

    th = s.control.thesis
    a, b, c, d = tf2ss([th.gain, 0.0], [1.0, th.a1, th.a0])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), 1.0 / s.control.rate_hz, method="zoh")
    return (
        np.ascontiguousarray(ad),
        np.ascontiguousarray(bd[:, 0]),
        np.ascontiguousarray(cd[0]),
        float(dd[0, 0]),
    )


def loop_params(s: Scenario, step: dict | None = None):
    """Actuator and control parameters of a scenario; ``step`` adds a reference step at t = 0.

    Parameters
    ----------
    step : optional ``{"x": 0.5}``-style step of the position reference [m], applied at t = 0.
    """
    from ..core.allocation import lift_vector, residual_weights
    from ..core.thruster import (
        gauss_markov_coefficients,
        lag_weights,
        pchip_arrays,
        plenum_gains,
        ppoly_lookup,
    )
    from ..engine.closed_loop import ALLOCATORS, DRIVES, ActuatorParams, ControlParams

    th = s.thrusters
    dt = s.simulation.dt_s
    pos, dirs, names, b = thruster_geometry(s)
    m_thr = len(names)
    curve = th.force_curve.curve()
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
        air = _inert_air_system(m_thr)
    phi, sig = gauss_markov_coefficients(dt, 1.0 / (2.0 * np.pi * th.noise.frequency_hz))
    act = ActuatorParams(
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
        scale=s.cabin.density / s.cabin.reference_density_kg_m3,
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
    c = s.control
    ratio = round(1.0 / (c.rate_hz * dt))
    b_alloc = np.ascontiguousarray(allocation_map(s))
    kp, ki, kd = pid_gains(s)
    ta, tb, tc, td = thesis_filter(s)
    waypoints = [(w.time_s, w.position_C_m) for w in c.waypoints]
    if step:
        target = np.zeros(3)
        for axis, value in step.items():
            target["xyz".index(axis)] = value
        waypoints = [(0.0, tuple(target))] + waypoints
    wp_step = np.array(
        [int(np.ceil(round(t / dt, 9) / ratio)) * ratio for t, _ in waypoints], dtype=np.int64
    ).reshape(-1)
    wp_target = np.array([p for _, p in waypoints], dtype=float).reshape(-1, 3)
    sensor_ratio = 1 if s.sensor.rate_hz is None else round(1.0 / (s.sensor.rate_hz * dt))
    ctl = ControlParams(
        enabled=c.enabled and th.enabled,
        ratio=ratio,
        ts=ratio * dt,
        kp=kp,
        ki=ki,
        kd=kd,
        tf=np.full(6, c.derivative_filter_s),
        tt=np.full(6, c.anti_windup_s),
        allocator=ALLOCATORS.index(s.allocation.method),
        pinv=np.ascontiguousarray(np.linalg.pinv(b_alloc)),
        alloc_wrench=b_alloc,
        lift=np.ascontiguousarray(lift_vector(b_alloc, f_hi, f_lo)[0]),
        alloc_weights=residual_weights(b_alloc, s.allocation.torque_priority),
        drive=DRIVES.index(c.drive),
        servo_gain=c.servo_gain_v_per_m,
        thesis_a=ta,
        thesis_b=tb,
        thesis_c=tc,
        thesis_d=td,
        wp_step=wp_step,
        wp_target=wp_target,
        shaped=c.reference == "profile",
        accel_fraction=c.accel_fraction,
        authority_F=np.ascontiguousarray(axis_authority(s)[:3]),
        v_max=c.max_speed_m_s,
        settle_band=c.settle_band_m,
        sensor_ratio=sensor_ratio,
        latency_steps=round(s.sensor.latency_s / dt),
        pos_noise=s.sensor.position_noise_m,
        att_noise=s.sensor.attitude_noise_rad,
        wheels=loop_wheel_params(s),
    )
    return act, ctl, names


def _inert_air_system(m: int):
    """An air system of the kernels' types that the table model carries and never uses."""
    from ..core import air_system as air

    return air.make_params(
        air.FanCurve.backward_curved(1.0, 1.0),
        nozzle_cd=np.ones(2 * m),
        nozzle_area=np.zeros(2 * m),
        single=np.zeros(m, dtype=bool),
    )


# --------------------------------------------------------------------------- reaction wheels
def wheel_profile(s: Scenario):
    """The experiment's :class:`~middeck.core.wheels.TorqueProfile` (wheels by index)."""
    from ..core.wheels import ProfileComponent, TorqueProfile, TorqueTable

    w = s.wheels
    names = [u.name for u in w.units]
    terms = tuple(
        ProfileComponent(
            kind=t.kind,
            wheel=names.index(t.wheel),
            amplitude=t.amplitude_Nm,
            start=t.start_s,
            stop=math.inf if t.stop_s is None else t.stop_s,
            frequency=t.frequency_hz,
            end_frequency=t.end_frequency_hz,
            phase=math.radians(t.phase_deg),
        )
        for t in w.experiment.terms
    )
    table = None
    tb = w.experiment.table
    if tb is not None:
        torque = np.zeros((len(tb.time_s), len(names)))
        for col, name in enumerate(tb.columns):
            torque[:, names.index(name)] = [row[col] for row in tb.torque_Nm]
        table = TorqueTable(np.asarray(tb.time_s, dtype=float), torque, tb.interpolation == "hold")
    return TorqueProfile(len(names), terms, table)


def wheel_params(s: Scenario):
    """The wheels' kernel bundle :class:`~middeck.core.wheels.WheelParams` of a scenario.

    The dumping torque caps are ``management.max_torque_fraction`` times the thrusters' pure-torque
    authority about each D axis (:func:`axis_authority`; zero with the thrusters off). With no
    wheels the bundle has W = 0 and ``inv_inertia_s`` equals the free-flyer's inverse inertia.
    """
    from ..core.wheels import Management, make_wheel_params

    w = s.wheels
    m = w.management
    if s.thrusters.enabled:
        cap = m.max_torque_fraction * axis_authority(s)[3:]
    else:
        cap = np.zeros(3)
    units = w.units
    return make_wheel_params(
        s.freeflyer.inertia_matrix,
        np.array([u.axis_D for u in units], dtype=float).reshape(-1, 3),
        [u.spin_inertia_kg_m2 for u in units],
        [u.torque_limit_Nm for u in units],
        [u.speed_limit_rad_s for u in units],
        viscous=[u.viscous_friction_Nms for u in units],
        coulomb=[u.coulomb_friction_Nm for u in units],
        smoothing=[u.coulomb_smoothing_rad_s for u in units],
        initial_speed=[u.initial_speed_rad_s for u in units],
        mode=w.mode,
        management=Management(
            form=m.form,
            gain=m.gain_per_s,
            threshold=m.threshold_Nms,
            release=m.release_Nms,
            target_D=tuple(m.target_D_Nms),
            torque_cap=tuple(float(c) for c in cap),
            off_periods=m.off_periods,
        ),
        profile=wheel_profile(s),
        dt=s.simulation.dt_s,
        enabled=w.enabled,
    )


def loop_wheel_params(s: Scenario):
    """The wheels the closed loop flies (``ControlParams.wheels``).

    :func:`wheel_params` when ``wheels.enabled``, else a bundle with no wheels (W = 0, the
    kernel skips every wheel branch). With the controller off (or no thrusters) nothing can
    take the dumped momentum, so the dumping caps are zero: the wheels follow the profile, and
    momentum management asks for nothing.
    """
    from ..core.wheels import make_wheel_params

    if not s.wheels.enabled:
        return make_wheel_params(
            s.freeflyer.inertia_matrix, np.zeros((0, 3)), [], [], [], dt=s.simulation.dt_s,
            enabled=False,
        )  # fmt: skip
    p = wheel_params(s)
    if not (s.control.enabled and s.thrusters.enabled):
        p = p._replace(torque_cap=np.zeros(3))
    return p


def held_wheels(s: Scenario):
    """The wheels of a survey's drift (:func:`~middeck.engine.flyer.drift_kernel`): held at their
    initial speeds by their motors, so that the free-flyer feels only their gyroscopic torque
    ``-omega_DI x h``; None without wheels or when every initial speed is zero (h = 0: nothing to
    feel). A survey has no controller: no profile, no dumping."""
    from ..engine.flyer import WheelStage

    w = s.wheels
    if not w.enabled or not any(u.initial_speed_rad_s for u in w.units):
        return None
    p = wheel_params(s)
    n = p.spin_inertia.size
    return WheelStage(
        p.axes, p.spin_inertia, p.viscous, p.coulomb, p.smoothing, p.inv_inertia_s, np.zeros(n),
        p.initial_speed.copy(), np.zeros((4, n)), True,
    )  # fmt: skip


_ALONG_CACHE: dict[str, np.ndarray] = {}


def wheel_authority_along(s: Scenario) -> np.ndarray:
    """(W,) [N m] the thrusters' pure-torque authority along each wheel axis, both ways (the
    smaller of +a_i and -a_i; :func:`~middeck.core.wheels.pure_torque_authority`); zeros with
    the thrusters off. Cached by the thruster, cabin, free-flyer and wheel settings."""
    import json

    from ..core.wheels import pure_torque_authority

    units = s.wheels.units
    if not (len(units) and s.thrusters.enabled):
        return np.zeros(len(units))
    d = s.to_dict()
    key = json.dumps(
        [d["thrusters"], d["cabin"], d["freeflyer"], [u.axis_D for u in units]], sort_keys=True
    )
    if key not in _ALONG_CACHE:
        if len(_ALONG_CACHE) > 256:
            _ALONG_CACHE.clear()
        lo, hi = thruster_bounds(s)
        axes = np.array([u.axis_D for u in units], dtype=float)
        b = allocation_map(s)
        both = pure_torque_authority(b, hi, lo, np.concatenate([axes, -axes]))
        _ALONG_CACHE[key] = np.minimum(both[: len(units)], both[len(units) :])
    return _ALONG_CACHE[key].copy()


DEADBAND_SAMPLES = 9
"""Valve states at which :func:`deadband_wrench` takes the thrusters' slopes (every valve at the
same position, evenly over the travel, both ends included)."""


def deadband_wrench(s: Scenario) -> np.ndarray:
    """(6,) [N, N m] the largest wrench error, per D axis, of valves stopped by the servo's dead
    band (:func:`middeck.core.thruster.deadband_wrench_bound`), at the cabin density.

    Each valve stops within ``thrusters.motor.deadband_v / control.servo_gain_v_per_m`` of its
    target; the thrust slopes are those of the force table (per thruster, its largest over the
    travel) or, with the plenum model, the coupled Jacobian of every thrust on every valve at
    :data:`DEADBAND_SAMPLES` valve states. Zero without thrusters, a dead band or the valve
    servo (the thesis's voltage drive has no position loop to stop within).
    """
    from ..core.thruster import deadband_wrench_bound

    th = s.thrusters
    if not th.enabled or th.motor.deadband_v == 0.0 or s.control.drive != "valve_servo":
        return np.zeros(6)
    m = len(th.units)
    err = np.full(m, th.motor.deadband_v / s.control.servo_gain_v_per_m)
    failed = np.array([u.name in set(th.failed) for u in th.units])
    err[failed] = 0.0  # a failed valve does not move
    rho = s.cabin.density
    if th.model == "plenum":
        from ..core import air_system as air

        p = air_system_params(s)
        xs = np.linspace(0.0, p.travel, DEADBAND_SAMPLES)
        h = 1e-6 * p.travel
        jac = []
        for xc in xs:
            x0 = np.full(m, min(max(xc, h), p.travel - h))
            cols = []
            for i in range(m):
                up, dn = x0.copy(), x0.copy()
                up[i] += h
                dn[i] -= h
                cols.append(
                    (air.thruster_forces(up, rho, p) - air.thruster_forces(dn, rho, p)) / (2 * h)
                )
            jac.append(np.array(cols).T)
        jac = np.array(jac)
    else:
        curve = th.force_curve.curve()
        x = np.linspace(0.0, curve.travel, 401)
        scale = rho / s.cabin.reference_density_kg_m3
        net = np.abs(np.gradient(curve.net(x), x)).max()
        single = np.abs(np.gradient(curve.nozzle_forces(x)[0], x)).max()
        slope = np.array(
            [(single if u.kind == "single" else net) * u.force_scale * scale for u in th.units]
        )
        jac = np.diag(slope)[None]
    return deadband_wrench_bound(allocation_map(s), jac, err)


def wheel_budget(s: Scenario, peak_torque_D=(0.0, 0.0, 0.0)) -> dict:
    """The wheels' static sizing numbers (issue 17 requirements), SI.

    Parameters
    ----------
    peak_torque_D : (3,) [N m] peak disturbance torque per D axis the thrusters must also hold
        (from a run or a survey; in ``experiment`` mode add the profile's peak torque).

    Returns
    -------
    dict with ``capacity_D`` (3,) [N m s] largest wheel momentum per axis; ``authority_D`` (3,)
    [N m] pure-torque authority per axis; ``cap_D`` (3,) [N m] dumping caps; ``need_D`` (3,)
    [N m] the largest dumping request (proportional: ``K`` times a full wheel, uncapped; impulse:
    the caps); ``deadband_D`` (6,) [N, N m] the wrench the valves' dead band may leave off the
    command (:func:`deadband_wrench`: dumping's pure torque arrives with up to its force part as
    a stray net force, and short of up to its torque part); ``margin_D`` (3,) dumping margins,
    which count the torque the dead band may withhold;
    ``authority_along`` (W,) [N m] pure-torque authority along each wheel axis (both ways);
    ``full_dump_time`` (W,) [s] time to empty each full wheel with the pure torque left along its
    axis; ``full_dump_time_law`` (W,) [s] the same under the capped proportional law down to the
    release level (inf without management or with the impulse form).
    """
    from ..core import wheels as wh

    p = wheel_params(s)
    m = s.wheels.management
    peak = np.abs(np.asarray(peak_torque_D, dtype=float))
    capacity = wh.momentum_capacity(p.axes, p.spin_inertia, p.speed_limit)
    authority = axis_authority(s)[3:] if s.thrusters.enabled else np.zeros(3)
    deadband = deadband_wrench(s)
    if m.form == "proportional":
        need = wh.dumping_torque_need(p.gain, capacity, p.target_D)
    elif m.form == "impulse":
        need = np.where(capacity > 0, p.torque_cap, 0.0)
    else:
        need = np.zeros(3)
    along = wheel_authority_along(s)
    dist_along = np.abs(p.axes) @ peak if p.axes.size else np.zeros(0)  # the worst signs
    h_full = p.spin_inertia * p.speed_limit
    law = np.full(h_full.shape, np.inf)
    if m.form == "proportional" and h_full.size and p.release > 0:
        with np.errstate(divide="ignore", invalid="ignore"):  # the caps' octahedron along a_i
            w = np.where(p.axes != 0.0, np.abs(p.axes) / p.torque_cap, 0.0)
            cap_along = 1.0 / np.sum(w, axis=-1)
        top = np.minimum(cap_along, along - dist_along)
        ok = top > 0
        law[ok] = wh.dump_time_proportional(h_full[ok], p.release, p.gain, top[ok])
    return {
        "capacity_D": capacity,
        "authority_D": authority,
        "cap_D": p.torque_cap.copy(),
        "need_D": need,
        "deadband_D": deadband,
        "margin_D": wh.dumping_margin(authority - deadband[3:], peak, need),
        "authority_along": along,
        "full_dump_time": wh.full_wheel_dump_time(p.spin_inertia, p.speed_limit, along, dist_along),
        "full_dump_time_law": law,
    }


# --------------------------------------------------------------------------- air field (issue 15)
AIR_FIELD_SUPERSEDES = {"replace": ("air_jets", "cabin_drag"), "add": ("cabin_drag",)}
"""Sources an enabled air field switches off, by ``disturbances.air_field.combine``."""


def air_field_supersedes(s: Scenario) -> tuple[str, ...]:
    """Names of the sources the scenario's air field replaces (none when it is off).

    ``replace``: the field is all the cabin air, so the analytic jets and the ventilation drag go;
    ``add``: the field adds to the ventilation (its drag uses both) and the jets stay, so only
    ``cabin_drag`` goes, which would count the ventilation and the free-flyer's own motion twice.
    """
    af = s.disturbances.air_field
    return AIR_FIELD_SUPERSEDES[af.combine] if af.enabled else ()


def check_air_field(s: Scenario) -> None:
    """Check an enabled air field's file from its metadata alone (the velocities stay on disk).

    Raises ScenarioError keyed ``disturbances.air_field.file`` for a missing or malformed file.
    """
    from ..airflow import AirflowError, open_field
    from .loader import ScenarioError

    af = s.disturbances.air_field
    if af.enabled:
        try:
            open_field(af.file).close()
        except AirflowError as exc:
            raise ScenarioError("disturbances.air_field.file", str(exc)) from None


def air_field_params(s: Scenario, duration_s: float | None = None):
    """The :class:`~middeck.core.airfield.AirFieldParams` of a scenario (inert when it is off).

    Reads only the block of the field the run can reach: the time steps of
    ``[time_offset, time_offset + duration]`` (all of them when a loop wraps) and the nodes of the
    cabin box grown by the shell's reach, carried into G by ``disturbances.air_field.frame``.

    Parameters
    ----------
    duration_s : [s] the run's length; default the longer of ``simulation.duration_s`` and
        ``survey.duration_s``.

    Raises
    ------
    ScenarioError
        Keyed ``disturbances.air_field.file``: the file is missing or malformed, the block is not
        finite, or it needs more than ``max_memory_mb``.
    """
    from ..airflow import AirflowError, load_for_run
    from ..core.airfield import grid_air_field, no_air_field, sphere_shell
    from .loader import ScenarioError

    af = s.disturbances.air_field
    rho = s.cabin.density
    if not af.enabled:
        return no_air_field(rho)
    ff = s.freeflyer
    shell_D, cd_area = sphere_shell(
        af.shell_points,
        ff.radius_m,
        ff.drag_cd * ff.cabin_drag_area,
        ff.cm_offset_D_m,
        af.shell_radius_m,
    )
    reach = float(np.linalg.norm(shell_D, axis=-1).max())
    dcm_GC = dcm_BO_euler(np.radians(af.frame.euler321_deg))
    r_GC_C = np.asarray(af.frame.origin_C_m, dtype=float)
    if duration_s is None:
        duration_s = max(s.simulation.duration_s, s.survey.duration_s)
    try:
        f = load_for_run(
            af.file,
            np.asarray(s.cabin.box_min_C_m) - reach,
            np.asarray(s.cabin.box_max_C_m) + reach,
            dcm_GC,
            r_GC_C,
            af.time_offset_s,
            duration_s,
            af.time_mode == "loop",
            int(af.max_memory_mb * 1e6),
        )
    except AirflowError as exc:
        raise ScenarioError("disturbances.air_field.file", str(exc)) from None
    base = s.cabin.ventilation_C_m_s if af.combine == "add" else (0.0, 0.0, 0.0)
    return grid_air_field(
        f.velocity_G,
        f.origin_G,
        f.spacing_G,
        shell_D,
        cd_area,
        rho,
        lo_G=f.lo_G,
        hi_G=f.hi_G,
        dcm_GC=dcm_GC,
        r_GC_C=r_GC_C,
        scale=af.scale,
        v_base_C=base,
        time_offset=af.time_offset_s,
        t_first=f.t_first,
        t_last=f.t_last,
        dt=f.dt,
        t0_loaded=f.t0_loaded,
        loop=af.time_mode == "loop",
        outside=af.outside,
    )


# --------------------------------------------------------------------------- air system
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
    from .loader import ScenarioError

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
        f.fan_curve(),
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
        valve=a.valve.law(),
        single=np.array([u.kind == "single" for u in th.units]),
    )


def failed_valve_positions(s: Scenario) -> np.ndarray:
    """(M,) [m] where each failed thruster's valve is stuck (NaN for a working one).

    ``thrusters.air_system.failed_valve``: ``neutral`` is the thruster's neutral (a T-nozzle's
    middle, a single nozzle shut at the full travel), ``open`` valve position 0 and ``closed``
    the full travel. The table model keeps a failed valve at its neutral.
    """
    th = s.thrusters
    travel = th.force_curve.curve().travel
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


_PLENUM_CACHE: dict[str, dict] = {}


def plenum_limits(s: Scenario) -> dict:
    """What the coupled air system allows at the cabin density (plenum model), cached.

    Keys: ``params`` (:class:`~middeck.core.air_system.AirSystemParams`), ``rho``; ``fixed``
    (M,) stuck valve positions (NaN: working); ``lo``, ``hi`` (M,) [N] the allocation box of
    :func:`middeck.core.air_system.guaranteed_bounds`; ``floor`` its operating point and
    ``floor_x`` its valves; ``stuck`` (M,) [N] the stuck thrusters' forces there; ``neutral``
    the operating point with every valve at neutral (stuck ones stuck); ``cooling`` the least
    cooling flow's operating point (:func:`~middeck.core.air_system.cooling_floor`).
    """
    import json

    from ..core import air_system as air

    d = s.to_dict()
    key = json.dumps([d["thrusters"], d["cabin"]], sort_keys=True)
    if key not in _PLENUM_CACHE:
        if len(_PLENUM_CACHE) > 256:
            _PLENUM_CACHE.clear()
        p = air_system_params(s)
        rho = s.cabin.density
        fixed = failed_valve_positions(s)
        lo, hi, floor, floor_x = air.guaranteed_bounds(p, rho, fixed)
        single = np.array([u.kind == "single" for u in s.thrusters.units])
        neutral_x = np.where(np.isnan(fixed), np.where(single, p.travel, 0.5 * p.travel), fixed)
        _PLENUM_CACHE[key] = {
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
            _PLENUM_CACHE[key][name].setflags(write=False)  # shared: read-only
    return dict(_PLENUM_CACHE[key])


def clear_caches() -> None:
    """Forget the authorities and air-system limits kept per scenario (for timing a cold call)."""
    for cache in (_AUTHORITY_CACHE, _ALONG_CACHE, _PLENUM_CACHE):
        cache.clear()

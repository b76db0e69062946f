"""The controller's builder: six PID channels, their gains, allocation, drive, reference, sensor."""

from __future__ import annotations

import numpy as np

from ..bundles.control import ControlParams
from ..core import constants as const
from ..quantities import tuning
from ..scenario.errors import ScenarioError
from ..scenario.schema import Scenario
from .memo import builder
from .thrusters import actuator_params, allocation_map, axis_authority, force_curve, thruster_bounds
from .wheels import loop_wheel_params

LOOP_READS = (
    "thrusters",
    "allocation",
    "control",
    "sensor",
    "freeflyer",
    "cabin",
    "wheels",
    "simulation.dt_s",
)
"""What the closed loop's bundles read: a sweep over the disturbances or the host shares them."""


def servo_bandwidth(s: Scenario) -> float:
    """[rad/s] bandwidth of the valve servo's position loop: K_v G k_m."""
    m = s.thrusters.motor
    return tuning.servo_bandwidth(
        s.control.servo_gain_v_per_m, m.gear_cm_per_rad * const.CM, m.k_m_rad_s_per_v
    )


def channel_plants(s: Scenario) -> list:
    """The six linearised channel plants (python-control), force or torque command to output."""
    from ..core.control import axis_plant, thesis_plant

    c = s.control
    ts = 1.0 / c.rate_hz
    inertia = np.diag(s.freeflyer.inertia_matrix)
    lag = s.thrusters.lag_time_constant_s
    js = [s.freeflyer.mass_kg] * 3 + list(inertia)
    if c.drive == "thesis_voltage":
        fit = force_curve(s.thrusters.force_curve).fit()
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
    """(kp, ki, kd), each (6,), for the channels x, y, z, rx, ry, rz
    (:mod:`middeck.quantities.tuning`)."""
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
            slope = abs(force_curve(s.thrusters.force_curve).fit()["slope_N_per_m"])
            rate = th.gain * m.gear_cm_per_rad * const.CM * m.k_m_rad_s_per_v * slope
            return tuning.pole_placement_gains(
                th.a0 * js / rate,
                [th.bandwidth_rad_s] * 3 + [th.attitude_bandwidth_rad_s] * 3,
                th.damping,
            )
        return tuning.pole_placement_gains(
            js, [t.position_bandwidth_rad_s] * 3 + [t.attitude_bandwidth_rad_s] * 3, t.damping
        )
    try:
        return tuning.ziegler_nichols_gains(channel_plants(s), t.method[3:])
    except tuning.TuningError as exc:
        raise ScenarioError(
            "control.tuning.method",
            f"Ziegler-Nichols {exc}; use 'pole_placement' or 'manual'",
        ) from None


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


@builder(*LOOP_READS, memo=False)
def control_params(s: Scenario, step: dict | None = None) -> ControlParams:
    """The controller's kernel bundle; ``step`` adds a reference step at t = 0.

    Parameters
    ----------
    step : optional ``{"x": 0.5}``-style step of the position reference [m], applied at t = 0.
    """
    from ..core.allocation import lift_vector, residual_weights
    from ..engine.closed_loop import ALLOCATORS, DRIVES

    th = s.thrusters
    dt = s.simulation.dt_s
    f_lo, f_hi = thruster_bounds(s)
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
    return ControlParams(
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
        wp_target_C=wp_target,
        shaped=c.reference == "profile",
        accel_fraction=c.accel_fraction,
        authority_force_D=np.ascontiguousarray(axis_authority(s)[:3]),
        v_max=c.max_speed_m_s,
        settle_band=c.settle_band_m,
        sensor_ratio=sensor_ratio,
        latency_steps=round(s.sensor.latency_s / dt),
        pos_noise=s.sensor.position_noise_m,
        att_noise=s.sensor.attitude_noise_rad,
        wheels=loop_wheel_params(s),
    )


@builder(*LOOP_READS)
def loop_params(s: Scenario, step: dict | None = None):
    """(ActuatorParams, ControlParams, thruster names) of a scenario, memoised; ``step`` adds a
    reference step at t = 0 (``{"x": 0.5}``, [m]). The bundles are shared: only read them."""
    act = actuator_params(s)
    return act, control_params(s, step), [u.name for u in s.thrusters.units]

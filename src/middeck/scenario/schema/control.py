"""Allocation, the six PID channels, the reference and the sensor (MODEL.md 14-16)."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    model_validator,
)

from .base import Bool, Float, Section, Vec3, _KeyedError, _vec


class Allocation(Section):
    """How the wrench is shared among the thrusters (MODEL.md section 14)."""

    method: Literal["scale", "redistribute", "bounded_lsq"] = Field(
        "scale",
        description="pseudo-inverse scaled into the limits; redistribution of saturated "
        "thrusters through the null space (redundant sets); or weighted bounded least squares",
    )
    torque_priority: Float = Field(
        10.0,
        gt=0.0,
        le=1e6,
        description="weight of torque residuals over force residuals (per lever arm) when a "
        "wrench is out of reach (redistribute, bounded_lsq)",
    )


# --------------------------------------------------------------------------- control, sensor
class ChannelGains(Section):
    """PID gains of three channels (x, y, z)."""

    kp: Vec3 = Field(description="proportional gains [N/m or N m/rad]")
    ki: Vec3 = Field(description="integral gains [N/(m s) or N m/(rad s)]")
    kd: Vec3 = Field(description="derivative gains [N s/m or N m s/rad]")

    @model_validator(mode="after")
    def _nonneg(self):
        for name in ("kp", "ki", "kd"):
            if min(getattr(self, name)) < 0:
                raise _KeyedError(name, "gains must be >= 0")
            if max(getattr(self, name)) > 1e6:
                raise _KeyedError(
                    name, f"gains must be at most 1e6 (got {_vec(getattr(self, name))})"
                )
        return self


class Tuning(Section):
    """How the PID gains are chosen."""

    method: Literal[
        "pole_placement", "manual", "zn_classic", "zn_some_overshoot", "zn_no_overshoot"
    ] = Field(
        "pole_placement",
        description="pole placement on the double integrator, given gains, or "
        "Ziegler-Nichols on the channel plant",
    )
    position_bandwidth_rad_s: Float = Field(
        0.4, gt=0, le=20, description="[rad/s] position closed-loop pole"
    )
    attitude_bandwidth_rad_s: Float = Field(
        1.0, gt=0, le=50, description="[rad/s] attitude closed-loop pole"
    )
    damping: Float = Field(0.8, gt=0, le=5, description="closed-loop damping ratio")


class ThesisDrive(Section):
    """The thesis's drive: PID output through T(s) = K s / (s^2 + a1 s + a0) as voltage."""

    gain: Float = Field(1000.0, gt=0, le=1e6, description="K of T(s) (thesis 1000)")
    a1: Float = Field(4.0, gt=0, le=1e4, description="[1/s] T(s) denominator (illegible: assumed)")
    a0: Float = Field(4.0, gt=0, le=1e6, description="[1/s^2] T(s) denominator (assumed)")
    bandwidth_rad_s: Float = Field(
        0.035,
        gt=0,
        le=10,
        description="[rad/s] PID pole placement on "
        "the loop's low-frequency plant (thesis gains illegible)",
    )
    attitude_bandwidth_rad_s: Float = Field(
        0.5, gt=0, le=50, description="[rad/s] the same for the attitude channels"
    )
    damping: Float = Field(0.48, gt=0, le=5, description="damping of that design")


class Waypoint(Section):
    time_s: Float = Field(ge=0, le=1e8, description="[s] when this waypoint becomes the target")
    position_C_m: Vec3 = Field(
        description="[m] target position of the CM in C, inside the cabin box"
    )


class Control(Section):
    """The stationkeeping controller (MODEL.md section 15)."""

    enabled: Bool = Field(True, description="closed loop; false gives the open-loop drift")
    rate_hz: Float = Field(10.0, gt=0, le=1000, description="[Hz] controller rate")
    drive: Literal["valve_servo", "thesis_voltage"] = Field(
        "valve_servo",
        description="valve-position servo through the inverse force curve, or the "
        "thesis's voltage through T(s)",
    )
    tuning: Tuning = Tuning()
    position: ChannelGains | None = Field(None, description="manual position gains")
    attitude: ChannelGains | None = Field(None, description="manual attitude gains")
    derivative_filter_s: Float = Field(0.2, ge=0, le=100, description="[s] derivative filter")
    anti_windup_s: Float = Field(
        5.0, ge=0, le=1e4, description="[s] back-calculation time constant (0: none)"
    )
    servo_gain_v_per_m: Float = Field(1500.0, gt=0, le=1e6, description="[V/m] valve servo gain")
    reference: Literal["profile", "step"] = Field(
        "profile", description="time-optimal rest-to-rest profile, or jump to each target"
    )
    accel_fraction: Float = Field(
        0.7, gt=0, le=1.0, description="share of the free authority the profile may use"
    )
    max_speed_m_s: Float = Field(0.1, gt=0, le=1.0, description="[m/s] profile cruise speed")
    settle_band_m: Float = Field(0.02, gt=0, le=1.0, description="[m] settling band")
    waypoints: list[Waypoint] = Field(default_factory=list, description="targets in time order")
    thesis: ThesisDrive = ThesisDrive()

    @model_validator(mode="after")
    def _gains(self):
        if self.tuning.method == "manual" and (self.position is None or self.attitude is None):
            raise _KeyedError("position", "manual tuning needs position and attitude gains")
        times = [w.time_s for w in self.waypoints]
        if times != sorted(times):
            raise _KeyedError("waypoints", "waypoints must be in time order")
        return self


class Sensor(Section):
    """Position and attitude sensing (the thesis assumes a perfect vision system)."""

    rate_hz: Float | None = Field(
        None, gt=0, le=10000, description="[Hz] sample rate (default: every step)"
    )
    position_noise_m: Float = Field(0.0, ge=0, le=1, description="[m] white noise per axis")
    attitude_noise_rad: Float = Field(0.0, ge=0, le=1, description="[rad] white noise per axis")
    latency_s: Float = Field(0.0, ge=0, le=100, description="[s] measurement delay")

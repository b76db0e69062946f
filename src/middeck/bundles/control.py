"""The controller's bundle: six PID channels, allocation, drive, reference and sensor."""

from __future__ import annotations

from . import Field, bundle

__all__ = ["ControlParams"]

CONTROL = (
    Field("enabled", "bool", "()", "the controller runs"),
    Field("ratio", "int", "()", "controller period / dt"),
    Field("ts", "s", "()", "controller period"),
    Field("kp", "N/m, N m/rad", "(6,)", "proportional gains: x, y, z, then rx, ry, rz"),
    Field("ki", "N/(m s), N m/(rad s)", "(6,)", "integral gains"),
    Field("kd", "N s/m, N m s/rad", "(6,)", "derivative gains"),
    Field("tf", "s", "(6,)", "derivative filter time constants"),
    Field("tt", "s", "(6,)", "anti-windup tracking time constants (0: none)"),
    Field("allocator", "int", "()", "index in ALLOCATORS"),
    Field("pinv", "1", "(M, 6)", "pseudo-inverse of the allocation map (failed columns zeroed)"),
    Field("alloc_wrench", "N/N", "(6, M)", "allocation map with failed columns zeroed"),
    Field("lift", "1", "(M,)", "null-space vector that pushes every single nozzle (or zeros)"),
    Field("alloc_weights", "1", "(6,)", "residual weights of the bounded least squares"),
    Field("drive", "int", "()", "index in DRIVES"),
    Field("servo_gain", "V/m", "()", "valve servo gain"),
    Field("thesis_a", "1", "(2, 2)", "discrete T(s) state matrix"),
    Field("thesis_b", "1", "(2,)", "discrete T(s) input vector"),
    Field("thesis_c", "1", "(2,)", "discrete T(s) output vector"),
    Field("thesis_d", "1", "()", "discrete T(s) feedthrough"),
    Field("wp_step", "int", "(W,)", "integer step at which each waypoint becomes the target"),
    Field("wp_target_C", "m", "(W, 3)", "waypoint positions", frame="C"),
    Field("shaped", "bool", "()", "shape the reference (True) or jump to the target (False)"),
    Field("accel_fraction", "1", "()", "share of the axis authority the profile may use"),
    Field("authority_force_D", "N", "(3,)", "pure-force authority per axis", frame="D"),
    Field("v_max", "m/s", "()", "speed limit of the reference profile"),
    Field("settle_band", "m", "()", "settling band of the step"),
    Field("sensor_ratio", "int", "()", "sensor period / dt"),
    Field("latency_steps", "int", "()", "sensor latency in steps"),
    Field("pos_noise", "m", "()", "position measurement noise (1 sigma)"),
    Field("att_noise", "rad", "()", "attitude measurement noise (1 sigma)"),
    Field("wheels", "bundle", "()", "the reaction wheels (W = 0: none)"),
)

ControlParams = bundle(
    "ControlParams",
    CONTROL,
    "Controller, servo, reference and sensor settings of one run\n"
    "(:func:`middeck.params.control.control_params`).",
    __name__,
)

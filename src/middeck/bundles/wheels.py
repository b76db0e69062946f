"""The reaction wheels' bundle. W wheels (W may be 0), P profile components, N table rows."""

from __future__ import annotations

from . import Field, bundle

__all__ = ["WheelParams"]

WHEELS = (
    Field("enabled", "bool", "()", "wheels installed"),
    Field("mode", "int", "()", "index in MODES"),
    Field("axes_D", "1", "(W, 3)", "unit spin axes", frame="D"),
    Field("spin_inertia", "kg m^2", "(W,)", "rotor inertia about its axis, J"),
    Field("torque_limit", "N m", "(W,)", "motor torque limit"),
    Field("speed_limit", "rad/s", "(W,)", "speed limit (relative to the body)"),
    Field("viscous", "N m s/rad", "(W,)", "viscous friction coefficient b"),
    Field("coulomb", "N m", "(W,)", "Coulomb friction c"),
    Field("smoothing", "rad/s", "(W,)", "linear-friction zone omega_s (0: exact sign)"),
    Field("initial_speed", "rad/s", "(W,)", "speed at release"),
    Field("pinv_D", "1", "(W, 3)", "pseudo-inverse of A = [a_1 .. a_W]: torque -> u", frame="D"),
    Field("inertia_s_D", "kg m^2", "(3, 3)", "I - sum J a a^T", frame="D"),
    Field("inv_inertia_s_D", "1/(kg m^2)", "(3, 3)", "its inverse", frame="D"),
    Field("management", "int", "()", "index in MANAGEMENT_FORMS"),
    Field("gain", "1/s", "()", "K of the proportional law"),
    Field("threshold", "N m s", "()", "|h - h_target| that starts dumping"),
    Field("release", "N m s", "()", "|h - h_target| at which dumping stops (impulse: h_min)"),
    Field("target_D", "N m s", "(3,)", "momentum target", frame="D"),
    Field("torque_cap_D", "N m", "(3,)", "per-axis dumping torque caps (inf: none)", frame="D"),
    Field("off_periods", "int", "()", "impulse form: control periods at rest after a firing"),
    Field("profile_rows", "1", "(P, N_PROFILE_COLS)", "the experiment's profile terms"),
    Field("table_step", "1", "(N,)", "table knots in steps (t / dt)"),
    Field("table_torque", "N m", "(N, W)", "table torques"),
    Field("table_hold", "bool", "()", "zero-order hold between knots (else linear)"),
    Field("dt", "s", "()", "integration step of the profile clock"),
)

WheelParams = bundle(
    "WheelParams",
    WHEELS,
    "The wheels of one run, SI, as the compiled kernels take them\n"
    "(:func:`middeck.params.wheels.wheel_params`).",
    __name__,
)

"""The air system's bundle: fans, modules, clusters, nozzles and the valve law.

Sizes: ``Nm`` modules (a fan set and its plenum each), ``Nc`` clusters (branches), ``Nz = 2 M``
nozzles (A and B of each of the M thrusters).
"""

from __future__ import annotations

from . import Field, bundle

__all__ = ["AirSystemParams"]

AIR_SYSTEM = (
    Field("fan_breaks", "m^3/s", "(n + 1,)", "the fan curve's flows at reference conditions"),
    Field("fan_coef", "Pa", "(k, n)", "its piecewise-polynomial coefficients (scipy PPoly)"),
    Field("fan_q_end", "m^3/s", "()", "the curve's last flow"),
    Field("fan_p_end", "Pa", "()", "the pressure rise there"),
    Field("fan_slope_end", "Pa s/m^3", "()", "the slope there"),
    Field("fan_q_peak", "m^3/s", "()", "the flow of the highest pressure rise"),
    Field("fan_q_free", "m^3/s", "()", "free delivery"),
    Field("fan_reference_speed", "rad/s", "()", "speed of the curve"),
    Field("fan_reference_density", "kg/m^3", "()", "density of the curve and of the losses"),
    Field("fan_size_ratio", "1", "()", "D / D_ref"),
    Field("fan_efficiency", "1", "()", "air power / shaft power"),
    Field("motor_efficiency", "1", "()", "shaft power / electrical power"),
    Field("n_parallel", "1", "(Nm,)", "fans in parallel per module"),
    Field("n_series", "1", "(Nm,)", "fans in series per module"),
    Field("speed", "rad/s", "(Nm,)", "set speed (the speed itself without a motor curve)"),
    Field("motor_on", "bool", "(Nm,)", "a motor curve sets the speed"),
    Field("motor_governed", "bool", "(Nm,)", "the motor holds its speed"),
    Field("motor_stall_torque", "N m", "(Nm,)", "the motor line's stall torque"),
    Field("motor_no_load_speed", "rad/s", "(Nm,)", "the motor line's no-load speed"),
    Field("internal_k", "Pa s^2/m^6", "(Nm,)", "quadratic internal loss at the reference density"),
    Field("internal_linear", "Pa s/m^3", "(Nm,)", "laminar internal loss"),
    Field("leak_area", "m^2", "(Nm,)", "effective leak area (Cd included)"),
    Field("cluster_module", "int", "(Nc,)", "the module of each cluster"),
    Field("cluster_duct_k", "Pa s^2/m^6", "(Nc,)", "each cluster's duct loss at reference density"),
    Field("nozzle_cluster", "int", "(Nz,)", "the cluster of each nozzle"),
    Field("nozzle_cd", "1", "(Nz,)", "discharge coefficients"),
    Field("nozzle_area", "m^2", "(Nz,)", "fully open areas"),
    Field("jet_contraction", "1", "()", "Cd_c"),
    Field("thrust_factor", "1", "()", "f"),
    Field("valve_law", "int", "()", "LAW_TABLE, LAW_WEDGE or LAW_FLAP"),
    Field("valve_params", "1", "(4,)", "the law's numbers (SI)"),
    Field("valve_breaks", "m", "(n + 1,)", "PCHIP of the open fraction (LAW_TABLE)"),
    Field("valve_coef", "1", "(4, n)", "its coefficients"),
    Field("travel", "m", "()", "full valve travel"),
    Field("single", "bool", "(M,)", "one-nozzle thrusters"),
)

AirSystemParams = bundle(
    "AirSystemParams",
    AIR_SYSTEM,
    "Everything the air-system functions need, as arrays (frozen; numba-ready).",
    __name__,
)

"""The thrusters' bundle: geometry, force curves, valve motors, noise, failures and bounds."""

from __future__ import annotations

from . import Field, bundle

__all__ = ["ActuatorParams", "ThrusterSet"]

ACTUATORS = (
    Field("positions_D", "m", "(M, 3)", "thruster positions relative to the centre", frame="D"),
    Field("directions_D", "1", "(M, 3)", "thruster unit directions", frame="D"),
    Field("wrench", "N/N", "(6, M)", "B about the CM: force and torque in D per unit thrust"),
    Field("breaks", "m", "(N,)", "PCHIP breakpoints of nozzle A's force over valve position"),
    Field("coef", "N", "(4, N - 1)", "PCHIP coefficients of nozzle A's force"),
    Field("inv_breaks", "N", "(N2,)", "PCHIP of the inverse net curve: force -> valve position"),
    Field("inv_coef", "m", "(4, N2 - 1)", "its coefficients"),
    Field("inv1_breaks", "N", "(N3,)", "PCHIP of the inverse of nozzle A alone (single nozzles)"),
    Field("inv1_coef", "m", "(4, N3 - 1)", "its coefficients"),
    Field("single", "bool", "(M,)", "single nozzle (nozzle B blanked, pushes only)"),
    Field("travel", "m", "()", "full valve travel"),
    Field("neutral", "m", "(M,)", "valve position with no thrust (closed for single nozzles)"),
    Field("calibration", "m", "(M,)", "valve offset the servo does not know"),
    Field("size", "1", "(M,)", "nominal force scale the servo knows"),
    Field("gain_a", "1", "(M,)", "force scale of nozzle A: size times the plenum gain"),
    Field("gain_b", "1", "(M,)", "the same for nozzle B (0 for single nozzles)"),
    Field("scale", "1", "()", "rho / rho_ref, the cabin density ratio"),
    Field("k_m", "rad/s/V", "()", "valve motor constant"),
    Field("gear", "m/rad", "()", "valve gear"),
    Field("v_sat", "V", "()", "motor voltage limit"),
    Field("v_deadband", "V", "()", "motor Coulomb dead band"),
    Field("lag_weights", "1", "(8,)", "first-order lag weights (core.thruster.lag_weights)"),
    Field("noise_on", "bool", "()", "thrust noise on"),
    Field("noise_fraction", "1", "()", "Gauss-Markov noise as a share of thrust"),
    Field("gm_phi", "1", "()", "Gauss-Markov step coefficient"),
    Field("gm_sigma", "1", "()", "Gauss-Markov step deviation"),
    Field("jitter", "N", "()", "white jitter per nozzle"),
    Field("failed", "bool", "(M,)", "motor dead, valve stuck"),
    Field("f_min", "N", "(M,)", "lower allocation bounds (0 for single nozzles)"),
    Field("f_max", "N", "(M,)", "upper allocation bounds (0 for failed thrusters)"),
    Field("enabled", "bool", "()", "thrusters installed"),
    Field("lookup", "int", "(K + 1,)", "uniform-grid index of breaks (core.thruster.ppoly_lookup)"),
    Field("inv_lookup", "int", "(K + 1,)", "the same for inv_breaks"),
    Field("inv1_lookup", "int", "(K + 1,)", "the same for inv1_breaks"),
    Field("plenum", "bool", "()", "forces from the air system's operating point"),
    Field("rho", "kg/m^3", "()", "cabin density, for the air system"),
    Field("air", "bundle", "()", "the fan-plenum-nozzle model (inert with the table model)"),
)

ActuatorParams = bundle(
    "ActuatorParams",
    ACTUATORS,
    "The thrusters of one run (M of them), SI (:func:`middeck.params.thrusters.actuator_params`).",
    __name__,
)

THRUSTER_SET = (
    Field("names", "str", "(M,)", "the thrusters' names"),
    Field("wrench_D", "N/N", "(6, M)", "force and torque about the CM per unit thrust", frame="D"),
    Field("alloc_D", "N/N", "(6, M)", "the allocation's map (failed columns zero)", frame="D"),
    Field("lo", "N", "(M,)", "each thruster's lowest force at the cabin density"),
    Field("hi", "N", "(M,)", "each thruster's highest force at the cabin density"),
    Field("single", "bool", "(M,)", "single nozzles (push only)"),
    Field("plenum", "bool", "()", "forces from the coupled air system (else the force table)"),
    Field("air", "bundle", "()", "the air system (plenum model) or None"),
    Field("rho", "kg/m^3", "()", "the cabin air's density"),
    Field("fixed", "m", "(M,)", "stuck valve positions of failed thrusters (NaN: working)"),
)

ThrusterSet = bundle(
    "ThrusterSet",
    THRUSTER_SET,
    "What the thrusters can do, for :mod:`middeck.quantities`: their map,\n"
    "their force box and, with the plenum model, the air system that couples them\n"
    "(:func:`middeck.params.thrusters.thruster_set`).",
    __name__,
)

"""The air field's bundle: a loaded block of a gridded field and the free-flyer's shell."""

from __future__ import annotations

from . import Field, bundle

__all__ = ["AirFieldParams"]

AIR_FIELD = (
    Field("velocity_G", "m/s", "(T, NX, NY, NZ, 3)", "loaded samples", frame="G"),
    Field("origin_G", "m", "(3,)", "node (0, 0, 0) of velocity_G", frame="G"),
    Field("inv_spacing_G", "1/m", "(3,)", "one over the node spacing along G's axes", frame="G"),
    Field("lo_G", "m", "(3,)", "lower corner of the whole field's extent", frame="G"),
    Field("hi_G", "m", "(3,)", "upper corner of the whole field's extent", frame="G"),
    Field("dcm_GC", "1", "(3, 3)", "maps C components to G components", frame="GC"),
    Field("r_GC_C", "m", "(3,)", "origin of G relative to home", frame="C"),
    Field("scale", "1", "()", "multiplies every field velocity"),
    Field("v_base_C", "m/s", "(3,)", "uniform flow added (the ventilation when 'add')", frame="C"),
    Field("time_offset", "s", "()", "field time at run time t = 0"),
    Field("t_first", "s", "()", "first time of the whole field"),
    Field("t_last", "s", "()", "last time of the whole field (t_first for a steady field)"),
    Field("t0_loaded", "s", "()", "field time of velocity_G[0]"),
    Field("inv_dt", "1/s", "()", "one over the field's time step (0 for a steady field)"),
    Field("loop", "bool", "()", "past t_last, start again at t_first; else hold the last"),
    Field("outside", "int", "()", "OUTSIDE_ZERO, OUTSIDE_NEAREST or OUTSIDE_STOP"),
    Field("shell_D", "m", "(N, 3)", "shell points relative to the CM", frame="D"),
    Field("shell_cd_area", "m^2", "(N,)", "C_D A_k of each point; the sum is C_D A"),
    Field("air_density", "kg/m^3", "()", "the cabin air's density"),
)

AirFieldParams = bundle(
    "AirFieldParams",
    AIR_FIELD,
    "Everything the air-field source needs, SI; the numpy functions and kernels take it alike.\n\n"
    "Build it with :func:`middeck.core.airfield.grid_air_field` (or\n"
    ":func:`~middeck.core.airfield.no_air_field` when the source is off).",
    __name__,
)

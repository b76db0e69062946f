"""The free-flyer's bundle: its body, its cabin and the parameters of its disturbance sources."""

from __future__ import annotations

import numpy as np

from . import Field, bundle

__all__ = ["FlyerParams"]

NO_JET_TABLE = np.zeros(0)
NO_JET_TABLE.flags.writeable = False  # read-only, like the table, so both compile alike

FLYER = (
    Field("mass", "kg", "()", "the free-flyer's mass"),
    Field("inertia_D", "kg m^2", "(3, 3)", "its inertia about its CM", frame="D"),
    Field("inv_inertia_D", "1/(kg m^2)", "(3, 3)", "the inverse of the inertia", frame="D"),
    Field("r_home_B", "m", "(3,)", "the home point relative to the host's CM", frame="B"),
    Field("cm_offset_D", "m", "(3,)", "the CM relative to the geometric (disc) centre", frame="D"),
    Field("radius", "m", "()", "the disc radius that faces the jets"),
    Field("air_density", "kg/m^3", "()", "the cabin air's density"),
    Field("drag_cd_area", "m^2", "()", "C_D A of the cabin-drag model"),
    Field("v_air_C", "m/s", "(3,)", "uniform ventilation", frame="C"),
    Field("jet_origin_C", "m", "(J, 3)", "each jet's nozzle, relative to home", frame="C"),
    Field("jet_axis_C", "1", "(J, 3)", "each jet's unit axis", frame="C"),
    Field("jet_flux", "N", "(J,)", "momentum flux J0 (momentum model) or rho A v_d^2 (heald1997)"),
    Field("jet_core", "m", "(J,)", "core length a D"),
    Field("jet_a", "1", "(J,)", "turbulence factor"),
    Field("jet_model", "int", "()", "index into JET_MODELS"),
    Field("jet_stepped", "bool", "()", "stepped (not smooth) weighting of the jets' profile"),
    Field("enabled", "1", "(N_SOURCES,)", "0/1 per source, in registry order"),
    Field("box_min_C", "m", "(3,)", "lower corner of the box the CM must stay in", frame="C"),
    Field("box_max_C", "m", "(3,)", "upper corner of that box", frame="C"),
    Field("air_field", "bundle", "()", "the air field's bundle (inert: no shell points)"),
    Field("jet_update", "int", "()", "0: every RK4 stage; 1: once a step, extrapolated", default=0),
    Field("jet_fast", "bool", "()", "momentum jets from the tabulated intercept", default=False),
    Field("jet_table", "1", "(K,)", "the intercept table when jet_fast", default=NO_JET_TABLE),
)

FlyerParams = bundle(
    "FlyerParams",
    FLYER,
    "Per-run free-flyer and cabin parameters, SI (:func:`middeck.params.flyer.flyer_params`).",
    __name__,
)

"""The checks that need a model, registered with :mod:`middeck.scenario.checks`.

Each builds the model a setting makes and refuses it, keyed by the setting, when it is not one:
the force table's net force must fall with valve position, a fan curve must be a fan's, the
plenum model enumerates at most :data:`~middeck.core.air_system.MAX_CORNER_THRUSTERS` valve
corners, the thruster geometry must reach every axis and single nozzles must balance.
"""

from __future__ import annotations

import numpy as np

from ..scenario.checks import register
from ..scenario.errors import ScenarioError
from ..scenario.schema import KeyedError, Scenario
from .thrusters import fan_curve, force_curve


@register
def force_table(s: Scenario) -> None:
    fc = s.thrusters.force_curve
    try:
        force_curve(fc)
    except ValueError as exc:
        if fc.source.startswith("CSV "):  # read from a table the scenario names (the loader)
            raise KeyedError("thrusters.force_curve.csv", f"{fc.source[4:]}: {exc}") from None
        raise KeyedError("thrusters.force_curve.reading_g", str(exc)) from None


@register
def fan(s: Scenario) -> None:
    a = s.thrusters.air_system
    if a is None:
        return
    try:
        fan_curve(a.fan)
    except ScenarioError as exc:
        raise KeyedError(f"thrusters.air_system.fan.{exc.key}", exc.message) from None
    except ValueError as exc:
        raise KeyedError("thrusters.air_system.fan.curve", str(exc)) from None


@register
def plenum_corners(s: Scenario) -> None:
    from ..core.air_system import MAX_CORNER_THRUSTERS

    th = s.thrusters
    if th.model != "plenum":
        return
    working = len(th.units) - len(set(th.failed))
    if working > MAX_CORNER_THRUSTERS:
        raise KeyedError(
            "thrusters.model",
            f"'plenum' takes at most {MAX_CORNER_THRUSTERS} working thrusters (the "
            f"runaway enumerates their valve corners); this design has {working}",
        )


@register
def geometry(s: Scenario) -> None:
    from ..core.allocation import RankDeficientGeometry, lift_vector, wrench_matrix

    units = s.thrusters.units
    try:
        b = wrench_matrix(
            [np.asarray(u.position_D_cm) * 0.01 for u in units], [u.direction_D for u in units]
        )
    except RankDeficientGeometry as exc:
        raise KeyedError("thrusters.units", str(exc)) from None
    single = np.array([u.kind == "single" for u in units])
    if single.any():
        hi = np.ones(len(units))
        _, t = lift_vector(b, hi, np.where(single, 0.0, -hi))
        if t <= 0.0:
            raise KeyedError(
                "thrusters.units",
                "the single nozzles cannot balance each other: with every thruster "
                "working, some force or torque is out of reach (add opposing nozzles)",
            )

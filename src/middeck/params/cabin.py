"""The cabin air: its density and its ratio to the reference density (one home for both)."""

from __future__ import annotations

from ..scenario.schema import Scenario


def density(s: Scenario) -> float:
    """[kg/m^3] the cabin air's density (``cabin.density``: the reference density scaled with
    the pressure at a fixed temperature, MODEL.md 11)."""
    return s.cabin.density


def density_ratio(s: Scenario) -> float:
    """rho / rho_ref: what the jets' momentum flux and the thrusters' forces scale with."""
    return s.cabin.density / s.cabin.reference_density_kg_m3

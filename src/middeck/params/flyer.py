"""The free-flyer's builder: its body, its cabin and its disturbance sources (MODEL.md 10-13)."""

from __future__ import annotations

import numpy as np

from ..bundles.flyer import NO_JET_TABLE, FlyerParams
from ..core import sources as src
from ..core.airjets import intercept_table, momentum_flux
from ..scenario.schema import Scenario
from .air_field import air_field_params
from .memo import builder

AIR_FIELD_SUPERSEDES = {"replace": ("air_jets", "cabin_drag"), "add": ("cabin_drag",)}
"""Sources an enabled air field switches off, by ``disturbances.air_field.combine``."""

FLYER_READS = (
    "freeflyer",
    "host",
    "cabin",
    "disturbances",
    "simulation.jet_update",
    "simulation.duration_s",
    "survey.duration_s",
)
"""What the free-flyer's bundle reads: its body, the home point, the cabin, every source's
table (which are on, the jets, the air field), and the run lengths an air field's block needs."""


def active_jets(jets) -> list:
    """The jets of ``disturbances.air_jets`` settings that blow: the fans on, then the extras."""
    on = set(jets.fans_on)
    return [f for f in jets.fans if f.name in on] + list(jets.extra_jets)


def air_field_supersedes(s: Scenario) -> tuple[str, ...]:
    """Names of the sources the scenario's air field replaces (none when it is off).

    ``replace``: the field is all the cabin air, so the analytic jets and the ventilation drag go;
    ``add``: the field adds to the ventilation (its drag uses both) and the jets stay, so only
    ``cabin_drag`` goes, which would count the ventilation and the free-flyer's own motion twice.
    """
    af = s.disturbances.air_field
    return AIR_FIELD_SUPERSEDES[af.combine] if af.enabled else ()


def enabled_sources(s: Scenario) -> np.ndarray:
    """(N_SOURCES,) float 0/1 per source, in registry order (:mod:`middeck.core.sources`).

    A source is on when its ``disturbances.<name>.enabled`` is true and no enabled source
    supersedes it (:func:`air_field_supersedes`).
    """
    d = s.disturbances
    off = air_field_supersedes(s)
    return np.array([float(getattr(d, name).enabled and name not in off) for name in src.NAMES])


@builder(*FLYER_READS, memo=False)
def flyer_params(s: Scenario, duration_s: float | None = None) -> FlyerParams:
    """The free-flyer and cabin parameters of a scenario.

    ``duration_s`` [s] is the run's length, for the block of an air field a run loads (default:
    see :func:`~middeck.params.air_field.air_field_params`). Jets of a source that is off (or
    superseded) are left out.
    """
    ff = s.freeflyer
    jets_cfg = s.disturbances.air_jets
    jets_on = jets_cfg.enabled and "air_jets" not in air_field_supersedes(s)
    active = active_jets(jets_cfg) if jets_on else []
    rho = s.cabin.density
    diam = np.array([j.diameter_m for j in active], dtype=float)
    speed = np.array([j.exit_speed_m_s for j in active], dtype=float)
    a = jets_cfg.turbulence_factor
    inertia = ff.inertia_matrix
    fast = jets_cfg.model == "momentum" and jets_cfg.accuracy == "fast" and len(active) > 0
    return FlyerParams(
        mass=ff.mass_kg,
        inertia_D=inertia,
        inv_inertia_D=np.linalg.inv(inertia),
        r_home_B=s.host.point_m("home") - s.host.point_m("cm"),
        cm_offset_D=np.asarray(ff.cm_offset_D_m, dtype=float),
        radius=ff.radius_m,
        air_density=rho,
        drag_cd_area=ff.drag_cd * ff.cabin_drag_area,
        v_air_C=np.asarray(s.cabin.ventilation_C_m_s, dtype=float),
        jet_origin_C=_anchored(s, np.array([j.position_m for j in active], dtype=float)),
        jet_axis_C=np.array([j.direction_C for j in active], dtype=float).reshape(-1, 3),
        jet_flux=np.asarray(momentum_flux(rho, diam, speed), dtype=float).reshape(-1),
        jet_core=a * diam,
        jet_a=np.full(diam.shape, a),
        jet_model=0 if jets_cfg.model == "momentum" else 1,
        jet_stepped=jets_cfg.weight == "stepped",
        enabled=enabled_sources(s),
        box_min_C=s.box_C_m()[0],
        box_max_C=s.box_C_m()[1],
        air_field=air_field_params(s, duration_s),
        jet_update=0 if s.simulation.jet_update == "stage" else 1,
        jet_fast=fast,
        jet_table=intercept_table().ravel() if fast else NO_JET_TABLE,
    )


def _anchored(s: Scenario, positions) -> np.ndarray:
    """(N, 3) [m] positions given relative to the cabin's anchor, made relative to home."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    off = s.host.anchor_offset_C_m()
    return positions if off is None else positions + off


def jet_names(s: Scenario) -> list[str]:
    """Names of the jets that act in this scenario."""
    j = s.disturbances.air_jets
    on = j.enabled and "air_jets" not in air_field_supersedes(s)
    return [x.name for x in active_jets(j)] if on else []

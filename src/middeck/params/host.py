"""The host's builder: its orbit, attitude, body, atmosphere and loads (MODEL.md 4-9)."""

from __future__ import annotations

import math

import numpy as np

from ..bundles.host import AtmosphereConfig, HostConfig
from ..core import constants as const
from ..core import orbit as orb
from ..core.host import dcm_BO_euler, dcm_BO_lvlh
from ..core.sources import HOST_STATE
from ..scenario.schema import Scenario
from .memo import builder


def mean_motion(s: Scenario) -> float:
    """[rad/s] the scenario's mean motion: the override if given, else sqrt(mu / r^3)."""
    if s.orbit.mean_motion_rad_s is not None:
        return float(s.orbit.mean_motion_rad_s)
    r = orb.orbit_radius(s.orbit.altitude_km * 1e3, s.orbit.earth_radius_km * 1e3)
    return float(orb.mean_motion(r))


def dcm_BO0(s: Scenario) -> np.ndarray:
    """``dcm_BO`` at t = 0 for the scenario's attitude mode."""
    att = s.host.attitude
    if att.mode == "lvlh":
        return dcm_BO_lvlh(att.forward_surface, att.earth_surface)
    return dcm_BO_euler(np.radians(att.euler321_deg))


@builder(*HOST_STATE)
def host_config(s: Scenario) -> HostConfig:
    """The host propagation settings of a scenario (it reads
    :data:`~middeck.core.sources.HOST_STATE`)."""
    d = s.disturbances
    a = d.atmosphere
    surfaces = s.host.surfaces
    return HostConfig(
        altitude_m=s.orbit.altitude_km * 1e3,
        mean_motion=mean_motion(s),
        earth_radius=s.orbit.earth_radius_km * 1e3,
        beta=math.radians(s.orbit.beta_deg),
        noon_time=s.orbit.noon_time_s,
        phase_of_year=s.orbit.phase_of_year_rad,
        inclination=math.radians(s.orbit.inclination_deg),
        arg_latitude0=math.radians(s.orbit.argument_of_latitude_deg),
        corotating_atmosphere=d.drag.corotating_atmosphere,
        atmosphere=AtmosphereConfig(
            model=a.model,
            diurnal=a.diurnal,
            diurnal_applies_to=a.diurnal_applies_to,
            diurnal_factors=tuple(a.diurnal_factors),
            reference_density=a.reference_density_kg_m3,
            epoch=a.epoch,
            f107=a.f107_sfu,
            f107a=a.f107a_sfu,
            ap=a.ap,
            sample_s=a.nrlmsis_sample_s,
        ),
        attitude_mode=s.host.attitude.mode,
        dcm_BO0=dcm_BO0(s),
        rotation=s.host.rotation,
        mass=s.host.mass_kg,
        inertia_B=s.host.inertia_matrix,
        r_cp_B=s.host.point_m("cp") - s.host.point_m("cm"),
        normals_B=np.array([f.normal_B for f in surfaces], dtype=float),
        areas=np.array([f.area_m2 for f in surfaces], dtype=float),
        drag_cd=np.array([f.drag_cd for f in surfaces], dtype=float),
        solar_k=np.array([f.solar_k for f in surfaces], dtype=float),
        specular=np.array([f.specular for f in surfaces], dtype=float),
        diffuse=np.array([f.diffuse for f in surfaces], dtype=float),
        srp_model=d.srp.model,
        drag_on=d.drag.enabled,
        srp_on=d.srp.enabled,
        gg_on=d.gravity_gradient.enabled,
        solar_constant=const.SOLAR_CONSTANT_THESIS,
    )

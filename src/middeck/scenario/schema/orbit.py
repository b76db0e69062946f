"""The orbit (MODEL.md section 4)."""

from __future__ import annotations

import math

from pydantic import (
    Field,
)

from .base import Float, Section


# --------------------------------------------------------------------------- orbit
class Orbit(Section):
    """The host's circular orbit and the Sun geometry (MODEL.md section 3)."""

    altitude_km: Float = Field(200.0, gt=119.0, le=100000.0, description="[km] orbit altitude")
    beta_deg: Float = Field(
        23.5, ge=-90.0, le=90.0, description="[deg] Sun angle above the orbit plane"
    )
    noon_time_s: Float = Field(
        0.0, ge=-1e9, le=1e9, description="[s] time of closest approach to the Sun"
    )
    phase_of_year_rad: Float = Field(
        math.pi,
        ge=0.0,
        le=2.0 * math.pi,
        description="[rad] 0 at aphelion (4 July), pi at perihelion",
    )
    inclination_deg: Float = Field(0.0, ge=0.0, le=180.0, description="[deg] orbit inclination")
    argument_of_latitude_deg: Float = Field(
        0.0, ge=-360.0, le=360.0, description="[deg] angle from the node at t = 0"
    )
    mean_motion_rad_s: Float | None = Field(
        None, gt=0.0, le=0.01, description="[rad/s] override n (thesis: 2 pi/5400)"
    )
    earth_radius_km: Float = Field(6378.1363, gt=6000.0, le=7000.0, description="[km] R_E")

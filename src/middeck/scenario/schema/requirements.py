"""The requirements a design must meet (thesis section 4.1)."""

from __future__ import annotations

from pydantic import (
    Field,
)

from .base import Float, Section


class Requirements(Section):
    """Stationkeeping requirements (MODEL.md section 16; thesis section 4.1)."""

    runaway_distance_m: Float = Field(3.5, gt=0, le=100, description="[m] free run to a wall")
    impact_energy_limit_J: Float = Field(0.5, gt=0, le=100, description="[J] runaway impact")
    max_speed_m_s: Float | None = Field(
        None,
        gt=0,
        le=10,
        description="[m/s] speed limit under control (default: the impact-energy speed)",
    )
    hold_rms_error_m: Float = Field(0.005, gt=0, le=1, description="[m] RMS hold error")
    min_cooling_flow_m3_s: Float | None = Field(
        None,
        gt=0,
        le=100,
        description="[m^3/s] least fan flow through the electronics of each module, at any valve "
        "positions (requirement 6; checked with thrusters.model = 'plenum')",
    )
    min_margin: Float = Field(1.0, gt=0, le=100, description="authority / peak disturbance")
    step_settle_factor: Float = Field(
        1.5, ge=1, le=100, description="design target: step settling within this x bang-bang time"
    )
    step_overshoot_fraction: Float = Field(
        0.05, ge=0, le=1, description="design target: step overshoot as a share of the step"
    )

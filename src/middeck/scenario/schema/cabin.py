"""The cabin air and the box the free-flyer keeps to (MODEL.md section 11)."""

from __future__ import annotations

import math

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from .base import Float, Section, Vec3, _vec

# --------------------------------------------------------------------------- cabin, free-flyer
MAX_AIR_SPEED_M_S = 10.0
"""[m/s] the fastest cabin air flow accepted (ISS ventilation: 0.08-0.2 m/s)."""


class Cabin(Section):
    """Cabin air (MODEL.md section 11). Density scales with pressure at fixed temperature."""

    pressure_psi: Float = Field(14.7, gt=0.0, le=30.0, description="[psi] cabin pressure")
    reference_pressure_psi: Float = Field(14.7, gt=0.0, le=30.0, description="[psi]")
    reference_density_kg_m3: Float = Field(
        1.2, gt=0.0, le=5.0, description="[kg/m^3] at the reference pressure"
    )
    ventilation_C_m_s: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[m/s] uniform air flow in C (speed at most 10 m/s)"
    )
    box_min_C_m: Vec3 = Field(
        (-0.45, -1.6, -0.9),
        description="[m] lower corner of the region the CM must stay in (huge values: no box)",
    )
    box_max_C_m: Vec3 = Field((0.9, 1.6, 0.9), description="[m] upper corner of that region")

    @field_validator("ventilation_C_m_s")
    @classmethod
    def _air_speed(cls, v):
        speed = math.hypot(*v)
        if not speed <= MAX_AIR_SPEED_M_S:
            raise ValueError(
                f"the air speed must be at most {MAX_AIR_SPEED_M_S:g} m/s (cabin ventilation is "
                f"0.08-0.2 m/s on the ISS) (got {_vec(v)})"
            )
        return v

    def box_text(self) -> str:
        """The box as ``[lo, hi] x [lo, hi] x [lo, hi] m``, as given (relative to the cabin's
        anchor; :meth:`middeck.scenario.schema.Scenario.box_C_m` gives it relative to home)."""
        lo, hi = self.box_min_C_m, self.box_max_C_m
        return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi, strict=True)) + " m"

    def outside(self, point) -> bool:
        """True unless ``point`` [m, C, relative to the cabin's anchor] is strictly inside."""
        p = np.asarray(point, dtype=float)
        return bool(np.any(p <= self.box_min_C_m) or np.any(p >= self.box_max_C_m))

    @property
    def density(self) -> float:
        return self.reference_density_kg_m3 * self.pressure_psi / self.reference_pressure_psi

    @model_validator(mode="after")
    def _box(self):
        lo, hi = np.array(self.box_min_C_m), np.array(self.box_max_C_m)
        if np.any(lo >= hi):
            raise ValueError("the cabin box needs box_min_C_m < box_max_C_m on every axis")
        return self

"""The free-flyer (MODEL.md section 12)."""

from __future__ import annotations

import math

import numpy as np
from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from .base import (
    Bool,
    Float,
    InertiaValue,
    Section,
    Text,
    Vec3,
    _bounded,
    _check_inertia,
    _inertia_matrix,
    _KeyedError,
    _plausible,
    _triangle_message,
    _vec,
    breaks_triangle,
)

THESIS_DICE_INERTIA = (0.0477, 0.00923, 0.00923)
"""[kg m^2] DICE's principal inertia as the thesis gives it. It breaks the triangle inequality
(0.0477 > 2 x 0.00923), so no rigid body has it; it is kept as given to reproduce the thesis."""


class FreeFlyer(Section):
    """The free-flyer (MODEL.md section 12)."""

    name: Text = Field("DICE", max_length=200, description="free-flyer name")
    mass_kg: Float = Field(
        22.7, gt=0.0, le=1000.0, description="[kg] (50 lb; plausible: 0.001 kg to 1000 kg)"
    )
    inertia_kg_m2: InertiaValue = Field(
        THESIS_DICE_INERTIA,
        description="[kg m^2] principal, in D (principal moments 1e-8 to 1e4, each at most the "
        "sum of the other two)",
    )
    allow_nonphysical_inertia: Bool | None = Field(
        None,
        description="accept principal moments that break the triangle inequality (no rigid body "
        "has them); default: only the thesis's own DICE values, which do",
    )
    radius_m: Float = Field(0.1515, gt=0.0, le=2.0, description="[m] disc radius facing jets")
    envelope_m: Vec3 = Field((0.3, 0.3, 0.15), description="[m] bus size")
    cm_offset_D_m: Vec3 = Field(
        (0.0, 0.0, 0.0), description="[m] CM relative to the geometric centre, in D"
    )
    drag_cd: Float = Field(1.05, ge=0.0, le=10.0, description="cabin-drag coefficient")
    drag_area_m2: Float | None = Field(
        None, gt=0.0, le=10.0, description="[m^2] cabin-drag area (default pi R^2)"
    )

    @field_validator("inertia_kg_m2")
    @classmethod
    def _inertia(cls, v):
        return _check_inertia(v, 1e-8, 1e4, "free-flyer")

    @field_validator("mass_kg")
    @classmethod
    def _mass(cls, v):
        return _plausible(v, 1e-3, 1000.0, "kg", "free-flyer mass")

    @field_validator("envelope_m")
    @classmethod
    def _positive(cls, v):
        if min(v) <= 0 or max(v) > 10.0:
            raise ValueError(f"envelope sizes must be > 0 and at most 10 m (got {_vec(v)})")
        return v

    @field_validator("cm_offset_D_m")
    @classmethod
    def _offset(cls, v):
        return _bounded(v, 10.0, "m", "cm_offset_D_m")

    @model_validator(mode="after")
    def _rigid_body(self):
        allowed = self.allow_nonphysical_inertia
        if allowed is None:  # the thesis's values are kept as given (docs/model.md)
            allowed = tuple(self.inertia_kg_m2) == THESIS_DICE_INERTIA
        if not allowed and breaks_triangle(self.inertia_kg_m2):
            raise _KeyedError(
                "inertia_kg_m2",
                _triangle_message(self.inertia_kg_m2)
                + " (set freeflyer.allow_nonphysical_inertia = true to keep them)",
            )
        return self

    @property
    def inertia_matrix(self) -> np.ndarray:
        return _inertia_matrix(self.inertia_kg_m2)

    @property
    def cabin_drag_area(self) -> float:
        return self.drag_area_m2 if self.drag_area_m2 is not None else math.pi * self.radius_m**2

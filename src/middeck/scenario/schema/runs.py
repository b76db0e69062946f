"""How long and how finely runs and surveys go."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    model_validator,
)

from .base import Float, Int, Section, _KeyedError

# --------------------------------------------------------------------------- runs
MAX_STEPS = 10**8
"""Most integration steps of a closed-loop run (duration_s / dt_s)."""
MAX_RECORDED = 10**6
"""Most recorded samples of a run (steps / record_every): about 1-2 GB of records."""
MAX_SURVEY_STEPS = 10**6
"""Most steps of a survey, which records every step (about 0.6 GB)."""


def _check_steps(duration: float, dt: float, max_steps: int = MAX_STEPS) -> int:
    ratio = duration / dt
    if not ratio <= max_steps:  # also catches an overflow to inf
        raise _KeyedError(
            "dt_s",
            f"{duration:g} s at dt_s = {dt:g} s would be {ratio:.3g} steps; at most "
            f"{max_steps:.0e} (raise dt_s or shorten duration_s)",
        )
    steps = round(ratio)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise _KeyedError(
            "duration_s", f"must be a positive whole multiple of dt_s = {dt} (got {duration})"
        )
    return steps


class SurveySettings(Section):
    """The open-loop disturbance survey (thesis chapter 3: 7-minute runs at 1 s steps)."""

    duration_s: Float = Field(420.0, gt=0.0, le=1e7, description="[s]")
    dt_s: Float = Field(1.0, gt=0.0, le=100.0, description="[s] fixed step")
    trajectory: Literal["drift", "home"] = Field(
        "drift", description="drift freely from home (thesis), or stay at home at rest"
    )

    @model_validator(mode="after")
    def _multiple(self):
        _check_steps(self.duration_s, self.dt_s, MAX_SURVEY_STEPS)
        return self


class SimulationSettings(Section):
    """Closed-loop runs (``middeck run``)."""

    duration_s: Float = Field(420.0, gt=0.0, le=1e8, description="[s]")
    dt_s: Float = Field(0.1, gt=0.0, le=10.0, description="[s] fixed integration step")
    seed: Int = Field(0, ge=0, le=2**63 - 1, description="noise seed")
    record_every: Int = Field(1, ge=1, le=10**7, description="record every k-th step")
    jet_update: Literal["step", "stage"] = Field(
        "step",
        description="jets once per step, extrapolated to the RK4 stages (second order, about "
        "three times cheaper), or evaluated at every stage",
    )

    @model_validator(mode="after")
    def _multiple(self):
        steps = _check_steps(self.duration_s, self.dt_s)
        if steps // self.record_every + 1 > MAX_RECORDED:
            raise _KeyedError(
                "record_every",
                f"{steps} steps recorded every {self.record_every} would keep "
                f"{steps // self.record_every + 1} samples; at most {MAX_RECORDED:.0e} (raise "
                "record_every)",
            )
        return self

    @property
    def steps(self) -> int:
        return round(self.duration_s / self.dt_s)

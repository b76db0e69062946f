"""The scenario schema: every MODEL.md parameter, with its MODEL.md default.

Keys are SI unless their name carries the unit (``altitude_km``, ``position_C_in``). Positions and
vectors name their frame. Validation is strict: unknown keys, NaN, infinities and wrong types are
errors, reported with the dotted key path by :mod:`middeck.scenario.loader`.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

# every section and constant, re-exported: `from middeck.scenario.schema import Cabin`
from .base import (  # noqa: F401
    MAX_DIRECTION_COMPONENT,
    TRIANGLE_RTOL,
    Bool,
    Float,
    InertiaValue,
    Int,
    KeyedError,
    Section,
    Str,
    Text,
    Vec3,
    _KeyedError,
    _vec,
)
from .cabin import (  # noqa: F401
    MAX_AIR_SPEED_M_S,
    Cabin,
)
from .control import (  # noqa: F401
    Allocation,
    ChannelGains,
    Control,
    Sensor,
    ThesisDrive,
    Tuning,
    Waypoint,
)
from .disturbances import (  # noqa: F401
    THESIS_FANS,
    AirFieldFrame,
    AirFieldSettings,
    AirJetSettings,
    AtmosphereSettings,
    Disturbances,
    DragSettings,
    Jet,
    SrpSettings,
    Toggle,
)
from .envelope import DesignTable, EnvelopeTable
from .freeflyer import (  # noqa: F401
    THESIS_DICE_INERTIA,
    FreeFlyer,
)
from .host import (  # noqa: F401
    THESIS_SURFACES,
    Attitude,
    Host,
    Surface,
)
from .orbit import Orbit
from .requirements import Requirements
from .runs import (  # noqa: F401
    MAX_RECORDED,
    MAX_STEPS,
    MAX_SURVEY_STEPS,
    SimulationSettings,
    SurveySettings,
)
from .thrusters import (  # noqa: F401
    MIN_VALVE_STEP_CM,
    AirClusterSettings,
    AirModuleSettings,
    AirSystemSettings,
    FanMotorSettings,
    FanSettings,
    ForceCurveSettings,
    MotorSettings,
    NoiseSettings,
    Thruster,
    Thrusters,
    ValveLawSettings,
)
from .wheels import (  # noqa: F401
    Wheel,
    WheelExperiment,
    WheelManagement,
    WheelProfileTerm,
    WheelRequirements,
    Wheels,
    WheelTable,
)


def _wheels_fit(s):
    """Cross-checks of [wheels] against the free-flyer and the step (called by Scenario)."""
    w = s.wheels
    inertia = s.freeflyer.inertia_matrix.copy()
    for i, u in enumerate(w.units):
        a = np.asarray(u.axis_D)
        inertia -= u.spin_inertia_kg_m2 * np.outer(a, a)
        if np.linalg.eigvalsh(inertia).min() <= 0.0:
            raise _KeyedError(
                f"wheels.units[{i}].spin_inertia_kg_m2",
                "the rotors' spin inertia must stay below the free-flyer's inertia about their "
                "axes (freeflyer.inertia_kg_m2 includes the rotors)",
            )
        if u.coulomb_smoothing_rad_s > 0 and u.coulomb_friction_Nm > 0:
            # RK4 on the linear friction zone is stable for lambda dt < 2.78
            lam = (u.coulomb_friction_Nm / u.coulomb_smoothing_rad_s) / u.spin_inertia_kg_m2
            if lam * s.simulation.dt_s > 2.5:
                least = u.coulomb_friction_Nm * s.simulation.dt_s / (2.5 * u.spin_inertia_kg_m2)
                raise _KeyedError(
                    f"wheels.units[{i}].coulomb_smoothing_rad_s",
                    f"too narrow for the step dt_s = {s.simulation.dt_s}: the friction zone is "
                    f"stiff; use at least {least:.3g} rad/s (or 0 for the exact sign)",
                )
    return s


class Scenario(Section):
    """A complete middeck scenario. Build one with :func:`middeck.preset` or
    :func:`middeck.load_scenario`; derive variants with :meth:`with_overrides`."""

    name: Text = Field("custom", max_length=200, description="scenario name")
    description: Text = Field("", max_length=2000, description="one line about the scenario")
    orbit: Orbit = Orbit()
    host: Host = Host()
    cabin: Cabin = Cabin()
    freeflyer: FreeFlyer = FreeFlyer()
    disturbances: Disturbances = Disturbances()
    survey: SurveySettings = SurveySettings()
    thrusters: Thrusters = Thrusters()
    allocation: Allocation = Allocation()
    control: Control = Control()
    sensor: Sensor = Sensor()
    requirements: Requirements = Requirements()
    simulation: SimulationSettings = SimulationSettings()
    wheels: Wheels = Wheels()
    envelope: EnvelopeTable | None = Field(
        None, description="the operating envelope that middeck verify searches"
    )
    design: DesignTable | None = Field(
        None, description="the design variables and objective that middeck design searches"
    )

    @model_validator(mode="after")
    def _wheels(self):
        return _wheels_fit(self)

    @model_validator(mode="after")
    def _gyroscopic_with_wheels(self):
        # The body's Euler term is -omega x (I omega + h): the rigid body's part and the wheels'
        # part of one momentum. Without the first the two are not a body (momentum drifts).
        if self.wheels.enabled and not self.disturbances.flyer_gyroscopic.enabled:
            raise _KeyedError(
                "disturbances.flyer_gyroscopic.enabled",
                "must be true while wheels.enabled is true: the Euler term -omega x (I omega + h) "
                "of a body with wheels keeps its rigid and wheel parts together (switch the "
                "wheels off to study the free-flyer without its own gyroscopic term)",
            )
        return self

    # -- the cabin's items relative to home (they are given relative to the cabin's anchor)
    def anchor_offset_C_m(self) -> np.ndarray:
        """[m] (3,) the cabin anchor relative to home, in C (zeros without an anchor)."""
        off = self.host.anchor_offset_C_m()
        return np.zeros(3) if off is None else off

    def box_C_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) [m] the cabin box relative to home, in C."""
        lo = np.asarray(self.cabin.box_min_C_m, dtype=float)
        hi = np.asarray(self.cabin.box_max_C_m, dtype=float)
        off = self.host.anchor_offset_C_m()
        return (lo, hi) if off is None else (lo + off, hi + off)

    def outside_box(self, point) -> bool:
        """True unless ``point`` [m, C, relative to home] is strictly inside the cabin box."""
        lo, hi = self.box_C_m()
        p = np.asarray(point, dtype=float)
        return bool(np.any(p <= lo) or np.any(p >= hi))

    def box_text(self) -> str:
        """The cabin box relative to home as ``[lo, hi] x [lo, hi] x [lo, hi] m``."""
        lo, hi = self.box_C_m()
        return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi, strict=True)) + " m"

    @model_validator(mode="after")
    def _home_in_box(self):
        lo, hi = self.box_C_m()
        if np.any(lo >= 0.0) or np.any(hi <= 0.0):
            where = "" if self.host.cabin_anchor_structural_in is None else " (after the anchor)"
            raise _KeyedError(
                "cabin",
                f"the cabin box must contain the home point (box_min < 0 < box_max{where})",
            )
        return self

    @model_validator(mode="after")
    def _jets_outside(self):
        jets = self.disturbances.air_jets
        r = self.freeflyer.radius_m
        for table, items in (("fans", jets.fans), ("extra_jets", jets.extra_jets)):
            for i, j in enumerate(items):
                if float(np.linalg.norm(j.position_m + self.anchor_offset_C_m())) < r:
                    unit = "position_C_m" if j.position_C_m is not None else "position_C_in"
                    raise _KeyedError(
                        f"disturbances.air_jets.{table}[{i}].{unit}",
                        f"the nozzle of {j.name!r} is inside the free-flyer at its "
                        f"home point (within freeflyer.radius_m = {r} m)",
                    )
        return self

    @model_validator(mode="after")
    def _masses(self):
        if self.host.mass_kg <= self.freeflyer.mass_kg:
            raise _KeyedError(
                "host.mass_kg",
                f"the host ({self.host.mass_kg:g} kg) must be heavier than the free-flyer it "
                f"carries (freeflyer.mass_kg = {self.freeflyer.mass_kg:g} kg)",
            )
        return self

    @model_validator(mode="after")
    def _targets_in_cabin(self):
        for i, w in enumerate(self.control.waypoints):
            if self.outside_box(w.position_C_m):
                raise _KeyedError(
                    f"control.waypoints[{i}].position_C_m",
                    f"{_vec(w.position_C_m)} m is outside the cabin box {self.box_text()} "
                    "(cabin.box_min_C_m to cabin.box_max_C_m)",
                )
        return self

    @model_validator(mode="after")
    def _cooling(self):
        if self.requirements.min_cooling_flow_m3_s is not None and self.thrusters.model != "plenum":
            raise _KeyedError(
                "requirements.min_cooling_flow_m3_s",
                "the cooling flow is an output of the air system: it needs "
                "thrusters.model = 'plenum' (the force table has no flow)",
            )
        return self

    @model_validator(mode="after")
    def _thesis_drive(self):
        if self.control.drive == "thesis_voltage":
            single = [u.name for u in self.thrusters.units if u.kind == "single"]
            if single:
                raise _KeyedError(
                    "control.drive",
                    f"the thesis voltage drive needs T-nozzles; {single} are single nozzles: "
                    "use 'valve_servo'",
                )
        return self

    @model_validator(mode="after")
    def _rates(self):
        dt = self.simulation.dt_s
        ratio = 1.0 / (self.control.rate_hz * dt)
        if ratio < 1.0 - 1e-9:
            raise _KeyedError(
                "control.rate_hz",
                f"controller rate {self.control.rate_hz} Hz is "
                f"faster than the step (dt_s = {dt} s)",
            )
        if abs(ratio - round(ratio)) > 1e-6:
            raise _KeyedError(
                "control.rate_hz",
                f"the controller period must be a whole number of steps (dt_s = {dt} s)",
            )
        if self.sensor.rate_hz is not None:
            r = 1.0 / (self.sensor.rate_hz * dt)
            if r < 1.0 - 1e-9 or abs(r - round(r)) > 1e-6:
                raise _KeyedError(
                    "sensor.rate_hz",
                    f"the sensor period must be a whole number of steps (dt_s = {dt} s)",
                )
        lat = self.sensor.latency_s / dt
        if abs(lat - round(lat)) > 1e-6:
            raise _KeyedError("sensor.latency_s", f"must be a whole number of steps (dt_s = {dt})")
        return self

    @model_validator(mode="after")
    def _models(self):
        from ..checks import run

        run(self)
        return self

    def with_overrides(self, overrides: dict) -> Scenario:
        """A new scenario with dotted-path overrides applied, e.g. ``{"orbit.altitude_km": 300}``.

        Values are validated like a file; a bad value raises :class:`ScenarioError`.
        """
        from pydantic import ValidationError

        from ..errors import ScenarioError, first_error
        from ..keys import apply_overrides

        data = apply_overrides(self.to_dict(), overrides)
        try:
            return type(self).model_validate(data)
        except ValidationError as exc:
            raise first_error(exc, type(self), data) from None
        except RecursionError:
            raise ScenarioError(self.name, "nested too deep") from None

    def to_dict(self) -> dict:
        """Plain nested dict of every value (None entries dropped), as in the TOML file."""
        return self.model_dump(mode="json", exclude_none=True)

    def to_toml(self) -> str:
        """The full scenario as TOML text that ``middeck check`` accepts."""
        from ..toml_out import dump_toml

        return dump_toml(self.to_dict(), type(self))

"""The disturbance sources: one registry from which every list of sources is derived.

Each source is a force on the free-flyer's CM (in the cabin frame C) and a torque about its CM
(in its body frame D), or one of the two. The kernels write them in registry order into arrays of
shape ``(N_SOURCES, 3)``; records, datasets, summaries, figures, report tables, the thesis cases
and the sweep store are all built from :data:`SOURCES`. Adding a source touches its core model,
this registry, its call in :func:`middeck.engine.flyer.flyer_rhs`, its toggle in the scenario
schema, its tests and its docs (docs/design.md).

Kinds
-----
``apparent``
    The cabin moves and the free-flyer does not: forces and torques that exist only because the
    host is pushed, turned or rotating (MODEL.md section 10).
``orbital``
    Gravity and the nominal orbital rotation of the cabin: the Clohessy-Wiltshire terms.
``real``
    Forces and torques that act on the free-flyer itself.
``inertial``
    The free-flyer's own rigid-body kinematics (its gyroscopic term), caused by whatever made it
    rotate; no outside agent.

The disturbance ``total`` is the sum over every source; thruster forces are control and are
reported separately.
"""

from __future__ import annotations

from dataclasses import dataclass

HOST_STATE = (
    "orbit",
    "host",
    "disturbances.atmosphere",
    "disturbances.drag",
    "disturbances.srp",
    "disturbances.gravity_gradient",
)
"""Scenario sections that set the host's motion (:func:`middeck.params.host.host_config`):
its orbit, its body and attitude, the air it flies through and the loads that turn it."""


@dataclass(frozen=True, kw_only=True)
class Source:
    """One disturbance source.

    name : key in outputs (``force_<name>``, ``torque_<name>``) and in the scenario
        (``disturbances.<name>``, whose ``enabled`` switches it).
    label : short text for figures and tables.
    kind : ``apparent``, ``orbital``, ``real`` or ``inertial`` (module notes).
    host_caused : True when the host's motion is its cause (it vanishes for a host that is not
        pushed or turned).
    has_force, has_torque : which of the two the source can produce; the other is identically
        zero (force in C [N], torque about the CM in D [N m]).
    reads : the scenario sections and values its value depends on, besides its own table
        ``disturbances.<name>``, as dotted paths (``"cabin.density"`` is the cabin air's
        density, set by ``cabin.pressure_psi`` and the reference values). Every cache of a part
        of the disturbance is keyed by the reads of the sources in it
        (:func:`middeck.scenario.keys.touching`); ``tests/test_architecture.py`` traces each
        source's parameters and fails if one reads something it does not declare.
    density_proportional : its value is proportional to the cabin air's density and depends on
        the cabin through it only (the screening model computes it once and scales it).
    description : one line for documentation and dataset attributes.
    """

    name: str
    label: str
    kind: str
    host_caused: bool
    has_force: bool
    has_torque: bool
    reads: tuple[str, ...]
    density_proportional: bool = False
    description: str

    force_frame = "C"
    torque_frame = "D"
    force_units = "N"
    torque_units = "N m"

    @property
    def table(self) -> str:
        """Its scenario table, ``disturbances.<name>``."""
        return f"disturbances.{self.name}"


SOURCES: tuple[Source, ...] = (
    Source(
        name="drag",
        label="atmospheric drag (apparent)",
        kind="apparent",
        host_caused=True,
        has_force=True,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description=(
            "the host's drag deceleration and the angular acceleration its drag torque causes"
        ),
    ),
    Source(
        name="srp",
        label="solar radiation pressure (apparent)",
        kind="apparent",
        host_caused=True,
        has_force=True,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description=(
            "the host's solar-pressure acceleration and the angular acceleration of its torque"
        ),
    ),
    Source(
        name="gravity_gradient",
        label="host gravity-gradient torque (apparent)",
        kind="apparent",
        host_caused=True,
        has_force=True,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description="the host's angular acceleration under its gravity-gradient torque",
    ),
    Source(
        name="host_rotation",
        label="host rotation off nominal (apparent)",
        kind="apparent",
        host_caused=True,
        has_force=True,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description=(
            "kinematics of the host's departure from its nominal rate: Coriolis, centripetal and "
            "gyroscopic terms of d_omega = omega - omega_nominal"
        ),
    ),
    Source(
        name="orbital_offset",
        label="orbital offset",
        kind="orbital",
        host_caused=False,
        has_force=True,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description=(
            "tidal gravity and the nominal orbital rotation of the cabin (Clohessy- Wiltshire)"
        ),
    ),
    Source(
        name="flyer_gravity_gradient",
        label="free-flyer gravity-gradient torque",
        kind="real",
        host_caused=False,
        has_force=False,
        has_torque=True,
        reads=(*HOST_STATE, "freeflyer"),
        description="the gravity-gradient torque on the free-flyer itself, 3 n^2 c x (I c)",
    ),
    Source(
        name="flyer_gyroscopic",
        label="free-flyer gyroscopic (own rotation)",
        kind="inertial",
        host_caused=False,
        has_force=False,
        has_torque=True,
        reads=("freeflyer",),
        description=(
            "the free-flyer's own Euler term -omega_DC x I omega_DC of its rotation in the cabin"
        ),
    ),
    Source(
        name="air_jets",
        label="cabin air jets",
        kind="real",
        host_caused=False,
        has_force=True,
        has_torque=True,
        reads=("host", "freeflyer", "cabin.density", "simulation.jet_update"),
        density_proportional=True,
        description=(
            "momentum of the cabin's locker-fan and vent jets intercepted by the free-flyer"
        ),
    ),
    Source(
        name="cabin_drag",
        label="cabin-air drag",
        kind="real",
        host_caused=False,
        has_force=True,
        has_torque=False,
        reads=("freeflyer", "cabin.density", "cabin.ventilation_C_m_s"),
        description="the free-flyer's drag in the cabin air (still or ventilated)",
    ),
    Source(
        name="air_field",
        label="cabin air field (CFD or measured)",
        kind="real",
        host_caused=False,
        has_force=True,
        has_torque=True,
        reads=("host", "freeflyer", "cabin", "simulation.duration_s", "survey.duration_s"),
        description=(
            "the free-flyer's drag in a gridded cabin air field (CFD or measured), summed over its "
            "shell points"
        ),
    ),
)
"""Every disturbance source, in kernel order."""

NAMES: tuple[str, ...] = tuple(s.name for s in SOURCES)
N_SOURCES = len(SOURCES)
INDEX: dict[str, int] = {s.name: i for i, s in enumerate(SOURCES)}
BY_NAME: dict[str, Source] = {s.name: s for s in SOURCES}

# kernel indices (numba reads module globals as compile-time constants)
I_DRAG = INDEX["drag"]
I_SRP = INDEX["srp"]
I_GRAVITY_GRADIENT = INDEX["gravity_gradient"]
I_HOST_ROTATION = INDEX["host_rotation"]
I_ORBITAL_OFFSET = INDEX["orbital_offset"]
I_FLYER_GRAVITY_GRADIENT = INDEX["flyer_gravity_gradient"]
I_FLYER_GYROSCOPIC = INDEX["flyer_gyroscopic"]
I_AIR_JETS = INDEX["air_jets"]
I_CABIN_DRAG = INDEX["cabin_drag"]
I_AIR_FIELD = INDEX["air_field"]

FORCE_SOURCES: tuple[str, ...] = tuple(s.name for s in SOURCES if s.has_force)
"""Sources with a force: each has a ``force_<name>`` output."""
TORQUE_SOURCES: tuple[str, ...] = tuple(s.name for s in SOURCES if s.has_torque)
"""Sources with a torque: each has a ``torque_<name>`` output."""

TOTAL_LABEL = "all disturbances"


def label(name: str) -> str:
    """The figure label of a source, or of ``total``."""
    return TOTAL_LABEL if name == "total" else BY_NAME[name].label


def with_total() -> tuple[str, ...]:
    """Every source name, then ``total``."""
    return (*NAMES, "total")


def output_variables() -> tuple[str, ...]:
    """The per-source output names ``force_<name>`` and ``torque_<name>``, then the totals."""
    return (
        *(f"force_{n}" for n in FORCE_SOURCES),
        "force_total",
        *(f"torque_{n}" for n in TORQUE_SOURCES),
        "torque_total",
    )


def split_variable(var: str) -> tuple[str, str]:
    """``"force_air_jets"`` -> ``("force", "air_jets")``; raises KeyError for other names."""
    quantity, _, name = var.partition("_")
    names = FORCE_SOURCES if quantity == "force" else TORQUE_SOURCES if quantity == "torque" else ()
    if name != "total" and name not in names:
        raise KeyError(var)
    return quantity, name


def all_off() -> dict[str, bool]:
    """Scenario overrides that switch every source off."""
    return {f"disturbances.{n}.enabled": False for n in NAMES}

"""The air field's builder: the block of a gridded field a run can reach, and the shell."""

from __future__ import annotations

import numpy as np

from ..core.host import dcm_BO_euler
from ..scenario.errors import ScenarioError
from ..scenario.schema import Scenario
from .memo import builder

AIR_FIELD_READS = (
    "disturbances.air_field",
    "freeflyer",
    "host",
    "cabin",
    "simulation.duration_s",
    "survey.duration_s",
)
"""What an air field's bundle reads (and, through the settings, the field's file)."""


def check_air_field(s: Scenario) -> None:
    """Check an enabled air field's file from its metadata alone (the velocities stay on disk).

    Raises ScenarioError keyed ``disturbances.air_field.file`` for a missing or malformed file.
    """
    from ..airflow import AirflowError, open_field

    af = s.disturbances.air_field
    if af.enabled:
        try:
            open_field(af.file).close()
        except AirflowError as exc:
            raise ScenarioError("disturbances.air_field.file", str(exc)) from None


@builder(*AIR_FIELD_READS, memo=False)
def air_field_params(s: Scenario, duration_s: float | None = None):
    """The :class:`~middeck.core.airfield.AirFieldParams` of a scenario (inert when it is off).

    Reads only the block of the field the run can reach: the time steps of
    ``[time_offset, time_offset + duration]`` (all of them when a loop wraps) and the nodes of the
    cabin box grown by the shell's reach, carried into G by ``disturbances.air_field.frame``.

    Parameters
    ----------
    duration_s : [s] the run's length; default the longer of ``simulation.duration_s`` and
        ``survey.duration_s``.

    Raises
    ------
    ScenarioError
        Keyed ``disturbances.air_field.file``: the file is missing or malformed, the block is not
        finite, or it needs more than ``max_memory_mb``.
    """
    from ..airflow import AirflowError, load_for_run
    from ..core.airfield import grid_air_field, no_air_field, sphere_shell

    af = s.disturbances.air_field
    rho = s.cabin.density
    if not af.enabled:
        return no_air_field(rho)
    ff = s.freeflyer
    shell_D, cd_area = sphere_shell(
        af.shell_points,
        ff.radius_m,
        ff.drag_cd * ff.cabin_drag_area,
        ff.cm_offset_D_m,
        af.shell_radius_m,
    )
    reach = float(np.linalg.norm(shell_D, axis=-1).max())
    dcm_GC = dcm_BO_euler(np.radians(af.frame.euler321_deg))
    r_GC_C = np.asarray(af.frame.origin_C_m, dtype=float)
    off = s.host.anchor_offset_C_m()
    if off is not None:  # the field's frame is fixed to the cabin's anchor, not to home
        r_GC_C = r_GC_C + off
    box_lo, box_hi = s.box_C_m()
    if duration_s is None:
        duration_s = max(s.simulation.duration_s, s.survey.duration_s)
    try:
        f = load_for_run(
            af.file,
            box_lo - reach,
            box_hi + reach,
            dcm_GC,
            r_GC_C,
            af.time_offset_s,
            duration_s,
            af.time_mode == "loop",
            int(af.max_memory_mb * 1e6),
        )
    except AirflowError as exc:
        raise ScenarioError("disturbances.air_field.file", str(exc)) from None
    base = s.cabin.ventilation_C_m_s if af.combine == "add" else (0.0, 0.0, 0.0)
    return grid_air_field(
        f.velocity_G,
        f.origin_G,
        f.spacing_G,
        shell_D,
        cd_area,
        rho,
        lo_G=f.lo_G,
        hi_G=f.hi_G,
        dcm_GC=dcm_GC,
        r_GC_C=r_GC_C,
        scale=af.scale,
        v_base_C=base,
        time_offset=af.time_offset_s,
        t_first=f.t_first,
        t_last=f.t_last,
        dt=f.dt,
        t0_loaded=f.t0_loaded,
        loop=af.time_mode == "loop",
        outside=af.outside,
    )

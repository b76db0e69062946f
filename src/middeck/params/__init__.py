"""The parameters layer: one builder per subsystem turns a scenario's settings into bundles.

``scenario`` (data) -> ``params`` (bundles of :mod:`middeck.bundles`, memoised by what each
builder reads, :mod:`~middeck.params.memo`) -> the kernels (:mod:`middeck.engine`) and the design
quantities (:mod:`middeck.quantities`). One module per subsystem:

* :mod:`~middeck.params.host`: the host's orbit, attitude, body and atmosphere;
* :mod:`~middeck.params.flyer`: the free-flyer, its cabin and its disturbance sources;
* :mod:`~middeck.params.air_field`: a gridded air field's block and the free-flyer's shell;
* :mod:`~middeck.params.thrusters`: the thrusters (force table or air system) and what they can
  do (authority, limits, dead band);
* :mod:`~middeck.params.control`: the controller, its gains, allocation, reference and sensor;
* :mod:`~middeck.params.wheels`: the reaction wheels and their budget.

Where each thing is anchored: the home point (``host.home_*``) is the origin of the cabin frame
C; the cabin box, the jets' nozzles and the air field's origin are given in C, relative to it
(docs/design.md).
"""

from . import checks  # noqa: F401  (registers the model checks with the schema)
from .air_field import AIR_FIELD_READS, air_field_params, check_air_field  # noqa: F401
from .cabin import density, density_ratio  # noqa: F401
from .control import (  # noqa: F401
    LOOP_READS,
    channel_plants,
    control_params,
    loop_params,
    pid_gains,
    servo_bandwidth,
    thesis_filter,
)
from .flyer import (  # noqa: F401
    AIR_FIELD_SUPERSEDES,
    FLYER_READS,
    air_field_supersedes,
    enabled_sources,
    flyer_params,
    jet_names,
)
from .host import dcm_BO0, host_config, mean_motion  # noqa: F401
from .memo import builder, clear  # noqa: F401
from .thrusters import (  # noqa: F401
    THRUSTER_READS,
    actuator_params,
    air_system_params,
    allocation_map,
    authority_along,
    authority_attained,
    axis_authority,
    deadband_wrench,
    failed_valve_positions,
    fan_curve,
    force_curve,
    plenum_limits,
    thruster_bounds,
    thruster_geometry,
    thruster_set,
    valve_law,
    wheel_authority_along,
)
from .wheels import (  # noqa: F401
    held_wheels,
    loop_wheel_params,
    wheel_budget,
    wheel_params,
    wheel_profile,
)

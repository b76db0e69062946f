"""Design quantities: what a set of parameters can do, as functions of parameter bundles.

Authority (pure force and torque along each axis, along any wrench, along the wheels' axes),
the coupled air system's limits, the runaway, the wheels' budget, the valves' dead band and the
controller's tuning. Each takes the bundles of :mod:`middeck.bundles` (a
:class:`~middeck.bundles.thrusters.ThrusterSet`, a :class:`~middeck.bundles.wheels.WheelParams`)
and numbers, never a scenario, so that a design optimiser can vary the parameters directly;
:mod:`middeck.params` offers each one for a scenario as well (memoised by what it reads).

This layer sits above the physics core (:mod:`middeck.core`) and below the builders
(:mod:`middeck.params`).
"""

"""The physics core of middeck: one model per module, as numpy functions and compiled kernels.

Every numpy model function accepts arrays with leading batch axes, for example ``(run, time)``,
and trailing components ``(..., 3)``, and broadcasts. Beside them, several modules hold the
model's compiled form (numba kernels on 3-tuples and bundles: the jets, the air field, the air
system, the wheels, the valve curves, the cabin drag), which the integrators of
:mod:`middeck.engine` call and which the tests pin to the numpy form or to an oracle. Nothing
here imports configuration, command-line, plotting or file I/O code; parameters arrive as plain
arrays or the bundles of :mod:`middeck.bundles`.

Modules
-------
constants   physical constants (MODEL.md section 1)
rotations   direction cosine matrices and quaternions (section 2)
orbit       circular orbit, Sun direction, eclipse, solar flux (section 3)
atmosphere  thesis density model and NRLMSIS (section 5)
host        host drag, SRP, gravity gradient, attitude modes, rotation (sections 2, 6-9)
sources     the registry of disturbance sources, from which every list of them is derived
relative    relative motion of the free-flyer and its per-source split (section 10)
airjets     cabin air jets and the offset-disc intercept (section 11)
cabin_drag  the free-flyer's own drag in cabin air (section 11)
thruster    the air-thruster actuator chain (section 13)
allocation  thruster wrench map and allocation under saturation (section 14)
control     PID channels, Ziegler-Nichols tuning and linear plants (section 15)
wheels      reaction wheels, torque profiles, momentum management (issue 17)
"""

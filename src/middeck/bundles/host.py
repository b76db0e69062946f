"""The host's bundles: its propagation settings, its atmosphere, its kernel constants."""

from __future__ import annotations

from . import Field, bundle

__all__ = ["AtmosphereConfig", "HostConfig", "HostKernelParams", "InertialHostParams"]

ATMOSPHERE = (
    Field("model", "str", "()", "density model: heald1997, exponential or nrlmsis"),
    Field("diurnal", "str", "()", "diurnal variation: smooth, stepped or none"),
    Field("diurnal_applies_to", "str", "()", "what the diurnal factors scale"),
    Field("diurnal_factors", "1", "(K,)", "the diurnal table's factors"),
    Field("reference_density", "kg/m^3", "()", "the reference density of the model"),
    Field("epoch", "str", "()", "ISO 8601 epoch of t = 0 (NRLMSIS)"),
    Field("f107", "sfu", "()", "daily solar 10.7 cm flux (NRLMSIS)"),
    Field("f107a", "sfu", "()", "81-day mean solar flux (NRLMSIS)"),
    Field("ap", "1", "()", "geomagnetic index (NRLMSIS)"),
    Field("sample_s", "s", "()", "NRLMSIS sampling grid; 0: every half-step", default=10.0),
)

AtmosphereConfig = bundle(
    "AtmosphereConfig",
    ATMOSPHERE,
    "Density model settings; see :mod:`middeck.core.atmosphere`.",
    __name__,
    frozen_dataclass=True,
)

HOST = (
    Field("altitude_m", "m", "()", "orbit altitude above the Earth's radius"),
    Field("mean_motion", "rad/s", "()", "orbital rate n"),
    Field("earth_radius", "m", "()", "the Earth's radius"),
    Field("beta", "rad", "()", "Sun angle to the orbit plane"),
    Field("noon_time", "s", "()", "time of orbit noon"),
    Field("phase_of_year", "rad", "()", "the Earth's phase on its orbit (Sun direction)"),
    Field("inclination", "rad", "()", "orbit inclination"),
    Field("arg_latitude0", "rad", "()", "argument of latitude at t = 0"),
    Field("corotating_atmosphere", "bool", "()", "the air turns with the Earth"),
    Field("atmosphere", "bundle", "()", "the :class:`AtmosphereConfig`"),
    Field("attitude_mode", "str", "()", "lvlh, lvlh_euler or inertial"),
    Field("dcm_BO0", "1", "(3, 3)", "maps O components to B at t = 0", frame="BO"),
    Field("rotation", "str", "()", "free_drift or ideal_hold"),
    Field("mass", "kg", "()", "the host's mass"),
    Field("inertia_B", "kg m^2", "(3, 3)", "the host's inertia about its CM", frame="B"),
    Field("r_cp_B", "m", "(3,)", "centre of pressure relative to the CM", frame="B"),
    Field("normals_B", "1", "(K, 3)", "outward unit normals of the K surfaces", frame="B"),
    Field("areas", "m^2", "(K,)", "surface areas"),
    Field("drag_cd", "1", "(K,)", "drag coefficients"),
    Field("solar_k", "1", "(K,)", "the thesis's solar-pressure coefficients K"),
    Field("specular", "1", "(K,)", "specular reflectivities (flat-plate model)"),
    Field("diffuse", "1", "(K,)", "diffuse reflectivities (flat-plate model)"),
    Field("srp_model", "str", "()", "heald1997 or flat_plate", default="heald1997"),
    Field("drag_on", "bool", "()", "drag acts on the host", default=True),
    Field("srp_on", "bool", "()", "solar pressure acts on the host", default=True),
    Field("gg_on", "bool", "()", "the gravity-gradient torque acts on the host", default=True),
    Field("solar_constant", "W/m^2", "()", "solar flux at 1 AU", default=1358.0),
)


def _radius(self) -> float:
    """[m] orbit radius, ``earth_radius + altitude_m``."""
    return self.earth_radius + self.altitude_m


def _key(self) -> bytes:
    """A byte string equal for hosts that give identical propagation."""
    from . import bundle_key

    return bundle_key(self)


HostConfig = bundle(
    "HostConfig",
    HOST,
    "Everything the host propagation needs, in SI (:func:`middeck.params.host.host_config`).\n\n"
    "Arrays are numpy; the dataclass is frozen and hashable by identity. Use :meth:`key` to group\n"
    "equal hosts in a batch.",
    __name__,
    frozen_dataclass=True,
    methods={"radius": property(_radius), "key": _key},
)

HOST_KERNEL = (
    Field("n", "rad/s", "()", "mean motion"),
    Field("pressure", "N/m^2", "()", "solar pressure"),
    Field("mass", "kg", "()", "the host's mass"),
    Field("inertia_B", "kg m^2", "(3, 3)", "inertia about the CM", frame="B"),
    Field("inv_inertia_B", "1/(kg m^2)", "(3, 3)", "its inverse", frame="B"),
    Field("r_cp_B", "m", "(3,)", "CP relative to the CM", frame="B"),
    Field("normals_B", "1", "(K, 3)", "outward surface normals", frame="B"),
    Field("cd_area", "m^2", "(K,)", "C_D times area"),
    Field("k_area", "m^2", "(K,)", "K times area (plain areas in flat-plate mode)"),
    Field("specular", "1", "(K,)", "specular reflectivities"),
    Field("diffuse", "1", "(K,)", "diffuse reflectivities"),
    Field("srp_flat", "bool", "()", "flat-plate SRP instead of the thesis K S model"),
    Field("drag_on", "bool", "()", "drag acts"),
    Field("srp_on", "bool", "()", "solar pressure acts"),
    Field("gg_on", "bool", "()", "the gravity-gradient torque acts"),
    Field("inertial", "bool", "()", "inertial hold (no orbital rate)"),
    Field("free_drift", "bool", "()", "integrate the rotation (else hold the nominal attitude)"),
)

HostKernelParams = bundle(
    "HostKernelParams",
    HOST_KERNEL,
    "The constants of the host kernel, SI (built by :func:`middeck.engine.host.propagate_host`).",
    __name__,
)

INERTIAL_HOST = (
    Field("mu", "m^3/s^2", "()", "the Earth's gravitational parameter"),
    Field("mass", "kg", "()", "the host's mass"),
    Field("inertia_B", "kg m^2", "(3, 3)", "inertia about the CM", frame="B"),
    Field("inv_inertia_B", "1/(kg m^2)", "(3, 3)", "its inverse", frame="B"),
    Field("r_cp_B", "m", "(3,)", "CP relative to the CM", frame="B"),
    Field("normals_B", "1", "(K, 3)", "outward facet normals", frame="B"),
    Field("cd_area", "m^2", "(K,)", "C_D times area"),
    Field("base_density", "kg/m^3", "()", "rho0 exp(h0 / H), the density at zero altitude"),
    Field("scale_height", "m", "()", "the exponential atmosphere's scale height"),
    Field("earth_radius", "m", "()", "the Earth's radius"),
    Field("drag_on", "bool", "()", "drag acts"),
    Field("gg_on", "bool", "()", "the gravity-gradient torque acts"),
)

InertialHostParams = bundle(
    "InertialHostParams",
    INERTIAL_HOST,
    "The constants of :func:`middeck.engine.inertial_host.inertial_host_kernel`, SI.",
    __name__,
)

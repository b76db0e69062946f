"""Gain tuning of the six PID channels (docs/control.md): pole placement or Ziegler-Nichols."""

from __future__ import annotations

import numpy as np


class TuningError(ValueError):
    """A rule that cannot tune a channel (the channel's name and the reason)."""

    def __init__(self, axis: str, reason: str):
        self.axis = axis
        super().__init__(f"cannot tune channel {axis}: {reason}")


AXES = ("x", "y", "z", "rx", "ry", "rz")


def servo_bandwidth(servo_gain_v_per_m: float, gear_m_per_rad: float, k_m: float) -> float:
    """[rad/s] bandwidth of the valve servo's position loop: ``K_v G k_m``."""
    return servo_gain_v_per_m * gear_m_per_rad * k_m


def pole_placement_gains(js, bandwidths, damping: float):
    """(kp, ki, kd), each (6,): the channels of plants ``1 / (J s^2)`` with ``J`` [kg, kg m^2]
    ``js`` placed at ``bandwidths`` [rad/s] (:func:`middeck.core.control.pole_placement`)."""
    from ..core.control import pole_placement

    gains = [pole_placement(j, w, damping) for j, w in zip(js, bandwidths, strict=True)]
    return _stack(gains)


def ziegler_nichols_gains(plants, rule: str):
    """(kp, ki, kd), each (6,), from each channel plant's ultimate point and ``rule``.

    Raises :class:`TuningError` for a channel without an ultimate point.
    """
    from ..core.control import NoUltimatePoint, ultimate_point, ziegler_nichols

    gains = []
    for axis, plant in zip(AXES, plants, strict=True):
        try:
            ku, tu = ultimate_point(plant)
        except NoUltimatePoint as exc:
            raise TuningError(axis, str(exc)) from None
        gains.append(ziegler_nichols(ku, tu, rule))
    return _stack(gains)


def _stack(gains):
    return (
        np.array([g.kp for g in gains]),
        np.array([g.ki for g in gains]),
        np.array([g.kd for g in gains]),
    )

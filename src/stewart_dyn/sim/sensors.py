"""Leg-length sensors of the plants: position only (the paper's partial state feedback),
with white noise and quantization (SI units: m). A stale sensor is a placement of the loop
delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`, ``placement="reading"``)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..core import validate
from ..core.exceptions import ConfigurationError

#: Largest sensor resolution or noise (m): the legs' stroke is below a metre.
MAX_SENSOR_M = 1.0


@dataclass(frozen=True)
class SensorModel:
    """Leg-length sensors (position only, the paper's partial state feedback).

    Attributes
    ----------
    resolution : float
        Quantization step (m); 0 for none; in [0, :data:`MAX_SENSOR_M`].
    noise_std : float
        White measurement noise, standard deviation (m); in [0, :data:`MAX_SENSOR_M`].
    """

    resolution: float = 0.0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("resolution", "noise_std"):
            object.__setattr__(self, name, validate.nonnegative(getattr(self, name), f"SensorModel.{name}",
                                                                "m", high=MAX_SENSOR_M, error=ConfigurationError))


def measurement(lengths, noise, sensor: SensorModel):
    """Measured leg lengths: true ``lengths`` + noise, quantized to the resolution (m)."""
    y = lengths + noise
    if sensor.resolution > 0:
        y = sensor.resolution * ca.floor(y / sensor.resolution + 0.5)
    return y


__all__ = ["SensorModel", "measurement"]

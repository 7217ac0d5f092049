"""Leg-length sensors of the plants: position only (the paper's partial state feedback),
with white noise and quantization (SI units: m). A stale sensor is a placement of the loop
delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`, ``placement="reading"``)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..core.exceptions import ConfigurationError


@dataclass(frozen=True)
class SensorModel:
    """Leg-length sensors (position only, the paper's partial state feedback).

    Attributes
    ----------
    resolution : float
        Quantization step (m); 0 for none.
    noise_std : float
        White measurement noise, standard deviation (m).
    """

    resolution: float = 0.0
    noise_std: float = 0.0

    def __post_init__(self) -> None:
        if not (self.resolution >= 0 and self.noise_std >= 0):
            raise ConfigurationError(f"sensor resolution and noise_std must be >= 0 m, got "
                                     f"{self.resolution}, {self.noise_std}")


def measurement(lengths, noise, sensor: SensorModel):
    """Measured leg lengths: true ``lengths`` + noise, quantized to the resolution (m)."""
    y = lengths + noise
    if sensor.resolution > 0:
        y = sensor.resolution * ca.floor(y / sensor.resolution + 0.5)
    return y


__all__ = ["SensorModel", "measurement"]

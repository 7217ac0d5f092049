r"""Where the digital loop's delay sits: :class:`LoopDelay`, a property of the plant.

A rig's real-time controller runs on a clock of period :math:`T` (docs/design.md, "The loop
delay"). Three placements of its delay of :math:`d` samples (``samples``) and a computation
delay of a fraction :math:`f` of the period (``computation``):

* ``"command"`` (the default, the paper's "the sampling period is the dominant time delay"):
  the controller reads :math:`y_k` at the tick :math:`kT`, computes :math:`u_k`, and the
  command acts from :math:`(k + d + f)T`; over the period :math:`[kT, (k+1)T)` the plant sees
  :math:`u_{k-d-1}` on :math:`[kT, (k+f)T)` and :math:`u_{k-d}` after (one segment when
  :math:`f = 0`). The rollout holds the commands in flight in a queue
  (:meth:`LoopDelay.command_queue`).
* ``"reading"``: a stale sensor, the controller sees :math:`y_{k-d}` and its command acts at
  once (plus :math:`f`); the rollout queues the readings (:meth:`LoopDelay.reading_queue`).
* ``"none"``: :math:`y_k` read and :math:`u_k` applied at :math:`kT` (``samples`` is ignored).

For a linear loop :math:`u = -K y` around a sampled plant :math:`G(z)` both placements close
:math:`1 + z^{-d}K G(z) = 0`: the stability limit depends on the delay, not on where it sits;
what differs is which reference instant the controller's reading belongs to.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import casadi as ca
import numpy as np

from ..core.exceptions import ConfigurationError

DelayPlacement = Literal["none", "command", "reading"]
DELAY_PLACEMENTS: tuple[str, ...] = get_args(DelayPlacement)
#: Largest sample delay of a loop (the queues are unrolled in the generated rollout).
MAX_DELAY_SAMPLES = 4


@dataclass(frozen=True)
class LoopDelay:
    r"""The delay of the digital loop and where it sits (module docstring).

    Attributes
    ----------
    placement : {"none", "command", "reading"}
        ``"command"``: the command computed from the reading at :math:`k` acts from
        :math:`(k + d + f)T`; ``"reading"``: the controller sees :math:`y_{k-d}`, its command
        acting from :math:`(k + f)T`; ``"none"``: no delay.
    samples : int
        :math:`d`, whole periods, 0 to :data:`MAX_DELAY_SAMPLES` (ignored by ``"none"``).
    computation : float
        :math:`f`, the computation delay as a fraction of the control period,
        :math:`0 \le f < 1` (0 with ``"none"``); :math:`fT` must be a whole number of the
        plant's integration steps (:meth:`check_step`).
    """

    placement: DelayPlacement = "command"
    samples: int = 1
    computation: float = 0.0

    def __post_init__(self) -> None:
        if self.placement not in DELAY_PLACEMENTS:
            raise ConfigurationError(f"LoopDelay.placement must be one of {list(DELAY_PLACEMENTS)}, "
                                     f"got {self.placement!r}")
        if (isinstance(self.samples, bool) or not isinstance(self.samples, int)
                or not 0 <= self.samples <= MAX_DELAY_SAMPLES):
            raise ConfigurationError(f"LoopDelay.samples must be an integer in [0, {MAX_DELAY_SAMPLES}], "
                                     f"got {self.samples!r}")
        f = self.computation
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 <= f < 1.0:
            raise ConfigurationError(f"LoopDelay.computation must be a fraction of the control period "
                                     f"in [0, 1), got {f!r}")
        if self.placement == "none" and f != 0.0:
            raise ConfigurationError(f"LoopDelay.computation = {f!r} needs a delay placement "
                                     "('command' or 'reading'), got 'none'")

    @property
    def reading_samples(self) -> int:
        """Periods by which the controller's reading is old (``"reading"``: ``samples``)."""
        return self.samples if self.placement == "reading" else 0

    @property
    def command_samples(self) -> int:
        """Whole periods between a command's instant and the period it acts in."""
        return self.samples if self.placement == "command" else 0

    @property
    def loop_samples(self) -> int:
        r""":math:`d` of the loop's transfer function :math:`z^{-d}` (either placement)."""
        return self.reading_samples + self.command_samples

    @property
    def command_queue(self) -> int:
        """Commands in flight held by the rollout state: :math:`d` (+1 with a computation
        delay, the previous command acting over the first :math:`fT` of a period)."""
        return self.command_samples + (1 if self.computation > 0 else 0)

    @property
    def reading_queue(self) -> int:
        """Past readings held by the rollout state."""
        return self.reading_samples

    def split_steps(self, period_steps: int, step: float, period: float, what: str) -> int:
        r"""Steps of size ``step`` (s) in the first segment :math:`fT` of a period of
        ``period_steps`` steps (``period`` s); a :class:`ConfigurationError` unless
        :math:`fT` is a whole number of them (``what`` names the step)."""
        n = self.computation * period / step
        if abs(n - round(n)) > 1e-9 or not 0 <= round(n) < period_steps:
            raise ConfigurationError(
                f"LoopDelay.computation = {self.computation!r}: the computation delay "
                f"{self.computation * period:g} s must be a multiple of {what} ({step:g} s); "
                f"allowed fractions: multiples of {step / period:g} below 1")
        return int(round(n))

    def describe(self) -> str:
        """A short text for tables, e.g. ``"command, 1 sample"``."""
        if self.placement == "none" or (self.loop_samples == 0 and self.computation == 0):
            return "none"
        text = f"{self.placement}, {self.samples} sample{'s' if self.samples != 1 else ''}"
        return text + (f" + {self.computation:g} T" if self.computation else "")


#: No delay at all.
NO_DELAY = LoopDelay("none", 0)


def advance_queue(entries: ca.MX, new: ca.MX) -> tuple[ca.MX, ca.MX]:
    """``(oldest, shifted)``: the oldest 6-vector of a rollout queue of commands or readings
    (``new`` if the queue is empty) and the queue with it dropped and ``new`` appended."""
    if entries.numel() == 0:
        return new, entries
    return entries[:6], ca.vertcat(entries[6:], new)


def initial_queues(delay: LoopDelay, y0: np.ndarray) -> np.ndarray:
    """``(N, 6 (command_queue + reading_queue))``: the queues of ``delay`` at the first
    instant for the first readings ``y0`` ``(N, 6)`` (m): no command in flight (0 V, the
    valves closed before the controller starts) and the first reading as every past one."""
    n = len(y0)
    return np.concatenate([np.zeros((n, 6 * delay.command_queue)),
                           np.tile(y0, (1, delay.reading_queue))], axis=1)

__all__ = ["DELAY_PLACEMENTS", "DelayPlacement", "LoopDelay", "MAX_DELAY_SAMPLES", "NO_DELAY", "advance_queue",
           "initial_queues"]

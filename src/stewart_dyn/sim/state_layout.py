r"""The layout of the compiled rollout: its per-sample input, its folded state, its record.

Per controller sample the rollout (:func:`stewart_dyn.sim.plant.control_period`) takes the
controllers' reference and the sensor noise (:data:`INPUT_WIDTH` entries), folds the plant
state, the controller state, the loop delay's queues, the outcome, the clock and the
controller parameters into one state vector (:class:`StateLayout`), and records one row per
sample (:meth:`StateLayout.record_slices`); :func:`plant_state_labels` names the plant state
entries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .drawn_parameters import LEG_PARAMETERS, PLANT_PARAMETERS
from .plant_config import PlantConfig

#: Per controller sample, the rollout's input is the controllers' reference
#: ``r = [l_d, ld_d, ldd_d, f_g]`` (m, m/s, m/s^2, N, 6 each; ``control.base.N_REFERENCE``)
#: and the sensor noise (m, 6).
REFERENCE_WIDTH = 24
NOISE_WIDTH = 6
INPUT_WIDTH = REFERENCE_WIDTH + NOISE_WIDTH
#: Names of the pose coordinates (``q``, m and rad; ``qd``, their rates).
POSE_NAMES = ("x", "y", "z", "alpha", "beta", "gamma")


def _slices(names: tuple[str, ...], widths: tuple[int, ...]) -> dict[str, slice]:
    """Consecutive slices of the given widths, by name."""
    o = np.cumsum([0, *widths])
    return {n: slice(int(a), int(b)) for n, a, b in zip(names, o[:-1], o[1:])}


def plant_state_labels(config: PlantConfig) -> tuple[str, ...]:
    """The name of every plant state entry: ``q.x`` ... ``qd.gamma``, then per leg the Eq. 23
    direction ``sigma.leg1`` (simulation) or ``xv.leg1, xv_dot.leg1, p_a.leg1, p_b.leg1``
    (experiment, leg-major), then a drawn plant's parameters (``spread``)."""
    labels = [f"q.{n}" for n in POSE_NAMES] + [f"qd.{n}" for n in POSE_NAMES]
    legs = [f"leg{j + 1}" for j in range(6)]
    labels += list(config.cylinders.state_labels())
    if config.spread is not None:
        labels += [f"{name}.{leg}" for name in LEG_PARAMETERS for leg in legs] + list(PLANT_PARAMETERS)
    return tuple(labels)


@dataclass(frozen=True)
class StateLayout:
    """Offsets of the folded rollout state ``s = [x, xc, commands, readings, status,
    t_event, t, p]`` (plant state, controller state, the commands in flight and the past
    readings of the loop delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`, oldest first,
    6 per entry), outcome, its time, clock, controller parameters) and of the record of each
    sample (:meth:`record_slices`)."""

    nx: int
    nc: int
    npar: int
    n_commands: int = 0
    n_readings: int = 0

    @classmethod
    def of(cls, nx: int, controller, config: PlantConfig) -> "StateLayout":
        """The layout of ``controller`` on a plant of ``nx`` states with ``config.delay``."""
        return cls(nx, controller.nx, controller.params.size, config.delay.command_queue,
                   config.delay.reading_queue)

    @property
    def size(self) -> int:
        return self.nx + self.nc + 6 * (self.n_commands + self.n_readings) + 3 + self.npar

    def slices(self) -> dict[str, slice]:
        """The parts of the folded state by name."""
        return _slices(("x", "xc", "commands", "readings", "status", "t_event", "t", "p"),
                       (self.nx, self.nc, 6 * self.n_commands, 6 * self.n_readings, 1, 1, 1, self.npar))

    def record_slices(self, n_diag: int) -> dict[str, slice]:
        """The columns of a sample's record by name: readings ``y``, true lengths ``l``,
        commands ``u``, leg forces ``leg_force``, the controller's ``diag`` (``n_diag``),
        the plant state ``x``, ``status``, ``t_event`` (:func:`~stewart_dyn.sim.plant.control_period`)."""
        return _slices(("y", "l", "u", "leg_force", "diag", "x", "status", "t_event"),
                       (6, 6, 6, 6, n_diag, self.nx, 1, 1))

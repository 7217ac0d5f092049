r"""The experiment plant one controller period at a time, as the simulated rig steps it.

The same pieces as the compiled closed loop (:func:`~stewart_dyn.sim.plant.control_period`),
without the controller: at the tick :math:`k` the sensor reads
:math:`y_k = q_r\lfloor (l(x_k) + n_k)/q_r + \tfrac12\rceil` (resolution :math:`q_r`, noise
:math:`n_k`, :func:`~stewart_dyn.sim.sensors.measurement`), then the plant advances over the
period with the command in flight (:func:`~stewart_dyn.sim.plant.delayed_plant_step`, the loop
delay's queues of :mod:`stewart_dyn.sim.loop_delay`). Both are generated C compiled with the
rollout's flags and math (:func:`~stewart_dyn.sim.compiled.compile_native`), so a rig fed the
offline loop's commands and noise reproduces its leg lengths bit for bit
(``tests/test_deploy_loop.py``). The noise of period :math:`k` is row :math:`k` of the
offline loop's draw, ``default_rng([seed, stream]).normal(0, sigma, (T, 6))``, drawn here one
row per period from the same generator (the same stream of numbers).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..sim.compiled import compile_native
from ..core.defaults import defaults
from ..core.exceptions import ConfigurationError
from ..sim.loop_delay import initial_queues
from ..sim.plant import continuous_dynamics, delayed_plant_step, latch_directions
from ..sim.plant_config import PlantConfig
from ..model.platform import Platform
from ..sim.sensors import measurement
from ..sim.simulate import ClosedLoop
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import LegReference


def _functions(plat: Platform, config: PlantConfig) -> tuple[ca.Function, ca.Function]:
    """``rig_measure(x, noise) -> (y, l)`` and ``rig_step(x, u_early, u_late) -> (x_next, U_P)``."""
    sym = build_symbolic_model(plat)
    f = continuous_dynamics(sym, plat, config)
    x, noise = ca.MX.sym("x", f.size1_in(0)), ca.MX.sym("noise", 6)
    l_now = sym["ik"](x[:6])
    measure = ca.Function("rig_measure", [x, noise], [measurement(l_now, noise, config.sensor), l_now])
    ue, ul = ca.MX.sym("u_early", 6), ca.MX.sym("u_late", 6)
    x_next, force = delayed_plant_step(sym, plat, config, f)(latch_directions(sym, config, x), ue, ul)
    return measure, ca.Function("rig_step", [x, ue, ul], [x_next, force])


class RigPlant:
    """The plant of ``config`` stepped period by period (module docstring).

    Parameters
    ----------
    platform : Platform
    config : PlantConfig
        Its ``delay`` must place the delay on the command (``"command"`` or ``"none"``): a
        rig's stale sensor is not simulated here.
    reference : LegReference
        Its first sample sets the initial pose and rates (as :class:`ClosedLoop` does).
    seed, stream : int
        The sensor-noise stream ``(seed, stream)`` (:meth:`ClosedLoop.run`'s ``seed`` and
        trajectory index).
    """

    def __init__(self, platform: Platform, config: PlantConfig, reference: LegReference, *,
                 seed: int = 1, stream: int = 0) -> None:
        if config.delay.reading_samples:
            raise ConfigurationError(f"the rig simulates the loop delay on the command only, got the plant's "
                                     f"delay {config.delay.describe()!r} (placement 'reading')")
        self.platform, self.config = platform, config
        measure, step = _functions(platform, config)
        self._measure, self._step = compile_native(measure), compile_native(step)
        self._ws = (self._measure.workspace(), self._step.workspace())
        # the closed loop's own initial state (pose on the reference, chambers as configured)
        loop = ClosedLoop.__new__(ClosedLoop)
        loop.platform, loop.config = platform, config
        self.x = np.ascontiguousarray(ClosedLoop.initial_states(loop, reference, None)[0])
        self.rng = np.random.default_rng([seed, stream])
        self.commands = initial_queues(config.delay, np.zeros((1, 6)))[0]
        self.k = 0
        stroke = platform.stroke
        self.bounds = (stroke[:, 0] - config.stroke_margin, stroke[:, 1] + config.stroke_margin)
        self.failed = ""

    def _measure_at(self, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y, l = np.empty(6), np.empty(6)
        self._measure([self.x, np.ascontiguousarray(noise, dtype=float), y, l], self._ws[0])
        return y, l

    def initial_reading(self) -> np.ndarray:
        """The noise-free reading at rest the controller is initialised from (the offline
        loop's :math:`y_0`, :meth:`ClosedLoop.run`)."""
        return self._measure_at(np.zeros(6))[0]

    def reading(self) -> tuple[np.ndarray, np.ndarray]:
        """``(y_k, l_k)``: the reading (m) and the true leg lengths (m) at the present tick;
        draws this period's noise (call once per period)."""
        return self._measure_at(self.rng.normal(0.0, self.config.sensor.noise_std, 6))

    def advance(self, u: np.ndarray) -> np.ndarray:
        """Queue the command ``u`` (V) computed at this tick and advance the plant one period
        with the command in flight (:func:`~stewart_dyn.sim.loop_delay.advance_queue`); returns
        the command that acted (the late one with a computation delay). A plant that
        diverges or leaves its stroke by more than ``stroke_margin`` is frozen and
        :attr:`failed` says why."""
        u = np.asarray(u, dtype=float).reshape(6)
        queue = np.concatenate([self.commands, u])
        oldest, self.commands = queue[:6], queue[6:]
        late = self.commands[:6] if self.config.delay.computation > 0 else oldest
        x_next, force = np.empty_like(self.x), np.empty(6)
        if not self.failed:
            self._step([self.x, np.ascontiguousarray(oldest), np.ascontiguousarray(late), x_next, force],
                       self._ws[1])
            self._check(x_next)
        self.k += 1
        return late

    def advance_with(self, u: np.ndarray) -> np.ndarray:
        """Advance the plant one period with ``u`` (V) acting over it, the queue bypassed: the
        wall-clock rig, whose one period of command delay is the real transport."""
        u = np.ascontiguousarray(np.asarray(u, dtype=float).reshape(6))
        x_next, force = np.empty_like(self.x), np.empty(6)
        if not self.failed:
            self._step([self.x, u, u, x_next, force], self._ws[1])
            self._check(x_next)
        self.k += 1
        return u

    def _check(self, x_next: np.ndarray) -> None:
        if not np.all(np.abs(x_next) < defaults["plant.divergence_bound"]):
            self.failed = f"the plant diverged at t = {(self.k + 1) * self.config.control_dt:.2f} s"
            return
        l_next = self.platform.inverse_kinematics(x_next[:6])
        if np.any(l_next < self.bounds[0]) or np.any(l_next > self.bounds[1]):
            self.failed = (f"a leg left its stroke by more than {self.config.stroke_margin} m at "
                           f"t = {(self.k + 1) * self.config.control_dt:.2f} s")
            return
        self.x = x_next

    def pose(self) -> np.ndarray:
        """The platform pose (6,) now (m, rad)."""
        return self.x[:6].copy()

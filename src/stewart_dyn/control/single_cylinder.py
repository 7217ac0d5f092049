r"""Single-cylinder closed loop (Eq. 26 plus perturbation) for SMC and SMCSPO (Figs. 7-8).

Plant, per leg (six identical, independent cylinders so the 6-leg step functions run
unchanged), Eq. 26 with an external load:

.. math::

    M_{eq}\ddot x_1 = -B_{eq}\dot x_1 + K_{sv}(U_A)\,U_A - F_g - F_c\tanh(\dot x_1/v_c)
        + F_d\sin(\omega_d t),

:math:`K_{sv} = K_{sv,e}` in expansion, :math:`K_{sv,r}` in retraction (ratio 2/3,
docs/design.md), the direction by the project's one criterion (the motion's, with hysteresis,
at the controller instants: :mod:`stewart_dyn.hydraulics.direction`), gravity load :math:`F_g`,
Coulomb friction :math:`F_c` (smoothed over :math:`v_c`), sinusoidal disturbance :math:`F_d`. Defaults: Table 2's
:math:`M_{eq} = 100` kg, :math:`B_{eq} = 2000` N s/m, and our choice
:math:`K_{sv,e} = 3000` N/V, :math:`K_{sv,r} = 2000` N/V (30 kN / 20 kN at 10 V).

Integration: classical RK4 with ``substeps`` steps per controller period (1 kHz for the
default 100 Hz controller and 10 substeps), valve command held (zero-order hold). The
actual perturbation of Eq. 6 is recorded at each sample as
:math:`\Psi_k = \ddot x_1(t_k^+) - \alpha_3\bar u_{app,k}`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.exceptions import ConfigurationError, SimulationError
from ..hydraulics.direction import DEFAULT_HYSTERESIS, initial_direction, motion_direction
from ..sim.loop_delay import NO_DELAY, LoopDelay
from ..model.nominal import NominalModel
from .base import N_LEGS, N_REFERENCE, PARAM_SCALARS, DiscreteController
from .controllers import sliding_mode_controller, smcspo
from .gains import Gains


@dataclass(frozen=True)
class CylinderPlant:
    """Eq. 26 cylinder with gravity load, Coulomb friction and sinusoidal disturbance.

    Attributes (SI): ``m_eq`` kg, ``b_eq`` N s/m, ``k_sv_expansion`` / ``k_sv_retraction``
    N/V, ``gravity_force`` N (opposes expansion), ``coulomb_force`` N, ``coulomb_velocity``
    m/s, ``disturbance_amplitude`` N, ``disturbance_frequency`` rad/s,
    ``sensor_resolution`` m (0: no rounding), ``sensor_noise`` m (standard deviation of
    white Gaussian measurement noise, generator seeded by ``seed``), ``direction_hysteresis``
    m/s (:func:`~stewart_dyn.hydraulics.direction.motion_direction`).
    """

    m_eq: float = 100.0
    b_eq: float = 2000.0
    k_sv_expansion: float = 3000.0
    k_sv_retraction: float = 2000.0
    gravity_force: float = 981.0
    coulomb_force: float = 200.0
    coulomb_velocity: float = 5e-3
    disturbance_amplitude: float = 500.0
    disturbance_frequency: float = 0.4 * np.pi
    sensor_resolution: float = 1e-5
    sensor_noise: float = 0.0
    seed: int = 0
    direction_hysteresis: float = DEFAULT_HYSTERESIS

    def nominal(self) -> NominalModel:
        """The plant's own linear part as a nominal model (no model error)."""
        return NominalModel.uniform(self.m_eq, self.b_eq, self.k_sv_expansion,
                                    self.k_sv_retraction, source="single-cylinder plant")

    def external_force(self, t: float, v: np.ndarray) -> float | np.ndarray:
        """Load force (N): gravity, smoothed Coulomb friction and the sinusoid."""
        force: float | np.ndarray = (self.disturbance_amplitude * math.sin(self.disturbance_frequency * t)
                 - self.gravity_force)
        if self.coulomb_force:
            force = force - self.coulomb_force * np.tanh(v / self.coulomb_velocity)
        return force

    def valve_force(self, u: np.ndarray, direction: np.ndarray) -> np.ndarray:
        r""":math:`K_{sv}(\sigma) U_A` (N) for the direction ``direction`` (1 expansion, 0
        retraction)."""
        return np.where(direction > 0.5, self.k_sv_expansion, self.k_sv_retraction) * u

    def direction(self, previous: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """The direction at a controller instant from the rod velocity ``x2`` (m/s)."""
        return motion_direction(previous, x2, self.direction_hysteresis)

    def acceleration(self, t: float, x2: np.ndarray, valve_force: np.ndarray) -> np.ndarray:
        """Right-hand side of Eq. 26 (m/s^2) for a valve force :math:`K_{sv}U_A` (N)."""
        return (valve_force - self.b_eq * x2 + self.external_force(t, x2)) / self.m_eq

    def advance(self, t: float, x1: np.ndarray, x2: np.ndarray, u: np.ndarray, dt: float,
                substeps: int, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Integrate over ``[t, t + dt]`` with the command ``u`` (V) and the direction held:
        ``substeps`` classical RK4 steps of :math:`(\dot x_1, \dot x_2) = (x_2, \ddot x_1)`."""
        fv, h = self.valve_force(u, direction), dt / substeps
        for i in range(substeps):
            ti = t + i * h
            a1 = self.acceleration(ti, x2, fv)
            v2 = x2 + h / 2 * a1
            a2 = self.acceleration(ti + h / 2, v2, fv)
            v3 = x2 + h / 2 * a2
            a3 = self.acceleration(ti + h / 2, v3, fv)
            v4 = x2 + h * a3
            a4 = self.acceleration(ti + h, v4, fv)
            x1 = x1 + h / 6 * (x2 + 2 * v2 + 2 * v3 + v4)
            x2 = x2 + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        return x1, x2

    def measure(self, x1: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Position sensor (m): additive noise (if ``rng`` is given and ``sensor_noise`` > 0),
        then rounding to ``sensor_resolution``."""
        y = x1 + self.sensor_noise * rng.standard_normal(x1.shape) if (
            rng is not None and self.sensor_noise > 0.0) else x1.copy()
        q = self.sensor_resolution
        return np.round(y / q) * q if q > 0.0 else y


@dataclass(frozen=True)
class SineReference:
    r"""Smooth-start sine :math:`l_d = l_0 + A(1 - \cos\omega t)` (m), with its derivatives,
    so that the plant starts at rest on the reference; ``holding_force`` :math:`f_g` (N) the
    load the gravity feed-forward holds (e.g. :attr:`CylinderPlant.gravity_force`)."""

    offset: float = 0.0
    amplitude: float = 0.05
    frequency: float = np.pi
    holding_force: float = 0.0

    def __call__(self, t: float) -> np.ndarray:
        """The reference vector ``[l_d, ld_d, ldd_d, f_g]`` (24,) at time ``t`` (s)."""
        a, w = self.amplitude, self.frequency
        one = np.ones(N_LEGS)
        return np.concatenate([(self.offset + a * (1 - np.cos(w * t))) * one,
                               a * w * np.sin(w * t) * one, a * w ** 2 * np.cos(w * t) * one,
                               self.holding_force * one])


@dataclass(frozen=True)
class SimulationResult:
    """Sampled record of a closed-loop run (``N`` samples, 6 legs)."""

    t: np.ndarray           #: (N,) sample times, s
    l: np.ndarray           #: (N, 6) true leg length at the samples, m
    ld: np.ndarray          #: (N, 6) true leg velocity, m/s
    r: np.ndarray           #: (N, 24) reference
    u: np.ndarray           #: (N, 6) valve command held over [t_k, t_k+1), V
    diag: dict              #: name -> (N, 6) diagnostics of the controller
    psi_actual: np.ndarray  #: (N, 6) actual perturbation of Eq. 6, m/s^2

    @property
    def error(self) -> np.ndarray:
        """True tracking error :math:`l - l_d` (m), (N, 6)."""
        return self.l - self.r[:, :N_LEGS]


def simulate(controller: DiscreteController, plant: CylinderPlant, reference,
             t_end: float, substeps: int = 10, x0: np.ndarray | None = None,
             p: np.ndarray | None = None, xc0: np.ndarray | None = None,
             delay: LoopDelay = NO_DELAY, pair_reference: bool = False) -> SimulationResult:
    """Run ``controller`` on ``plant`` for ``t_end`` s.

    Parameters
    ----------
    reference : callable
        ``reference(t) -> (24,)`` (e.g. :class:`SineReference`).
    substeps : int
        RK4 steps per controller period.
    x0 : ndarray, shape (2, 6), optional
        Initial plant position and velocity; default: at rest on ``reference(0)``.
    p : ndarray, optional
        Controller parameter vector (default ``controller.params``).
    xc0 : ndarray, optional
        Initial controller state (default: ``controller.init`` at the first sample).
    delay : LoopDelay
        The loop delay in whole samples (:mod:`stewart_dyn.sim.loop_delay`; as the platform's
        rollout: a stale reading queue, commands in flight 0 V at the start; no computation
        delay). ``u`` records the command computed at each sample.
    pair_reference : bool
        With a stale reading, the controller gets the reference of its reading's instant
        less what it predicts itself (:class:`~stewart_dyn.sim.simulate.ClosedLoop`).
    """
    if delay.computation:
        raise ConfigurationError(f"single-cylinder simulate: LoopDelay.computation must be 0 (whole "
                                 f"samples only), got {delay.computation!r}")
    lag = max(0, delay.reading_samples - controller.predicts) if pair_reference else 0
    p = controller.params if p is None else np.asarray(p, dtype=float)
    dt, n = controller.dt, int(round(t_end / controller.dt))
    if n < 1 or substeps < 1:
        raise SimulationError(f"need t_end >= dt and substeps >= 1, got {t_end}, {substeps}")
    a3 = p[PARAM_SCALARS.index("alpha3")]
    x1, x2 = (np.array(v, dtype=float) for v in (
        x0 if x0 is not None else (reference(0.0)[:N_LEGS], np.zeros(N_LEGS))))
    rng = np.random.default_rng(plant.seed)
    xc = (controller.initial_state(plant.measure(x1, rng), reference(0.0), p) if xc0 is None
          else np.asarray(xc0, dtype=float))
    rec = {k: np.zeros((n, w)) for k, w in
           (("l", N_LEGS), ("ld", N_LEGS), ("r", N_REFERENCE), ("u", N_LEGS),
            ("diag", controller.nd), ("psi", N_LEGS))}
    direction = initial_direction(x2)
    readings = [plant.measure(x1, rng)] * delay.reading_samples
    commands = [np.zeros(N_LEGS)] * delay.command_samples
    for k in range(n):
        t = k * dt
        r = reference(t)
        readings.append(plant.measure(x1, rng))
        xc, u, diag = controller.simulate_step(xc, readings.pop(0), reference(max(0.0, t - lag * dt)), p)
        commands.append(u)
        applied = commands.pop(0)
        ubar = controller.diag_dict(diag)["ubar"]
        for name, val in (("l", x1), ("ld", x2), ("r", r), ("u", u), ("diag", diag)):
            rec[name][k] = val
        direction = plant.direction(direction, x2)
        rec["psi"][k] = plant.acceleration(t, x2, plant.valve_force(applied, direction)) - a3 * ubar
        x1, x2 = plant.advance(t, x1, x2, applied, dt, substeps, direction)
        if not (np.all(np.isfinite(x1)) and np.all(np.isfinite(x2))):
            raise SimulationError(f"controller '{controller.name}': plant state diverged at t = {t:.3f} s")
    return SimulationResult(t=np.arange(n) * dt, l=rec["l"], ld=rec["ld"], r=rec["r"], u=rec["u"],
                            diag=controller.diag_dict(rec["diag"]), psi_actual=rec["psi"])


def metrics(result: SimulationResult, leg: int = 0, t_from: float = 0.0) -> dict[str, float]:
    """RMS and peak tracking error (m) and input total variation :math:`\\sum_k|U_{k+1}-U_k|`
    (V) of one leg over ``t >= t_from``."""
    sel = result.t >= t_from
    e, u = result.error[sel, leg], result.u[sel, leg]
    return {"rms_error": float(np.sqrt(np.mean(e ** 2))), "peak_error": float(np.max(np.abs(e))),
            "input_tv": float(np.sum(np.abs(np.diff(u))))}


def compare_controllers(gains: Gains, plant: CylinderPlant | None = None,
                        reference=None, t_end: float = 6.0) -> dict[str, SimulationResult]:
    """Runs of Figs. 7-8 / 9-10: ``SMC``, ``SMCSPO beta=0`` and ``SMCSPO beta=1`` with the
    same gains (the SMC uses ``K``, ``c``, ``eps_s``, ``tau_v`` of ``gains``)."""
    plant = CylinderPlant() if plant is None else plant
    reference = SineReference() if reference is None else reference
    runs = {"SMC": sliding_mode_controller(gains)}
    for beta in (0.0, 1.0):
        runs[f"SMCSPO beta={beta:g}"] = smcspo(replace(gains, beta=beta))
    return {label: simulate(c, plant, reference, t_end) for label, c in runs.items()}

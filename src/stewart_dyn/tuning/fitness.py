r"""The GA fitness of Sec. 3.2 (Eqs. 19-20), evaluated for a whole population at once.

.. math::

    S_e = \sum_{k=0}^{T-1} \sum_{j=1}^{6} |\hat s_j(t_k)| \quad (19), \qquad
    f_{GA} = \frac{W}{1 + S_e} \quad (20)

with :math:`\hat s_j` the estimated sliding function of leg ``j`` (Eq. 10, the SMCSPO
diagnostic ``s_hat``, m/s) at every controller instant of the motion (the reference's
hold at home before it, where the controller settles, is not scored). The settings'
``objective`` replaces :math:`S_e` by another score :math:`S` (true error, measured error,
measured error plus input activity: :mod:`stewart_dyn.tuning.objectives`). :math:`S_e` is a
plain sum over samples (not multiplied by :math:`\Delta t`), so it has units of m/s and
grows with the reference length. A run that diverges, leaves the stroke, yields a
non-finite :math:`S_e`, or whose gains are rejected by Eq. 18's design checks gets
:math:`f = 0`, never an exception (a stopped run is frozen, so its :math:`S_e` alone
would flatter it).

:class:`RolloutFitness` evaluates every individual in one batched
:class:`~stewart_dyn.sim.simulate.ClosedLoop` call; :class:`DaskFitness` splits the population
into chunks evaluated by the workers of a dask cluster (each worker builds and keeps its own
``ClosedLoop``; the compiled library comes from the on-disk cache).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass, replace
from typing import Any, Sequence
from urllib.parse import urlsplit

import numpy as np

from ..control import RobustnessWarning, build_controller, gains_from_lambda
from ..control.gains import Gains
from ..core.exceptions import ConfigurationError
from ..core.options import PlantKind
from ..core.status import status_texts
from ..identification import load_identification
from ..model.nominal import NominalModel
from ..model.platform import Platform
from ..model.split import linear_split
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import LegReference, paper_roll_translation
from ..sim.plant_config import PlantConfig
from ..sim.metrics import true_leg_velocity
from ..sim.simulate import ClosedLoop, check_memory
from .objectives import TRACKING_SLOPE, measured_score, sliding_error
from .settings import TuningSettings, plant_config

#: Status codes of an evaluation: the plant's (:data:`stewart_dyn.sim.plant.STATUS`) and ours.
STATUS = status_texts()
NON_FINITE, INVALID_GAINS = 3, 4
#: Trajectories per compiled call of the rollout (chunks sent to dask are multiples of it).
BLOCK = 8


def fitness_from_score(score: np.ndarray, status: np.ndarray, weight: float = 1.0) -> np.ndarray:
    r"""Eq. 20: :math:`f = W/(1 + S)`, and 0 where ``status != 0`` or :math:`S` is not finite."""
    se = np.asarray(score, dtype=float)
    ok = (np.asarray(status) == 0) & np.isfinite(se)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.where(ok, weight / (1.0 + np.where(ok, se, 0.0)), 0.0)


def fitness_values(s_hat: np.ndarray, status: np.ndarray, weight: float = 1.0) -> np.ndarray:
    r"""Eq. 20: :math:`f = W/(1 + S_e)`, and 0 where ``status != 0`` or :math:`S_e` is not finite.

    Parameters
    ----------
    s_hat : ndarray (N, T, 6)
        Estimated sliding functions (m/s).
    status : ndarray (N,)
        Rollout status codes (0 = ran to the end).
    weight : float
        :math:`W` (> 0).
    """
    return fitness_from_score(sliding_error(s_hat), status, weight)


@dataclass(frozen=True)
class Evaluation:
    """Fitness ``(N,)`` (Eq. 20), score ``(N,)`` (Eq. 19's :math:`S_e` or the settings'
    objective's :math:`S`, m/s; ``nan`` when not run) and status ``(N,)`` (:data:`STATUS`)
    of ``N`` individuals."""

    fitness: np.ndarray
    sliding_error: np.ndarray
    status: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["Evaluation"]) -> "Evaluation":
        return cls(*(np.concatenate([getattr(p, k) for p in parts])
                     for k in ("fitness", "sliding_error", "status")))


def with_noise(config: PlantConfig, noise_std: float | None) -> PlantConfig:
    """``config`` with its sensor's white-noise standard deviation set to ``noise_std`` (m);
    ``None`` keeps the plant's."""
    if noise_std is None:
        return config
    return replace(config, sensor=replace(config.sensor, noise_std=float(noise_std)))


def default_nominal(platform: Platform, sym: Any, kind: PlantKind) -> NominalModel:
    """The Eq. 25 nominal model of the plant ``kind`` (the cylinders' Eq. 23 parameters)."""
    return linear_split(platform, sym, PlantConfig.for_evaluation(kind).equivalent_cylinder).nominal


def problem_inputs(settings: TuningSettings, platform: Platform, nominal: NominalModel | None = None,
                   reference: LegReference | None = None, sym: Any = None
                   ) -> tuple[NominalModel, LegReference]:
    """The nominal model and the reference of the fitness, defaults filled in.

    Nominal: ``settings.identification`` if given, else :func:`default_nominal`; reference:
    the Fig. 6 motion of ``settings.duration`` s at the controller rate.
    """
    if nominal is None and settings.identification is not None:
        nominal = load_identification(settings.identification, allow_flagged=True).nominal
    if nominal is None:
        nominal = default_nominal(platform, sym if sym is not None else build_symbolic_model(platform),
                                  settings.plant)
    if reference is None:
        reference = paper_roll_translation(platform, duration=settings.duration, hold=settings.hold,
                                           dt=plant_config(settings.plant).control_dt)
    return nominal, reference


def fingerprint(settings: TuningSettings, nominal: NominalModel, reference: LegReference) -> str:
    """Hash of what the fitness depends on besides the settings' fields: the nominal tables,
    the reference arrays and the plant (a resumed run must see the same)."""
    h = hashlib.sha256(settings.plant.encode())
    for arr in (nominal.m_tl, nominal.c_tl, nominal.k_sv, reference.t, reference.stacked()):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.hexdigest()[:20]


class RolloutFitness:
    r"""Eqs. 19-20 of a population from one batched closed-loop run of the SMCSPO.

    Parameters
    ----------
    settings : TuningSettings
        Plant, fixed/free variables, reference duration, :math:`W`, seed.
    platform : Platform, optional
        Default: the packaged URDF (or the one of ``loop``).
    nominal, reference : optional
        Nominal model of the decoupling (Eqs. 4-5, 25) and the one trajectory to track
        (defaults: :func:`problem_inputs`).
    loop : ClosedLoop, optional
        A rollout built before for the same plant kind (it is reused; gains are inputs).

    Notes
    -----
    Eq. 18 designs with the default boundary layers violate :math:`K \ge k_1^2/\varepsilon_o`;
    the GA still judges such a design by its fitness, and :meth:`evaluate` reports the
    violation as one :class:`~stewart_dyn.control.RobustnessWarning` per set of boundary
    layers (not one per individual). Every individual sees the same sensor-noise realization
    (stream 0 of the settings' seed: common random numbers), so its fitness does not depend
    on its place in the batch, and two designs differ only by their design.
    """

    def __init__(self, settings: TuningSettings, *, platform: Platform | None = None,
                 nominal: NominalModel | None = None, reference: LegReference | None = None,
                 loop: ClosedLoop | None = None) -> None:
        self.settings = settings
        self.config = with_noise(plant_config(settings.plant, settings.delay), settings.noise_std)
        loop_config = getattr(loop, "config", None)     # (a stand-in loop may have none)
        if loop_config is not None and loop_config.sensor.noise_std != self.config.sensor.noise_std:
            raise ConfigurationError(f"the given loop's sensor noise ({loop_config.sensor.noise_std:g} m) is not "
                                     f"the settings' noise_std ({self.config.sensor.noise_std:g} m)")
        self.platform = platform or (loop.platform if loop is not None else Platform.from_urdf(settings.urdf))
        self.nominal, self.reference = problem_inputs(settings, self.platform, nominal, reference,
                                                      sym=loop.sym if loop is not None else None)
        #: boundary layers (eps_o, eps_s) whose robustness violation was reported already
        self._reported_layers: set[tuple[float, float]] = set()
        if loop is None:     # the rollout's structure; its gains are inputs of every run
            middle = np.array([[0.5 * (lo + hi) for lo, hi in zip(*settings.bounds)]])
            controller = build_controller("smcspo", self.population_gains(middle)[0][0])
            loop = ClosedLoop(self.platform, self.config, controller, block=BLOCK)
        self.loop = loop
        check_memory(loop.rollout_bytes(settings.population, self.reference.n_samples),
                     f"a GA population of {settings.population} on {self.reference.n_samples} samples")
        self.fingerprint = fingerprint(settings, self.nominal, self.reference)

    def gains(self, values: dict[str, float]) -> Gains:
        """Eq. 18 gains of one individual (``values``: lambda_d, beta, eps_o, eps_s), the
        command compensating the plant valve's dead band (:attr:`PlantConfig.command_dead_band`)."""
        return gains_from_lambda(values["lambda_d"], eps_o=values["eps_o"], eps_s=values["eps_s"],
                                 beta=values["beta"], nominal=self.nominal, dt=self.config.control_dt,
                                 mode=self.settings.design_mode).with_changes(
                                     deadband_v=self.config.command_dead_band)

    def population_gains(self, X: np.ndarray) -> tuple[list[Gains], list[int]]:
        """Gains of the valid individuals of ``X`` and their indices; the robustness
        violations are reported as one warning per new set of boundary layers."""
        gains, valid, violations = [], [], []
        for k, x in enumerate(X):
            values = self.settings.decode(x)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RobustnessWarning)
                try:
                    gains.append(self.gains(values))
                    valid.append(k)
                except ConfigurationError:
                    continue
            if any(issubclass(w.category, RobustnessWarning) for w in caught):
                violations.append(values)
        layers = sorted({(v["eps_o"], v["eps_s"]) for v in violations} - self._reported_layers)
        if layers:
            self._reported_layers.update(layers)
            warnings.warn(f"GA designs violate the robustness condition K >= k1^2/eps_o (Section 3.1) "
                          f"with (eps_o m, eps_s m/s) in {layers[:3]}{' ...' if len(layers) > 3 else ''}; "
                          "they are judged by their fitness", RobustnessWarning, stacklevel=3)
        return gains, valid

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Fitness, :math:`S_e` and status of the individuals ``X`` (N, n_free)."""
        return self.evaluate_objectives(X, (self.settings.objective,))[0]

    def evaluate_objectives(self, X: np.ndarray, objectives: Sequence[str]) -> list[Evaluation]:
        """:meth:`evaluate` of ``X`` under each score of ``objectives`` (names of
        :class:`TuningSettings` ``objective``), from one rollout: the rollout does not depend
        on the objective, so each result equals that of a fitness with that objective."""
        names = [self.settings.with_changes(objective=obj).objective for obj in objectives]  # checked
        X = np.atleast_2d(np.asarray(X, dtype=float))
        n = len(X)
        gains, valid = self.population_gains(X)
        status = np.zeros(n, dtype=int)
        status[np.setdiff1d(np.arange(n), valid)] = INVALID_GAINS
        res = self.rollout(gains) if valid else None
        out = []
        for objective in names:
            fit, se, st = np.zeros(n), np.full(n, math.nan), status.copy()
            if res is not None:
                se[valid] = self.score(res, objective)
                fit[valid] = fitness_from_score(se[valid], res.status, self.settings.weight)
                st[valid] = np.where((res.status == 0) & ~np.isfinite(se[valid]), NON_FINITE, res.status)
            out.append(Evaluation(fit, se, st))
        return out

    def rollout(self, gains: list[Gains]):
        """One batched closed-loop run of the designs ``gains`` on the fitness's reference,
        every design on the same sensor noise (stream 0 of the settings' seed)."""
        return self.loop.run(LegReference.concatenate([self.reference] * len(gains)),
                             params=np.stack([g.param_vector() for g in gains]), seed=self.settings.seed,
                             streams=np.zeros(len(gains), dtype=int))

    def score(self, res, objective: str | None = None) -> np.ndarray:
        r"""The score :math:`S` (m/s) of every trajectory of ``res`` over the motion under
        ``objective`` (default: the settings'; the hold
        is not scored; :mod:`~stewart_dyn.tuning.objectives`): Eq. 19 on the estimate
        :math:`\hat s` (``"sliding"``); on :math:`\dot e + c_0 e` of the true leg error with
        the fixed :math:`c_0` = :data:`~.objectives.TRACKING_SLOPE` (``"tracking"``); on the
        measured error :math:`y - l_d` (``"measured"``), plus the input activity
        (``"measured_effort"``)."""
        motion = self.reference.motion
        objective = self.settings.objective if objective is None else objective
        if objective == "sliding":
            return sliding_error(res.diag["s_hat"][:, motion])
        if objective == "tracking":
            s = true_leg_velocity(res) - res.reference.velocity + TRACKING_SLOPE * res.error
            return sliding_error(s[:, motion])
        u = res.u if objective == "measured_effort" else None
        return measured_score(res.y, res.reference.position, u, self.config.control_dt, motion)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.evaluate(X).fitness


def split_population(n: int, workers: int, block: int = BLOCK) -> list[slice]:
    """Contiguous chunks of ``n`` individuals, one per worker at most, each a multiple of
    ``block`` (but the last) so that no compiled call runs padding it could avoid."""
    per = -(-n // max(1, workers))
    per = -(-per // block) * block
    return [slice(a, min(a + per, n)) for a in range(0, n, per)]


_WORKER_LOOPS: dict[str, ClosedLoop] = {}


def worker_evaluate(payload: tuple[dict, NominalModel, LegReference], X: np.ndarray) -> Evaluation:
    """Evaluate a chunk on a dask worker; the worker's ``ClosedLoop`` is built once per
    plant kind and kept for later calls."""
    settings = TuningSettings.from_dict(payload[0])
    fitness = RolloutFitness(settings, nominal=payload[1], reference=payload[2],
                             loop=_WORKER_LOOPS.get(settings.plant))
    _WORKER_LOOPS[settings.plant] = fitness.loop
    return fitness.evaluate(X)


#: Transport schemes of dask.distributed addresses.
DASK_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def scheduler_address(address: str) -> str:
    """``address`` checked as a dask scheduler address ``scheme://host:port``.

    Raises
    ------
    ConfigurationError
        Not a string of that form, an unknown scheme (allowed: :data:`DASK_SCHEMES`), or a
        port outside 1..65535.
    """
    example = "e.g. tcp://127.0.0.1:8786"
    if not isinstance(address, str) or "://" not in address:
        raise ConfigurationError(f"scheduler address {address!r} must be scheme://host:port ({example})")
    parts = urlsplit(address)
    if parts.scheme not in DASK_SCHEMES:
        raise ConfigurationError(f"scheduler address {address!r}: scheme {parts.scheme!r}; allowed: "
                                 f"{list(DASK_SCHEMES)} ({example})")
    try:
        port = parts.port
    except ValueError:
        port = -1
    if parts.scheme != "inproc" and (not parts.hostname or port is None or not 0 < port < 65536):
        raise ConfigurationError(f"scheduler address {address!r} needs a host and a port in 1..65535 "
                                 f"({example})")
    return address


class DaskFitness:
    """:class:`RolloutFitness` of a population split over the workers of a dask cluster.

    The population is cut into one chunk per worker process (:func:`split_population`);
    workers should run one thread each (``--nthreads 1``), their rollout being compiled C.

    Parameters
    ----------
    settings : TuningSettings
    address : str
        Scheduler address, e.g. ``tcp://127.0.0.1:8786``.
    platform, nominal, reference : optional
        As for :class:`RolloutFitness`; nominal and reference are sent to the workers once.
    timeout : float
        Seconds to wait for the scheduler.
    security : distributed.Security, optional
        dask's TLS settings (certificates), passed to the client; use with a ``tls://``
        address.

    Notes
    -----
    A dask scheduler and its workers exchange pickles: connect only to a cluster you trust,
    on a network you trust, and prefer ``tls://`` with certificates between machines.

    Raises
    ------
    ConfigurationError
        dask.distributed missing, a malformed address, or the scheduler cannot be reached.
    """

    def __init__(self, settings: TuningSettings, address: str, *, platform: Platform | None = None,
                 nominal: NominalModel | None = None, reference: LegReference | None = None,
                 timeout: float = 20.0, security: Any = None) -> None:
        address = scheduler_address(address)
        try:
            from distributed import Client  # optional: dask.distributed ([distributed] extra)
        except ImportError:
            raise ConfigurationError(f"scheduler = {address!r} needs dask.distributed: "
                                     "pip install 'stewart-dyn[distributed]'") from None
        try:
            self.client = Client(address, timeout=f"{timeout}s", security=security)
        except (OSError, TimeoutError) as exc:
            raise ConfigurationError(f"cannot reach the dask scheduler {address!r}: {exc}") from None
        nominal, reference = problem_inputs(settings, platform or Platform.from_urdf(settings.urdf), nominal, reference)
        self.fingerprint = fingerprint(settings, nominal, reference)
        self._payload = self.client.scatter([(settings.to_dict(), nominal, reference)], broadcast=True)[0]

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """As :meth:`RolloutFitness.evaluate`, one task per worker."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        chunks = [X[s] for s in split_population(len(X), len(self.client.nthreads()))]
        futures = self.client.map(worker_evaluate, [self._payload] * len(chunks), chunks, pure=False)
        return Evaluation.concatenate(self.client.gather(futures))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.evaluate(X).fitness

    def close(self) -> None:
        self.client.close()

r"""Robust GA tuning: the fitness of Eq. 20 on a quantile of :math:`S_e` over drawn plants.

For an individual (a design) and a set of :math:`K` drawn experiment plants
(:class:`~stewart_dyn.studies.robustness.PlantSet`, each with its controller nominal-model error),

.. math::

    S_e^{(q)} = Q_q\left(S_{e,1}, \dots, S_{e,K}\right), \qquad f = \frac{W}{1 + S_e^{(q)}}

with :math:`S_{e,k}` Eq. 19's sum on plant :math:`k` (or the true-error objective of the
settings), :math:`Q_q` the empirical quantile ``q`` (the smallest sample with at least a
fraction ``q`` of the samples at or below it, so that no interpolation runs into a failed
plant's :math:`S_e = \infty`), and a failed plant (diverged, stroke exceeded, non-finite
:math:`S_e`) counting as :math:`S_{e,k} = \infty`: more than :math:`1 - q` of the plants
failing gives :math:`f = 0`. All :math:`N K` trajectories of a population run as compiled
batches of the spread plant (one plant per trajectory, plant :math:`k` on noise stream
:math:`k` for every individual: common random numbers). The GA itself is
:func:`~stewart_dyn.tuning.runner.run_tuning` (checkpoints, resume) with this fitness.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import replace
from typing import Any, cast

import numpy as np

from ..control import RobustnessWarning, build_controller, gains_from_lambda
from ..core.exceptions import ConfigurationError
from ..model.nominal import NominalModel
from ..model.platform import Platform
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import LegReference
from ..sim.simulate import ClosedLoop
from .fitness import BLOCK, INVALID_GAINS, NON_FINITE, Evaluation, RolloutFitness, with_noise
from .runner import run_tuning
from .settings import TuningSettings, plant_config

#: Trajectories per rollout call of the robust fitness (bounds the record memory).
MAX_BATCH = 64


def plant_quantile(values: np.ndarray, q: float, axis: int = -1) -> np.ndarray:
    r"""Empirical quantile :math:`Q_q` of ``values`` along ``axis`` (``inf`` entries allowed):
    the :math:`\lceil qK\rceil`-th smallest of the :math:`K` samples."""
    if not 0.0 < q <= 1.0:
        raise ConfigurationError(f"quantile q = {q!r} must lie in (0, 1]")
    v = np.sort(np.asarray(values, dtype=float), axis=axis)
    k = max(1, math.ceil(q * v.shape[axis] - 1e-12)) - 1
    return np.take(v, k, axis=axis)


class RobustFitness(RolloutFitness):
    r"""Eq. 20 of the quantile of :math:`S_e` over drawn plants (module docstring).

    Parameters
    ----------
    settings : TuningSettings
        As for :class:`~stewart_dyn.tuning.fitness.RolloutFitness` (experiment plant).
    plants : PlantSet
        The drawn plants (:meth:`~stewart_dyn.studies.robustness.PlantSpread.draw`).
    spread : PlantSpread
        Their spread (the parameter-state layout of the plant).
    quantile : float
        :math:`q` in (0, 1].
    platform, nominal, reference : optional
        As for ``RolloutFitness``; ``nominal`` is the model each plant's error scales.
    """

    def __init__(self, settings: TuningSettings, plants: Any, spread: Any, *, quantile: float = 0.9,
                 platform: Any = None, nominal: NominalModel | None = None,
                 reference: LegReference | None = None, loop: ClosedLoop | None = None) -> None:
        if settings.plant != "experiment":
            raise ConfigurationError(f"robust tuning runs on the experiment plant, settings.plant = {settings.plant!r}")
        plant_quantile(np.zeros(1), quantile)
        if loop is None:
            platform = platform or Platform.from_urdf(settings.urdf)
            probe = RolloutFitness(settings, platform=platform, nominal=nominal, reference=reference,
                                   loop=cast(ClosedLoop, _Stub(platform)))    # duck-typed stand-in
            lo, hi = settings.bounds
            gains = probe.gains(settings.decode([0.5 * (a + b) for a, b in zip(lo, hi)]))
            config = replace(with_noise(plant_config(settings.plant, settings.delay), settings.noise_std),
                             spread=spread)
            loop = ClosedLoop(platform, config, build_controller("smcspo", gains), block=BLOCK)
            nominal, reference = probe.nominal, probe.reference
        super().__init__(settings, platform=platform, nominal=nominal, reference=reference, loop=loop)
        self.plants, self.quantile = plants, float(quantile)
        self._reported_plants = False
        h = hashlib.sha256(f"{self.fingerprint}|robust|{self.quantile!r}".encode())
        for arr in (plants.parameters, plants.m_tl_scale, plants.c_tl_scale):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        self.fingerprint = h.hexdigest()[:20]

    def plant_gains(self, values: dict[str, float]) -> list:
        """The individual's Eq. 18 gains with each plant's nominal model (``ConfigurationError``
        if a design is invalid for one of them)."""
        return [gains_from_lambda(values["lambda_d"], eps_o=values["eps_o"], eps_s=values["eps_s"],
                                  beta=values["beta"], nominal=self.plants.nominal(self.nominal, k),
                                  dt=self.config.control_dt, mode=self.settings.design_mode).with_changes(
                                      deadband_v=self.config.command_dead_band)
                for k in range(self.plants.n)]

    def sliding_errors(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:math:`S_{e,k}` ``(N, K)`` of every individual on every plant (``inf`` when failed)
        and the invalid-gains mask ``(N,)``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        n, K = len(X), self.plants.n
        se, invalid = np.full((n, K), np.inf), np.zeros(n, dtype=bool)
        self.population_gains(X)                       # reports robustness violations once
        params: list[np.ndarray] = []
        owners: list[int] = []
        violations = 0
        for i, x in enumerate(X):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RobustnessWarning)
                try:
                    gains = self.plant_gains(self.settings.decode(x))
                except ConfigurationError:
                    invalid[i] = True
                    continue
            violations += sum(issubclass(w.category, RobustnessWarning) for w in caught)
            params += [g.param_vector() for g in gains]
            owners.append(i)
        if violations and not self._reported_plants:
            self._reported_plants = True
            warnings.warn(f"{violations} designs of this population with the drawn plants' nominal models "
                          "violate K >= k1^2/eps_o (Section 3.1); they are judged by their fitness",
                          RobustnessWarning, stacklevel=3)
        rows = np.tile(self.plants.parameters, (len(owners), 1))
        streams = np.tile(np.arange(K), len(owners))
        values = np.empty(len(params))
        for a in range(0, len(params), MAX_BATCH):
            b = min(a + MAX_BATCH, len(params))
            res = self.loop.run(LegReference.concatenate([self.reference] * (b - a)),
                                params=np.stack(params[a:b]), seed=self.settings.seed, streams=streams[a:b],
                                plant_parameters=rows[a:b])
            s = self.score(res)
            values[a:b] = np.where((res.status == 0) & np.isfinite(s), s, np.inf)
        if owners:
            se[owners] = values.reshape(len(owners), K)
        return se, invalid

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Fitness ``W/(1 + Q_q(S_e))``, the quantile :math:`S_e` and a status per individual
        (0; :data:`~stewart_dyn.tuning.fitness.NON_FINITE` when more than 1 - q of the plants
        failed; ``INVALID_GAINS``)."""
        se, invalid = self.sliding_errors(X)
        q = plant_quantile(se, self.quantile, axis=1)
        ok = np.isfinite(q) & ~invalid
        fit = np.where(ok, self.settings.weight / (1.0 + np.where(ok, q, 0.0)), 0.0)
        status = np.where(invalid, INVALID_GAINS, np.where(ok, 0, NON_FINITE))
        return Evaluation(fit, np.where(invalid, math.nan, q), status)


class _Stub:
    """Stands in for a loop while :class:`RobustFitness` resolves its nominal model and
    reference with ``RolloutFitness``' rules (no rollout is built or run)."""

    def __init__(self, platform: Any) -> None:
        self.platform, self.sym = platform, build_symbolic_model(platform)

    def rollout_bytes(self, n: int, T: int) -> int:
        return 0


def robust_tuning(settings: TuningSettings, plants: Any, spread: Any, *, quantile: float = 0.9,
                  platform: Any = None, nominal: NominalModel | None = None,
                  reference: LegReference | None = None, out_dir: Any = None, resume: bool = False,
                  progress: Any = None) -> Any:
    """The GA of :func:`~stewart_dyn.tuning.runner.run_tuning` on :class:`RobustFitness`
    (checkpoint ``tuning_checkpoint.npz`` in ``out_dir``); returns its ``TuningResult``."""
    fitness = RobustFitness(settings, plants, spread, quantile=quantile, platform=platform, nominal=nominal,
                            reference=reference)
    return run_tuning(settings, out_dir=out_dir, resume=resume, fitness=fitness, progress=progress)


__all__ = ["MAX_BATCH", "RobustFitness", "plant_quantile", "robust_tuning"]

r"""The Monte-Carlo study: SMC and SMCSPO on drawn experiment plants.

Every plant of a :class:`~stewart_dyn.studies.robustness.spread.PlantSet` runs the evaluation
protocol (:mod:`stewart_dyn.studies.evaluation`: 3 s hold at home, then the Fig. 6 motion, metrics
over the motion) under each controller of :func:`study_runs`, in two scenarios: ``"fig6"``
(the motion alone) and ``"disturbance"`` (the same with the ``[disturbance]`` payload step
and leg-force pulse of the spread file, which the controller does not know). The
controller's nominal model carries the plant's nominal-model error (per-leg multipliers of
:math:`M_{TL}, C_{TL}`). Per trajectory: RMS and peak leg error over the motion (mm, all
legs), input total variation (V, mean over legs of :math:`\sum_k |u_{k+1} - u_k|`), the
status, whether the SMCSPO design meets Sec. 3.1's :math:`K \ge k_1^2/\varepsilon_o`
(``robust_condition``, 1/0, ``nan`` for the SMC) and, in the disturbance scenario, the
metrics of each event's window (:mod:`stewart_dyn.studies.robustness.disturbance`: peak deviation
from the undisturbed run, its integral, the recovery time, the saturation activity); a
run *fails* when its status is not ok, its RMS error exceeds ``failure_rms_mm`` or its
peak error ``failure_peak_mm``.

A disturbance unit runs its plants twice in one batch, with and without the disturbance
(same noise streams): the undisturbed half is the ``"fig6"`` scenario's unit of the same
plants, so the pairing costs no extra rollout.

The work is cut into units (run, scenario, block of plants), each one batched
:class:`~stewart_dyn.sim.simulate.ClosedLoop` call in which every trajectory is another plant;
units run locally or on the workers of a dask scheduler (the GA's path,
:func:`~stewart_dyn.tuning.fitness.scheduler_address`). After each unit a data-only
checkpoint (:mod:`~stewart_dyn.studies.robustness.checkpoint`: JSON + float arrays in an
``.npz``, read with ``allow_pickle=False``) is written atomically; ``resume=True`` skips the
units it holds, so an interrupted study ends with the result of an uninterrupted one. Plant
``k`` always sees noise stream ``k`` of the seed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
import warnings
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ...control import RobustnessWarning, build_controller
from ...core.exceptions import ConfigurationError
from ...core.options import ControllerName, DesignMode
from ...core.outlock import output_lock
from ...core.progress import messages
from ...core.progress import progress as progress_bar
from ...model.nominal import NominalModel
from ...model.platform import Platform
from ...model.trajectory import LegReference
from ...scenario.sections import DesignSection
from ...sim.metrics import percentiles
from ...sim.plant_config import PlantConfig
from ...sim.simd import native_lanes
from ...sim.simulate import ClosedLoop
from ...tuning.fitness import scheduler_address
from ..evaluation import Run, run_gains
from .checkpoint import CHECKPOINT_NAME, read_checkpoint, write_checkpoint
from .disturbance import DISTURBANCE_METRICS, disturbance_metrics, disturbance_windows
from .spread import PlantSet, PlantSpread

logger = logging.getLogger(__name__)

SCENARIOS = ("fig6", "disturbance")
METRICS = ("rms_mm", "peak_mm", "tv_V", "status", "robust_condition", *DISTURBANCE_METRICS)
#: Prefix of the undisturbed twin's metrics in a disturbance unit's result.
TWIN = "undisturbed:"


def study_runs(design: DesignSection, lambda_ga: float, ga_mode: DesignMode,
               source: str = "reproduce GA") -> dict[str, Run]:
    """The compared controllers: SMC with the raw and the filtered velocity, SMCSPO at the
    Eq. 18 design (``design``'s lambda_d and mode) and at the GA's ``lambda_ga`` (rad/s)
    with the GA's design mode ``ga_mode``, labelled ``"SMCSPO <source> <lambda_ga>"`` (the
    robustness stage's own GA pair adds "robust GA" and "nominal-plant GA" rows)."""
    return {"SMC": Run("smc"), "SMC filtered": Run("smc", filtered_velocity=True),
            "SMCSPO": Run("smcspo", beta=design.beta),
            f"SMCSPO {source} {lambda_ga:.1f}": Run("smcspo", beta=design.beta, lambda_d=lambda_ga, mode=ga_mode)}


@dataclass(frozen=True)
class Unit:
    """One batched call: ``run`` label, ``scenario`` and the plants ``start..stop``."""
    run: str
    scenario: str
    start: int
    stop: int


@dataclass(frozen=True)
class StudyInputs:
    """Everything a unit needs (sent once to dask workers)."""
    config: PlantConfig
    spread: PlantSpread
    plants: PlantSet
    nominal: NominalModel
    design: DesignSection
    reference: LegReference
    runs: dict[str, Run]
    seed: int = 1
    urdf: str | None = None          # the platform's URDF (None: the packaged one), for dask workers
    precision: str = "float64"       # the rollouts' number format (ClosedLoop(precision=))

    def fingerprint(self) -> str:
        """Hash of the drawn plants, the nominal model, the reference, the design, the noise
        seed, the disturbance and the rollouts' number format (each unit's key names its run,
        :meth:`unit_key`)."""
        key = {"design": dataclasses.asdict(self.design), "seed": self.seed, "spread": repr(self.spread.disturbance)}
        if self.precision != "float64":
            key["precision"] = self.precision
        h = hashlib.sha256(json.dumps(key | ({"urdf": self.urdf} if self.urdf else {}), sort_keys=True).encode())
        for arr in (self.plants.parameters, self.plants.m_tl_scale, self.plants.c_tl_scale,
                    self.nominal.m_tl, self.nominal.c_tl, self.nominal.k_sv, self.reference.stacked()):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        return h.hexdigest()[:24]

    def unit_key(self, unit: Unit) -> str:
        """``unit``'s checkpoint key: its label, scenario, plants and a hash of its run, so
        that a study with more runs resumes the units of the ones it shares."""
        run = hashlib.sha256(repr(self.runs[unit.run]).encode()).hexdigest()[:12]
        return f"{unit.run}|{unit.scenario}|{unit.start}-{unit.stop}|{run}"


@dataclass
class StudyResult:
    """``metrics[(run, scenario)][name]``: ``(n_plants,)`` arrays of :data:`METRICS`;
    ``seconds``: the rollout wall time summed over the ``timed_units`` units whose time the
    checkpoint holds (all units of a study run in one session, resumed or not);
    ``disturbance``: the ``[disturbance]`` fields of the disturbance scenario."""

    runs: list[str]
    scenarios: list[str]
    plants: PlantSet
    metrics: dict[tuple[str, str], dict[str, np.ndarray]]
    failure_rms_mm: float
    failure_peak_mm: float = float("inf")
    seconds: float = 0.0
    timed_units: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    disturbance: dict[str, float] = field(default_factory=dict)

    def failed(self, run: str, scenario: str) -> np.ndarray:
        m = self.metrics[(run, scenario)]
        return failures(m, self.failure_rms_mm, self.failure_peak_mm)

    def summary(self) -> list[dict]:
        """One row per run and scenario: medians and 90 % quantiles (of the disturbance
        windows' metrics too, ``nan`` outside the disturbance scenario), failure rate, the
        fraction of plants whose SMCSPO design violates the robustness condition."""
        rows = []
        for scenario in self.scenarios:
            for run in self.runs:
                m = self.metrics[(run, scenario)]
                row: dict[str, Any] = {"scenario": scenario, "controller": run, "plants": len(m["rms_mm"])}
                nan = np.full(len(m["rms_mm"]), np.nan)    # metrics a result may lack (nan: not measured)
                for name in ("rms_mm", "peak_mm", "tv_V", *DISTURBANCE_METRICS):
                    row[f"{name}_median"], row[f"{name}_q90"] = percentiles(m.get(name, nan), (50.0, 90.0))
                row["failure_rate"] = float(np.mean(self.failed(run, scenario)))
                row["not_ok"] = int(np.sum(m["status"] != 0))
                flag = m.get("robust_condition", nan)
                row["robust_condition_violated"] = (float(np.mean(flag == 0.0)) if not np.all(np.isnan(flag))
                                                    else float("nan"))
                rows.append(row)
        return rows


def failures(m: dict[str, np.ndarray], rms_mm: float, peak_mm: float) -> np.ndarray:
    """Failed runs: status not ok, RMS error above ``rms_mm`` or peak above ``peak_mm`` (mm)."""
    return (m["status"] != 0) | ~(m["rms_mm"] <= rms_mm) | ~(m["peak_mm"] <= peak_mm)


def trajectory_metrics(res: Any) -> dict[str, np.ndarray]:
    """:data:`METRICS` of every trajectory of a rollout, over the reference's motion."""
    m = res.reference.motion
    e = res.error[:, m]
    return {"rms_mm": 1e3 * np.sqrt(np.mean(e**2, axis=(1, 2))), "peak_mm": 1e3 * np.abs(e).max(axis=(1, 2)),
            "tv_V": np.abs(np.diff(res.u[:, m], axis=1)).sum(axis=1).mean(axis=1),
            "status": res.status.astype(float)}


_LOOPS: dict[tuple[str, str], ClosedLoop] = {}


def study_lanes(precision: str) -> int | None:
    """SIMD lanes of the study's rollouts: float64 as wide as this CPU's registers (8 with
    AVX-512: the study's units are batches of 2 x ``batch`` trajectories, a multiple of 8 at the
    packaged batch, and a lane reproduces the scalar library to the bit whatever the width;
    ``benchmarks/lane_precision.py``: 1.5x the CPU time of 4 lanes on the drawn plant); the
    other formats at :func:`~stewart_dyn.sim.simd.default_lanes` (``None``)."""
    return native_lanes("float64") if precision == "float64" else None


def _loop(inputs: StudyInputs, controller: ControllerName, gains: Any, platform: Any) -> ClosedLoop:
    key = (inputs.fingerprint(), controller)
    if key not in _LOOPS:
        if len(_LOOPS) > 4:          # a worker keeps the loops of the current study only
            _LOOPS.clear()
        _LOOPS[key] = ClosedLoop(platform, inputs.config, build_controller(controller, gains),
                                 precision=inputs.precision, lanes=study_lanes(inputs.precision))
    return _LOOPS[key]


def run_unit(inputs: StudyInputs, unit: Unit, platform: Any = None) -> dict[str, np.ndarray]:
    """Metrics of ``unit``'s plants: one batched rollout (also the dask task)."""
    if platform is None:
        platform = Platform.from_urdf(inputs.urdf)
    t0 = time.perf_counter()
    run, idx = inputs.runs[unit.run], np.arange(unit.start, unit.stop)
    with warnings.catch_warnings(record=True) as caught:     # counted, reported once by run_study
        warnings.simplefilter("always", RobustnessWarning)
        gains = [run_gains(run, inputs.design, inputs.plants.nominal(inputs.nominal, int(k)), inputs.config.control_dt,
                           plant=inputs.config) for k in idx]
    for w in caught:
        if not issubclass(w.category, RobustnessWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    n_violations = sum(issubclass(w.category, RobustnessWarning) for w in caught)
    loop = _loop(inputs, run.controller, gains[0], platform)
    params, n = inputs.plants.parameters[idx], len(idx)
    paired = unit.scenario == "disturbance"      # the disturbed plants, then the same undisturbed
    rows = np.concatenate([inputs.spread.with_disturbance(params), params]) if paired else params
    copies = 2 if paired else 1
    res = loop.run(LegReference.concatenate([inputs.reference] * (copies * n)),
                   params=np.tile(np.stack([g.param_vector() for g in gains]), (copies, 1)), seed=inputs.seed,
                   streams=np.tile(idx, copies), plant_parameters=rows)
    every = trajectory_metrics(res)
    every["robust_condition"] = np.tile([float(g.robustness_ratio >= 1.0 - 1e-12) if run.controller == "smcspo"
                                         else np.nan for g in gains], copies)
    nan = {name: np.full(n, np.nan) for name in DISTURBANCE_METRICS}
    out = {k: v[:n] for k, v in every.items()} | nan
    if paired:
        out |= disturbance_metrics(res, n, disturbance_windows(dict(inputs.spread.disturbance), res.t[-1]),
                                   np.array([g.eps_o for g in gains]), np.array([g.eps_s for g in gains]))
        out |= {TWIN + k: v[n:] for k, v in every.items()} | {TWIN + k: v for k, v in nan.items()}
    out["warnings"] = np.array([n_violations], dtype=float)
    out["seconds"] = np.array([time.perf_counter() - t0])
    return out


def plan_units(n_plants: int, runs: list[str], scenarios: list[str], batch: int) -> list[Unit]:
    """Units of at most ``batch`` plants, in a fixed order."""
    return [Unit(r, s, a, min(a + batch, n_plants)) for s in scenarios for r in runs
            for a in range(0, n_plants, batch)]


def run_study(inputs: StudyInputs, *, scenarios: tuple[str, ...] = SCENARIOS, batch: int = 40,
              failure_rms_mm: float = 2.0, failure_peak_mm: float = 10.0, out: str | Path | None = None, resume: bool = False,
              scheduler: str | None = None, platform: Any = None,
              log: Callable[[str], None] | None = None) -> StudyResult:
    """Every run of ``inputs`` on every plant in each of ``scenarios`` (module docstring).

    Parameters
    ----------
    inputs : StudyInputs
    scenarios : tuple of str
        Subset of :data:`SCENARIOS`.
    batch : int
        Plants per unit (one compiled batch; a multiple of 8 wastes no padding).
    failure_rms_mm, failure_peak_mm : float
        RMS and peak error (mm) above which a run counts as failed.
    out : path, optional
        Folder of the checkpoint :data:`CHECKPOINT_NAME`; ``None``: no checkpoint.
    resume : bool
        Skip the units of an existing checkpoint (it must match ``inputs``).
    scheduler : str, optional
        Address of a dask scheduler (``tcp://host:8786``); ``None``: run locally.
    log : callable, optional
        Receives one line per unit as it finishes (default: the module's logger at INFO).

    Raises
    ------
    OutputInUseError
        Another process holds ``out`` (:func:`~stewart_dyn.core.outlock.output_lock`, held for the run).
    """
    for s in scenarios:
        if s not in SCENARIOS:
            raise ConfigurationError(f"scenario {s!r}; allowed: {list(SCENARIOS)}")
    with output_lock(out, "the robustness study (run_study)") if out is not None else nullcontext():
        return _run_study(inputs, scenarios, batch, failure_rms_mm, failure_peak_mm, out, resume, scheduler,
                          platform, messages(log, logger))


def _run_study(inputs: StudyInputs, scenarios: tuple[str, ...], batch: int, failure_rms_mm: float,
               failure_peak_mm: float, out: str | Path | None, resume: bool, scheduler: str | None,
               platform: Any, say: Callable[[str], None]) -> StudyResult:
    """:func:`run_study` with its output folder locked."""
    key = inputs.fingerprint()
    ckpt = Path(out) / CHECKPOINT_NAME if out is not None else None
    done = read_checkpoint(ckpt, key, METRICS) if resume and ckpt is not None and ckpt.exists() else {}
    if done:
        say(f"resumed {len(done)} units from {ckpt}")
    units = [u for u in plan_units(inputs.plants.n, list(inputs.runs), list(scenarios), batch)
             if _needed(inputs, u, scenarios, done)]
    n_warn = 0
    with progress_bar(total=len(units), desc="robustness units", unit="unit",
                      enabled=None) as bar:
        for unit, metrics in _execute(inputs, units, scheduler, platform):
            n_warn += int(metrics.pop("warnings")[0])
            twin = {k[len(TWIN):]: metrics.pop(k) for k in list(metrics) if k.startswith(TWIN)}
            done[inputs.unit_key(unit)] = metrics
            if twin:
                done[inputs.unit_key(dataclasses.replace(unit, scenario="fig6"))] = twin
            if ckpt is not None:
                ckpt.parent.mkdir(parents=True, exist_ok=True)
                write_checkpoint(ckpt, key, done, METRICS)
            fails = np.mean(failures(metrics, failure_rms_mm, failure_peak_mm))
            say(f"  {unit.scenario:11s} {unit.run:18s} plants {unit.start:3d}-{unit.stop - 1:3d}: median rms "
                f"{np.median(metrics['rms_mm']):.3g} mm, failed {100 * fails:.0f} %")
            bar.update(1)
    if n_warn:
        warnings.warn(f"{n_warn} Eq. 18 designs of the study's nominal models violate K >= k1^2/eps_o "
                      "(Section 3.1); they are evaluated as designed", RobustnessWarning, stacklevel=3)
    metrics = {}
    for run in inputs.runs:
        for s in scenarios:
            parts = [done[inputs.unit_key(u)] for u in plan_units(inputs.plants.n, [run], [s], batch)]
            metrics[(run, s)] = {m: np.concatenate([p[m] for p in parts]) for m in METRICS}
    timed = [float(done[inputs.unit_key(u)]["seconds"][0])
             for u in plan_units(inputs.plants.n, list(inputs.runs), list(scenarios), batch)
             if "seconds" in done[inputs.unit_key(u)]]
    return StudyResult(list(inputs.runs), list(scenarios), inputs.plants, metrics, failure_rms_mm,
                       failure_peak_mm, seconds=float(np.sum(timed)), timed_units=len(timed),
                       disturbance=dict(inputs.spread.disturbance))


def _needed(inputs: StudyInputs, unit: Unit, scenarios: tuple[str, ...], done: dict) -> bool:
    """Whether ``unit`` must run: with the disturbance scenario a fig6 unit is the undisturbed
    twin of its disturbance unit, which runs while either of the two is missing."""
    if unit.scenario == "fig6" and "disturbance" in scenarios:
        return False
    keys = [inputs.unit_key(unit)]
    if unit.scenario == "disturbance":
        keys.append(inputs.unit_key(dataclasses.replace(unit, scenario="fig6")))
    return any(k not in done for k in keys)


def _execute(inputs: StudyInputs, units: list[Unit], scheduler: str | None, platform: Any):
    """``(unit, metrics)`` as they finish, locally in order or from dask workers."""
    if not units:
        return
    if scheduler is None:
        for unit in units:
            yield unit, run_unit(inputs, unit, platform)
        return
    address = scheduler_address(scheduler)
    try:
        from distributed import Client, as_completed  # optional: dask.distributed ([distributed] extra)
    except ImportError:
        raise ConfigurationError(f"scheduler = {address!r} needs dask.distributed: "
                                 "pip install 'stewart-dyn[distributed]'") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ConfigurationError(f"cannot reach the dask scheduler {address!r}: {exc}") from None
    try:
        payload = client.scatter(inputs, broadcast=True)
        futures = {client.submit(run_unit, payload, u, pure=False): u for u in units}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()


__all__ = ["CHECKPOINT_NAME", "METRICS", "TWIN", "SCENARIOS", "StudyInputs", "StudyResult", "Unit", "plan_units",
           "read_checkpoint", "run_study", "run_unit", "study_lanes", "study_runs", "trajectory_metrics"]

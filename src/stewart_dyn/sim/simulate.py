r"""Closed-loop runs: the compiled, batched rollout of a plant and a controller.

>>> from stewart_dyn import Platform
>>> from stewart_dyn.sim.plant import PlantConfig
>>> from stewart_dyn.sim.simulate import ClosedLoop
>>> loop = ClosedLoop(Platform.from_urdf(), PlantConfig.simulation(), controller)  # doctest: +SKIP
>>> result = loop.run(reference)                                                   # doctest: +SKIP

The rollout function is built once per (platform, plant, controller), generated as C,
compiled and cached (:mod:`stewart_dyn.sim.compiled`), also as SIMD code computing several
trajectories per instruction (:mod:`stewart_dyn.sim.simd`); :meth:`ClosedLoop.run` then calls it
on numpy buffers, once per group of trajectories and chunk of time, never once per step,
from a pool of threads (:mod:`stewart_dyn.sim.batch`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings
from dataclasses import dataclass
from functools import partial

import casadi as ca
import numpy as np

from ..core.defaults import defaults
from ..core.exceptions import InputError, SimulationError, StewartDynWarning
from ..core import validate
from ..core.arrays import as_array, solve
from ..core.status import Status
from ..core.validate import available_memory
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import LegReference
from .batch import ScalarAsLanes, run_batch
from .compiled import NativeFunction, compile_native
from .drawn_parameters import N_PARAMETER_STATES, nominal_parameters, parameter_index, payload_reference
from .loop_delay import initial_queues
from .plant import continuous_dynamics, control_period
from .plant_config import PlantConfig
from .sensors import measurement
from .state_layout import INPUT_WIDTH, NOISE_WIDTH, StateLayout, plant_state_labels
from .simd import LANES_BY_PRECISION, check_precision, default_lanes, wide_lanes


@dataclass
class RolloutResult:
    """Arrays of a batch of closed-loop runs, sampled at the controller instants.

    Shapes: ``t (T,)``; per trajectory ``(N, T, 6)`` for ``y`` (measured lengths, m),
    ``l`` (true lengths, m), ``u`` (valve commands, V), ``leg_force`` (N), each
    ``diag[name]``; ``x (N, T, nx)`` the plant state (pose, rates, cylinders);
    ``status (N,)`` codes of :class:`~stewart_dyn.core.status.Status`; ``t_stop (N,)`` the time a
    stopped trajectory was frozen (``nan`` if it ran to the end); ``state_labels`` names the
    columns of ``x`` (:func:`~stewart_dyn.sim.state_layout.plant_state_labels`), read by :meth:`state`.
    """

    t: np.ndarray
    y: np.ndarray
    l: np.ndarray
    u: np.ndarray
    leg_force: np.ndarray
    diag: dict[str, np.ndarray]
    x: np.ndarray
    status: np.ndarray
    t_stop: np.ndarray
    reference: LegReference
    platform: object = None
    state_labels: tuple[str, ...] = ()

    @property
    def error(self) -> np.ndarray:
        """Leg-length tracking error ``l - l_d`` (m), shape (N, T, 6)."""
        return self.l - self.reference.position

    def state(self, name: str) -> np.ndarray:
        """The plant state entry ``name`` (e.g. ``"q.z"``, ``"p_a.leg1"``), shape (N, T), in SI
        units; a name that is not a state is an InputError listing the labels."""
        if name not in self.state_labels:
            raise InputError(f"unknown plant state {name!r}; the states are {list(self.state_labels)}")
        return self.x[..., self.state_labels.index(name)]

    @property
    def outcomes(self) -> list[Status]:
        """The outcome of every trajectory (:class:`~stewart_dyn.core.status.Status`)."""
        return [Status(int(s)) for s in self.status]

    def status_text(self) -> list[str]:
        """The outcome of every trajectory as text (``"ok"``, ``"diverged"``, ...)."""
        return [s.text for s in self.outcomes]


@contextlib.contextmanager
def silenced_stderr():
    """Silence the process's file descriptor 2 (C++ warnings) for the ``with`` body."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def check_memory(needed: int, what: str) -> None:
    """Refuse, with the number, a job that needs more memory than is available
    (:func:`stewart_dyn.core.validate.memory`, with this module's :func:`available_memory`)."""
    validate.memory(needed, what, available=available_memory())


def default_threads() -> int:
    """Threads for rollouts: ``$OMP_NUM_THREADS`` if set, else the CPUs this process may use."""
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _finite(name: str, arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr, dtype=float)
    if not np.all(np.isfinite(arr)):
        idx = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InputError(f"{name} has a non-finite entry at index {idx}")
    return arr


def _positive_int(name: str, value, what: str) -> int:
    """``value`` as an int >= 1, else InputError naming the argument and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"ClosedLoop: {name} ({what}) must be an integer >= 1, got {value!r}")
    return int(value)


class ClosedLoop:
    """A plant and a controller compiled into one batched rollout.

    Parameters
    ----------
    platform : Platform
    config : PlantConfig
    controller : DiscreteController
        Any sampled controller (``step``, ``init``, ``params``, ``diag_names``); its
        ``dt`` must equal ``config.control_dt``.
    chunk : int
        Controller samples per compiled call.
    block : int
        Kept for compatibility (validated, >= 1): the batch granularity callers split work
        by (e.g. :func:`stewart_dyn.tuning.fitness.split_population`). The rollout itself runs
        one trajectory per compiled call, so no batch is padded.
    threads : int, optional (keyword-only)
        Threads running trajectories in parallel (default :func:`default_threads`); each
        takes the next trajectory when it finishes one (dynamic scheduling), and the
        compiled calls release the GIL.
    lanes : int, optional (keyword-only)
        Trajectories per SIMD call (:mod:`stewart_dyn.sim.simd`; default :func:`~stewart_dyn.sim.simd.default_lanes`,
        4 on a CPU with AVX2, 8 for float32 and mixed ``precision``); 1: scalar code only. A
        batch runs in groups of ``lanes``, the remainder scalar
        (:func:`stewart_dyn.sim.batch.lane_groups`); at the default, float64, a batch large
        enough also in groups of the CPU's widest lanes (:func:`~stewart_dyn.sim.simd.wide_lanes`, 8 with AVX-512;
        :func:`stewart_dyn.sim.batch.lane_plan`: e.g. 12 trajectories on 2 threads as 8 + 4,
        16 as 8 + 8; 1.1-1.5x from 12, ``benchmarks/lane_width.py``), the same results to the bit.
    precision : {"float64", "float32", "mixed"}, optional (keyword-only)
        Number format of the SIMD lanes (:data:`stewart_dyn.sim.simd.PRECISIONS`; default
        "float64", every lane bitwise the scalar library). "float32": W = 8 floats per AVX2
        vector (16 with AVX-512: ``lanes=16``), the rollout state, inputs and records of the
        compiled calls in float32. "mixed": the plant's right-hand side in W float32 lanes,
        states, step sums, controller and records float64 (:mod:`stewart_dyn.sim.mixed`).
        Both run every trajectory in a (padded) group of W and are not bitwise the float64
        result; accuracy against the 5 um step guard and speed: ``benchmarks/plant_speed.py``.
    pair_reference : bool, optional (keyword-only)
        With a stale reading (``config.delay``, placement ``"reading"``) the controller gets
        the reference of its reading's instant, :math:`r_{k-d}` with :math:`d` the reading's
        age less what the controller predicts itself
        (:attr:`~stewart_dyn.control.base.DiscreteController.predicts`,
        :meth:`~stewart_dyn.model.trajectory.LegReference.delayed`); results keep the true
        reference. Default ``False``: the current reference, as a loop that does not know
        its sensor is late (and the identification's P loops, whose fitted model has the
        delay in the loop only).
    """

    def __init__(self, platform, config: PlantConfig, controller, *, chunk: int = 100,
                 block: int | None = None, verbose: bool = False, threads: int | None = None,
                 lanes: int | None = None, pair_reference: bool = False,
                 precision: str = "float64") -> None:
        if abs(controller.dt - config.control_dt) > 1e-12:
            raise InputError(f"controller '{controller.name}' samples at {controller.dt} s, the "
                             f"plant's control_dt is {config.control_dt} s")
        self.platform, self.config, self.controller = platform, config, controller
        self.pair_reference = bool(pair_reference)
        self.chunk = _positive_int("chunk", chunk, "controller samples per compiled call")
        self.block = _positive_int("block", defaults["simulate.block"] if block is None else block,
                                   "trajectories per compiled call")
        self.threads = _positive_int("threads", default_threads() if threads is None else threads,
                                     "threads running trajectories")
        self.precision = check_precision(precision, "ClosedLoop: precision")
        self.lanes = default_lanes(precision) if lanes is None else _positive_int("lanes", lanes, "SIMD lanes")
        self.wide_lanes = wide_lanes(precision) if lanes is None else None
        allowed = sorted(LANES_BY_PRECISION[precision].values())
        scalar = precision == "float64"                  # the scalar library is float64
        if self.lanes not in ([1] if scalar else []) + allowed:
            raise InputError(f"ClosedLoop: lanes must be {'1 or ' if scalar else ''}one of "
                             f"{allowed} with precision {precision!r}, got {self.lanes}")
        self.sym = build_symbolic_model(platform)
        self.dynamics = continuous_dynamics(self.sym, platform, config)
        self.layout = StateLayout.of(self.dynamics.size1_in(0), controller, config)
        period = control_period(self.sym, platform, config, controller, self.dynamics)
        self.n_record = period.size1_out(1)
        self._fn = self._chunk_function(period)
        self.compile_seconds = 0.0
        self._compiled: NativeFunction | None = None
        self._lane_builds: dict[int, NativeFunction] = {}
        self._lanes_failed = False
        self.verbose = verbose

    def _chunk_function(self, period: ca.Function) -> ca.Function:
        """``chunk`` controller samples of one trajectory: ``(s0, rw (24 x chunk)) ->
        (s_end, records (n_record x chunk))``, a loop (``mapaccum``) in the generated C."""
        acc = period.mapaccum("rollout_chunk_acc", self.chunk)
        s0, rw = ca.MX.sym("s0", self.layout.size), ca.MX.sym("rw", INPUT_WIDTH, self.chunk)
        S, rec = acc(s0, rw)
        return ca.Function(f"rollout_{self.config.kind}_{self.controller.name}", [s0, rw],
                           [S[:, -1], rec])

    @property
    def compiled(self) -> NativeFunction:
        """The compiled chunk function (compiles, or loads from the cache, on first use)."""
        if self._compiled is None:
            t0 = time.perf_counter()
            self._compiled = compile_native(self._fn, verbose=self.verbose)
            self.compile_seconds = time.perf_counter() - t0
        return self._compiled

    @property
    def compiled_lanes(self) -> NativeFunction:
        """The SIMD build of the chunk function, ``lanes`` trajectories per call."""
        return self.lane_build(self.lanes)

    def lane_build(self, width: int) -> NativeFunction:
        """The SIMD build of the chunk function, ``width`` trajectories per call (compiles, or
        loads from the cache, on first use)."""
        if width not in self._lane_builds:
            t0 = time.perf_counter()
            self._lane_builds[width] = compile_native(self._fn, verbose=self.verbose, lanes=width,
                                                      precision=self.precision)
            self.compile_seconds += time.perf_counter() - t0
        return self._lane_builds[width]

    def _vector(self, width: int | None = None) -> NativeFunction | ScalarAsLanes:
        """:meth:`lane_build` (default ``lanes``), or the scalar build (with a warning, once) if
        the SIMD build fails: generated code outside what :mod:`stewart_dyn.sim.simd` supports."""
        width = self.lanes if width is None else width
        try:
            return self.lane_build(width)
        except SimulationError as exc:
            self._lanes_failed = True
            warnings.warn(f"SIMD build of '{self._fn.name()}' failed, running scalar code "
                          f"(ClosedLoop(..., lanes=1) skips the attempt): {str(exc)[:300]}",
                          StewartDynWarning, stacklevel=3)
            return ScalarAsLanes(self.compiled, width)

    def initial_states(self, reference: LegReference, q0: np.ndarray | None,
                       plant_parameters: np.ndarray | None = None) -> np.ndarray:
        """Plant states at rest (or moving with the reference) at its first sample; the
        servo-hydraulic chambers hold the static load, or none (``config.loaded_start``);
        with ``config.spread`` the drawn ``plant_parameters`` (see :meth:`run`)."""
        plat = self.platform
        n = reference.n_trajectories
        if q0 is None:
            q0 = plat.forward_kinematics(reference.position[:, 0])
        q0 = as_array(q0, "initial pose q0")
        if q0.ndim == 2 and len(q0) not in (1, n):
            raise InputError(f"initial pose q0 has shape {q0.shape} for {n} trajectories: give one "
                             "pose (6,) or one per trajectory (N, 6)")
        q0 = np.broadcast_to(q0, (n, 6))
        J = plat.jacobian(q0)
        qd0 = solve(J, reference.velocity[:, 0][..., None], "the platform Jacobian at the initial pose q0",
                    q0)[..., 0]
        x0 = [np.concatenate([q0, qd0], axis=1)]
        model = self.config.cylinders
        hold = (plat.inverse_dynamics(q0, qd0, np.zeros((n, 6))) if self.config.loaded_start and model.holds_load
                else np.zeros((n, 6)))
        x0.append(model.initial_states(np.einsum("nij,nj->ni", J, qd0), hold))
        if self.config.spread is not None:
            x0.append(self._parameter_states(reference, plant_parameters))
        return np.concatenate(x0, axis=1)

    def _parameter_states(self, reference: LegReference, rows: np.ndarray | None) -> np.ndarray:
        """The drawn plants' parameter block ``rows`` (one row per trajectory or one for all;
        ``None``: the undrawn plant), the plant clock set to the reference's first instant
        (:mod:`stewart_dyn.sim.drawn_parameters`)."""
        n = reference.n_trajectories
        if rows is None:
            rows = nominal_parameters(self.config.hydraulics, payload_reference(self.platform)[1])
        rows = validate.array(rows, "plant_parameters", ((N_PARAMETER_STATES,), (None, N_PARAMETER_STATES)))
        if rows.ndim == 2 and len(rows) not in (1, n):
            raise InputError(f"plant_parameters has {len(rows)} rows for {n} trajectories")
        rows = np.array(np.broadcast_to(rows, (n, N_PARAMETER_STATES)))
        rows[:, parameter_index("clock")] = reference.t[0]
        return rows

    def run(self, reference: LegReference, *, params: np.ndarray | None = None,
            q0: np.ndarray | None = None, seed: int = 0, progress: bool = False,
            streams: np.ndarray | None = None, plant_parameters: np.ndarray | None = None) -> RolloutResult:
        """Simulate every trajectory of ``reference`` in closed loop.

        Parameters
        ----------
        reference : LegReference
            Desired leg lengths, rates, accelerations at the controller instants.
        params : ndarray (np,) or (N, np), optional
            Controller parameter vectors (default: the controller's).
        q0 : ndarray (6,) or (N, 6), optional
            Initial poses (default: forward kinematics of the first reference sample).
        seed : int
            Seed of the sensor noise; trajectory ``k`` draws from the stream
            ``(seed, streams[k])``, by default ``(seed, k)``.
        streams : sequence of int, optional
            Noise stream of each trajectory (e.g. all 0: every trajectory sees the same noise,
            as the individuals of a GA population should).
        plant_parameters : ndarray (N, N_PARAMETER_STATES) or one row, optional
            With ``config.spread``: the drawn plants' parameter block, one row per
            trajectory (:mod:`stewart_dyn.sim.drawn_parameters`); default the undrawn plant.
        """
        if not isinstance(reference, LegReference):
            raise InputError(f"ClosedLoop.run: reference must be a LegReference, got {type(reference).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed must be an integer >= 0 (the sensor-noise seed), got {seed!r}")
        ctrl, lay, n, T = self.controller, self.layout, reference.n_trajectories, reference.n_samples
        what = f"a rollout of {n} trajectories x {T} samples"
        check_memory(self.rollout_bytes(n, T), what)
        p = np.broadcast_to(ctrl.checked_params(ctrl.params if params is None else params, n), (n, lay.npar))
        try:
            return self._run(reference, p, q0, seed, progress, streams, plant_parameters)
        except MemoryError:
            raise InputError(f"{what} ran out of memory (it needs about "
                             f"{self.rollout_bytes(n, T) / 2**30:.3g} GiB, "
                             f"{(available_memory() or 0) / 2**30:.3g} GiB are available now): run "
                             "fewer trajectories or shorter references per call") from None

    def _run(self, reference: LegReference, p: np.ndarray, q0, seed: int, progress: bool,
             streams, plant_parameters) -> RolloutResult:
        """:meth:`run` after its arguments are checked."""
        ctrl, n, T = self.controller, reference.n_trajectories, reference.n_samples
        x0 = _finite("initial plant state", self.initial_states(reference, q0, plant_parameters))
        sensor = self.config.sensor
        # one noise stream per trajectory, so a run does not depend on its place in the batch
        stream_ids = (list(range(n)) if streams is None else
                      [validate.integer(k, f"streams[{i}]", low=0) for i, k in enumerate(np.asarray(streams).tolist())]
                      if np.ndim(streams) == 1 else [])
        if len(stream_ids) != n:
            raise InputError(f"streams has {len(stream_ids)} entries (shape {np.shape(streams)}) for {n} "
                             "trajectories: give one integer >= 0 per trajectory")
        noise = np.stack([np.random.default_rng([seed, k]).normal(0.0, sensor.noise_std, (T, 6))
                          for k in stream_ids])
        r = reference.delayed(self.reference_delay).stacked()
        y0 = np.asarray(measurement(self.platform.inverse_kinematics(x0[:, :6]), 0.0, sensor))
        xc0 = np.stack([ctrl.initial_state(y0[k], r[k, 0], p[k]) for k in range(n)])
        s = np.concatenate([x0, xc0, initial_queues(self.config.delay, y0), np.zeros((n, 2)),
                            np.full((n, 1), reference.t[0]), p], axis=1)
        t_pad = -T % self.chunk
        rw = np.concatenate([r, noise], axis=2)
        rw = np.ascontiguousarray(np.concatenate([rw, np.repeat(rw[:, -1:], t_pad, 1)], axis=1))
        records = np.empty((n, T + t_pad, self.n_record))
        vector = self._vector if self.lanes > 1 and not self._lanes_failed else None
        wide = None if self.wide_lanes is None else (self.wide_lanes, partial(self._vector, self.wide_lanes))
        run_batch(lambda: self.compiled, vector, self.lanes, self.threads, s, rw, records,
                  self.chunk, progress, pad_all=self.precision != "float64", wide=wide)
        return self._result(reference, records[:, :T])

    @property
    def reference_delay(self) -> int:
        """Periods by which the controller's reference lags the true one (``pair_reference``)."""
        if not self.pair_reference:
            return 0
        return max(0, self.config.delay.reading_samples - int(getattr(self.controller, "predicts", 0)))

    def rollout_bytes(self, n: int, T: int) -> int:
        """Bytes :meth:`run` allocates for ``n`` trajectories of ``T`` samples (records,
        reference, noise and state, padding included)."""
        t_pad = T + (-T % self.chunk)
        # records, the padded input and its unpadded concatenation, the stacked reference and
        # the noise, three copies of the state
        return 8 * (n * t_pad * (self.n_record + 2 * INPUT_WIDTH) + n * T * (INPUT_WIDTH + NOISE_WIDTH)
                    + 3 * n * self.layout.size)

    def _result(self, reference, rec) -> RolloutResult:
        col = {name: rec[..., sl] for name, sl in self.layout.record_slices(self.controller.nd).items()}
        # the outcome at the last real sample: padded steps beyond the reference never count
        status = col["status"][:, -1, 0].astype(int)
        t_stop = np.where(status != 0, col["t_event"][:, -1, 0], np.nan)
        return RolloutResult(t=reference.t, y=col["y"], l=col["l"], u=col["u"], leg_force=col["leg_force"],
                             diag=self.controller.diag_dict(col["diag"]), x=col["x"], status=status,
                             t_stop=t_stop, reference=reference, platform=self.platform,
                             state_labels=plant_state_labels(self.config))

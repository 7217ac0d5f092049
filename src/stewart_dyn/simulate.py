r"""Closed-loop runs: the compiled, batched rollout of a plant and a controller.

>>> from stewart_dyn import Platform
>>> from stewart_dyn.plant import PlantConfig
>>> from stewart_dyn.simulate import ClosedLoop
>>> loop = ClosedLoop(Platform.from_urdf(), PlantConfig.simulation(), controller)  # doctest: +SKIP
>>> result = loop.run(reference)                                                   # doctest: +SKIP

The rollout function is built once per (platform, plant, controller), generated as C,
compiled and cached (:mod:`stewart_dyn.compiled`); :meth:`ClosedLoop.run` then calls it
once per block of trajectories and chunk of time, never once per step.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .compiled import compile_function
from .exceptions import InputError
from .hydraulics import equilibrium_state
from .hydraulics.direction import initial_direction
from .plant import (STATUS, PlantConfig, StateLayout, continuous_dynamics, control_period,
                    measurement)
from .symbolic import build_symbolic_model
from .trajectory import LegReference


@dataclass
class RolloutResult:
    """Arrays of a batch of closed-loop runs, sampled at the controller instants.

    Shapes: ``t (T,)``; per trajectory ``(N, T, 6)`` for ``y`` (measured lengths, m),
    ``l`` (true lengths, m), ``u`` (valve commands, V), ``leg_force`` (N), each
    ``diag[name]``; ``x (N, T, nx)`` the plant state (pose, rates, cylinders);
    ``status (N,)`` codes of :data:`stewart_dyn.plant.STATUS`; ``t_stop (N,)`` the time a
    stopped trajectory was frozen (``nan`` if it ran to the end).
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

    @property
    def error(self) -> np.ndarray:
        """Leg-length tracking error ``l - l_d`` (m), shape (N, T, 6)."""
        return self.l - self.reference.position

    def status_text(self) -> list[str]:
        return [STATUS[int(s)] for s in self.status]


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


def available_memory() -> int | None:
    """Physical memory available now (bytes), ``None`` where the system does not say."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(needed: int, what: str) -> None:
    """Refuse, with the number, a job that needs more memory than is available."""
    free = available_memory()
    if free is not None and needed > free:
        raise InputError(f"{what} needs {needed / 2**30:.3g} GiB of memory, {free / 2**30:.3g} GiB are "
                         "available: run fewer trajectories or shorter references per call")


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
        Trajectories per compiled call (mapped with OpenMP over the cores).
    """

    def __init__(self, platform, config: PlantConfig, controller, chunk: int = 100,
                 block: int = 8, verbose: bool = False) -> None:
        if abs(controller.dt - config.control_dt) > 1e-12:
            raise InputError(f"controller '{controller.name}' samples at {controller.dt} s, the "
                             f"plant's control_dt is {config.control_dt} s")
        self.platform, self.config, self.controller = platform, config, controller
        self.chunk = _positive_int("chunk", chunk, "controller samples per compiled call")
        self.block = _positive_int("block", block, "trajectories per compiled call")
        self.sym = build_symbolic_model(platform)
        self.dynamics = continuous_dynamics(self.sym, platform, config)
        self.layout = StateLayout(self.dynamics.size1_in(0), controller.nx, controller.params.size)
        period = control_period(self.sym, platform, config, controller, self.dynamics)
        self.n_record = period.size1_out(1)
        self._fn = self._chunk_function(period)
        self.compile_seconds = 0.0
        self._compiled = None
        self.verbose = verbose

    def _chunk_function(self, period: ca.Function) -> ca.Function:
        acc = period.mapaccum("rollout_chunk_acc", self.chunk)
        s0, rw = ca.MX.sym("s0", self.layout.size), ca.MX.sym("rw", 24, self.chunk)
        S, rec = acc(s0, rw)
        one = ca.Function("rollout_chunk_one", [s0, rw], [S[:, -1], rec])
        # the OpenMP map is for the generated C (compiled with -fopenmp); the CasADi wheel
        # itself has no OpenMP and says so on stderr, which is noise here
        with silenced_stderr():
            return one.map(f"rollout_{self.config.kind}_{self.controller.name}", "openmp",
                           self.block, [], [])

    @property
    def compiled(self) -> ca.Function:
        """The compiled chunk function (compiles, or loads from the cache, on first use)."""
        if self._compiled is None:
            t0 = time.perf_counter()
            self._compiled = compile_function(self._fn, verbose=self.verbose)
            self.compile_seconds = time.perf_counter() - t0
        return self._compiled

    def initial_states(self, reference: LegReference, q0: np.ndarray | None) -> np.ndarray:
        """Plant states at rest (or moving with the reference) at its first sample; the
        servo-hydraulic chambers hold the static load, or none (``config.loaded_start``)."""
        plat = self.platform
        n = reference.n_trajectories
        if q0 is None:
            q0 = plat.forward_kinematics(reference.position[:, 0])
        q0 = np.broadcast_to(_finite("initial pose q0", q0), (n, 6))
        J = plat.jacobian(q0)
        qd0 = np.linalg.solve(J, reference.velocity[:, 0][..., None])[..., 0]
        x0 = [np.concatenate([q0, qd0], axis=1)]
        if self.config.kind == "simulation":     # Eq. 23 directions: expansion, or moving in
            x0.append(initial_direction(np.einsum("nij,nj->ni", J, qd0)))
        else:
            hold = plat.inverse_dynamics(q0, qd0, np.zeros((n, 6)))
            if not self.config.loaded_start:
                hold = np.zeros_like(hold)
            z = np.stack([equilibrium_state(self.config.hydraulics, h).T.reshape(-1) for h in hold])
            x0.append(z)
        return np.concatenate(x0, axis=1)

    def run(self, reference: LegReference, params: np.ndarray | None = None,
            q0: np.ndarray | None = None, seed: int = 0, progress: bool = False,
            streams: np.ndarray | None = None) -> RolloutResult:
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
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed must be an integer >= 0 (the sensor-noise seed), got {seed!r}")
        ctrl, lay, n, T = self.controller, self.layout, reference.n_trajectories, reference.n_samples
        check_memory(self.rollout_bytes(n, T), f"a rollout of {n} trajectories x {T} samples")
        p = np.broadcast_to(_finite("controller parameters", ctrl.params if params is None else params),
                            (n, lay.npar))
        x0 = _finite("initial plant state", self.initial_states(reference, q0))
        sensor = self.config.sensor
        # one noise stream per trajectory, so a run does not depend on its place in the batch
        streams = range(n) if streams is None else [int(k) for k in streams]
        if len(streams) != n:
            raise InputError(f"streams has {len(streams)} entries for {n} trajectories")
        noise = np.stack([np.random.default_rng([seed, k]).normal(0.0, sensor.noise_std, (T, 6))
                          for k in streams])
        r = reference.stacked()
        y0 = np.asarray(measurement(self.platform.inverse_kinematics(x0[:, :6]), 0.0, sensor))
        xc0 = np.stack([ctrl.initial_state(y0[k], r[k, 0], p[k]) for k in range(n)])
        s = np.concatenate([x0, xc0, y0, np.zeros((n, 2)), np.full((n, 1), reference.t[0]), p], axis=1)
        rw = np.concatenate([r, noise], axis=2)
        n_pad, t_pad = -n % self.block, -T % self.chunk
        s = np.concatenate([s, np.repeat(s[-1:], n_pad, 0)])
        rw = np.concatenate([rw, np.repeat(rw[-1:], n_pad, 0)])
        rw = np.concatenate([rw, np.repeat(rw[:, -1:], t_pad, 1)], axis=1)
        records = np.empty((len(s), T + t_pad, self.n_record))
        fn = self.compiled
        for b in range(0, len(s), self.block):
            sb = s[b:b + self.block].T
            for c in range(0, T + t_pad, self.chunk):
                chunk_rw = rw[b:b + self.block, c:c + self.chunk]
                sb, rec = fn(sb, np.concatenate(list(chunk_rw), axis=0).T)
                records[b:b + self.block, c:c + self.chunk] = np.asarray(rec).T.reshape(
                    self.block, self.chunk, self.n_record)
                sb = np.asarray(sb)
                if progress:
                    print(f"\r  trajectories {b + 1}-{min(b + self.block, n)} of {n}: "
                          f"t = {reference.t[0] + (c + self.chunk) * ctrl.dt:.2f} s", end="", flush=True)
        if progress:
            print()
        return self._result(reference, records[:n, :T])

    def rollout_bytes(self, n: int, T: int) -> int:
        """Bytes :meth:`run` allocates for ``n`` trajectories of ``T`` samples (records,
        reference, noise and state, padding included)."""
        n_pad, t_pad = n + (-n % self.block), T + (-T % self.chunk)
        return 8 * (n_pad * t_pad * (self.n_record + 24) + n * T * 6 + n_pad * self.layout.size)

    def _result(self, reference, rec) -> RolloutResult:
        nd = self.controller.nd
        cols = np.cumsum([0, 6, 6, 6, 6, nd, self.layout.nx, 1, 1])
        y, l, u, f, d, x, st, te = (rec[..., a:b] for a, b in zip(cols[:-1], cols[1:]))
        # the outcome at the last real sample: padded steps beyond the reference never count
        status = st[:, -1, 0].astype(int)
        t_stop = np.where(status != 0, te[:, -1, 0], np.nan)
        return RolloutResult(t=reference.t, y=y, l=l, u=u, leg_force=f,
                             diag=self.controller.diag_dict(d), x=x, status=status,
                             t_stop=t_stop, reference=reference, platform=self.platform)

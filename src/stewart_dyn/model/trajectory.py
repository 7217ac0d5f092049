r"""Reference motions in leg space, sampled at the controller instants.

A :class:`LegReference` holds desired leg lengths :math:`l_d` (m), rates
:math:`\dot l_d` (m/s) and accelerations :math:`\ddot l_d` (m/s^2) for a batch of
trajectories, and the rod forces :math:`f_g` (N) that hold the platform's weight at the
reference pose (the gravity feed-forward of the controllers,
:mod:`stewart_dyn.control.decoupling`); :func:`from_pose_trajectory` maps a pose trajectory
through the inverse kinematics (:math:`\dot l = J\dot q`,
:math:`\ddot l = J\ddot q + \dot J\dot q`) and the static dynamics,
:math:`f_g = J^{-T}G_P(q)` (Eq. 22 at rest, :func:`holding_forces`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..core import validate
from ..core.exceptions import InputError
from .symbolic import build_symbolic_model

_SIGNALS = ("position", "velocity", "acceleration", "holding_force")


@dataclass(frozen=True)
class LegReference:
    """Desired leg motion of ``N`` trajectories at ``T`` instants ``t`` (s).

    ``position``, ``velocity``, ``acceleration``: ``(N, T, 6)`` (m, m/s, m/s^2).
    ``holding_force``: ``(N, T, 6)`` (N), the leg forces :math:`f_g = J^{-T}G_P(q_d)` that
    hold the platform's weight at the reference pose (:func:`holding_forces`); empty (the
    default): zeros, a reference without a pose (e.g. one leg at a time).
    The motion starts at ``t = 0``: instants ``t < 0`` are a hold at the start position
    (the evaluation protocol's settling time), excluded from tracking metrics and from the
    GA's :math:`S_e` (:attr:`motion`).
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    holding_force: np.ndarray = field(default_factory=lambda: np.empty(0))

    def __post_init__(self) -> None:
        t = validate.array(self.t, "reference times t", ((None,),), unit="s")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise InputError(f"reference times t must increase strictly (s): t[{k}] = {t[k]!r}, "
                             f"t[{k + 1}] = {t[k + 1]!r}")
        object.__setattr__(self, "t", t)
        if np.size(self.holding_force) == 0:
            object.__setattr__(self, "holding_force", np.zeros(np.shape(self.position)))
        for name in _SIGNALS:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim == 2:
                arr = arr[None]
            if arr.ndim != 3 or arr.shape[1:] != (len(t), 6):
                raise InputError(f"reference {name} must have shape (N, {len(t)}, 6) or "
                                 f"({len(t)}, 6), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"reference {name} has non-finite entries")
            object.__setattr__(self, name, arr)
        if len({getattr(self, name).shape for name in _SIGNALS}) > 1:
            raise InputError("reference position, velocity, acceleration and holding_force differ in "
                             f"shape: {[getattr(self, name).shape for name in _SIGNALS]}")

    @property
    def n_trajectories(self) -> int:
        return self.position.shape[0]

    @property
    def n_samples(self) -> int:
        return len(self.t)

    @property
    def motion(self) -> np.ndarray:
        """``(T,)`` boolean: the instants of the motion, ``t >= 0`` (the rest is the hold)."""
        return self.t >= -1e-9

    @property
    def hold_duration(self) -> float:
        """Length of the hold before the motion (s), 0 if the reference starts moving."""
        return float(max(0.0, -self.t[0]))

    def stacked(self) -> np.ndarray:
        """``(N, T, 24)``: ``[l_d, ld_d, ldd_d, f_g]`` per instant, the controllers' ``r``
        (:data:`stewart_dyn.control.base.REFERENCE_SIGNALS`)."""
        return np.concatenate([getattr(self, name) for name in _SIGNALS], axis=2)

    def delayed(self, samples: int) -> "LegReference":
        r"""The same instants with every signal ``samples`` instants late,
        :math:`r'_k = r_{k-d}` (the first sample repeated before the start): the reference
        that matches a reading :math:`d` samples old, so that a controller compares the
        measurement with the reference of the instant it was taken."""
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
            raise InputError(f"reference delay must be an integer >= 0 samples, got {samples!r}")
        if samples == 0:
            return self

        def late(a: np.ndarray) -> np.ndarray:
            return np.concatenate([np.repeat(a[:, :1], samples, axis=1), a[:, :-samples]], axis=1)

        return LegReference(self.t, *(late(getattr(self, name)) for name in _SIGNALS))

    @classmethod
    def concatenate(cls, refs: list["LegReference"]) -> "LegReference":
        """Stack references with the same instants into one batch."""
        return cls(refs[0].t, *(np.concatenate([getattr(r, k) for r in refs]) for k in _SIGNALS))


def holding_forces(plat, q) -> np.ndarray:
    r"""The leg forces that hold the platform at rest at the poses ``q`` (``(..., 6)``), N.

    .. math:: f_g = J(q)^{-T} G_P(q)

    (Eq. 22 at :math:`\dot q = \ddot q = 0`, :math:`\tilde G_P`; positive pushes the legs
    apart), evaluated with the CasADi model of :mod:`stewart_dyn.model.symbolic` mapped over the
    poses (about 10 us per pose; :meth:`Platform.inverse_dynamics
    <stewart_dyn.model.platform.Platform.inverse_dynamics>` at zero rates gives the same forces
    at 0.6 ms per pose).
    """
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, 6)
    sym = build_symbolic_model(plat).functions
    qs = ca.SX.sym("q", 6)
    f = ca.Function("holding_force", [qs], [ca.solve(sym["jacobian"](qs).T, sym["gravity"](qs))])
    return np.asarray(f.map(len(flat))(flat.T)).T.reshape(q.shape)


def from_pose_trajectory(plat, t, q, qd, qdd) -> LegReference:
    """Leg reference of pose trajectories ``q, qd, qdd`` of shape ``(T, 6)`` or ``(N, T, 6)``,
    with the holding forces :func:`holding_forces` of the poses."""
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    flat = lambda a: a.reshape(-1, 6)  # noqa: E731
    l = plat.inverse_kinematics(flat(q))
    J = plat.jacobian(flat(q))
    ld = np.einsum("nij,nj->ni", J, flat(qd))
    ldd = np.einsum("nij,nj->ni", J, flat(qdd)) + plat.jacobian_dot_times_qd(flat(q), flat(qd))
    shape = q.shape if q.ndim == 3 else (1,) + q.shape
    return LegReference(t, l.reshape(shape), ld.reshape(shape), ldd.reshape(shape),
                        holding_forces(plat, q).reshape(shape))


def pose_sine(plat, t, amplitude, frequency, phase=None, center=None) -> LegReference:
    r"""Sinusoidal pose motion :math:`q = q_c + a\sin(2\pi f t + \varphi)` per coordinate.

    ``amplitude`` (m, rad) and ``frequency`` (Hz) are 6-vectors (or ``(N, 6)``).
    """
    t = np.asarray(t, dtype=float)
    a = np.atleast_2d(amplitude)
    w = 2 * np.pi * np.atleast_2d(frequency)
    ph = np.zeros_like(a) if phase is None else np.atleast_2d(phase)
    qc = plat.home_pose if center is None else np.asarray(center)
    arg = w[:, None, :] * t[None, :, None] + ph[:, None, :]
    q = qc + a[:, None, :] * np.sin(arg)
    qd = a[:, None, :] * w[:, None, :] * np.cos(arg)
    qdd = -a[:, None, :] * w[:, None, :] ** 2 * np.sin(arg)
    return from_pose_trajectory(plat, t, q, qd, qdd)


def hold(plat, t, q=None, n: int = 1) -> LegReference:
    """Hold a pose (default home) at rest for every instant of ``t``, with its holding
    forces (:func:`holding_forces`)."""
    q = plat.home_pose if q is None else np.asarray(q, dtype=float)
    T = len(t)
    l = np.broadcast_to(plat.inverse_kinematics(q), (n, T, 6))
    f_g = np.broadcast_to(holding_forces(plat, q), (n, T, 6))
    return LegReference(np.asarray(t, dtype=float), l, np.zeros((n, T, 6)), np.zeros((n, T, 6)), f_g)


def smooth_start(t: np.ndarray, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Window :math:`w(t)` rising from 0 to 1 over ``ramp`` s with zero rate and
    acceleration at both ends (quintic :math:`10s^3 - 15s^4 + 6s^5`), and its derivatives."""
    s = np.clip(t / ramp, 0.0, 1.0)
    inside = (t > 0) & (t < ramp)
    w = 10 * s**3 - 15 * s**4 + 6 * s**5
    wd, wdd, si = np.zeros_like(s), np.zeros_like(s), s[inside]     # (a ramp below dt: no inside sample)
    wd[inside] = (30 * si**2 - 60 * si**3 + 30 * si**4) / ramp
    wdd[inside] = (60 * si - 180 * si**2 + 120 * si**3) / ramp**2
    return w, wd, wdd


#: ``(low, high, unit, low included)`` of every argument of :func:`paper_roll_translation`
#: (also the ranges of the scenario's ``[reference]``, :mod:`stewart_dyn.scenario.schema`).
REFERENCE_LIMITS: dict[str, tuple[float, float, str, bool]] = {
    "duration": (0.0, 600.0, "s", False), "roll_deg": (0.0, 30.0, "deg", True), "roll_hz": (0.0, 5.0, "Hz", False),
    "surge": (0.0, 0.2, "m", True), "surge_hz": (0.0, 5.0, "Hz", False), "heave": (0.0, 0.2, "m", True),
    "heave_hz": (0.0, 5.0, "Hz", False), "ramp": (1e-3, 60.0, "s", True), "hold": (0.0, 600.0, "s", True),
}
#: Shortest and longest sample period (s) of :func:`paper_roll_translation`.
MIN_REFERENCE_DT, MAX_REFERENCE_DT = 1e-6, 1.0


def paper_roll_translation(plat, duration: float = 10.0, dt: float = 0.01, roll_deg: float = 6.0,
                           roll_hz: float = 0.25, surge: float = 0.05, surge_hz: float = 0.2,
                           heave: float = 0.03, heave_hz: float = 0.4, ramp: float = 1.0,
                           hold: float = 0.0) -> LegReference:
    r"""The reference of the paper's Fig. 6: roll combined with translation.

    The paper shows the motion only as a plot; this is our reading of it: roll
    :math:`\alpha` of ``roll_deg`` at ``roll_hz``, surge :math:`x` and heave :math:`z` sines,
    each faded in by :func:`smooth_start` over ``ramp`` s so that the platform starts at
    rest at home. Sampled every ``dt`` s (the controller's 100 Hz) over
    :math:`[-h, T]`: ``hold`` :math:`h` s at home (under control, before the motion; see
    :attr:`LegReference.motion`), then ``duration`` :math:`T` s of motion from ``t = 0``.
    Every argument inside :data:`REFERENCE_LIMITS` (``dt`` in [1e-6, 1] s), else InputError.
    """
    values = dict(duration=duration, roll_deg=roll_deg, roll_hz=roll_hz, surge=surge, surge_hz=surge_hz,
                  heave=heave, heave_hz=heave_hz, ramp=ramp, hold=hold)
    for name, value in values.items():
        low, high, unit, closed = REFERENCE_LIMITS[name]
        validate.number(value, f"reference {name}", unit=unit, low=low, high=high, closed_low=closed)
    validate.number(dt, "reference dt", unit="s", low=MIN_REFERENCE_DT, high=MAX_REFERENCE_DT)
    validate.memory(int(8 * 60 * (hold + duration) / dt), f"a reference of {(hold + duration) / dt:.3g} samples",
                    "use a longer dt or a shorter duration")
    n_hold, n_motion = int(round(hold / dt)), int(round(duration / dt))
    t = dt * np.arange(-n_hold, n_motion + 1)
    w, wd, wdd = smooth_start(t, ramp)
    q, qd, qdd = (np.zeros((len(t), 6)) for _ in range(3))
    q[:] = plat.home_pose
    for k, amp, f in ((0, surge, surge_hz), (2, heave, heave_hz), (3, np.deg2rad(roll_deg), roll_hz)):
        om = 2 * np.pi * f
        s, c = np.sin(om * t), np.cos(om * t)
        q[:, k] += amp * w * s
        qd[:, k] = amp * (wd * s + w * om * c)
        qdd[:, k] = amp * (wdd * s + 2 * wd * om * c - w * om**2 * s)
    return from_pose_trajectory(plat, t, q, qd, qdd)

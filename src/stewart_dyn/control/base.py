r"""The common interface of every observer and controller: :class:`DiscreteController`.

Every observer/controller of :mod:`stewart_dyn.control` is a sampled system

.. math::

    (x_{k+1},\; u_k,\; d_k) = \mathrm{step}(x_k,\; y_k,\; r_k,\; p)

evaluated once per sample period :math:`\Delta t` (default 0.01 s, 100 Hz), with the
command :math:`u_k` held (zero-order hold) until the next sample. The signals are

========  =====  =======================================================================
name      size   meaning
========  =====  =======================================================================
``x``     nx     controller / observer state (layout documented by each builder)
``y``     6      measured leg lengths :math:`l_j` (m), position only
``r``     24     reference :math:`[l_d\,(m),\ \dot l_d\,(m/s),\ \ddot l_d\,(m/s^2),\ f_g\,(N)]`,
                 6 each (:data:`REFERENCE_SIGNALS`); :math:`f_g` the rod forces that hold
                 the platform's weight at the reference pose
                 (:attr:`~stewart_dyn.model.trajectory.LegReference.holding_force`)
``p``     50     parameter vector, layout :data:`PARAM_NAMES` (built by
                 :meth:`stewart_dyn.control.gains.Gains.param_vector`)
``u``     6      valve command :math:`U_A` (V), saturated to :math:`\pm u_{max}`
``diag``  nd     diagnostics, 6 rows per group named in ``diag_names``
========  =====  =======================================================================

Parameter layout (``p``, :data:`N_PARAMS` entries): the :math:`n_s` scalars of
:data:`PARAM_SCALARS` in order, then the nominal model of Eq. 25 as three ``(6, 2)`` tables
flattened row-major (leg ``j``, direction ``d``: index :math:`n_s + 2j + d` for
:math:`M_{TL}` (kg), :math:`n_s + 12 + 2j + d` for :math:`C_{TL}` (N s/m),
:math:`n_s + 24 + 2j + d` for :math:`K_{SV}` (N/V), ``d = 0`` expansion, ``d = 1``
retraction).

>>> len(PARAM_SCALARS), N_PARAMS, PARAM_NAMES[len(PARAM_SCALARS)]
(15, 51, 'm_tl[0,0]')

The step functions are CasADi ``SX`` graphs built only from operations that generate C
(``fmin``, ``fmax``, ``if_else``, arithmetic), so the same object runs from numpy, inside
a compiled rollout, and as generated C code (:mod:`stewart_dyn.control.codegen`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from ..core import validate
from ..core.exceptions import ConfigurationError, InputError

N_LEGS = 6
#: Every observer/controller state ends with the direction estimate :math:`\hat\sigma` of
#: its six legs (:func:`~stewart_dyn.control.decoupling.estimated_direction`), a piecewise
#: constant state that linear analyses hold fixed; a controller whose direction needs more
#: states (the SMC's rate filter) declares them in
#: :attr:`DiscreteController.n_direction_states`.
N_DIRECTION_STATES = N_LEGS

#: Scalar parameters at the head of ``p``, with their units.
PARAM_SCALARS: tuple[str, ...] = (
    "k1",      # observer switching gain on x1, m/s (Eq. 8a)
    "k2",      # observer switching gain on x2, m/s^2 (Eq. 8b)
    "alpha1",  # observer linear gain on x1, 1/s (Eq. 8a)
    "alpha2",  # observer linear gain on x2, 1/s^2 (Eq. 8b)
    "alpha3",  # decoupling / perturbation-observer gain, s^-1/2 (Eqs. 4, 7-9)
    "eps_o",   # observer boundary layer, m (Eq. 16)
    "K",       # robust control gain, m/s^2 (Eqs. 11, 27)
    "eps_s",   # controller boundary layer, m/s (Eq. 12)
    "c",       # sliding-surface slope, 1/s (Eq. 10)
    "beta",    # perturbation compensation gain, - (Eq. 15)
    "u_max",   # valve command limit, V
    "tau_v",   # SMC velocity filter time constant, s (0: raw backward difference)
    "v_h",     # direction hysteresis of the nominal column choice, m/s (Eqs. 4-5, 23)
    "gravity_ff",  # 1: the valve command adds the holding force f_g of r (Eq. 5), 0: bare, -
    "deadband_v",  # valve dead band compensated on the command, V (control.deadband; 0: none)
)
#: The four 6-vectors of the reference input ``r``, in order: desired leg lengths (m),
#: rates (m/s), accelerations (m/s^2) and the gravity holding force :math:`f_g` (N).
REFERENCE_SIGNALS: tuple[str, ...] = ("l_d", "ld_d", "ldd_d", "f_g")
#: Size of ``r``.
N_REFERENCE = N_LEGS * len(REFERENCE_SIGNALS)
NOMINAL_TABLES: tuple[str, ...] = ("m_tl", "c_tl", "k_sv")
#: Every entry of ``p`` by name: the scalars, then ``m_tl[j,d]``, ``c_tl[j,d]``, ``k_sv[j,d]``.
PARAM_NAMES: tuple[str, ...] = PARAM_SCALARS + tuple(
    f"{t}[{j},{d}]" for t in NOMINAL_TABLES for j in range(N_LEGS) for d in range(2)
)
N_PARAMS = len(PARAM_NAMES)
#: ``(unit, lower bound, bound included)`` of each parameter by its base name (before ``[``):
#: the ranges :class:`~stewart_dyn.control.gains.Gains` enforces, checked on every vector a
#: rollout gets (:meth:`DiscreteController.checked_params`). The leg PD's (:mod:`stewart_dyn.control.leg_pd`)
#: ``u_max`` > 0; its ``kp``, ``kd`` and ``u_ff`` are any finite numbers (a test device: a negative
#: gain makes a trajectory diverge on purpose).
PARAM_BOUNDS: dict[str, tuple[str, float, bool]] = {
    "k1": ("m/s", 0.0, False), "k2": ("m/s^2", 0.0, False), "alpha1": ("1/s", 0.0, True),
    "alpha2": ("1/s^2", 0.0, True), "alpha3": ("s^-1/2", 0.0, False), "eps_o": ("m", 0.0, False),
    "K": ("m/s^2", 0.0, False), "eps_s": ("m/s", 0.0, False), "c": ("1/s", 0.0, False),
    "beta": ("-", 0.0, True), "u_max": ("V", 0.0, False), "tau_v": ("s", 0.0, True),
    "v_h": ("m/s", 0.0, True), "gravity_ff": ("-", 0.0, True), "deadband_v": ("V", 0.0, True),
    "m_tl": ("kg", 0.0, False), "c_tl": ("N s/m", 0.0, False), "k_sv": ("N/V", 0.0, False),
    "kp": ("V/m", -math.inf, True), "kd": ("V s/m", -math.inf, True), "u_ff": ("V", -math.inf, True),
}


def sat(v):
    r"""Unit saturation :math:`\mathrm{sat}(v) = \min(1, \max(-1, v))` (Eqs. 12, 16 with the
    boundary layer already divided out); works on CasADi and numpy values."""
    if isinstance(v, (ca.SX, ca.MX, ca.DM)):
        return ca.fmin(ca.fmax(v, -1.0), 1.0)
    return np.clip(v, -1.0, 1.0)


class ParamView:
    """Named, symbolic view of a parameter vector ``p`` (CasADi ``SX``, length :data:`N_PARAMS`).

    Scalars are attributes (``pv.k1``); the nominal tables are attributes holding the
    pair ``(expansion, retraction)`` of 6-vectors (``pv.m_tl[0]``). The annotations below
    declare these attributes (set by name in ``__init__``) for the type checker:

    >>> list(ParamView.__annotations__) == list(PARAM_SCALARS + NOMINAL_TABLES)
    True
    """

    k1: ca.SX
    k2: ca.SX
    alpha1: ca.SX
    alpha2: ca.SX
    alpha3: ca.SX
    eps_o: ca.SX
    K: ca.SX
    eps_s: ca.SX
    c: ca.SX
    beta: ca.SX
    u_max: ca.SX
    tau_v: ca.SX
    v_h: ca.SX
    gravity_ff: ca.SX
    deadband_v: ca.SX
    m_tl: tuple[ca.SX, ca.SX]
    c_tl: tuple[ca.SX, ca.SX]
    k_sv: tuple[ca.SX, ca.SX]

    def __init__(self, p: ca.SX) -> None:
        if p.numel() != N_PARAMS:
            raise ConfigurationError(f"parameter vector must have {N_PARAMS} entries, got {p.numel()}")
        for i, name in enumerate(PARAM_SCALARS):
            setattr(self, name, p[i])
        base = len(PARAM_SCALARS)
        for t, table in enumerate(NOMINAL_TABLES):
            start = base + 2 * N_LEGS * t
            exp = ca.vertcat(*[p[start + 2 * j] for j in range(N_LEGS)])
            ret = ca.vertcat(*[p[start + 2 * j + 1] for j in range(N_LEGS)])
            setattr(self, table, (exp, ret))


def symbols(nx: int) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ParamView]:
    """Fresh symbols ``(x, y, r, p)`` of sizes ``(nx, 6, 24, N_PARAMS)`` and the view of ``p``."""
    x = ca.SX.sym("x", nx)
    y = ca.SX.sym("y", N_LEGS)
    r = ca.SX.sym("r", N_REFERENCE)
    p = ca.SX.sym("p", N_PARAMS)
    return x, y, r, p, ParamView(p)


def split(v: ca.SX, parts: int) -> list[ca.SX]:
    """Split a stacked vector into ``parts`` consecutive 6-vectors (one per quantity)."""
    return [v[N_LEGS * i:N_LEGS * (i + 1)] for i in range(parts)]


@dataclass(frozen=True, kw_only=True, eq=False)
class DiscreteController:
    r"""A sampled observer/controller (see the module docstring for the signal layout).

    Attributes
    ----------
    name : str
        Short identifier (``"so"``, ``"spo"``, ``"smc"``, ``"smcspo"``).
    step : casadi.Function
        ``(x[nx], y[6], r[24], p[np]) -> (x_next[nx], u[6], diag[nd])``.
    init : casadi.Function
        ``(y0[6], r0[24], p[np]) -> x0[nx]``.
    dt : float
        Sample period (s); the step functions are discretized for this value.
    params : ndarray, shape (np,)
        Default parameter vector ``p``.
    diag_names : tuple of str
        Names of the 6-row groups of ``diag``, in order.
    n_direction_states : int
        The trailing states that only decide the direction :math:`\hat\sigma` (it last);
        linear analyses hold them fixed (:func:`~.sampled_response.loop_matrix`).
    predicts : int
        Periods by which the controller predicts a stale reading forward itself (the SPO's
        one-step predictor, :func:`~stewart_dyn.control.observers.observer_controller`);
        0: it takes its reading as the present. A loop that pairs the reference with the
        reading (:class:`~stewart_dyn.sim.simulate.ClosedLoop` ``pair_reference``) delays the
        reference by the reading's age less this.
    param_names : tuple of str
        The name of every entry of ``p`` (default :data:`PARAM_NAMES`); the entries named in
        :data:`PARAM_BOUNDS` are range-checked by :meth:`checked_params`.
    """

    name: str
    step: ca.Function
    init: ca.Function
    dt: float = 0.01
    params: np.ndarray = field(default_factory=lambda: np.zeros(N_PARAMS))
    diag_names: tuple[str, ...] = ()
    n_direction_states: int = N_DIRECTION_STATES
    predicts: int = 0
    param_names: tuple[str, ...] = PARAM_NAMES

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", np.asarray(self.params, dtype=float).reshape(-1))
        if self.params.size != self.step.size1_in(3):
            raise ConfigurationError(
                f"controller '{self.name}': params has {self.params.size} entries, "
                f"step expects {self.step.size1_in(3)}")
        if self.step.size1_out(2) != N_LEGS * len(self.diag_names):
            raise ConfigurationError(
                f"controller '{self.name}': diag has {self.step.size1_out(2)} rows, "
                f"diag_names {self.diag_names} imply {N_LEGS * len(self.diag_names)}")
        validate.positive(self.dt, f"controller '{self.name}': dt", "s", error=ConfigurationError)
        validate.array(self.params, f"controller '{self.name}': params", ((self.params.size,),),
                       error=ConfigurationError)

    def checked_params(self, p, n: int) -> np.ndarray:
        """Parameter vectors ``p`` ((np,) or (n, np)) of a run of ``n`` trajectories, each
        entry finite and inside :data:`PARAM_BOUNDS`, else InputError naming the entry, its
        value, unit and range."""
        size = self.step.size1_in(3)
        what = f"controller '{self.name}' parameter vector params"
        arr = validate.array(p, what, ((size,), (None, size)))
        if arr.ndim == 2 and len(arr) not in (1, n):
            raise InputError(f"{what} has {len(arr)} rows for {n} trajectories: give one row per "
                             f"trajectory, or one vector ({size},) for all")
        if len(self.param_names) != size:
            return arr
        rows = arr.reshape(-1, size)
        for i, name in enumerate(self.param_names):
            bound = PARAM_BOUNDS.get(name.split("[")[0])
            if bound is None:
                continue
            unit, low, closed = bound
            column = rows[:, i]
            worst = column[np.argmin(column)]
            validate.number(float(worst), f"{what} entry {i} ({name})", unit=unit, low=low,
                            closed_low=closed)
        return arr

    @property
    def nx(self) -> int:
        """Size of the controller state."""
        return int(self.step.size1_in(0))

    @property
    def nd(self) -> int:
        """Size of the diagnostics vector."""
        return int(self.step.size1_out(2))

    def _p(self, p: np.ndarray | None) -> np.ndarray:
        return self.params if p is None else np.asarray(p, dtype=float)

    def initial_state(self, y0: np.ndarray, r0: np.ndarray | None = None,
                      p: np.ndarray | None = None) -> np.ndarray:
        """Numpy call of :attr:`init`; ``r0`` defaults to a zero reference."""
        r0 = np.zeros(N_REFERENCE) if r0 is None else r0
        return np.asarray(self.init(y0, r0, self._p(p))).reshape(-1)

    def simulate_step(self, x: np.ndarray, y: np.ndarray, r: np.ndarray,
                      p: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numpy call of :attr:`step`: returns ``(x_next, u, diag)`` as 1-D float arrays."""
        x_next, u, diag = (np.asarray(o).reshape(-1) for o in self.step(x, y, r, self._p(p)))
        return x_next, u, diag

    def diag_dict(self, diag: np.ndarray) -> dict[str, np.ndarray]:
        """Split ``diag`` (shape ``(nd,)`` or ``(N, nd)``) into ``{name: (..., 6)}``."""
        diag = np.asarray(diag)
        return {n: diag[..., N_LEGS * i:N_LEGS * (i + 1)] for i, n in enumerate(self.diag_names)}

    def with_params(self, p: np.ndarray) -> "DiscreteController":
        """The same controller with another default parameter vector."""
        return replace(self, params=np.asarray(p, dtype=float))


def make_controller(name: str, nx: int, body, init_body, params: np.ndarray, dt: float,
                    diag_names: tuple[str, ...], n_direction_states: int = N_DIRECTION_STATES,
                    predicts: int = 0) -> DiscreteController:
    """Build a :class:`DiscreteController` from symbolic bodies.

    Parameters
    ----------
    body : callable
        ``body(x, y, r, pv) -> (x_next, u, diag)`` on CasADi symbols (``pv`` a
        :class:`ParamView`).
    init_body : callable
        ``init_body(y0, r0, pv) -> x0``.
    predicts : int
        :attr:`DiscreteController.predicts`.
    """
    x, y, r, p, pv = symbols(nx)
    x_next, u, diag = body(x, y, r, pv)
    step = ca.Function(name, [x, y, r, p], [x_next, u, diag],
                       ["x", "y", "r", "p"], ["x_next", "u", "diag"])
    _, y0, r0, p0, pv0 = symbols(nx)
    init = ca.Function(f"{name}_init", [y0, r0, p0], [init_body(y0, r0, pv0)],
                       ["y0", "r0", "p"], ["x0"])
    return DiscreteController(name=name, step=step, init=init, dt=float(dt), params=params,
                              diag_names=diag_names, n_direction_states=n_direction_states,
                              predicts=predicts)

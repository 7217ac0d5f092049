r"""The stable range of :math:`\lambda_d` of the sampled loop with the plant's loop delay.

:data:`~stewart_dyn.control.gains.MAX_LAMBDA_DT` was derived without delay. A rig's
real-time loop reads at :math:`t_k`, computes, and its command acts after a delay
:math:`\tau = D\Delta t` (:math:`D = 1`: the command computed from the reading at
:math:`t_k` acts from :math:`t_{k+1}`; a fractional part is a computation delay). This
module linearizes one leg's nominal loop at rest, inside the boundary layers, with the
direction estimate held at expansion (as :func:`~.sampled_response.loop_matrix`):

* the controller, :math:`x_{c,k+1} = A_c x_{c,k} + B_c y_k`,
  :math:`u_k = C_c x_{c,k} + D_c y_k` (CasADi Jacobians of its ``step``);
* the nominal leg (Eq. 26 with the design's nominal model, leg 1 expansion),
  :math:`\dot x = A x + B u`, :math:`A = [[0, 1], [0, -C_{TL}/M_{TL}]]`,
  :math:`B = [0, K_{SV}/M_{TL}]^T`, with :math:`D = n + f` (:math:`n` integer,
  :math:`0 \le f < 1`) samples of delay on the command: over one period
  :math:`u_{k-n-1}` acts for :math:`f\Delta t`, then :math:`u_{k-n}`, so with
  :math:`\Gamma(T) = \int_0^T e^{As}\,ds\,B`

  .. math::

      x_{k+1} = e^{A\Delta t}x_k + \Gamma((1-f)\Delta t)\,u_{k-n}
                + e^{A(1-f)\Delta t}\,\Gamma(f\Delta t)\,u_{k-n-1};

* a shift register of the last :math:`\lceil D\rceil` commands.

For a linear loop the characteristic polynomial is the same whether the :math:`n` whole
samples sit on the command or on the reading, so the limit holds for both placements
(a fractional computation delay is a command-side quantity). The loop is stable iff the
spectral radius :math:`\rho` of the augmented one-sample map is below 1;
:func:`stable_lambda_limit` returns the smallest :math:`\lambda_d` above ``lambda_low``
with :math:`\rho \ge \rho_{max}` (grid scan, then bisection). The GA's upper bound is
:data:`BOUND_FRACTION` of that limit at :math:`\rho_{max} = 1`, and never above the
no-delay sampling rule (:func:`lambda_upper_bound`):
the radius climbs steeply near the limit, so a fixed fraction of :math:`\lambda_d` is a
steadier margin than a radius threshold. The fraction covers what the nominal model leaves
out (the valve's pilot stage, the oil, the direction switch, the saturations): on the
experiment plant (identified nominal, one sample of delay, no sensor noise, the Fig. 6
motion) the input's total variation per leg stays at 36-48 V up to 44 rad/s and jumps to
279 V at 46 and 9780 V at 48 rad/s for the paper design (nominal-model limit 56.4 rad/s:
the onset is at 0.80 of it), and rises from 45 V at 46 to 132 V at 50 rad/s for the
compensated one (limit 62.5 rad/s: 0.78-0.80). :data:`BOUND_FRACTION` = 0.75 keeps the
GA's range below both onsets. The module tests check the limit itself against a
time-domain run of the nonlinear sampled controller on the nominal leg (decays at 90 %
of the limit, grows at 110 %).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..core.atomic import save_png_svg
from ..core.exceptions import ConfigurationError
from ..core.options import ControllerName, DesignMode
from ..model.nominal import NominalModel
from .base import N_LEGS, N_REFERENCE
from .controllers import build_controller
from .design import gains_from_lambda, robust_sliding_layer
from .gains import MAX_LAMBDA_DT, Gains

#: Share of the stability limit used as the GA's upper bound of :math:`\lambda_d` (module
#: docstring: the experiment plant's loop breaks into chatter at about 0.8 of the limit).
BOUND_FRACTION = 0.75
#: Observer boundary layer (m) of the linearized designs; the linear loop does not depend on it.
_EPS_O = 0.0135


def _linearization(gains: Gains, name: ControllerName) -> tuple[np.ndarray, ...]:
    """``(A_c, B_c, C_c, D_c)`` of leg 1 (module docstring), at rest, direction held."""
    controller = build_controller(name, gains)
    n_held = controller.n_direction_states
    n_cont = controller.nx - n_held
    xc, y = ca.SX.sym("xc", n_cont), ca.SX.sym("y", N_LEGS)
    x_next, u, _ = controller.step(ca.vertcat(xc, ca.DM.ones(n_held)), y,
                                   ca.DM.zeros(N_REFERENCE), controller.params)
    x_next = x_next[:n_cont]
    jac = ca.Function("lin", [xc, y], [ca.jacobian(x_next, xc), ca.jacobian(x_next, y),
                                       ca.jacobian(u, xc), ca.jacobian(u, y)])
    mats = [np.array(m) for m in jac(np.zeros(n_cont), np.zeros(N_LEGS))]
    return mats[0][::N_LEGS, ::N_LEGS], mats[1][::N_LEGS, :1], mats[2][:1, ::N_LEGS], mats[3][:1, :1]


def _hold_integral(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    r"""``(e^{A t}, \Gamma(t))`` by the augmented exponential."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm(aug * t)
    return e[:n, :n], e[:n, n:]


@functools.lru_cache(maxsize=64)
def _leg_hold(m: float, c: float, k: float, dt: float, frac: float) -> tuple[np.ndarray, ...]:
    r"""``(\Gamma_{late}, \Gamma_{early}, \Phi)`` of the nominal leg
    :math:`\ddot x = -(c/m)\dot x + (k/m) u` held over a period ``dt`` (s) whose command
    switches at ``frac`` of it: the inputs of :func:`delayed_loop_matrix`, which do not depend
    on the design (computed once per leg, period and delay; read-only)."""
    a = np.array([[0.0, 1.0], [0.0, -c / m]])
    b = np.array([[0.0], [k / m]])
    e_late, g_late = _hold_integral(a, b, (1.0 - frac) * dt)   # u_{k-n}
    g_early = e_late @ _hold_integral(a, b, frac * dt)[1]      # u_{k-n-1}
    phi = _hold_integral(a, b, dt)[0]
    for arr in (g_late, g_early, phi):
        arr.flags.writeable = False
    return g_late, g_early, phi


def delayed_loop_matrix(gains: Gains, name: ControllerName, delay: float = 0.0) -> np.ndarray:
    r"""One-sample map of leg 1's linearized loop with ``delay`` samples on the command.

    State :math:`z = (x_1, \dot x_1, x_c, u_{k-1}, \dots, u_{k-\lceil D\rceil})`; with
    ``delay = 0`` its nonzero eigenvalues are those of
    :func:`~.sampled_response.loop_matrix` restricted to leg 1.

    Parameters
    ----------
    gains : Gains
        Design; the nominal model's leg 1 expansion entry is the plant.
    name : {"smc", "smcspo"}
        Controller.
    delay : float
        :math:`D \ge 0` (samples): whole samples plus a computation fraction.
    """
    if name not in ("smc", "smcspo"):
        raise ConfigurationError(f"controller = {name!r}; allowed: 'smc', 'smcspo'")
    if isinstance(delay, bool) or not isinstance(delay, (int, float)) or not 0.0 <= delay <= 10.0:
        raise ConfigurationError(f"'delay' = {delay!r} must be a number of samples in [0, 10]")
    a_c, b_c, c_c, d_c = _linearization(gains, name)
    m, c, k = (float(getattr(gains.nominal, t)[0, 0]) for t in ("m_tl", "c_tl", "k_sv"))
    n_whole = int(math.floor(delay))
    frac = float(delay) - n_whole
    g_late, g_early, phi = _leg_hold(m, c, k, float(gains.dt), frac)
    n_buf = n_whole + (1 if frac > 0.0 else 0)
    nc = a_c.shape[0]
    size = 2 + nc + n_buf
    u_row = np.zeros((1, size))           # u_k as a function of z
    u_row[0, 0], u_row[0, 2:2 + nc] = d_c[0, 0], c_c[0]

    def command(i: int) -> np.ndarray:    # u_{k-i} as a row of z
        if i == 0:
            return u_row
        row = np.zeros((1, size))
        row[0, 2 + nc + i - 1] = 1.0
        return row

    out = np.zeros((size, size))
    out[:2, :2] = phi
    out[:2] += g_late @ command(n_whole)
    if frac > 0.0:
        out[:2] += g_early @ command(n_whole + 1)
    out[2:2 + nc, 2:2 + nc] = a_c
    out[2:2 + nc, :1] += b_c
    if n_buf:
        out[2 + nc] = u_row[0]
        for i in range(1, n_buf):
            out[2 + nc + i, 2 + nc + i - 1] = 1.0
    return out


def design_gains(lambda_d: float, mode: DesignMode, nominal: NominalModel, dt: float = 0.01,
                 tau_v: float = 0.0) -> Gains:
    r"""The Eq. 18 design at ``lambda_d`` (rad/s) without the sampling rule, with the robust
    layer :math:`\varepsilon_s` (:func:`~.design.robust_sliding_layer`) and
    :math:`\varepsilon_o` = 13.5 mm (the linearized loop does not depend on the layers)."""
    eps_s = robust_sliding_layer(lambda_d, _EPS_O, nominal, mode)
    return gains_from_lambda(lambda_d, eps_o=_EPS_O, eps_s=eps_s, beta=1.0, nominal=nominal, dt=dt,
                             tau_v=tau_v, mode=mode, sampling_rule=False)


def loop_radius(lambda_d: float, name: ControllerName, mode: DesignMode, nominal: NominalModel,
                dt: float = 0.01, delay: float = 0.0, tau_v: float = 0.0) -> float:
    r"""Spectral radius :math:`\rho` (-) of :func:`delayed_loop_matrix` for the design at
    ``lambda_d``."""
    gains = design_gains(lambda_d, mode, nominal, dt, tau_v)
    return float(np.max(np.abs(np.linalg.eigvals(delayed_loop_matrix(gains, name, delay)))))


def stable_lambda_limit(name: ControllerName, mode: DesignMode, nominal: NominalModel,
                        dt: float = 0.01, delay: float = 0.0, *, radius: float = 1.0,
                        tau_v: float = 0.0, lambda_low: float = 10.0, lambda_high: float | None = None,
                        rtol: float = 1e-3) -> float:
    r"""Smallest :math:`\lambda_d` (rad/s) above ``lambda_low`` where the loop's spectral
    radius reaches ``radius`` (module docstring).

    A geometric scan (5 % steps) from ``lambda_low`` to ``lambda_high`` (default
    :math:`1.5/\Delta t`) finds the first crossing, then bisection narrows it to a relative
    width ``rtol``; the returned value is the last :math:`\lambda_d` below ``radius``.

    Raises
    ------
    ConfigurationError
        ``lambda_low`` itself is not below ``radius``, or no crossing up to ``lambda_high``.
    """
    high = 1.5 / dt if lambda_high is None else lambda_high
    if not 0.0 < radius <= 1.0 or not 0.0 < lambda_low < high:
        raise ConfigurationError(f"need 0 < radius <= 1 and 0 < lambda_low < lambda_high, got "
                                 f"radius = {radius!r}, lambda_low = {lambda_low!r}, lambda_high = {high!r}")

    def stable(lam: float) -> bool:
        return loop_radius(lam, name, mode, nominal, dt, delay, tau_v) < radius

    if not stable(lambda_low):
        raise ConfigurationError(f"{name} ({mode} design) is not stable at lambda_low = {lambda_low:g} rad/s "
                                 f"with delay = {delay:g} samples; lower 'lambda_low'")
    lo = lambda_low
    hi = lo * 1.05
    while stable(hi):
        lo, hi = hi, hi * 1.05
        if lo > high:
            raise ConfigurationError(f"{name} ({mode} design) stays stable up to lambda_high = {high:g} rad/s")
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def lambda_upper_bound(mode: DesignMode, nominal: NominalModel, dt: float = 0.01, delay: float = 1.0,
                       name: ControllerName = "smcspo") -> float:
    r"""The GA's upper bound of :math:`\lambda_d` (rad/s) for the design being tuned:
    :math:`\min(\rho_b\,\lambda_{lim}(D),\ \lambda\Delta t_{max}/\Delta t)`, with
    :math:`\rho_b` = :data:`BOUND_FRACTION`, :math:`\lambda_{lim}` =
    :func:`stable_lambda_limit` at the plant's loop delay :math:`D`, and the no-delay
    sampling rule :data:`~.gains.MAX_LAMBDA_DT` that :func:`~.design.gains_from_lambda`
    enforces. Measured on the identified experiment model: with :math:`D = 1` the SMCSPO
    limits are 56.4 (paper) and 62.5 rad/s (compensated), bounds 42.3 and 46.9 rad/s.
    The SMC's own limit is lower (44.6 rad/s at :math:`D = 1`): a comparison that runs SMC
    at the GA's :math:`\lambda_d` must stay below it."""
    return min(BOUND_FRACTION * stable_lambda_limit(name, mode, nominal, dt, delay), MAX_LAMBDA_DT / dt)


#: The loops of :func:`limit_table`: (controller, design mode, label).
LOOPS: tuple[tuple[ControllerName, DesignMode, str], ...] = (
    ("smc", "compensated", "SMC"), ("smcspo", "paper", "SMCSPO, paper design"),
    ("smcspo", "compensated", "SMCSPO, compensated design"))


def limit_table(nominal: NominalModel, delays: Sequence[float] = (0.0, 1.0, 2.0), dt: float = 0.01
                ) -> dict[str, np.ndarray]:
    r"""Stability limits (rad/s) of :data:`LOOPS` at each delay (samples):
    ``{"delay": (n,), label: (n,)}``."""
    table = {"delay": np.asarray(delays, dtype=float)}
    for name, mode, label in LOOPS:
        table[label] = np.array([stable_lambda_limit(name, mode, nominal, dt, float(d)) for d in delays])
    return table


def plot_limits(table: dict[str, np.ndarray], out_dir: Path, dt: float = 0.01,
                name: str = "lambda_limit_vs_delay") -> Path:
    r"""Figure of :func:`limit_table`: the stable :math:`\lambda_d` limit against the loop
    delay, with :data:`~.gains.MAX_LAMBDA_DT` (the no-delay rule) dashed; writes
    ``out_dir/name.png`` and ``.svg`` and returns the PNG path."""
    import matplotlib.pyplot as plt  # matplotlib on first plot: the numerical layers import without it

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    try:
        delays = table["delay"]
        for (label, values), style in zip(((k, v) for k, v in table.items() if k != "delay"),
                                          ("o-", "s-", "^-", "d-")):
            ax.plot(delays, values, style, ms=5, label=label)
        ax.axhline(MAX_LAMBDA_DT / dt, color="0.4", ls="--", lw=1,
                   label=rf"no-delay rule $\lambda_d\Delta t = {MAX_LAMBDA_DT}$")
        ax.set_xlabel(r"loop delay $D$ (samples of $\Delta t$ = " f"{dt * 1e3:g} ms)")
        ax.set_ylabel(r"stability limit of $\lambda_d$ (rad/s)")
        ax.set_title("Nominal sampled loop, spectral radius = 1")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        png = save_png_svg(fig, out_dir, name)
    finally:
        plt.close(fig)
    return png


__all__ = ["BOUND_FRACTION", "LOOPS", "delayed_loop_matrix", "design_gains", "lambda_upper_bound",
           "limit_table", "loop_radius", "plot_limits", "stable_lambda_limit"]

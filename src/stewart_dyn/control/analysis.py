r"""Region of attraction of the saturated SPO and closed-loop poles against :math:`\lambda_d`
(``docs/smcspo_derivation.md`` sections 5, 7, 9).

Region of attraction. The sampled SPO (:func:`~.observers.sliding_perturbation_observer`,
command :math:`\bar u = 0` for the zero reference) runs against a plant with a constant
perturbation :math:`P` (m/s^2): ``plant="integrator"`` is :math:`\ddot x_1 = P` (exact
samples :math:`y_k = P t_k^2/2`, no coupling); ``plant="leg"`` is the nominal leg driven
by the SPO's valve command, :math:`\ddot x_1 = -d\dot x_1 + (K_{SV}/M_{TL})U_A + P`, i.e.
with Eq. 4 at :math:`\hat x_2` the perturbation :math:`\Psi = P + d\tilde x_2`,
:math:`d = C_{TL}/M_{TL}` (section 7), which the ``"compensated"`` design assumes. The
valve limit is removed (:math:`u_{max} = 10^{30}` V): the only saturation is the
observer's :math:`\mathrm{sat}(\tilde x_1/\varepsilon_o)`. Two initial errors:
``"position"``, :math:`\tilde x_1(0) = a\varepsilon_o` at rest with :math:`P = 0`;
``"perturbation"``, :math:`\hat x(0) = 0`, :math:`\tilde\Psi(0) = -P` with
:math:`P = a P_{lin}`,

.. math::

    P_{lin} = \frac{\lambda_d^2\varepsilon_o}{2e^{-2}}

the largest step that keeps the Eq. 18 observer inside the layer
(:func:`.design.min_observer_layer`). Converged: finite throughout and, at
:math:`t_{end}`, :math:`|\tilde x_1| < 10^{-3}\varepsilon_o` and (perturbation)
:math:`|\hat\Psi - P_\infty| < 10^{-3}|P_\infty|`. On the leg the damping compensation
:math:`C_{TL}\hat x_{2,k}` is held while the velocity ramps, so the sampled steady state
is :math:`P_\infty = P/(1 + d\Delta t/2)` (with :math:`\tilde x_2 \ne 0` at the samples);
:math:`P_\infty = P` on the integrator.

Poles. :func:`closed_loop_poles` maps the eigenvalues :math:`z` of
:func:`~.sampled_response.loop_matrix` to :math:`s = \ln z/\Delta t`. The compensated
SMCSPO's :math:`(p+\lambda_d)^5` is a five-fold root, which sampling splits widely: at
:math:`\Delta t` = 10 ms its slowest pole is near :math:`-0.45\lambda_d` and tends to
:math:`-\lambda_d` only slowly as :math:`\Delta t \to 0`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, NamedTuple, Sequence

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..core.atomic import save_png_svg
from ..core.exceptions import ConfigurationError
from ..model.nominal import NominalModel
from ..core.options import DesignMode, LoopName
from .base import N_DIRECTION_STATES, N_LEGS, N_REFERENCE
from .controllers import build_controller
from .design import gains_from_lambda, min_observer_layer, robust_sliding_layer
from .gains import Gains
from .sampled_response import loop_matrix

Kind = Literal["position", "perturbation"]
PlantKind = Literal["integrator", "leg"]
#: Convergence tolerance: final :math:`|\tilde x_1| < 10^{-3}\varepsilon_o` and
#: :math:`|\hat\Psi - P| < 10^{-3}|P|`.
TOLERANCE = 1e-3
_NO_VALVE_LIMIT = 1e30  # V


class ObserverRun(NamedTuple):
    """One run of :func:`observer_run`."""

    converged: bool     #: finite throughout and within :data:`TOLERANCE` at ``t_end``
    x1_peak: float      #: :math:`\max_k|\tilde x_{1,k}|/\varepsilon_o` (-)
    x1_final: float     #: :math:`\tilde x_1(t_{end})/\varepsilon_o` (-)
    psi_final: float    #: :math:`\hat\Psi(t_{end})` (m/s^2)
    psi_target: float   #: the sampled steady state :math:`P/(1 + d\Delta t/2)` (m/s^2)


def linear_perturbation_limit(gains: Gains) -> float:
    r""":math:`P_{lin} = \lambda_d^2\varepsilon_o/(2e^{-2})` (m/s^2), the inverse of
    :func:`~.design.min_observer_layer` (19.95 m/s^2 for 20 rad/s, 13.5 mm)."""
    return gains.eps_o / min_observer_layer(1.0, gains.lambda_d)


def _rollout(gains: Gains, t_end: float, plant: PlantKind) -> tuple[ca.Function, float]:
    r"""``(F, d dt/2)``, ``F(z0, P) -> Z``: :math:`n = t_{end}/\Delta t` samples of SPO and
    plant, :math:`z = [\hat x_1, \hat x_2, \hat x_3, x_1, \dot x_1]` (6 each), column ``k``
    of ``Z`` the state at :math:`t_{k+1}`; :math:`\hat\sigma` held at 1 (expansion)."""
    if plant not in ("integrator", "leg"):
        raise ConfigurationError(f"plant = {plant!r}; allowed: 'integrator', 'leg'")
    g = gains.with_changes(u_max=_NO_VALVE_LIMIT)
    ctrl = build_controller("spo", g)
    n_obs = ctrl.nx - N_DIRECTION_STATES
    m, c, k = (float(getattr(g.nominal, t)[0, 0]) for t in ("m_tl", "c_tl", "k_sv"))
    leg = plant == "leg"
    phi = expm(np.array([[0.0, 1.0, 0.0], [0.0, -c / m if leg else 0.0, 1.0], [0.0, 0.0, 0.0]])
               * g.dt)  # exact ZOH with the held acceleration input w
    z, p_step = ca.SX.sym("z", n_obs + 2 * N_LEGS), ca.SX.sym("P")
    y, v = z[n_obs:n_obs + N_LEGS], z[n_obs + N_LEGS:]
    xc = ca.vertcat(z[:n_obs], ca.DM.ones(N_DIRECTION_STATES))
    xc_next, u, _ = ctrl.step(xc, y, ca.DM.zeros(N_REFERENCE), ctrl.params)
    w = p_step + (k / m * u if leg else 0.0)
    z_next = ca.vertcat(xc_next[:n_obs], phi[0, 0] * y + phi[0, 1] * v + phi[0, 2] * w,
                        phi[1, 1] * v + phi[1, 2] * w)
    n = int(round(t_end / g.dt))
    roll = ca.Function("spo_rollout", [z, p_step], [z_next]).mapaccum(n)
    return roll, (c / m if leg else 0.0) * g.dt / 2.0


def _run(rollout: tuple[ca.Function, float], gains: Gains, kind: Kind, size: float
         ) -> ObserverRun:
    roll, lag = rollout
    if kind not in ("position", "perturbation"):
        raise ConfigurationError(f"kind = {kind!r}; allowed: 'position', 'perturbation'")
    z0 = np.zeros(roll.size1_in(0))
    p_step = size * linear_perturbation_limit(gains) if kind == "perturbation" else 0.0
    if kind == "position":
        z0[:N_LEGS] = size * gains.eps_o
    with np.errstate(all="ignore"):
        traj = np.asarray(roll(z0, np.full((1, roll.size2_in(1)), p_step)))
        x1t = (traj[0] - traj[3 * N_LEGS]) / gains.eps_o
        a3 = gains.alpha3
        psi = a3 * (-traj[2 * N_LEGS, -1] + a3 * traj[N_LEGS, -1])
        target = p_step / (1.0 + lag)
        ok = bool(np.isfinite(traj).all() and abs(x1t[-1]) < TOLERANCE
                  and (kind == "position" or abs(psi - target) < TOLERANCE * abs(target)))
        return ObserverRun(ok, float(np.max(np.abs(x1t))), float(x1t[-1]), float(psi), target)


def observer_run(gains: Gains, kind: Kind, size: float, *, t_end: float = 10.0,
                 plant: PlantKind = "integrator") -> ObserverRun:
    r"""Run the saturated SPO from one initial error (module docstring).

    Parameters
    ----------
    gains : Gains
        Design (only the observer gains, :math:`\Delta t` and, for ``plant="leg"``, the
        nominal leg 1 in expansion are used).
    kind : {"position", "perturbation"}
        :math:`\tilde x_1(0) = a\varepsilon_o` or a step :math:`P = a P_{lin}`.
    size : float
        :math:`a` (-).
    t_end : float
        Duration (s); convergence is judged at :math:`t_{end}`.
    plant : {"integrator", "leg"}
        :math:`\ddot x_1 = P`, or the nominal leg with the damping coupling.
    """
    return _run(_rollout(gains, t_end, plant), gains, kind, size)


def region_of_attraction(gains: Gains, kind: Kind, *, t_end: float = 10.0, high: float = 1e4,
                         low: float = 1e-2, rtol: float = 0.01,
                         plant: PlantKind = "integrator") -> float:
    r"""Largest initial error :math:`a` (units of :math:`\varepsilon_o`, or of
    :math:`P_{lin}` for ``kind="perturbation"``) from which the SPO converges.

    Bisection on :math:`\ln a` between ``low`` and ``high`` until the bracket ratio is
    below :math:`1 + r_{tol}`; returns the converging end of the bracket, ``high`` if
    ``high`` converges and 0 if ``low`` does not. The bisection assumes one boundary;
    see :func:`observer_run` for the parameters.
    """
    roll = _rollout(gains, t_end, plant)
    ok = lambda a: _run(roll, gains, kind, a).converged  # noqa: E731
    if ok(high):
        return float(high)
    if not ok(low):
        return 0.0
    lo, hi = float(low), float(high)
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def closed_loop_poles(gains: Gains, name: LoopName = "smcspo") -> np.ndarray:
    r"""Continuous-equivalent poles :math:`s = \ln z/\Delta t` (rad/s) of one leg's loop.

    :math:`z` are the eigenvalues of :func:`~.sampled_response.loop_matrix` (held
    direction) restricted to leg 1 (the legs are decoupled; every 6-vector is stacked leg
    by leg), without the structural zeros (:math:`|z| \le 10^{-9}`), sorted by decreasing
    real part (slowest first). A negative real :math:`z` gives
    :math:`\mathrm{Im}\,s = \pi/\Delta t`.
    """
    full = loop_matrix(gains, name)
    legs = np.arange(full.shape[0]) % N_LEGS
    if np.any(full[legs[:, None] != legs[None, :]] != 0.0):
        raise ConfigurationError(f"loop matrix of '{name}' couples the legs")
    z = np.linalg.eigvals(full[::N_LEGS, ::N_LEGS])
    s = np.log(z[np.abs(z) > 1e-9].astype(complex)) / gains.dt
    return s[np.argsort(-s.real, kind="stable")]


def pole_sweep(nominal: NominalModel, lambdas: Sequence[float] | np.ndarray, mode: DesignMode,
               eps_o: float = 0.0135, eps_s: float | None = None, name: LoopName = "smcspo"
               ) -> dict[str, np.ndarray]:
    r"""Poles of the ``name`` loop for the designs ``gains_from_lambda(lambda_d, eps_o=eps_o,
    eps_s=eps_s, beta=1.0, nominal=nominal, mode=mode)`` over ``lambdas`` (rad/s). The boundary-layer poles do
    not depend on the layers' widths; ``eps_s=None`` takes at each :math:`\lambda_d` the
    thinnest robust layer (:func:`~stewart_dyn.control.design.robust_sliding_layer`).

    Returns
    -------
    dict
        ``"lambda_d"`` (rad/s); ``"slowest_real"``, :math:`\max\mathrm{Re}\,s` (rad/s);
        ``"fastest_abs"``, :math:`\max|s|` (rad/s); ``"spectral_radius"``,
        :math:`\max|z| = e^{\Delta t\max\mathrm{Re}\,s}` (-); one entry per :math:`\lambda_d`.
    """
    rows = []
    for lam in lambdas:
        layer = robust_sliding_layer(float(lam), eps_o, nominal, mode) if eps_s is None else eps_s
        g = gains_from_lambda(float(lam), eps_o=eps_o, eps_s=layer, beta=1.0, nominal=nominal, mode=mode)
        s = closed_loop_poles(g, name)
        rows.append((lam, s.real.max(), np.abs(s).max(), np.exp(s.real.max() * g.dt)))
    cols = np.asarray(rows, dtype=float).reshape(-1, 4).T
    return dict(zip(("lambda_d", "slowest_real", "fastest_abs", "spectral_radius"), cols))


def plot_pole_sweep(nominal: NominalModel, lambdas: Sequence[float] | np.ndarray, out_dir: Path,
                    name: str = "poles_vs_lambda") -> Path:
    r"""Figure: slowest SMCSPO pole :math:`-\mathrm{Re}\,s` (rad/s) against
    :math:`\lambda_d` for the ``"paper"`` and ``"compensated"`` designs, with the line
    :math:`-\mathrm{Re}\,s = \lambda_d`, and the spectral radius below; writes
    ``out_dir/name.png`` and ``.svg`` and returns the PNG path."""
    import matplotlib.pyplot as plt  # matplotlib on first plot: the numerical layers import without it

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, (ax_s, ax_r) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    try:
        lam = np.asarray(lambdas, dtype=float)
        ax_s.plot(lam, lam, color="0.5", ls="--", lw=1, label=r"$-\mathrm{Re}\,s = \lambda_d$")
        designs: tuple[tuple[DesignMode, str], ...] = (("paper", "o-"), ("compensated", "s-"))
        for mode, style in designs:
            sweep = pole_sweep(nominal, lam, mode)
            ax_s.plot(lam, -sweep["slowest_real"], style, ms=4, label=f"{mode} design")
            ax_r.plot(lam, sweep["spectral_radius"], style, ms=4, label=f"{mode} design")
        ax_r.axhline(1.0, color="r", lw=0.8, ls=":")
        ax_s.set_ylabel(r"slowest pole $-\mathrm{Re}\,s$ (rad/s)")
        ax_r.set_ylabel(r"spectral radius $\max|z|$ (-)")
        ax_r.set_xlabel(r"design pole $\lambda_d$ (rad/s)")
        ax_r.set_xlim(8.0, 50.0)
        ax_s.set_title(f"SMCSPO closed loop, sampled at 100 Hz, d = "
                       f"{float(np.mean(nominal.c_tl / nominal.m_tl)):.1f} 1/s")
        for ax in (ax_s, ax_r):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        png = save_png_svg(fig, out_dir, name)
    finally:
        plt.close(fig)
    return png


__all__ = ["ObserverRun", "TOLERANCE", "closed_loop_poles", "linear_perturbation_limit",
           "observer_run", "plot_pole_sweep", "pole_sweep", "region_of_attraction"]

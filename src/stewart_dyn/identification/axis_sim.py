r"""Simulation of the identified axis, output-error refinement and validation.

The axis of :mod:`.axis_fit`, :math:`m\ddot x + c\dot x + f_c\,\mathrm{sign}\,\dot x + f_0 = k u`,
is integrated exactly over each sample period :math:`T_s` for the force held constant
(zero-order hold of the input, as a digital controller applies it): with
:math:`a = c/m`, :math:`F = k u - f_0 - f_c\,\mathrm{sign}\,\dot x`,

.. math::

    \dot x^+ = e^{-aT_s}\dot x + \frac{F}{m}\varphi_1,\quad
    x^+ = x + \dot x\,\varphi_1 + \frac{F}{m}\,\frac{T_s - \varphi_1}{a},\quad
    \varphi_1 = \frac{1 - e^{-aT_s}}{a},

with Coulomb sticking (Karnopp): at rest the axis stays at rest while
:math:`|k u - f_0| \le f_c`, and a velocity that changes sign within a step is set to zero.

Input to the simulation
    *open loop* (an input column, no controller): the recorded :math:`u`, delayed by the
    identified :math:`d` samples. An axis without stiffness integrates any parameter error,
    so the record is cut into consecutive segments of :math:`T_{seg} = \mathrm{clip}(10\,m/c, 20 T_s, 2\,s)`
    (ten time constants), each started from the measured state (position and velocity
    low-passed at the fit's cut-off; the first and last :math:`\lceil 2 f_s/f_{cut}\rceil`
    samples, where that filter is not exact, are not simulated).
    *closed loop* (a reference and a stated controller): the loop is simulated on the whole
    record,

    .. math:: u_k = K_p (r_k - x_k) - K_d \frac{x_k - x_{k-1}}{T_s} + u_0,
              \quad |u_k| \le u_{max},

    applied :math:`d` samples later (``Controller``; P when :math:`K_d = 0`).

Output error (:func:`fit_output_error`) minimizes :math:`\sum_k (x_{sim,k} - x_k)^2` over
:math:`\theta` (Levenberg-Marquardt-type trust region, :func:`scipy.optimize.least_squares`),
started from the inverse-dynamics estimate; :math:`\mathrm{cov}\,\theta = \hat\sigma^2
(J^TJ)^{-1}` (white residual assumed: a lower bound for correlated residuals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.optimize import least_squares

from ..core.exceptions import ConfigurationError, IdentificationError
from .axis_fit import NAMES, AxisFit, spectral_filter
from .recordings import AxisRecording

__all__ = ["Controller", "Validation", "controller_input", "fit_output_error", "parse_controller",
           "simulate", "validate"]


@dataclass(frozen=True)
class Controller:
    """The position controller of a closed-loop recording (module docstring).

    Attributes
    ----------
    kp : float
        :math:`K_p` (input units per m).
    kd : float
        :math:`K_d` (input units per m/s), 0 for a P loop.
    u0 : float
        Constant feed-forward (input units).
    limit : float or None
        :math:`u_{max}` (input units), None: no limit.
    """

    kp: float
    kd: float = 0.0
    u0: float = 0.0
    limit: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kp) and self.kp > 0 and math.isfinite(self.kd) and self.kd >= 0):
            raise ConfigurationError(f"controller gains must be finite with kp > 0 and kd >= 0, got "
                                     f"kp = {self.kp!r}, kd = {self.kd!r}")


def parse_controller(text: str | None, limit: float | None = None) -> Controller | None:
    """``"p:KP"`` or ``"pd:KP,KD"`` (optionally ``,U0``) -> :class:`Controller`."""
    if not text:
        return None
    kind, _, values = text.partition(":")
    try:
        numbers = [float(v) for v in values.split(",")] if values else []
    except ValueError:
        numbers = []
    want = {"p": (1, 2), "pd": (2, 3)}.get(kind.lower())
    if want is None or not (want[0] <= len(numbers) <= want[1]):
        raise ConfigurationError(f"--controller {text!r}: expected p:KP[,U0] or pd:KP,KD[,U0] "
                                 "(KP in input units per m, KD per m/s)")
    kp = numbers[0]
    kd = numbers[1] if kind.lower() == "pd" else 0.0
    u0 = numbers[want[0]] if len(numbers) > want[0] else 0.0
    return Controller(kp, kd, u0, limit)


def controller_input(ctrl: Controller, reference: np.ndarray, position: np.ndarray, dt: float
                     ) -> np.ndarray:
    """The controller's output :math:`u_k` rebuilt from the recorded reference and position."""
    prev = np.concatenate([position[:1], position[:-1]])
    u = ctrl.kp * (reference - position) - ctrl.kd * (position - prev) / dt + ctrl.u0
    return u if ctrl.limit is None else np.clip(u, -ctrl.limit, ctrl.limit)


def _free(x: np.ndarray, v: np.ndarray, b: np.ndarray, a: np.ndarray, h) -> tuple[np.ndarray, np.ndarray]:
    r"""State after ``h`` (s) of :math:`\ddot x = b - a\dot x` (exact; ``a -> 0`` safe)."""
    ah = a * h
    small = np.abs(ah) < 1e-8
    a_safe = np.where(small, 1.0, a)
    phi1 = np.where(small, h, -np.expm1(-a_safe * h) / a_safe)
    phi2 = np.where(small, 0.5 * h**2, (h - phi1) / a_safe)
    return x + v * phi1 + b * phi2, v * np.exp(-ah) + b * phi1


def _integrate(theta: np.ndarray, k: float, dt: float, steps: int, x0: np.ndarray, v0: np.ndarray,
               force: Callable[[int, np.ndarray], np.ndarray]) -> np.ndarray:
    r"""Positions ``(P, S, steps)`` of ``P`` parameter sets x ``S`` runs (module docstring).

    A step in which the velocity reaches zero is split there (time :math:`\tau` from
    :math:`\dot x(\tau) = 0`): the axis then sticks, or moves on the other way with the
    friction reversed."""
    m, c, fc, f0 = (theta[:, i:i + 1] for i in range(4))
    fc = np.abs(fc)
    a = c / m
    x, v = x0.copy(), v0.copy()
    out = np.empty((*x.shape, steps))
    for i in range(steps):
        out[..., i] = x
        ext = k * force(i, x) - f0
        breakaway = (ext - fc * np.sign(ext)) / m          # acceleration moving off from rest
        moving = v != 0.0
        b = np.where(moving, (ext - fc * np.sign(v)) / m, breakaway)
        x1, v1 = _free(x, v, b, a, dt)
        stays = ~moving & (np.abs(ext) <= fc)
        x1, v1 = np.where(stays, x, x1), np.where(stays, 0.0, v1)
        turned = moving & (np.sign(v1) != np.sign(v))
        if turned.any():
            ratio = np.where(turned, b / (b - a * v), 0.5)
            tau = np.where(np.abs(a * dt) < 1e-8, -v / np.where(turned, b, 1.0),
                           -np.log(np.clip(ratio, 1e-300, None)) / np.where(a == 0, 1.0, a))
            tau = np.clip(np.where(turned, tau, 0.0), 0.0, dt)
            xt, _ = _free(x, v, b, a, tau)
            x2, v2 = _free(xt, np.zeros_like(v), breakaway, a, dt - tau)
            stick = np.abs(ext) <= fc
            x1 = np.where(turned, np.where(stick, xt, x2), x1)
            v1 = np.where(turned, np.where(stick, 0.0, v2), v1)
        x, v = x1, v1
    return out


def _segment_length(theta: np.ndarray, dt: float, n: int) -> int:
    m, c = float(theta[0]), float(theta[1])
    t_seg = 10.0 * m / c if c > 0 else 2.0
    return int(min(n, max(20, round(min(t_seg, 2.0) / dt))))


def simulate(theta: np.ndarray, rec: AxisRecording, force: np.ndarray, *, input_gain: float | None,
             delay: int, controller: Controller | None = None, seg_theta: np.ndarray | None = None,
             cutoff_hz: float | None = None) -> np.ndarray:
    """Simulated positions, shape ``(P, n)``, for parameter sets ``theta`` (P, 4).

    Closed loop when ``controller`` is given (needs ``rec.reference``), else open-loop
    segments (module docstring); ``force`` is the recorded input then (the controller's
    rebuilt output gives the applied inputs before the first ``delay`` samples).
    ``seg_theta`` fixes the segment length (default: from the first parameter set); the
    initial states are the position and velocity low-passed at ``cutoff_hz`` (default
    :math:`0.2 f_s`; the fit's cut-off, :func:`~.axis_fit.spectral_filter`).
    """
    theta = np.atleast_2d(np.asarray(theta, float))
    k, dt, n = 1.0 if input_gain is None else float(input_gain), rec.dt, rec.n
    u = np.asarray(force, float)
    applied = np.concatenate([np.full(delay, u[0]), u[:n - delay]])
    p = theta.shape[0]
    cut = 0.2 / dt if cutoff_hz is None else cutoff_hz
    first = min(math.ceil(2.0 / (cut * dt)), n // 4)      # the filtered state is exact from here
    x_f = spectral_filter(rec.position, dt, cut)
    v_f = spectral_filter(rec.position, dt, cut, order=1)
    out = np.full((p, n), np.nan)
    if controller is not None:
        if rec.reference is None:
            raise ConfigurationError(f"{rec.source}: a closed-loop simulation needs a reference signal")
        r = rec.reference[first:]
        history: list[np.ndarray] = []
        prev = [np.full((p, 1), rec.position[first - 1] if first else rec.position[0])]

        def loop_force(i: int, x: np.ndarray) -> np.ndarray:
            cmd = controller.kp * (r[i] - x) - controller.kd * (x - prev[0]) / dt + controller.u0
            if controller.limit is not None:
                cmd = np.clip(cmd, -controller.limit, controller.limit)
            prev[0] = x
            history.append(cmd)
            return history[i - delay] if i >= delay else np.full((p, 1), applied[first + i])

        out[:, first:] = _integrate(theta, k, dt, n - first, np.full((p, 1), x_f[first]),
                                    np.full((p, 1), v_f[first]), loop_force)[:, 0, :]
        return out
    length = _segment_length(theta[0] if seg_theta is None else seg_theta, dt, n)
    starts = np.arange(first, max(n - first, first + 1), length)
    idx = np.minimum(starts[:, None] + np.arange(length)[None, :], n - 1)
    seg_u = applied[idx]                                        # (S, L)
    pos = _integrate(theta, k, dt, length, np.tile(x_f[starts], (p, 1)), np.tile(v_f[starts], (p, 1)),
                     lambda i, x: seg_u[None, :, i])
    for j, start in enumerate(starts.tolist()):
        stop = min(start + length, n)
        out[:, start:stop] = pos[:, j, :stop - start]
    return out


def fit_output_error(rec: AxisRecording, first: AxisFit, force: np.ndarray, *,
                     controller: Controller | None = None, max_nfev: int = 40) -> AxisFit:
    """Output-error refinement of ``first`` (module docstring); the same delay and flags.

    Raises
    ------
    IdentificationError
        The refinement ends at a non-physical point (m <= 0) or a singular Jacobian.
    """
    free = [i for i, name in enumerate(NAMES) if not (name == "f_c" and "one_direction" in first.flags)]
    base = first.vector
    scale = np.abs(base[free]) + np.array([first.std[NAMES[i]] for i in free]) + 1e-12
    seg = base.copy()
    probe = simulate(base, rec, force, input_gain=first.input_gain, delay=first.delay_samples,
                     controller=controller, seg_theta=seg, cutoff_hz=first.cutoff_hz)[0]
    valid = rec.valid & np.isfinite(probe)

    def full(z: np.ndarray) -> np.ndarray:
        out = np.tile(base, (z.shape[0], 1))
        out[:, free] = z
        return out

    def sim(z2: np.ndarray) -> np.ndarray:
        return simulate(full(z2), rec, force, input_gain=first.input_gain, delay=first.delay_samples,
                        controller=controller, seg_theta=seg, cutoff_hz=first.cutoff_hz)[:, valid]

    def residual(z: np.ndarray) -> np.ndarray:
        return sim(z[None, :])[0] - rec.position[valid]

    def jacobian(z: np.ndarray) -> np.ndarray:
        h = 1e-6 * scale
        runs = sim(np.vstack([z, z + np.diag(h)]))
        return ((runs[1:] - runs[0]) / h[:, None]).T

    sol = least_squares(residual, base[free], jac=jacobian, x_scale=scale, max_nfev=max_nfev,
                        method="trf")
    theta = full(sol.x[None, :])[0]
    if theta[0] <= 0:
        raise IdentificationError(f"{rec.source}: output error ended at m = {theta[0]:.4g} <= 0: "
                                  "the record does not determine the model (use the inverse-dynamics result)")
    r = sol.fun
    jac = sol.jac
    sigma2 = float(r @ r) / max(r.size - len(free), 1)
    sv = np.linalg.svd(jac / np.linalg.norm(jac, axis=0), compute_uv=False)
    cov = sigma2 * np.linalg.pinv(jac.T @ jac)
    std = np.zeros(len(NAMES))
    std[free] = np.sqrt(np.abs(np.diag(cov)))
    centred = rec.position[valid] - rec.position[valid].mean()
    rel = float(np.linalg.norm(r) / np.linalg.norm(centred))
    return replace(first, method="output error", theta=dict(zip(NAMES, theta.tolist())),
                   std=dict(zip(NAMES, std.tolist())), cond=float(sv[0] / sv[-1]), rel_residual=rel,
                   n_used=int(r.size), notes={**first.notes, "nfev": float(sol.nfev),
                                              "mode_closed_loop": float(controller is not None)})


@dataclass(frozen=True)
class Validation:
    """A model run on a recording (:func:`validate`).

    Attributes
    ----------
    source : str
    time, position, simulated : ndarray
        s, m, m (open loop: segments restarted from the measured state).
    force, force_model : ndarray
        :math:`k u` (N or input units) and the model's
        :math:`m\\ddot x + c\\dot x + f_c\\,\\mathrm{sign}\\,\\dot x + f_0` from the
        filtered measured motion (NaN within the filter's transients at the ends; compared
        where the axis moves faster than the fit's
        :math:`v_{min}`, away from stops, as in the fit).
    position_rms, position_fit, force_rel_error : float
        RMS position error (m); fit :math:`1 - \\|x_{sim} - x\\|/\\|x - \\hat x\\|` with
        :math:`\\hat x` the position's linear trend (a ramp does not count as fitted);
        :math:`\\|F_{model} - ku\\|/\\|ku - \\overline{ku}\\|` over the valid samples.
    """

    source: str
    time: np.ndarray
    position: np.ndarray
    simulated: np.ndarray
    force: np.ndarray
    force_model: np.ndarray
    position_rms: float
    position_fit: float
    force_rel_error: float


def validate(fit: AxisFit, rec: AxisRecording, force: np.ndarray, *,
             controller: Controller | None = None) -> Validation:
    """Simulate ``fit`` on ``rec`` and compare position and force (class docstring)."""
    theta = fit.vector
    sim = simulate(theta, rec, force, input_gain=fit.input_gain, delay=fit.delay_samples,
                   controller=controller, cutoff_hz=fit.cutoff_hz)[0]
    k = 1.0 if fit.input_gain is None else fit.input_gain
    d, dt, cut = fit.delay_samples, rec.dt, fit.cutoff_hz
    v, a = (spectral_filter(rec.position, dt, cut, order=o) for o in (1, 2))
    model = theta[0] * a + theta[1] * v + theta[2] * spectral_filter(np.sign(v), dt, cut) + theta[3]
    shifted = np.concatenate([np.full(d, force[0]), np.asarray(force, float)[:rec.n - d]])
    applied = k * spectral_filter(shifted, dt, cut, hold=True)
    edge = math.ceil(2.0 / (cut * dt))
    slow = np.convolve((np.abs(v) < fit.v_min).astype(float), np.ones(2 * edge + 1), "same") > 0
    ok = rec.valid & ~slow
    ok[:edge] = ok[-edge:] = False
    used = rec.valid & np.isfinite(sim)
    err = (sim - rec.position)[used]
    tk = rec.time[used]
    centred = rec.position[used] - np.polyval(np.polyfit(tk, rec.position[used], 1), tk)
    f_err = np.linalg.norm((model - applied)[ok]) / np.linalg.norm(applied[ok] - applied[ok].mean())
    applied[:edge] = applied[-edge:] = model[:edge] = model[-edge:] = np.nan   # filter transients
    return Validation(rec.source, rec.time, rec.position, sim, applied, model,
                      float(np.sqrt(np.mean(err**2))),
                      float(1.0 - np.linalg.norm(err) / np.linalg.norm(centred)), float(f_err))

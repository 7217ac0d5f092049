r"""What identification should find: the sampled P loops of the linearized plant.

For either plant, the compiled model's own dynamics :math:`\dot x = f(x, u)`
(:func:`stewart_dyn.sim.plant.continuous_dynamics`) is linearized at the operating point of
the experiment (home, every leg moving at the ramp speed, the cylinders in steady motion),
discretized with a zero-order hold over the controller period :math:`T`,

.. math::

    x_{k+1} = A_d x_k + B_d u_k, \qquad l_k = C x_k, \qquad
    G(z) = C (zI - A_d)^{-1} B_d \quad (6\times 6),

and closed by the identification's digital P(-D) loops on every leg
(:func:`~stewart_dyn.identification.on_plant.plant_respond_factory`): the controller reads
:math:`z^{-d} l` (a stale sensor, :math:`d` the loop delay's samples,
:attr:`~stewart_dyn.sim.loop_delay.LoopDelay.loop_samples`) and commands
:math:`u = K_p (r - z^{-d} l) - K_d \frac{1 - z^{-1}}{T} z^{-d} l`, so that

.. math::

    H_j(z) = z^{-d}\,\big[G (I + D G)^{-1}\big]_{jj} K_{p,j}, \qquad
    D(z) = \mathrm{diag}\big(K_p + K_d (1 - z^{-1})/T\big)\, z^{-d}.

With the delay on the command side (:math:`u` computed from :math:`l`, acting :math:`d`
periods later) the response of the reading :math:`l` itself is the same :math:`H_j`:
:math:`(I + G z^{-d} D')^{-1} G z^{-d} K_p` with :math:`D' = z^{d} D` equals
:math:`z^{-d} G (I + D G)^{-1} K_p` (push-through; the delay is a scalar), so one model
identifies both placements. The 2nd-order sampled-loop model of :mod:`.model` fitted to
:math:`H_j` by least squares over the identification band is the prediction
(:func:`linearized_loop_prediction`). It needs no knowledge of the cylinder model: on the simulation plant it reproduces
:func:`~.on_plant.coupled_loop_prediction` (built by hand from Eq. 24), on the
experiment plant it includes the valve's spool, the orifices' flow-pressure
characteristic, the chamber compressibility and the friction.

The agreement of an identification with this prediction (0.3 % in :math:`\omega_n`,
0.4 % in :math:`\zeta` for the experiment plant's leg 1) is a *self-consistency check*:
the data come from the same model that is linearized, so it shows that compression, fit
and conversion recover what the model contains, not that the model or the method
describes a real rig. Validating the method needs data the project's model did not
produce (a recorded experiment, :mod:`.recorded`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq, least_squares

from ..core.options import Direction
from ..hydraulics import steady_motion
from ..model.nominal import DIRECTIONS
from ..sim.plant import continuous_dynamics
from ..sim.plant_config import PlantConfig
from ..model.symbolic import build_symbolic_model
from .model import frequency_response

__all__ = ["operating_point", "sampled_loop_response", "linearized_loop_prediction"]


def _steady_spool(config: PlantConfig, load: float, velocity: float) -> float:
    """Normalised spool opening at which the cylinder moves at ``velocity`` (m/s) against
    ``load`` (N) in steady motion (:func:`~stewart_dyn.hydraulics.steady_motion`)."""
    sign = 1.0 if velocity > 0 else -1.0

    def gap(s: float) -> float:
        return steady_motion(config.hydraulics, sign * s, load).velocity - velocity

    return sign * brentq(gap, 1e-6, 0.9, xtol=1e-12)


def operating_point(platform, config: PlantConfig, direction: Direction, ramp_speed: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    r"""``(x, u)``: plant state and valve commands (V) at home with every leg moving at
    :math:`\pm` ``ramp_speed`` (m/s, + expansion) in steady motion (:math:`\ddot q = 0`).

    The leg forces are :math:`U_P` = ``inverse_dynamics(q, qd, 0)``; the nominal
    cylinders' directions (if they switch) are the motion's and their command solves Eq. 26; the
    servo-hydraulic cylinders sit at the spool opening and chamber pressures of steady
    motion against :math:`U_P`.
    """
    sign = 1.0 if direction == DIRECTIONS[0] else -1.0
    q = np.asarray(platform.home_pose, dtype=float)
    ldot = np.full(6, sign * ramp_speed)
    qd = np.linalg.solve(platform.jacobian(q), ldot)
    force = platform.inverse_dynamics(q, qd, np.zeros(6))
    if config.kind == "simulation":
        cyl = config.cylinder
        c_a = cyl.c_a_expansion if sign > 0 else cyl.c_a_retraction
        sigma = np.full(config.n_cylinder_states, 1.0 if sign > 0 else 0.0)
        return np.concatenate([q, qd, sigma]), (force + c_a * ldot) / cyl.k_sv
    rows = []
    for f_j, v_j in zip(force, ldot):
        s = _steady_spool(config, float(f_j), float(v_j))
        m = steady_motion(config.hydraulics, s, float(f_j))
        rows.append([s, 0.0, m.p_a, m.p_b])
    spool = np.array(rows)
    return np.concatenate([q, qd, spool.reshape(-1)]), config.hydraulics.command_max * spool[:, 0]


def _linear_model(platform, config: PlantConfig, x0: np.ndarray, u0: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of the compiled dynamics at ``(x0, u0)``, leg lengths as output."""
    sym = build_symbolic_model(platform)
    f = continuous_dynamics(sym, platform, config)
    x, u = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", 6)
    xdot = f(x, u)[0]
    jac = ca.Function("plant_linearization", [x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u),
                                      ca.jacobian(sym["ik"](x[:6]), x)])
    A, B, C = (np.asarray(m) for m in jac(x0, u0))
    return A, B, C


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    r""":math:`A_d = e^{A T}`, :math:`B_d = \int_0^T e^{A\tau} d\tau\, B` (exact ZOH)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


def sampled_loop_response(platform, config: PlantConfig, kp: float, leg: int, direction: Direction, *,
                          hold_gain: float, hold_damping: float = 0.0, ramp_speed: float = 0.015,
                          frequencies_hz: np.ndarray, delay: int | None = None) -> np.ndarray:
    r""":math:`H_j(e^{j 2\pi f T})` (module docstring) at ``frequencies_hz`` (Hz): the response
    of the reading of leg ``leg`` (0-based) to its reference, the other legs held at
    ``hold_gain`` (V/m) and ``hold_damping`` (V s/m); ``delay`` defaults to the sensor's."""
    x0, u0 = operating_point(platform, config, direction, ramp_speed)
    A, B, C = _linear_model(platform, config, x0, u0)
    dt = config.control_dt
    Ad, Bd = _zoh(A, B, dt)
    d = config.delay.loop_samples if delay is None else delay
    kps, kds = np.full(6, float(hold_gain)), np.full(6, float(hold_damping))
    kps[leg], kds[leg] = kp, 0.0
    eye_n, out = np.eye(len(Ad)), []
    for f in np.asarray(frequencies_hz, dtype=float):
        z = np.exp(2j * np.pi * f * dt)
        G = C @ np.linalg.solve(z * eye_n - Ad, Bd)
        D = np.diag(kps + kds * (1.0 - 1.0 / z) / dt) * z ** (-d)
        closed = G @ np.linalg.inv(np.eye(6) + D @ G)
        out.append(z ** (-d) * closed[leg, leg] * kps[leg])
    return np.array(out)


def linearized_loop_prediction(platform, config: PlantConfig, kp: float, leg: int, direction: Direction, *,
                               hold_gain: float, hold_damping: float = 0.0, ramp_speed: float = 0.015,
                               band_hz: tuple[float, float] = (0.39, 10.0),
                               delay: int | None = None) -> tuple[float, float, float]:
    r"""``(omega_n, zeta, g)`` (rad/s, -, -): the sampled-loop 2nd-order model
    (:func:`~.model.frequency_response`, ``loop="sampled"``) fitted by least squares to
    :func:`sampled_loop_response` over ``band_hz`` (200 points), i.e. what signal
    compression on the same loop should identify: agreement with it is a self-consistency
    check of the method on the model's own data (module docstring), not a validation."""
    freqs = np.linspace(band_hz[0], band_hz[1], 200)
    d = config.delay.loop_samples if delay is None else delay
    H = sampled_loop_response(platform, config, kp, leg, direction, hold_gain=hold_gain,
                              hold_damping=hold_damping, ramp_speed=ramp_speed,
                              frequencies_hz=freqs, delay=d)
    fs = 1.0 / config.control_dt

    def residual(theta: np.ndarray) -> np.ndarray:
        r = frequency_response(np.exp(theta[0]), np.exp(theta[1]), theta[2], freqs, fs,
                               "sampled", d) - H
        return np.concatenate([r.real, r.imag])

    fit = least_squares(residual, [np.log(15.0), np.log(0.7), 1.0])
    return float(np.exp(fit.x[0])), float(np.exp(fit.x[1])), float(fit.x[2])

r"""Operating points of the servo-hydraulic cylinder and the integrator step they allow.

* :func:`equilibrium_state`: spool and pressures that hold a static load at rest, so a
  plant can start without a start-up transient.
* :func:`steady_motion`: velocity and pressures of steady motion at a fixed spool opening
  against a constant load (the flow and load-pressure balance of the asymmetric cylinder).
* :func:`stiffness_hint`: eigenvalues of the cylinder + load-mass system over a set of
  operating points, and the largest stable fixed RK4 step.

All three solve the model of :mod:`stewart_dyn.hydraulics.servo` itself (leakage,
friction and regularisation included) numerically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np
from scipy.optimize import brentq, root

from ..core.exceptions import ConfigurationError
from .parameters import ServoHydraulicCylinder
from .servo import end_stop_force, friction_force, mass_load_derivatives, valve_flows

#: The plant's base period (s): recommended steps divide it (1 kHz plant, paper Sec. 4).
PLANT_PERIOD = 1.0e-3


def _solve(fun, x0: np.ndarray, what: str) -> np.ndarray:
    """``scipy.optimize.root`` (hybr) on a residual scaled to order one; raises
    ``ConfigurationError`` unless the residual falls below 1e-9."""
    sol = root(fun, x0, method="hybr", options={"xtol": 1e-13})
    if not np.all(np.isfinite(sol.x)) or np.max(np.abs(fun(sol.x))) > 1e-9:
        raise ConfigurationError(f"{what}: no operating point found ({sol.message})")
    return sol.x


def _check_load(params: ServoHydraulicCylinder, load: float, name: str) -> None:
    """Raise unless ``-F_stall,r < load < F_stall,e`` (N)."""
    lo, hi = -params.stall_force_retraction, params.stall_force_expansion
    if not (math.isfinite(load) and lo < load < hi):
        raise ConfigurationError(f"{name} = {float(load)!r} N cannot be held by the cylinder; "
                                 f"allowed range ({lo:.6g}, {hi:.6g}) N (stall forces)")


def equilibrium_state(params: ServoHydraulicCylinder, load_force: float | np.ndarray,
                      x_rel: float = 0.0) -> np.ndarray:
    r"""Cylinder state that holds ``load_force`` at rest (:math:`v = 0`).

    Solves for :math:`x_v, p_A, p_B` with :math:`\dot x_v = 0` (for each opening the two
    flow balances give the pressures; the opening is bracketed in [-1, 1]):

    .. math::

        Q_A(x_v, p_A, p_B) = 0, \quad Q_B(x_v, p_A, p_B) = 0, \quad
        p_A A_A - p_B A_B - F_{es}(x, 0) = F_L

    (:func:`~stewart_dyn.hydraulics.servo.valve_flows`; the friction vanishes at rest).
    The leakages make the solution unique; a small spool offset balances them (beyond the
    lands' overlap, inside which the pressure force does not depend on the spool). Hold the
    command at ``command_max * state[0]`` to stay there.

    Parameters
    ----------
    params : ServoHydraulicCylinder
    load_force : float or (n,) array
        Rod force to hold (N), positive pushing (e.g. the leg's share of the weight,
        :math:`\tilde G_P` of Eq. 22 at rest).
    x_rel : float
        Piston position from mid-stroke (m); only matters in an end stop.

    Returns
    -------
    ndarray, shape (4,) or (4, n)
        :math:`[x_v, 0, p_A, p_B]` per leg.

    Raises
    ------
    ConfigurationError
        If the load is outside the stall forces or needs more than full spool opening.
    """
    loads = np.atleast_1d(np.asarray(load_force, dtype=float))
    if params.valve_leakage == 0.0 and params.internal_leakage == 0.0:
        raise ConfigurationError(f"{params.source}: with valve_leakage = internal_leakage = 0 "
                                 "the pressures at rest are not unique; set either > 0")
    ps, pt = params.supply_pressure, params.tank_pressure
    q_scale = params.orifice_coefficient * math.sqrt(ps)

    def rest_pressures(xv: float) -> np.ndarray:
        """(p_A, p_B) with zero net flow into both chambers at spool ``xv`` and v = 0."""
        z = _solve(lambda z: np.array(valve_flows(params, xv, z[0] * ps, z[1] * ps)) / q_scale,
                   np.full(2, 0.5 * (ps + pt) / ps), f"pressures at rest for spool {xv}")
        return z * ps

    def pressure_force(xv: float) -> float:
        p_a, p_b = rest_pressures(xv)
        return p_a * params.piston_area - p_b * params.annulus_area

    f_min, f_max = pressure_force(-1.0), pressure_force(1.0)
    targets = loads + float(end_stop_force(params, x_rel, 0.0))
    for j, (load, target) in enumerate(zip(loads, targets)):
        _check_load(params, load, f"load_force[{j}]")
        if not f_min < target < f_max:
            raise ConfigurationError(
                f"load_force[{j}] = {load} N needs a pressure force of {target:.6g} N, beyond "
                f"full spool opening; allowed range ({f_min:.6g}, {f_max:.6g}) N")
    out = np.zeros((4, loads.size))
    xv_0 = brentq(lambda s: pressure_force(s) - float(np.median(targets)), -1.0, 1.0, xtol=1e-14, rtol=1e-14)
    out[[0, 2, 3]], solved = _newton_equilibria(params, targets, np.r_[xv_0, rest_pressures(xv_0)])
    for k in np.flatnonzero(~solved):
        # The pressure force grows monotonically with the spool opening: bracket and solve.
        xv = brentq(lambda s, target=targets[k]: pressure_force(s) - target, -1.0, 1.0, xtol=1e-14, rtol=1e-14)
        out[:, k] = (xv, 0.0, *rest_pressures(xv))
    return out[:, 0] if np.ndim(load_force) == 0 else out


def _newton_equilibria(params: ServoHydraulicCylinder, targets: np.ndarray,
                       start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""``([x_v; p_A; p_B] (3, n), converged (n,))``: Newton's method on the rest balances
    :math:`Q_A = Q_B = 0`, :math:`p_A A_A - p_B A_B = F` for all ``targets`` :math:`F` (N)
    at once, from the equilibrium ``start`` of one of them (forward-difference Jacobian);
    converged where the scaled residual falls below 1e-12 with the spool in [-1, 1] and
    the pressures in [p_t, p_s] (the others are left to the bracketed search)."""
    ps, n = params.supply_pressure, len(targets)
    q_scale, f_scale = params.orifice_coefficient * math.sqrt(ps), params.piston_area * ps

    def residual(z: np.ndarray) -> np.ndarray:
        q_a, q_b = valve_flows(params, z[0], z[1] * ps, z[2] * ps)
        force = z[1] * ps * params.piston_area - z[2] * ps * params.annulus_area
        return np.stack([q_a / q_scale, q_b / q_scale, (force - targets) / f_scale])

    z = np.repeat((np.asarray(start, dtype=float) / [1.0, ps, ps])[:, None], n, axis=1)
    r = residual(z)
    for _ in range(30):
        if np.max(np.abs(r)) < 1e-13:
            break
        jac = np.stack([(residual(z + 1e-7 * e[:, None]) - r) / 1e-7 for e in np.eye(3)], axis=-1)
        z = z - np.linalg.solve(np.moveaxis(jac, 1, 0), np.moveaxis(r, 1, 0)[..., None])[..., 0].T
        r = residual(z)
    inside = (np.abs(z[0]) <= 1.0) & (z[1:] * ps >= params.tank_pressure).all(0) & (z[1:] <= 1.0).all(0)
    return z * np.array([1.0, ps, ps])[:, None], inside & (np.max(np.abs(r), axis=0) < 1e-12)


class SteadyMotion(NamedTuple):
    """Steady motion at a fixed spool opening: velocity (m/s) and pressures (Pa)."""

    velocity: float
    p_a: float
    p_b: float


def steady_motion(params: ServoHydraulicCylinder, spool: float, load_force: float = 0.0,
                  x_rel: float = 0.0) -> SteadyMotion:
    r"""Velocity and chamber pressures of steady motion at spool opening ``spool``.

    Solves, for :math:`v, p_A, p_B`,

    .. math::

        Q_A - A_A v = 0, \quad Q_B + A_B v = 0, \quad
        p_A A_A - p_B A_B - F_f(v) - F_{es}(x, v) = F_L

    Parameters
    ----------
    spool : float
        Normalised spool position in [-1, 1] (the steady spool for command
        ``spool * command_max``); the lands open beyond the overlap ``valve_overlap``, full
        opening (the rated flow) at 1.
    load_force : float
        External force the rod pushes against (N), positive compressing the cylinder.
    x_rel : float
        Position from mid-stroke (m) at which the state is evaluated.

    Raises
    ------
    ConfigurationError
        If no steady motion with pressures inside [tank, supply] exists.
    """
    if not -1.0 <= spool <= 1.0:
        raise ConfigurationError(f"spool = {spool!r} is outside the allowed range [-1, 1]")
    _check_load(params, load_force, "load_force")
    ps, a_a, a_b = params.supply_pressure, params.piston_area, params.annulus_area
    v_scale = params.orifice_coefficient * math.sqrt(ps) / a_a
    f_scale = ps * a_a

    def residual(z: np.ndarray) -> np.ndarray:
        v, p_a, p_b = z[0] * v_scale, z[1] * ps, z[2] * ps
        q_a, q_b = valve_flows(params, spool, p_a, p_b)
        force = (p_a * a_a - p_b * a_b - friction_force(params, v)
                 - end_stop_force(params, x_rel, v) - load_force)
        return np.array([(q_a - a_a * v) / (a_a * v_scale), (q_b + a_b * v) / (a_a * v_scale),
                         force / f_scale])

    z = _solve(residual, np.array([0.5 * spool, 0.5, 0.5]),
               f"steady motion at spool {spool} against {load_force} N")
    motion = SteadyMotion(float(z[0] * v_scale), float(z[1] * ps), float(z[2] * ps))
    for name, p in (("p_a", motion.p_a), ("p_b", motion.p_b)):
        if not params.tank_pressure <= p <= ps:
            raise ConfigurationError(f"steady motion at spool {spool} against {load_force} N "
                                     f"needs {name} = {p:.4g} Pa outside [tank, supply]")
    return motion


def rk4_max_step(eigenvalues: np.ndarray) -> float:
    r"""Largest step :math:`h` for which the classical RK4 is stable on every eigenvalue.

    For each :math:`\lambda` with :math:`\mathrm{Re}\,\lambda \le 0` it finds the first
    :math:`h` along the ray where :math:`|R(h\lambda)| > 1`,
    :math:`R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24` (e.g. :math:`|h\lambda| = 2.785` on the
    negative real axis, :math:`2\sqrt 2` on the imaginary axis). Eigenvalues with positive
    real part (a physical instability, no step makes them decay) and zero are skipped.
    Returns ``inf`` if nothing limits the step.
    """
    def growth(z: np.ndarray) -> np.ndarray:
        return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)

    t = np.linspace(1e-3, 3.0, 3000)
    best = math.inf
    for lam in np.atleast_1d(np.asarray(eigenvalues, dtype=complex)):
        mag = abs(lam)
        if mag == 0.0 or lam.real > 0.0:
            continue
        direction = lam / mag
        outside = np.nonzero(growth(t * direction) > 1.0 + 1e-12)[0]
        if outside.size == 0:
            continue
        lo, hi = (t[outside[0] - 1] if outside[0] > 0 else 0.0), t[outside[0]]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if growth(mid * direction) <= 1.0 + 1e-12 else (lo, mid)
        best = min(best, lo / mag)
    return best


@dataclass(frozen=True)
class StiffnessHint:
    r"""Stiffness of the cylinder + load-mass system and the fixed RK4 step it allows.

    Attributes
    ----------
    max_abs_eigenvalue : float
        Largest :math:`|\lambda|` over the sampled operating points (1/s).
    rk4_max_step : float
        Largest stable RK4 step over those points (s), from :func:`rk4_max_step`.
    recommended_step : float
        ``PLANT_PERIOD / k`` with the smallest integer ``k`` such that the step is at most
        ``safety * rk4_max_step`` (s).
    limiting_point : str
        The operating point and eigenvalue that set ``rk4_max_step``.
    """

    max_abs_eigenvalue: float
    rk4_max_step: float
    recommended_step: float
    limiting_point: str


def _operating_points(params: ServoHydraulicCylinder) -> list[tuple[str, np.ndarray, float]]:
    """(description, rig state [xv, vv, pA, pB, x, v], load) at rest, in steady motion and
    in stall, across the stroke (2 % short of the stops, where the stop force has its kink)
    and pressed into both end stops."""
    half, ps, pt = 0.5 * params.stroke, params.supply_pressure, params.tank_pressure
    f_e, f_r = params.stall_force_expansion, params.stall_force_retraction
    points = []
    for x in np.linspace(-0.98 * half, 0.98 * half, 5):
        for load in (-0.5 * f_r, 0.0, 0.5 * f_e, 0.9 * f_e):
            s = equilibrium_state(params, load, x)
            points.append((f"holding {load:.0f} N at x = {x:+.3f} m", np.r_[s, x, 0.0], load))
        for spool in (-1.0, -0.2, 0.2, 1.0):
            m = steady_motion(params, spool, 0.0, x)
            points.append((f"moving at spool {spool:+.1f}, x = {x:+.3f} m",
                           np.array([spool, 0.0, m.p_a, m.p_b, x, m.velocity]), 0.0))
        points.append((f"stall at spool +1, x = {x:+.3f} m",
                       np.array([1.0, 0.0, ps, pt, x, 0.0]), f_e))
        points.append((f"stall at spool -1, x = {x:+.3f} m",
                       np.array([-1.0, 0.0, pt, ps, x, 0.0]), -f_r))
    k = params.end_stop_stiffness
    points.append(("pressed into the upper end stop at spool +1",
                   np.array([1.0, 0.0, ps, pt, half + f_e / k, 0.0]), 0.0))
    points.append(("pressed into the lower end stop at spool -1",
                   np.array([-1.0, 0.0, pt, ps, -half - f_r / k, 0.0]), 0.0))
    return points


def stiffness_hint(params: ServoHydraulicCylinder, mass: float = 100.0,
                   safety: float = 0.5) -> StiffnessHint:
    r"""Estimate the stiffness of the hydraulic subsystem and a stable fixed RK4 step.

    Linearises :func:`~stewart_dyn.hydraulics.servo.mass_load_derivatives` (cylinder +
    point mass ``mass``) at operating points across the stroke: holding static loads,
    steady motion at several openings, stall at full opening and pressed into the end
    stops. The fast modes are the hydraulic spring
    :math:`\omega_h^2 = \beta (A_A^2/V_A + A_B^2/V_B)/m`, the orifice-chamber pole
    :math:`\beta K_v/(V\sqrt{\Delta p_{lam}})` at stall, friction at rest
    :math:`(F_S/v_\epsilon)/m`, the end stop and the spool.

    Parameters
    ----------
    mass : float
        Mass moved by the piston (kg). In the platform use the smallest eigenvalue of the
        leg-space mass matrix :math:`M_T` (Eq. 24), which bounds the fastest coupled mode.
    safety : float
        Fraction of the linear stability limit the recommended step may use (the limit is
        a linearisation; large transients are stiffer).

    Notes
    -----
    At the defaults the limit comes from stall (spool fully open, :math:`v = 0`) at the
    smallest chamber volume, :math:`\lambda \approx -1.37\times10^4` 1/s: the laminar
    orifice relaxing a chamber pushed above its stall pressure. There the pressure
    equation is one-sided (below, the fade band slows the rate), so a larger step gives a
    spurious overshoot rather than a growing oscillation; the smooth modes (hydraulic
    spring, friction at rest, ~2.2e3 1/s with 100 kg) allow about 1.3 ms. Below about
    16 kg the friction mode at rest, :math:`(F_S/v_\epsilon + \sigma)/m`, is the faster one
    (0.25 ms at 20 kg), and it is smooth: the step must respect it.
    """
    if not (mass > 0 and math.isfinite(mass)) or not 0 < safety <= 1:
        raise ConfigurationError(f"stiffness_hint: mass = {mass!r} must be > 0 (kg) and "
                                 f"safety = {safety!r} in (0, 1]")
    s, u, load = ca.SX.sym("s", 6), ca.SX.sym("u"), ca.SX.sym("load")
    rhs = mass_load_derivatives(params, s, u, mass, load)
    jac = ca.Function("rig_jacobian", [s, u, load], [ca.jacobian(rhs, s)])
    max_abs, h_max, limiting = 0.0, math.inf, ""
    for name, state, f_load in _operating_points(params):
        eig = np.linalg.eigvals(np.array(jac(state, state[0] * params.command_max, f_load)))
        max_abs = max(max_abs, float(np.max(np.abs(eig))))
        h = rk4_max_step(eig)
        if h < h_max:
            worst = eig[np.argmax(np.abs(eig))]
            h_max, limiting = h, f"{name} (|lambda| max {abs(worst):.4g} 1/s, {worst:.4g})"
    substeps = math.ceil(PLANT_PERIOD / (safety * h_max))
    return StiffnessHint(max_abs, float(h_max), PLANT_PERIOD / substeps, limiting)

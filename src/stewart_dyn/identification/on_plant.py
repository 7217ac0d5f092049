r"""Signal-compression identification on the project's simulated platforms.

Each experiment closes a digital P loop (100 Hz, zero-order hold) on every leg,

.. math:: U_{A,j} = K_p\,(r_j - y_j) + U_{ff,j},

with a constant feed-forward :math:`U_{ff}` that holds the platform's weight at the start
(so the operating point is the reference, not a droop). The whole platform heaves slowly
in the direction under test (every leg follows the ramp, so that every cylinder moves
one way only and none sits at the zero-velocity switch between its two spool
constants); the leg under test also carries the TSP (:class:`~.signal.ExperimentDesign`)
and its measured length is the response. All legs start ``start_offset`` from
mid-stroke, on the side the ramp leaves from, so that the ramp stays in the stroke. The
identified :math:`M_{TL}, C_{TL}` include what the other legs (closed by their own P
loops) and the configuration change along the ramp add to the leg's apparent inertia and
damping.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from ..control.leg_pd import leg_pd_controller, pd_params
from ..core.exceptions import SimulationError
from ..core.options import Direction
from ..model.nominal import DIRECTIONS
from ..model.trajectory import LegReference
from ..sim.plant_config import PlantConfig
from ..sim.simulate import ClosedLoop
from .campaign import RespondFactory


def hold_command(platform, config: PlantConfig, lengths: np.ndarray) -> np.ndarray:
    """Valve commands (V) that hold the platform at rest with leg lengths ``lengths``."""
    q = platform.forward_kinematics(lengths)
    zero = np.zeros(6)
    return config.cylinders.hold_command(platform.inverse_dynamics(q, zero, zero))


def spool_constants(config: PlantConfig) -> np.ndarray:
    r"""``(6, 2)`` :math:`K_{SV}` (N/V) used to turn the loop gain into N/m, in Table 1's
    convention (one :math:`C_A`, the direction in :math:`K_{SV}`): the plant's Eq. 23
    cylinder (:attr:`~stewart_dyn.sim.plant_config.PlantConfig.equivalent_cylinder`) gives
    :math:`K_{SV}` expanding and :math:`r K_{SV}` retracting, :math:`r` its velocity-gain
    ratio (1 for Eq. 26; 0.81 for the valve: 90.9 and 73.8 N/V). Dividing the retraction
    row :math:`rM\ddot l + C\dot l = rK_{SV}U` by :math:`r` gives the flow-switched
    cylinder's :math:`M\ddot l + (C/r)\dot l = K_{SV}U` with :math:`M_{TL}` scaled alike: one
    model, two labellings; the controller uses the ratios :math:`M_{TL}/K_{SV}`,
    :math:`C_{TL}/K_{SV}`, the same in both."""
    cyl = config.equivalent_cylinder
    return np.tile([cyl.k_sv, cyl.k_sv * cyl.retraction_velocity_ratio], (6, 1))


def plant_respond_factory(platform, config: PlantConfig, kp: float, *, ramp_speed: float = 0.015,
                          hold_gain: float | None = None, hold_damping: float = 0.0,
                          start_offset: float = 0.13, seed: int = 0,
                          verbose: bool = False) -> RespondFactory:
    """``factory(j, direction) -> respond(u) -> y`` on the plant ``config`` (see module doc).

    ``u`` is the reference of leg ``j`` relative to its start (m) at the controller's rate;
    ``y`` the sensor reading of leg ``j`` (m) the controller acted on at the same instants
    (:func:`controller_reading`: delayed by the loop delay's stale-reading samples; with the
    delay on the command side the controller acts on the current reading). ``ramp_speed`` (m/s)
    must be the one the experiment design uses (the other legs follow that ramp).
    ``hold_gain`` (V/m, default ``kp``) and ``hold_damping`` (V s/m) close the loops of
    the other legs: stiffer holding legs make the leg under test see the decoupled
    inertia of Eq. 25 (the analytic :math:`M_{TL}` is the diagonal of :math:`M_T` with the
    other legs locked).
    """
    loop = ClosedLoop(platform, config, leg_pd_controller(kp, 0.0), block=1, verbose=verbose)
    hold_gain = kp if hold_gain is None else hold_gain
    mid = platform.mid_stroke_lengths

    def factory(j: int, direction: Direction):
        sign = 1.0 if direction == DIRECTIONS[0] else -1.0
        start = mid - sign * start_offset
        gains, damping = np.full(6, hold_gain), np.full(6, hold_damping)
        gains[j], damping[j] = kp, 0.0
        params = pd_params(gains, damping, config.cylinder.command_max,
                           hold_command(platform, config, start))

        def respond(u: np.ndarray) -> np.ndarray:
            n = len(u)
            t = np.arange(n) * config.control_dt
            pos = start + sign * ramp_speed * t[:, None] * np.ones(6)
            pos[:, j] = start[j] + u - u[0]
            zeros = np.zeros((n, 6))
            ref = LegReference(t, pos, zeros, zeros)
            res = loop.run(ref, params=params, q0=platform.forward_kinematics(start), seed=seed + 7 * j)
            if res.status[0] != 0:
                raise SimulationError(f"identification of leg{j + 1} ({direction}) stopped at "
                                      f"t = {res.t_stop[0]:.2f} s: {res.status_text()[0]}")
            return controller_reading(res.y[0, :, j], config.delay.reading_samples) - start[j] + u[0]

        return respond

    return factory


def controller_reading(y: np.ndarray, delay_samples: int) -> np.ndarray:
    """The readings the controller acted on: ``y`` (m, per sample) delayed by
    ``delay_samples`` (the first reading repeated), as a rig's controller would log them;
    the sampled-loop fit models this delay (:class:`~.fit.FitOptions` ``delay``)."""
    if delay_samples == 0:
        return y
    return np.concatenate([np.repeat(y[:1], delay_samples), y[:-delay_samples]])


def gravity_stiffness(platform, lengths: np.ndarray | None = None, step: float = 1e-5) -> np.ndarray:
    r""":math:`\partial\tilde G_P/\partial l` (N/m, 6x6) at rest: the first-order gravity
    term of F (Eq. 25) that a position experiment sees as a (negative) spring."""
    l0 = platform.mid_stroke_lengths if lengths is None else np.asarray(lengths, dtype=float)
    zero = np.zeros(6)

    def g(l):
        return platform.leg_space_dynamics(platform.forward_kinematics(l), zero)[2]

    return np.column_stack([(g(l0 + step * e) - g(l0 - step * e)) / (2 * step) for e in np.eye(6)])


def coupled_loop_prediction(platform, config: PlantConfig, kp: float, leg: int, direction: Direction, *,
                            hold_gain: float, hold_damping: float = 0.0,
                            band_hz: tuple[float, float] = (0.39, 10.0)) -> tuple[float, float, float]:
    r"""``(omega_n, zeta, g)`` that the experiment of :func:`plant_respond_factory` should find
    (rad/s, -, static gain -).

    The platform linearized at home, every leg in its (continuous-time) loop:

    .. math::

        (M_T s^2 + (C_A + K_d) s + K_p + \partial\tilde G_P/\partial l)\,\delta l = K_p e_j r_j

    with :math:`M_T = \tilde M_P + M_A` (Eq. 24) and :math:`K_p, K_d` diagonal in N/m,
    N s/m (leg ``leg`` at ``kp`` times its direction's :math:`K_{SV}`, the others at the
    holding gains), and the least-squares 2nd-order fit of :math:`\delta l_j / r_j` over
    ``band_hz``. With locked holding legs and no gravity this is :math:`M_{TL}, C_{TL}` of
    Eq. 25 exactly; the holding legs' compliance and the gravity stiffness shift it.
    """

    cyl = config.cylinder
    expanding = direction == DIRECTIONS[0]
    k_sv = cyl.k_sv_expansion if expanding else cyl.k_sv_retraction
    c_a = cyl.c_a_expansion if expanding else cyl.c_a_retraction
    zero = np.zeros(6)
    Mt = platform.leg_space_dynamics(platform.home_pose, zero)[0] + cyl.m_a * np.eye(6)
    stiff = np.full(6, hold_gain * k_sv)
    damp = np.full(6, c_a + hold_damping * k_sv)
    stiff[leg], damp[leg] = kp * k_sv, c_a
    Kg = gravity_stiffness(platform)
    w = 2 * np.pi * np.linspace(band_hz[0], band_hz[1], 200)
    H = np.array([np.linalg.solve(-wi**2 * Mt + 1j * wi * np.diag(damp) + np.diag(stiff) + Kg,
                                  np.eye(6)[leg] * stiff[leg])[leg] for wi in w])

    def residual(theta):
        wn, z, g = theta
        r = g * wn**2 / (wn**2 - w**2 + 2j * z * wn * w) - H
        return np.concatenate([r.real, r.imag])

    wn0 = np.sqrt(stiff[leg] / Mt[leg, leg])
    wn, z, g = least_squares(residual, [wn0, damp[leg] / (2 * wn0 * Mt[leg, leg]), 1.0]).x
    return float(wn), float(z), float(g)

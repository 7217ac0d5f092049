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

from ..control.leg_pd import leg_pd_controller, pd_params
from ..exceptions import SimulationError
from ..nominal import DIRECTIONS
from ..plant import PlantConfig
from ..simulate import ClosedLoop
from ..trajectory import LegReference
from .campaign import RespondFactory


def hold_command(platform, config: PlantConfig, lengths: np.ndarray) -> np.ndarray:
    """Valve commands (V) that hold the platform at rest with leg lengths ``lengths``."""
    q = platform.forward_kinematics(lengths)
    zero = np.zeros(6)
    if config.kind == "simulation":
        # at rest the direction latches start on expansion (Eq. 23, simulate.initial_states)
        return platform.inverse_dynamics(q, zero, zero) / config.cylinder.k_sv_expansion
    from ..hydraulics import equilibrium_state
    hold = platform.inverse_dynamics(q, zero, zero)
    return config.hydraulics.command_max * equilibrium_state(config.hydraulics, hold)[0]


def spool_constants(config: PlantConfig) -> np.ndarray:
    """``(6, 2)`` :math:`K_{SV}` (N/V) used to turn the loop gain into N/m (Eq. 23's)."""
    cyl = config.cylinder
    return np.tile([cyl.k_sv_expansion, cyl.k_sv_retraction], (6, 1))


def plant_respond_factory(platform, config: PlantConfig, kp: float, *, ramp_speed: float = 0.015,
                          hold_gain: float | None = None, hold_damping: float = 0.0,
                          start_offset: float = 0.13, seed: int = 0,
                          verbose: bool = False) -> RespondFactory:
    """``factory(j, direction) -> respond(u) -> y`` on the plant ``config`` (see module doc).

    ``u`` is the reference of leg ``j`` relative to its start (m) at the controller's rate;
    ``y`` the sensor reading of leg ``j`` (m) at the same instants. ``ramp_speed`` (m/s)
    must be the one the experiment design uses (the other legs follow that ramp).
    ``hold_gain`` (V/m, default ``kp``) and ``hold_damping`` (V s/m) close the loops of
    the other legs: stiffer holding legs make the leg under test see the decoupled
    inertia of Eq. 25 (the analytic :math:`M_{TL}` is the diagonal of :math:`M_T` with the
    other legs locked).
    """
    loop = ClosedLoop(platform, config, leg_pd_controller(kp, 0.0), block=1, verbose=verbose)
    hold_gain = kp if hold_gain is None else hold_gain
    mid = platform.mid_stroke_lengths

    def factory(j: int, direction: str):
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
            return res.y[0, :, j] - start[j] + u[0]

        return respond

    return factory

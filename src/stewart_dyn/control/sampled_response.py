r"""Frequency response of the sampled, saturating implementation, measured in time domain.

A known sinusoidal perturbation :math:`\Psi(t) = A\sin\omega t` (m/s^2) is injected into
a cylinder that equals its nominal model (Eq. 26 with negligible damping, so that the
decoupled plant is exactly Eq. 6, :math:`\ddot x_1 = \alpha_3\bar u + \Psi`), the observer
or controller runs at its sample rate with zero-order hold, and after the transients the
sampled outputs are fitted by :math:`a\cos\omega t_k + b\sin\omega t_k + c_0` (least
squares over whole periods). The ratio of output to input phasors is the measured
frequency response, to be compared with :func:`stewart_dyn.control.frequency.frequency_responses`
(same keys). The outputs are taken at the sample instants: :math:`\tilde x_1 = \hat x_1 - x_1`,
:math:`\tilde x_2 = \hat x_2 - x_2`, :math:`\hat\Psi`, the true :math:`s = \dot e + c e` and
:math:`\hat s`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..core.exceptions import ConfigurationError
from ..model.nominal import NominalModel
from ..core.options import LoopName
from .base import N_REFERENCE
from .controllers import build_controller
from .gains import Gains
from .single_cylinder import CylinderPlant, simulate

#: Measured responses per controller: TF key -> signal name.
RESPONSES: dict[str, dict[str, str]] = {
    "so": {"so_x1_error": "x1_tilde", "so_x2_error": "x2_tilde"},
    "spo": {"spo_x1_error": "x1_tilde", "spo_x2_error": "x2_tilde", "spo_psi_hat": "psi_hat"},
    "smc": {"smc_s": "s"},
    "smcspo": {"smcspo_s": "s", "smcspo_s_hat": "s_hat", "spo_x1_error": "x1_tilde",
               "spo_x2_error": "x2_tilde", "spo_psi_hat": "psi_hat"},
}
_INERTIAL_DAMPING = 1e-9  # N s/m: "negligible" damping of the verification plant


@dataclass(frozen=True)
class SampledResponse:
    """Result of :func:`sampled_response`."""

    gains: dict[str, complex]     #: TF key -> measured complex gain
    x1_tilde_peak: float          #: max |x~1| / eps_o over the run (< 1: inside the layer)
    s_hat_peak: float             #: max |s^| / eps_s over the run (0 if the law has none)
    u_peak: float                 #: max |U_A| / u_max over the run


def _phasor(t: np.ndarray, v: np.ndarray, omega: float) -> complex:
    """Complex amplitude :math:`X` of :math:`\\mathrm{Im}(X e^{j\\omega t})` fitted to ``v``."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    (a_sin, a_cos, _), *_ = np.linalg.lstsq(basis, v, rcond=None)
    return complex(a_sin, a_cos)


def sampled_response(gains: Gains, name: LoopName, omega: float, amplitude: float,
                     n_periods: int = 3, settle: float | None = None,
                     substeps: int = 10, keep_damping: bool = False) -> SampledResponse:
    r"""Measure the responses of controller ``name`` to :math:`\Psi = A\sin\omega t`.

    Parameters
    ----------
    gains : Gains
        Design; its nominal masses and expansion valve gain are kept (for both directions:
        the switch of Eq. 23's direction is a nonlinearity the transfer functions do not
        describe, and a verification of them must not contain it), its damping replaced by a
        negligible value (the plant is the nominal model, see the module docstring)
        unless ``keep_damping``: then plant and controller keep :math:`C_{TL}` and the
        responses are those of :func:`~stewart_dyn.control.frequency.transfer_functions`
        with ``damping`` :math:`= C_{TL}/M_{TL}`.
    name : str
        ``"so"``, ``"spo"``, ``"smc"`` or ``"smcspo"``.
    omega : float
        Perturbation frequency (rad/s).
    amplitude : float
        Perturbation amplitude :math:`A` (m/s^2); choose it so that the run stays inside
        the boundary layers (check the ``*_peak`` fields).
    n_periods : int
        Whole periods used for the fit.
    settle : float, optional
        Time discarded before the fit (s); default :math:`30/\lambda` of the design.
    """
    nom = gains.nominal
    m_eq, b_eq = float(nom.m_tl[0, 0]), float(nom.c_tl[0, 0])
    if not (np.allclose(nom.m_tl, m_eq) and np.allclose(nom.k_sv, nom.k_sv[:1])
            and (np.allclose(nom.c_tl, b_eq) or not keep_damping)):
        raise ConfigurationError("sampled_response needs one M_TL (and, with keep_damping, one "
                                 "C_TL) for all legs and directions and the same K_SV columns "
                                 "on every leg")
    if not keep_damping:
        b_eq = _INERTIAL_DAMPING
    k_sv = nom.k_sv[0, 0]
    nom = NominalModel(nom.m_tl, np.full_like(nom.c_tl, b_eq), np.full_like(nom.k_sv, k_sv),
                       source="verification: one spool constant" + ("" if keep_damping else
                                                                   ", nominal without damping"))
    g = gains.with_changes(nominal=nom)
    controller = build_controller(name, g)
    plant = CylinderPlant(m_eq=m_eq, b_eq=b_eq, k_sv_expansion=k_sv,
                          k_sv_retraction=k_sv, gravity_force=0.0, coulomb_force=0.0,
                          disturbance_amplitude=m_eq * amplitude, disturbance_frequency=omega,
                          sensor_resolution=0.0)
    settle = 30.0 / gains.bandwidth if settle is None else settle
    t_end = settle + n_periods * 2 * np.pi / omega
    # observer-only runs have no feedback: start on the drift-free sinusoidal solution, with
    # the velocity estimate on the true velocity and the perturbation estimate at 0 = Psi(0)
    x0, xc0 = np.zeros((2, 6)), None
    if name in ("so", "spo"):
        x0[1] = -amplitude / omega
        xc0 = controller.initial_state(x0[0])
        xc0[6:12] = x0[1]
        if name == "spo":
            xc0[12:18] = g.alpha3 * x0[1]  # Eq. 9: psi_hat = alpha3 (-x3 + alpha3 x2) = 0
    res = simulate(controller, plant, lambda t: np.zeros(N_REFERENCE), t_end, substeps=substeps, x0=x0,
                   xc0=xc0)
    signals = {"x1_tilde": res.diag.get("x1_tilde"), "psi_hat": res.diag.get("psi_hat"),
               "s_hat": res.diag.get("s_hat"), "x2_tilde": res.diag["x2_hat"] - res.ld,
               "s": res.ld + g.c * res.l}
    n_fit = int(round(n_periods * 2 * np.pi / omega / controller.dt))
    sel = slice(len(res.t) - n_fit, None)
    psi_phasor = complex(amplitude, 0.0)
    measured = {key: _phasor(res.t[sel], signals[sig][sel, 0], omega) / psi_phasor
                for key, sig in RESPONSES[name].items()}
    x1t = res.diag.get("x1_tilde")
    s_hat = res.diag.get("s_hat")
    return SampledResponse(
        gains=measured,
        x1_tilde_peak=float(np.abs(x1t).max() / g.eps_o) if x1t is not None else 0.0,
        s_hat_peak=float(np.abs(s_hat).max() / g.eps_s) if s_hat is not None else 0.0,
        u_peak=float(np.abs(res.u).max() / g.u_max))


def loop_matrix(gains: Gains, name: LoopName) -> np.ndarray:
    r"""Linearized one-sample map of the sampled loop (at rest, inside the boundary layers).

    For ``"smc"`` / ``"smcspo"``: state :math:`z = (x_1, x_2, x_c)` of the nominal plant
    (Eq. 26 with the design's nominal model, leg 1, exact zero-order hold over
    :math:`\Delta t`) in closed loop with the controller; for ``"so"`` / ``"spo"`` the
    observer's error map :math:`\partial\hat x_{k+1}/\partial\hat x_k`. The loop is stable
    iff the spectral radius of this matrix is < 1.
    The direction estimate (the last
    :attr:`~.base.DiscreteController.n_direction_states` controller states, piecewise
    constant :math:`\hat\sigma` last) is held at expansion.
    """
    controller = build_controller(name, gains)
    p = controller.params
    n_cont = controller.nx - controller.n_direction_states
    xc = ca.SX.sym("xc", n_cont)
    xc_full = ca.vertcat(xc, ca.DM.ones(controller.n_direction_states))
    if name in ("so", "spo"):
        x_next = controller.step(xc_full, ca.DM.zeros(6), ca.DM.zeros(N_REFERENCE), p)[0][:n_cont]
        return np.array(ca.Function("j", [xc], [ca.jacobian(x_next, xc)])(np.zeros(n_cont)))
    m, c, k = (float(getattr(gains.nominal, t)[0, 0]) for t in ("m_tl", "c_tl", "k_sv"))
    ac = np.array([[0.0, 1.0, 0.0], [0.0, -c / m, k / m], [0.0, 0.0, 0.0]])
    phi = expm(ac * controller.dt)  # augmented with the held command: exact ZOH
    x = ca.SX.sym("x", 2, 6)
    x_next, u, _ = controller.step(xc_full, x[0, :].T, ca.DM.zeros(N_REFERENCE), p)
    x_next = x_next[:n_cont]
    plant_next = [phi[i, 0] * x[0, :].T + phi[i, 1] * x[1, :].T + phi[i, 2] * u for i in (0, 1)]
    z = ca.vertcat(ca.vec(x.T), xc)
    z_next = ca.vertcat(*plant_next, x_next)
    jac = ca.Function("j", [z], [ca.jacobian(z_next, z)])
    return np.array(jac(np.zeros(z.numel())))


def spectral_radius(gains: Gains, name: LoopName) -> float:
    """Largest eigenvalue magnitude of :func:`loop_matrix`."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(gains, name)))))

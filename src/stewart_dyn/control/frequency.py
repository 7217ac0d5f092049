r"""Boundary-layer (linear) transfer functions of SO, SPO, SMC and SMCSPO (Figs. 3-4).

Inside the boundary layers (:math:`\mathrm{sat}(v) = v`) every observer and controller is
linear. With :math:`L_1 = k_1/\varepsilon_o + \alpha_1`, :math:`L_2 = k_2/\varepsilon_o +
\alpha_2`, :math:`K_s = K/\varepsilon_s` and the perturbation :math:`\Psi` of Eq. 6 as input:

* SPO estimation error, states :math:`(\tilde x_1, \tilde x_2, \hat\Psi)` (Eqs. 8-9):
  :math:`\dot{\tilde x}_1 = \tilde x_2 - L_1\tilde x_1`,
  :math:`\dot{\tilde x}_2 = -L_2\tilde x_1 + \hat\Psi - \Psi`,
  :math:`\dot{\hat\Psi} = -\alpha_3^2 L_2\tilde x_1`.
  With Eq. 18: :math:`\tilde x_1/\Psi = -p/(p+\lambda_d)^3`,
  :math:`\tilde x_2/\Psi = -p(p+3\lambda_d)/(p+\lambda_d)^3`,
  :math:`\hat\Psi/\Psi = \lambda_d^3/(p+\lambda_d)^3`.
* SO: the same without :math:`\hat\Psi`: :math:`\tilde x_1/\Psi = -1/(p^2 + L_1 p + L_2)`,
  :math:`\tilde x_2/\Psi = -(p+L_1)/(p^2 + L_1 p + L_2)` (same :math:`k_1, k_2` as the SPO).
* SMC (Eq. 27, exact velocity): :math:`s/\Psi = 1/(p + K_s)`.
* SMCSPO: the plant :math:`\ddot x_1 = \alpha_3\bar u + \Psi`, the SPO and the law of
  Eq. 15 (:mod:`stewart_dyn.control.controllers`); with Eq. 18 and :math:`\beta = 1`,
  :math:`s/\Psi = p(p^2 + 5\lambda_d p + 10\lambda_d^2)/(p+\lambda_d)^4`.

The models are built as state-space systems from the equations (not from the closed
forms, which the tests use as the check) and converted with python-control.
"""

from __future__ import annotations

import math

import control
import numpy as np
from scipy.optimize import brentq

from ..core.exceptions import ConfigurationError
from .design import observer_ratios


def _ratios(lambda_d: float, damping: float = 0.0, compensated: bool = False) -> dict[str, float]:
    r"""Boundary-layer gains for a given :math:`\lambda_d` (rad/s): Eq. 18, or the
    damping-compensated observer of :func:`stewart_dyn.control.design.observer_ratios`."""
    if not lambda_d > 0.0:
        raise ConfigurationError(f"lambda_d must be > 0 rad/s, got {lambda_d}")
    l1, l2, a3 = observer_ratios(lambda_d, damping if compensated else 0.0)
    return {"L1": l1, "L2": l2, "a3": a3, "c": lambda_d, "Ks": lambda_d}


def observer_error_ss(L1: float, L2: float, a3: float, perturbation: bool,
                      damping: float = 0.0) -> control.StateSpace:
    r"""Estimation-error system of the SPO (``perturbation=True``) or SO, input :math:`\Psi`
    (the external perturbation), outputs :math:`[\tilde x_1, \tilde x_2, \hat\Psi,
    \tilde\Psi]` (SO: first two; :math:`\tilde\Psi = \hat\Psi - \Psi`).

    ``damping`` :math:`d = C_{TL}/M_{TL}` (1/s) adds the term :math:`-d\tilde x_2` that the
    decoupling at :math:`\hat x_2` (Eqs. 4-5) puts into :math:`\dot{\tilde x}_2`.
    """
    if perturbation:
        A = [[-L1, 1.0, 0.0], [-L2, -damping, 1.0], [-a3 ** 2 * L2, 0.0, 0.0]]
        B = [[0.0], [-1.0], [0.0]]
        C = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, 1.0]]
        D = [[0.0], [0.0], [0.0], [-1.0]]
    else:
        A, B = [[-L1, 1.0], [-L2, -damping]], [[0.0], [-1.0]]
        C, D = [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]]
    return control.ss(A, B, C, D)


def smc_ss(c: float, Ks: float) -> control.StateSpace:
    r"""SMC loop in the boundary layer: plant :math:`\ddot x_1 = \alpha_3\bar u + \Psi`,
    :math:`\alpha_3\bar u = -K_s s - c\,\dot x_1` (zero reference), output :math:`s`."""
    A = [[0.0, 1.0], [-Ks * c, -Ks - c]]
    return control.ss(A, [[0.0], [1.0]], [[c, 1.0]], [[0.0]])


def smcspo_ss(L1: float, L2: float, a3: float, c: float, Ks: float, beta: float,
              damping: float = 0.0) -> control.StateSpace:
    r"""SMCSPO loop in the boundary layers, states :math:`(x_1, x_2, \hat x_1, \hat x_2,
    \hat x_3)`, input :math:`\Psi`, outputs :math:`[s, \hat s, \tilde x_1, \tilde x_2, \hat\Psi]`.

    Law (Eq. 15 inside the layers, zero reference): :math:`\hat s = \hat x_2 - L_1\tilde x_1
    + c\hat x_1`, :math:`\alpha_3\bar u = -K_s\hat s - c(\hat x_2 - L_1\tilde x_1) + (L_2 -
    L_1^2)\tilde x_1 - \beta\hat\Psi`; with ``damping`` :math:`d` the plant sees
    :math:`\ddot x_1 = \alpha_3\bar u + d(\hat x_2 - x_2) + \Psi` (Eqs. 4-5 at :math:`\hat x_2`).
    """
    # rows over z = (x1, x2, x1h, x2h, x3h)
    xt1 = np.array([-1.0, 0, 1.0, 0, 0])
    x2h = np.array([0, 0, 0, 1.0, 0])
    psih = np.array([0, 0, 0, a3 ** 2, -a3])
    s_hat = x2h - L1 * xt1 + c * np.array([0, 0, 1.0, 0, 0])
    acc = -Ks * s_hat - c * (x2h - L1 * xt1) + (L2 - L1 ** 2) * xt1 - beta * psih
    A = np.vstack([
        [0, 1.0, 0, 0, 0],
        acc + damping * (x2h - np.array([0, 1.0, 0, 0, 0])),
        x2h - L1 * xt1,
        acc - L2 * xt1 + psih,
        a3 ** 2 * (-np.array([0, 0, 0, 0, 1.0]) + a3 * x2h) + a3 * acc,
    ])
    B = np.array([[0.0], [1.0], [0.0], [0.0], [0.0]])
    C = np.vstack([[c, 1.0, 0, 0, 0], s_hat, xt1, x2h - np.array([0, 1.0, 0, 0, 0]), psih])
    return control.ss(A, B, C, np.zeros((5, 1)))


def _tf(sys: control.StateSpace, output: int) -> control.TransferFunction:
    """SISO transfer function of one output: round-off coefficients (below 1e-9 of the
    largest) zeroed, then cancelled pole-zero pairs removed where python-control finds them."""
    tf = control.ss2tf(sys[output, 0])
    num, den = (np.array(v[0][0], dtype=float) for v in (tf.num, tf.den))
    num[np.abs(num) < 1e-9 * np.abs(num).max()] = 0.0
    return control.minreal(control.tf(np.trim_zeros(num, "f"), den), tol=1e-7, verbose=False)


def transfer_functions(lambda_d: float, beta: float = 1.0, damping: float = 0.0,
                       compensated: bool = False) -> dict[str, control.TransferFunction]:
    r"""The boundary-layer transfer functions of the Eq. 18 design at :math:`\lambda_d`.

    Keys: ``spo_x1_error`` (:math:`\tilde x_1/\Psi`, s^2), ``spo_x2_error``
    (:math:`\tilde x_2/\Psi`, s), ``spo_psi_hat`` (:math:`\hat\Psi/\Psi`), ``spo_psi_error``
    (:math:`\tilde\Psi/\Psi`), ``so_x1_error``, ``so_x2_error``, ``smc_s`` (:math:`s/\Psi`, s),
    ``smcspo_s`` (with compensation gain ``beta``), ``smcspo_s_hat`` (:math:`\hat s/\Psi`) and
    ``smcspo_s_beta0`` (:math:`s/\Psi` with :math:`\beta = 0`).

    ``damping`` is the nominal :math:`d = C_{TL}/M_{TL}` (1/s) seen through the decoupling
    (0: the paper's decoupled plant, Figs. 3-4); ``compensated`` uses the observer gains
    that keep the poles at :math:`-\lambda_d` for that :math:`d`.
    """
    g = _ratios(lambda_d, damping, compensated)
    obs = (g["L1"], g["L2"], g["a3"])
    spo = observer_error_ss(*obs, True, damping)
    so = observer_error_ss(*obs, False, damping)
    loop = smcspo_ss(*obs, g["c"], g["Ks"], beta, damping)
    loop0 = smcspo_ss(*obs, g["c"], g["Ks"], 0.0, damping)
    return {
        "spo_x1_error": _tf(spo, 0), "spo_x2_error": _tf(spo, 1),
        "spo_psi_hat": _tf(spo, 2), "spo_psi_error": _tf(spo, 3),
        "so_x1_error": _tf(so, 0), "so_x2_error": _tf(so, 1),
        "smc_s": _tf(smc_ss(g["c"], g["Ks"]), 0),
        "smcspo_s": _tf(loop, 0), "smcspo_s_hat": _tf(loop, 1),
        "smcspo_s_beta0": _tf(loop0, 0),
    }


def frequency_responses(lambda_d: float, omega: np.ndarray, beta: float = 1.0,
                        damping: float = 0.0, compensated: bool = False) -> dict[str, np.ndarray]:
    r"""Complex frequency responses :math:`G(j\omega)` of :func:`transfer_functions`.

    Parameters
    ----------
    lambda_d : float
        Design pole magnitude (rad/s).
    omega : array_like
        Angular frequencies (rad/s).
    beta, damping, compensated
        As in :func:`transfer_functions`.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    return {k: np.asarray(tf(1j * w), dtype=complex).reshape(w.shape)
            for k, tf in transfer_functions(lambda_d, beta, damping, compensated).items()}


def _db(x: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(x))


#: Crossovers reported by :func:`crossover_frequencies`: name -> (response a, response b).
CROSSOVER_PAIRS: dict[str, tuple[str, str]] = {
    "spo_vs_so_x1": ("spo_x1_error", "so_x1_error"),
    "spo_vs_so_x2": ("spo_x2_error", "so_x2_error"),
    "smcspo_vs_smc_s": ("smcspo_s", "smc_s"),
}


def crossover_frequencies(lambda_d: float, beta: float = 1.0, w_min: float = 1e-3,
                          w_max: float = 1e2) -> dict[str, float]:
    r"""Frequencies (rad/s) where the magnitudes of each pair in :data:`CROSSOVER_PAIRS`
    cross, searched on :math:`\omega/\lambda_d \in [w_{min}, w_{max}]` (first crossing,
    refined by Brent's method; ``nan`` if none). Also ``smcspo_vs_smc_max_gap_db``, the
    largest excess (dB) of :math:`|s/\Psi|_{SMCSPO}` over SMC, and ``..._at`` (rad/s).
    """
    tfs = transfer_functions(lambda_d, beta)
    grid = lambda_d * np.logspace(np.log10(w_min), np.log10(w_max), 4000)
    out: dict[str, float] = {}
    for name, (a, b) in CROSSOVER_PAIRS.items():
        def gap(w: float, a: str = a, b: str = b) -> float:
            return float(_db(tfs[a](1j * w)) - _db(tfs[b](1j * w)))

        vals = _db(tfs[a](1j * grid)) - _db(tfs[b](1j * grid))
        idx = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
        out[name] = brentq(gap, grid[idx[0]], grid[idx[0] + 1], xtol=1e-12) if idx.size else math.nan
    excess = _db(tfs["smcspo_s"](1j * grid)) - _db(tfs["smc_s"](1j * grid))
    out["smcspo_vs_smc_max_gap_db"] = float(excess.max())
    out["smcspo_vs_smc_max_gap_at"] = float(grid[int(excess.argmax())])
    return out

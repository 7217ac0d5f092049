r"""Gain design of the SMCSPO (Eq. 18), robustness and sampling rules, boundary layers by rule.

The designed gains are a :class:`~stewart_dyn.control.gains.Gains` (its checks and TOML storage in
:mod:`stewart_dyn.control.gains`; ``Gains``, ``RobustnessWarning`` and ``MAX_LAMBDA_DT`` are also
importable from here).

Pole placement (Eq. 18, corrected form, see ``docs/smcspo_derivation.md``). Inside the
boundary layers the observer error obeys
:math:`p^3 + L_1 p^2 + L_2 p + \alpha_3^2 L_2` with the linear gains
:math:`L_1 = k_1/\varepsilon_o + \alpha_1`, :math:`L_2 = k_2/\varepsilon_o + \alpha_2`, and
the estimated sliding variable :math:`p + K/\varepsilon_s`; with the sliding surface
:math:`p + c` every pole sits at :math:`-\lambda_d` when

.. math::

    L_1 = 3\lambda_d,\quad L_2 = 3\lambda_d^2,\quad
    \alpha_3 = \sqrt{\lambda_d/3},\quad c = \frac{K}{\varepsilon_s} = \lambda_d .

Two designs (:data:`DESIGN_MODES`):

* ``"paper"``: Table 2, :math:`\alpha_1 = \alpha_2 = 0` (all of :math:`L_1, L_2` in the
  switching gains, :math:`k_1/\varepsilon_o = 60`, :math:`k_2/k_1 = 20`,
  :math:`\alpha_3 = 2.58` at :math:`\lambda_d = 20`) and the damping coupling of the
  decoupling (Eqs. 4-5) ignored.
* ``"compensated"`` (the project's default): the observer poles placed with the nominal
  damping :math:`d = C_{TL}/M_{TL}` (:func:`observer_ratios`), and the linear gains split
  between the switching and the linear terms, :math:`\alpha_i = \rho L_i`,
  :math:`k_i/\varepsilon_o = (1 - \rho)L_i` with :data:`LINEAR_SHARE` :math:`\rho = 1/2`.
  The split leaves the boundary-layer (linear) design unchanged; outside the layer the
  linear terms keep a correction proportional to the error, which the saturated switching
  terms alone cannot provide (the paper calls :math:`\alpha_1, \alpha_2` positive).

Robustness (Section 3.1). In sliding mode :math:`|\tilde x_2| \le k_1`, and the estimated
sliding dynamics carry the term :math:`(k_1/\varepsilon_o)\tilde x_2`, so reaching of the
boundary layer :math:`|\hat s|\le\varepsilon_s` needs :math:`K \ge k_1^2/\varepsilon_o`;
with Eq. 18 this reads :math:`\varepsilon_s \ge ((1-\rho)L_1)^2\varepsilon_o/\lambda_d`
(:func:`robust_sliding_layer`; :math:`9\lambda_d\varepsilon_o` in the paper's design).

Sampling rule. The observer and the SMC/SMCSPO loops are discretized for the sample
period :math:`\Delta t` (exact zero-order hold, :mod:`stewart_dyn.control.observers`).
With Eq. 18 gains and Table 2's nominal damping the sampled loops lose stability at
:math:`\lambda_d\Delta t` = 0.667 (SO), 0.675 (SPO), 0.705 (SMCSPO) and 0.845 (SMC)
(:func:`stewart_dyn.control.sampled_response.spectral_radius`); the design requires
:math:`\lambda_d \Delta t \le 0.5` (:data:`~stewart_dyn.control.gains.MAX_LAMBDA_DT`; 50 rad/s at 100 Hz), where the
spectral radii are 0.42 (SO), 0.70 (SPO), 0.87 (SMCSPO) and 0.75 (SMC).
This rule assumes no loop delay. With the rig's one-sample delay (the command computed from
the reading at :math:`t_k` acts from :math:`t_{k+1}`) the limits drop: on the identified
experiment model to 44.6 rad/s (SMC), 56.4 (SMCSPO, paper design) and 62.5 (compensated),
and with two samples to 33.6, 42.0 and 39.5 rad/s
(:func:`stewart_dyn.control.stability.stable_lambda_limit`); the GA's bounds come from
:func:`~stewart_dyn.control.stability.lambda_upper_bound`.
"""

from __future__ import annotations

import math

import numpy as np

from ..core import options
from ..core.exceptions import ConfigurationError
from ..core.options import DesignMode
from ..model.nominal import NominalModel
from .gains import MAX_LAMBDA_DT, Gains, RobustnessWarning

#: Largest :math:`\lambda_d` (rad/s) :func:`gains_from_lambda` designs, with or without the
#: sampling rule (stability analyses; a tiny ``dt`` passes the rule); beyond it the gains
#: (:math:`\propto\lambda_d^3`) lose precision, and overflow from about 1e102 rad/s.
MAX_ANALYSIS_LAMBDA = 1.0e6
#: The designs of :func:`gains_from_lambda` (module docstring).
DESIGN_MODES = options.DESIGN_MODES
#: :math:`\rho`: share of the linear observer gains :math:`L_1, L_2` given to
#: :math:`\alpha_1, \alpha_2` in the ``"compensated"`` design.
LINEAR_SHARE = 0.5


def nominal_damping(nominal: NominalModel) -> float:
    """Mean :math:`C_{TL}/M_{TL}` (1/s) over legs and directions."""
    return float(np.mean(nominal.c_tl / nominal.m_tl))


def observer_ratios(lambda_d: float, damping: float = 0.0) -> tuple[float, float, float]:
    r"""Boundary-layer observer gains :math:`(L_1, L_2, \alpha_3)` placing the three
    observer poles at :math:`-\lambda_d`, :math:`L_1 = k_1/\varepsilon_o`,
    :math:`L_2 = k_2/\varepsilon_o`.

    With the decoupling of Eqs. 4-5 evaluated at :math:`\hat x_2`, the perturbation contains
    :math:`d\,\tilde x_2` with :math:`d = C_{TL}/M_{TL}` (1/s), and the error polynomial is
    :math:`p^3 + (L_1 + d)p^2 + (L_2 + d L_1)p + \alpha_3^2 L_2`. Matching
    :math:`(p+\lambda_d)^3`: :math:`L_1 = 3\lambda_d - d`, :math:`L_2 = 3\lambda_d^2 - d L_1`,
    :math:`\alpha_3 = \sqrt{\lambda_d^3/L_2}`; ``damping = 0`` gives Eq. 18.
    """
    if not 0.0 <= damping < 3.0 * lambda_d:
        raise ConfigurationError(
            f"nominal damping C_TL/M_TL = {damping:.6g} 1/s must lie in [0, 3 lambda_d = "
            f"{3 * lambda_d:.6g}) for the damping-compensated observer design")
    l1 = 3.0 * lambda_d - damping
    l2 = 3.0 * lambda_d ** 2 - damping * l1
    return l1, l2, math.sqrt(lambda_d ** 3 / l2)


def min_observer_layer(psi_step: float, lambda_d: float) -> float:
    r"""Smallest :math:`\varepsilon_o` (m) keeping the SPO linear for a perturbation step.

    For a step of :math:`\Psi` of size :math:`P` (m/s^2) the Eq. 18 observer error is
    :math:`\tilde x_1(t) = -P t^2 e^{-\lambda_d t}/2`, whose peak is
    :math:`2e^{-2}P/\lambda_d^2` at :math:`t = 2/\lambda_d`; a boundary layer at least this
    wide keeps :math:`\mathrm{sat}` linear. Outside the layer the corrections are bounded
    (:math:`|\dot{\hat\Psi}| \le \alpha_3^2 k_2 = \lambda_d^3\varepsilon_o`), and steps many
    times larger than this bound can make the saturated SPO diverge.
    """
    return 2.0 * math.exp(-2.0) * abs(psi_step) / _positive("lambda_d", lambda_d) ** 2


def _positive(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ConfigurationError(f"'{name}' must be a finite number > 0, got {value!r}")
    return float(value)


def gains_from_lambda(lambda_d: float, *, eps_o: float, eps_s: float, beta: float,
                      nominal: NominalModel, dt: float = 0.01, u_max: float = 10.0,
                      tau_v: float = 0.0, strict: bool = False,
                      mode: DesignMode = "compensated", gravity_ff: bool = False,
                      sampling_rule: bool = True) -> Gains:
    r"""Eq. 18: every observer and sliding pole at :math:`-\lambda_d`.

    .. math::

        k_1 = (1-\rho)L_1\varepsilon_o,\; \alpha_1 = \rho L_1,\;
        k_2 = (1-\rho)L_2\varepsilon_o,\; \alpha_2 = \rho L_2,\;
        c = \lambda_d,\; K = \lambda_d \varepsilon_s

    with :math:`(L_1, L_2, \alpha_3)` from :func:`observer_ratios`. ``mode="paper"``:
    :math:`\rho = 0` and :math:`d = 0` (Table 2: :math:`L_1 = 3\lambda_d`,
    :math:`L_2 = 3\lambda_d^2`, :math:`\alpha_3 = \sqrt{\lambda_d/3}`), whose observer has a
    slow pole (about -3.8 rad/s for :math:`\lambda_d = 20`, :math:`d = 20` 1/s);
    ``mode="compensated"``: :math:`\rho` = :data:`LINEAR_SHARE` and the nominal model's
    mean :math:`d = C_{TL}/M_{TL}`, so that the observer poles stay at :math:`-\lambda_d`
    in spite of the damping coupling of the decoupling (Eqs. 4-5).

    Parameters
    ----------
    lambda_d : float
        Pole magnitude (rad/s), > 0, with ``lambda_d * dt <= MAX_LAMBDA_DT``.
    eps_o : float
        Observer boundary layer (m), > 0.
    eps_s : float
        Controller boundary layer (m/s), > 0.
    beta : float
        Perturbation compensation gain (-), >= 0 (1: full compensation).
    nominal : NominalModel
        Nominal model (Eq. 25) for the decoupling of Eqs. 4-5.
    dt : float
        Sample period (s).
    u_max, tau_v : float
        Valve limit (V) and SMC velocity-filter time constant (s).
    strict : bool
        Raise instead of warn when :math:`K < k_1^2/\varepsilon_o`.
    mode : {"compensated", "paper"}
        The design (module docstring).
    gravity_ff : bool
        Gravity feed-forward in the valve command (:attr:`~stewart_dyn.control.gains.Gains.gravity_ff`).
    sampling_rule : bool
        Enforce :data:`~stewart_dyn.control.gains.MAX_LAMBDA_DT`; ``False`` only for analyses that locate the stability
        limit itself (:func:`stewart_dyn.control.stability.stable_lambda_limit`).

    Raises
    ------
    ConfigurationError
        Non-positive ``lambda_d``, ``eps_o``, ``eps_s``, ``dt``; ``lambda_d`` above
        :data:`MAX_ANALYSIS_LAMBDA`; negative ``beta``; an
        unknown ``mode``; sampling too slow; and, with ``strict``, the robustness condition.
    """
    lam = _positive("lambda_d", lambda_d)
    eps_o = _positive("eps_o", eps_o)
    eps_s = _positive("eps_s", eps_s)
    dt = _positive("dt", dt)
    if sampling_rule and lam * dt > MAX_LAMBDA_DT:          # before the gains, which overflow
        raise ConfigurationError(f"sampling too slow for the design: lambda_d * dt = {lam:.6g} rad/s x "
                                 f"{dt:.6g} s = {lam * dt:.4g} > {MAX_LAMBDA_DT}; use lambda_d <= "
                                 f"{MAX_LAMBDA_DT / dt:.6g} rad/s or dt <= {MAX_LAMBDA_DT / lam:.6g} s")
    if lam > MAX_ANALYSIS_LAMBDA:          # with the rule too: a tiny dt passes it
        raise ConfigurationError(f"'lambda_d' = {lam:g} rad/s lies outside the allowed range "
                                 f"(0, {MAX_ANALYSIS_LAMBDA:g}] rad/s")
    if not isinstance(beta, (int, float)) or not math.isfinite(beta) or beta < 0.0:
        raise ConfigurationError(f"'beta' must be a finite number >= 0, got {beta!r}")
    if not isinstance(nominal, NominalModel):
        raise ConfigurationError(f"'nominal' must be a NominalModel, got {type(nominal).__name__}")
    if mode not in DESIGN_MODES:
        raise ConfigurationError(f"design mode = {mode!r}; allowed: {list(DESIGN_MODES)}")
    paper = mode == "paper"
    l1, l2, alpha3 = observer_ratios(lam, 0.0 if paper else nominal_damping(nominal))
    rho = 0.0 if paper else LINEAR_SHARE
    gains = Gains(lambda_d=lam, k1=(1 - rho) * l1 * eps_o, k2=(1 - rho) * l2 * eps_o,
                  alpha1=rho * l1, alpha2=rho * l2, alpha3=alpha3, eps_o=eps_o, K=lam * eps_s,
                  eps_s=eps_s, c=lam, beta=float(beta), u_max=u_max, tau_v=tau_v, dt=dt,
                  gravity_ff=gravity_ff, nominal=nominal)
    if sampling_rule:
        gains.check_sampling()
    gains.check_robustness(strict=strict)
    return gains


def robust_sliding_layer(lambda_d: float, eps_o: float, nominal: NominalModel,
                         mode: DesignMode = "compensated") -> float:
    r"""The thinnest controller boundary layer :math:`\varepsilon_s` (m/s) for which the
    design of :func:`gains_from_lambda` meets :math:`K \ge k_1^2/\varepsilon_o`
    (Section 3.1): :math:`\varepsilon_s = ((1-\rho)L_1)^2\varepsilon_o/\lambda_d`."""
    paper = mode == "paper"
    l1 = observer_ratios(_positive("lambda_d", lambda_d), 0.0 if paper else nominal_damping(nominal))[0]
    k1_per_eps = (1.0 if paper else 1.0 - LINEAR_SHARE) * l1
    return k1_per_eps ** 2 * _positive("eps_o", eps_o) / lambda_d


#: Largest perturbation step (m/s^2) the observer boundary layer keeps linear: the gravity
#: load per leg (4 m/s^2 at home) and the Fig. 6 motion's perturbation range with margin.
PSI_STEP_MAX = 20.0


def boundary_layers(lambda_d: float, nominal: NominalModel, *, noise_std: float = 0.0,
                    psi_step: float = PSI_STEP_MAX, mode: DesignMode = "compensated") -> tuple[float, float]:
    r"""The boundary layers :math:`(\varepsilon_o, \varepsilon_s)` (m, m/s) by the project's rule.

    * :math:`\varepsilon_o = \max(2e^{-2}P/\lambda_d^2,\ 3\sigma_y)`: a perturbation step
      up to :math:`P` (``psi_step``, m/s^2) keeps the observer in its linear layer
      (:func:`min_observer_layer`), and so does the sensor noise (:math:`\sigma_y`,
      ``noise_std`` m); larger errors are handled by the saturated switching terms and the
      linear :math:`\alpha_1, \alpha_2` terms.
    * :math:`\varepsilon_s` = :func:`robust_sliding_layer`: the thinnest controller layer
      for which the robustness condition :math:`K \ge k_1^2/\varepsilon_o` (Section 3.1)
      holds, so the switching term acts as early as the condition allows.
    """
    eps_o = max(min_observer_layer(psi_step, lambda_d), 3.0 * noise_std)
    return eps_o, robust_sliding_layer(lambda_d, eps_o, nominal, mode)


def table2_ratios(gains: Gains) -> dict[str, float]:
    """The quantities of Table 2 as the linear design sees them: ``k1/eps_o`` (the linear
    gain :math:`L_1 = k_1/\\varepsilon_o + \\alpha_1`), ``k2/k1`` (:math:`L_2/L_1`),
    ``alpha3``, ``K/eps_s``, ``c``."""
    l1 = gains.k1 / gains.eps_o + gains.alpha1
    l2 = gains.k2 / gains.eps_o + gains.alpha2
    return {"k1/eps_o": l1, "k2/k1": l2 / l1, "alpha3": gains.alpha3, "K/eps_s": gains.K / gains.eps_s,
            "c": gains.c}


__all__ = ["Gains", "gains_from_lambda", "table2_ratios", "RobustnessWarning", "MAX_LAMBDA_DT",
           "DESIGN_MODES", "LINEAR_SHARE", "robust_sliding_layer", "boundary_layers", "PSI_STEP_MAX",
           "observer_ratios", "nominal_damping", "min_observer_layer"]

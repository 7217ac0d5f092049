r"""Table 1 in two definitions: the model we fit, and the closed-loop 2nd order of the paper.

*Ours* (``fit_loop = "sampled"``, ``fit_delay = 1``): :math:`(\omega_n, \zeta)` of the
open-loop plant :math:`\omega_n^2/(s(s + 2\zeta\omega_n))` that the 100 Hz digital P
controller closes with its one-sample delay (:mod:`.model`); :math:`M_{TL} = K/\omega_n^2`,
:math:`C_{TL} = 2\zeta\omega_n M_{TL}`, :math:`K = K_pK_{SV}`, are then the Eq. 25
parameters of that plant.

*The paper's* (most likely): an analog 2nd-order model
:math:`g\,\omega^2/(s^2 + 2\zeta\omega s + \omega^2)` of the *closed-loop* response, read as
:math:`M\ddot y + C\dot y + K y = K r`, so :math:`M = K/\omega^2`,
:math:`C = 2\zeta\omega M`. Two ways to obtain it from our data:

* :func:`dominant_closed_loop` -- the dominant (slowest complex) pole pair :math:`z` of the
  fitted sampled loop, :math:`1 + z^{-d}L(z) = 0`, mapped to :math:`s = f_s\ln z`:
  :math:`\omega = |s|`, :math:`\zeta = -\mathrm{Re}\,s/|s|`;
* :func:`analog_closed_loop_fit` -- a direct fit of the analog closed loop
  (``loop = "continuous"``) without delay to the compressed response, what a fit that
  ignores the sample delay gives; its residual is larger (the delay's phase is not in the
  model: 10.8 % against 3.2 % on the experiment plant's leg 1 expansion), and it may be
  flagged.

The two definitions differ by the loop's own dynamics (delay, sampling), not by the plant:
on the experiment plant's leg 1 expansion our (14.53 rad/s, 0.689) gives dominant poles
14.34 rad/s, 0.573, and the analog fit 13.28 rad/s, 0.535 (:math:`M` 113 kg, :math:`C`
1611 N s/m against our 94.7 kg, 1897 N s/m). Only ours is the plant the controller's
Eq. 25 nominal model describes.

Both use :math:`K_{SV}`, which on the experiment plant is derived from an assumed
:math:`C_A` = 2000 N s/m (:meth:`~stewart_dyn.hydraulics.NominalCylinder.from_servo`);
the ratios :math:`M_{TL}/K_{SV} = K_p/(g\omega_n^2)` and
:math:`C_{TL}/K_{SV} = 2\zeta K_p/(g\omega_n)` (:func:`assumption_free_ratios`) do not
depend on it, and they are what the controller uses (Eq. 6's
:math:`\alpha_3^2\bar u`, Eq. 25's :math:`K_{SV}/M_{TL}` and :math:`C_{TL}/M_{TL}`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core.exceptions import ConfigurationError
from .compression import CompressedResponse
from .fit import FitOptions, SecondOrderFit, fit_second_order
from .model import _zoh_state_space

__all__ = ["ClosedLoopModel", "analog_closed_loop_fit", "assumption_free_ratios", "dominant_closed_loop",
           "paper_definition"]


@dataclass(frozen=True)
class ClosedLoopModel:
    r"""A closed-loop 2nd-order description :math:`(\omega, \zeta)` and the Table 1
    conversion :math:`M = K/(g\omega^2)`, :math:`C = 2\zeta\omega M` (kg, N s/m), labelled
    by ``definition``; ``rel_residual`` (-) is the fit's relative residual (``nan`` for a
    reading derived from another fit)."""

    definition: str
    omega_n: float
    zeta: float
    m_tl: float
    c_tl: float
    rel_residual: float = float("nan")


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0.0):
        raise ConfigurationError(f"'{name}' must be a finite number > 0, got {value!r}")
    return float(value)


def dominant_closed_loop(omega_n: float, zeta: float, fs: float, delay: int = 1) -> tuple[float, float]:
    r"""Dominant closed-loop pole pair :math:`(\omega, \zeta)` (rad/s, -) of the sampled loop
    :math:`z^{-d}L(z)/(1 + z^{-d}L(z))`, :math:`L` the ZOH equivalent of
    :math:`\omega_n^2/(s(s + 2\zeta\omega_n))` (:mod:`.model`, ``loop = "sampled"``).

    The characteristic polynomial is :math:`z^d D(z) + N(z)` with :math:`L = N/D`; the
    dominant pole is the root of largest :math:`|z|` with a positive imaginary part (a real
    dominant root gives :math:`\zeta \ge 1`: then the slowest real root is returned as
    :math:`\omega = |s|`, :math:`\zeta = 1`).
    """
    w, zt, f = _positive("omega_n", omega_n), _positive("zeta", zeta), _positive("fs", fs)
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ConfigurationError(f"'delay' must be an integer number of samples >= 0, got {delay!r}")
    ad, bd = _zoh_state_space(np.array(w), np.array(zt), False, f)
    a11, a12, a21, a22 = ad[0, 0], ad[0, 1], ad[1, 0], ad[1, 1]
    num = np.array([bd[0], a12 * bd[1] - a22 * bd[0]])
    den = np.array([1.0, -(a11 + a22), a11 * a22 - a12 * a21])
    char = np.polyadd(np.concatenate([den, np.zeros(delay)]), num)
    roots = np.roots(char)
    roots = roots[np.abs(roots) > 1e-12]
    s = np.log(roots.astype(complex)) * f
    complex_pair = s[s.imag > 1e-9]
    if complex_pair.size:
        dom = complex_pair[np.argmax(complex_pair.real)]
        return float(abs(dom)), float(-dom.real / abs(dom))
    return float(abs(s[np.argmax(s.real)])), 1.0


def analog_closed_loop_fit(compressed: CompressedResponse, options: FitOptions = FitOptions()) -> SecondOrderFit:
    r"""The analog closed-loop 2nd-order fit (``loop = "continuous"``, no delay) of a
    compressed response, with the other fit settings of ``options``."""
    return fit_second_order(compressed, replace(options, loop="continuous", delay=0))


def assumption_free_ratios(omega_n: float, zeta: float, kp: float, static_gain: float = 1.0
                           ) -> tuple[float, float]:
    r""":math:`(M_{TL}/K_{SV},\ C_{TL}/K_{SV}) = (K_p/(g\omega_n^2),\ 2\zeta K_p/(g\omega_n))`
    in V s^2/m and V s/m: independent of the assumed :math:`C_A` behind :math:`K_{SV}`."""
    w, g = _positive("omega_n", omega_n), _positive("static_gain", static_gain)
    kp = _positive("kp", kp)
    return kp / (g * w * w), 2.0 * _positive("zeta", zeta) * kp / (g * w)


def _model(definition: str, omega: float, zeta: float, loop_gain: float, g: float = 1.0,
           rel_residual: float = float("nan")) -> ClosedLoopModel:
    m = loop_gain / (g * omega * omega)
    return ClosedLoopModel(definition, omega, zeta, m, 2.0 * zeta * omega * m, rel_residual)


def paper_definition(fit: SecondOrderFit, compressed: CompressedResponse | None, loop_gain: float,
                     fs: float) -> dict[str, ClosedLoopModel]:
    r"""Table 1 entries of one fit in both closed-loop readings (module docstring):
    ``"dominant_poles"`` (from ``fit``; needs ``fit.options.loop == "sampled"``) and, when
    ``compressed`` is given, ``"analog_fit"``; each with :math:`M, C` for the loop gain
    :math:`K` (N/m)."""
    out: dict[str, ClosedLoopModel] = {}
    k = _positive("loop_gain", loop_gain)
    if fit.options.loop == "sampled":
        w, z = dominant_closed_loop(fit.omega_n, fit.zeta, fs, fit.options.delay)
        out["dominant_poles"] = _model("dominant closed-loop poles of the fitted sampled loop", w, z, k, fit.gain)
    if compressed is not None:
        a = analog_closed_loop_fit(compressed, fit.options)
        out["analog_fit"] = _model("analog closed-loop 2nd-order fit, no delay", a.omega_n, a.zeta, k, a.gain,
                                   a.rel_residual)
    return out

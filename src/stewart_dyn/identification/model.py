r"""The 2nd-order model of a P-controlled cylinder and its conversion to Eq. 25 parameters.

A cylinder of Eq. 25 (per direction, :math:`F` treated as a disturbance)
:math:`M_{TL}\ddot y + C_{TL}\dot y = K_{SV} U_A` under the proportional position loop
:math:`U_A = K_p (r - y)` is the 2nd-order system

.. math::

    \frac{Y(s)}{R(s)} = \frac{g\,\omega_n^2}{s^2 + 2\zeta\omega_n s + \omega_n^2},\qquad
    \omega_n^2 = \frac{K}{M_{TL}},\quad 2\zeta\omega_n = \frac{C_{TL}}{M_{TL}},\quad
    K = K_p K_{SV}\ (\mathrm{N/m}),

hence :math:`M_{TL} = K/\omega_n^2` and :math:`C_{TL} = 2\zeta\omega_n M_{TL}` (Table 1;
its rows imply :math:`K \approx 23245` N/m in expansion and 15497 N/m in retraction).

The experiment is sampled (:math:`T = 1/f_s`) with a zero-order-hold command, so the model
compared with the data is the exact discrete one. Two loop structures:

``"continuous"``
    an analog P loop driven by the held reference: :math:`H(z)` = ZOH equivalent of
    :math:`Y/R` above, times :math:`z^{-d}` for a sensor delay of :math:`d` samples;
``"sampled"``
    a digital P controller at :math:`f_s` (the project's 100 Hz controller): open loop
    :math:`L(z)` = ZOH equivalent of :math:`\omega_n^2 / (s(s + 2\zeta\omega_n))` and
    :math:`H(z) = g\,z^{-d}L(z) / (1 + z^{-d}L(z))` with the delay inside the loop.

:math:`g` is the static gain (1 for an ideal P loop; a sensor scale error shows in it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ..core import options
from ..core.options import LoopStructure
from ..core.exceptions import ConfigurationError

__all__ = ["LOOPS", "frequency_response", "impulse_response", "PhysicalParameters",
           "physical_parameters"]

#: Supported loop structures of the discrete model.
LOOPS: tuple[LoopStructure, ...] = options.LOOPS


def _phi1(x: np.ndarray) -> np.ndarray:
    r""":math:`\varphi_1(x) = (e^x - 1)/x`, accurate near 0 (complex allowed)."""
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 + x / 2.0, np.expm1(safe) / safe)


def _phi2(x: np.ndarray) -> np.ndarray:
    r""":math:`\varphi_2(x) = (e^x - 1 - x)/x^2`, accurate near 0."""
    small = np.abs(x) < 1e-3
    safe = np.where(small, 1.0, x)
    return np.where(small, 0.5 + x / 6.0 + x**2 / 24.0, (np.expm1(safe) - safe) / safe**2)


def _zoh_state_space(omega_n: np.ndarray, zeta: np.ndarray, stiffness: bool, fs: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact ZOH discretization :math:`A_d = e^{AT}`, :math:`B_d = \int_0^T e^{A\tau}d\tau\,B`.

    Closed forms (vectorized over parameter stacks), state :math:`[y, \dot y]`:

    - ``stiffness=True`` (closed loop :math:`\ddot y + 2\zeta\omega_n\dot y
      + \omega_n^2 y = \omega_n^2 r`): Putzer's formula
      :math:`e^{AT} = e^{\lambda_1 T} I + T e^{\lambda_2 T}\varphi_1((\lambda_1 - \lambda_2)T)
      (A - \lambda_1 I)` with the (possibly complex) poles :math:`\lambda_{1,2}`, and, since
      the static gain is 1, :math:`B_d = (I - A_d)[1, 0]^T`;
    - ``stiffness=False`` (open loop :math:`\ddot y + a\dot y = \omega_n^2 e`,
      :math:`a = 2\zeta\omega_n`): :math:`A_d = [[1, T\varphi_1(-aT)], [0, e^{-aT}]]`,
      :math:`B_d = \omega_n^2 [T^2\varphi_2(-aT), T\varphi_1(-aT)]^T`.

    Returns ``Ad (..., 2, 2)`` and ``Bd (..., 2)``.
    """
    T = 1.0 / fs
    w2, a = omega_n**2, 2.0 * zeta * omega_n
    ad = np.zeros(omega_n.shape + (2, 2))
    bd = np.zeros(omega_n.shape + (2,))
    if stiffness:
        root = omega_n * np.sqrt(zeta.astype(complex) ** 2 - 1.0)
        lam1, lam2 = -zeta * omega_n + root, -zeta * omega_n - root
        r1 = np.exp(lam1 * T)
        r2 = T * np.exp(lam2 * T) * _phi1((lam1 - lam2) * T)
        ad[..., 0, 0] = np.real(r1 - r2 * lam1)
        ad[..., 0, 1] = np.real(r2)
        ad[..., 1, 0] = np.real(-r2 * w2)
        ad[..., 1, 1] = np.real(r1 + r2 * (-a - lam1))
        bd[..., 0] = 1.0 - ad[..., 0, 0]
        bd[..., 1] = -ad[..., 1, 0]
    else:
        x = -a * T
        ad[..., 0, 0] = 1.0
        ad[..., 0, 1] = T * _phi1(x)
        ad[..., 1, 1] = np.exp(x)
        bd[..., 0] = w2 * T**2 * _phi2(x)
        bd[..., 1] = w2 * T * _phi1(x)
    return ad, bd


def _transfer(ad: np.ndarray, bd: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Numerator and denominator of :math:`[1, 0](zI - A_d)^{-1}B_d` (closed-form 2x2 inverse)."""
    a11, a12 = ad[..., 0, 0, None], ad[..., 0, 1, None]
    a21, a22 = ad[..., 1, 0, None], ad[..., 1, 1, None]
    b1, b2 = bd[..., 0, None], bd[..., 1, None]
    return (z - a22) * b1 + a12 * b2, (z - a11) * (z - a22) - a12 * a21


def _check_loop(loop: LoopStructure, delay: int) -> None:
    if loop not in LOOPS:
        raise ConfigurationError(f"loop must be one of {LOOPS}, got {loop!r}")
    if not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ConfigurationError(f"delay must be an integer number of samples >= 0, got {delay!r}")


def frequency_response(omega_n, zeta, gain, frequencies_hz: np.ndarray, fs: float,
                       loop: LoopStructure = "continuous", delay: int = 0) -> np.ndarray:
    r"""Exact discrete frequency response :math:`H(e^{j 2\pi f/f_s})` of the model.

    Parameters
    ----------
    omega_n, zeta, gain : float or ndarray
        Natural frequency :math:`\omega_n` (rad/s), damping ratio :math:`\zeta` (-) and
        static gain :math:`g`; arrays broadcast together (a grid of models).
    frequencies_hz : ndarray, shape (F,)
        Evaluation frequencies (Hz), below :math:`f_s/2`.
    fs : float
        Sample rate (Hz).
    loop : {"continuous", "sampled"}
        Loop structure (module docstring).
    delay : int
        Sensor delay :math:`d` (samples).

    Returns
    -------
    ndarray, complex, shape broadcast(omega_n, zeta, gain) + (F,)
    """
    _check_loop(loop, delay)
    w, zt, g = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (omega_n, zeta, gain)))
    z = np.exp(2j * np.pi * np.asarray(frequencies_hz, dtype=float) / fs)
    ad, bd = _zoh_state_space(w, zt, loop == "continuous", fs)
    lag = z ** (-delay)
    num, den = _transfer(ad, bd, z)
    if loop == "continuous":
        return g[..., None] * lag * num / den
    return g[..., None] * lag * num / (den + lag * num)  # L/(1+L), finite at z = 1


def impulse_response(omega_n: float, zeta: float, gain: float, n_period: int, fs: float,
                     loop: LoopStructure = "continuous", delay: int = 0,
                     excited: np.ndarray | None = None) -> np.ndarray:
    r"""Periodic, mean-removed impulse response of the model over one period.

    This is what :func:`~.compression.compress` returns for the model itself (same DC
    convention, same time aliasing, same band), so the two are directly comparable.

    Parameters
    ----------
    omega_n, zeta, gain : float
        Model parameters (rad/s, -, m/m).
    n_period : int
        Period :math:`N` (samples).
    fs : float
        Sample rate (Hz).
    loop, delay
        See :func:`frequency_response`.
    excited : ndarray of bool, shape (N//2 + 1,), optional
        Keep only these bins (the band of a band-limited TSP); default all but DC.

    Returns
    -------
    ndarray, shape (n_period,)
        :math:`h_n` (m/m per sample).
    """
    freqs = np.fft.rfftfreq(n_period, 1.0 / fs)
    spec = frequency_response(omega_n, zeta, gain, freqs, fs, loop, delay)
    spec[..., 0] = 0.0
    spec[..., -1] = spec[..., -1].real
    if excited is not None:
        spec = np.where(excited, spec, 0.0)
    return np.fft.irfft(spec, n_period)


@dataclass(frozen=True)
class PhysicalParameters:
    r"""Equivalent mass and damping of Eq. 25 for one cylinder and direction.

    Attributes
    ----------
    m_tl : float
        :math:`M_{TL} = K/(g\,\omega_n^2)` (kg).
    c_tl : float
        :math:`C_{TL} = 2\zeta\omega_n M_{TL} = 2\zeta K/(g\,\omega_n)` (N s/m).
    m_tl_std, c_tl_std : float
        Standard errors (kg, N s/m), propagated from the fit covariance.
    loop_gain : float
        :math:`K = K_p K_{SV}` (N/m) used.
    static_gain : float
        The fitted static gain :math:`g` (-) used.
    """

    m_tl: float
    c_tl: float
    m_tl_std: float
    c_tl_std: float
    loop_gain: float
    static_gain: float = 1.0


def physical_parameters(omega_n: float, zeta: float, loop_gain: float,
                        log_covariance: np.ndarray | None = None,
                        static_gain: float = 1.0) -> PhysicalParameters:
    r"""Convert :math:`(\omega_n, \zeta, g)` into :math:`(M_{TL}, C_{TL})` (Eq. 25, Table 1).

    The P loop :math:`M\ddot y + C\dot y + k_o y = K(r - y)` (:math:`k_o`: any stiffness
    besides the loop's, e.g. the gravity stiffness of the platform or the holding legs'
    compliance) has :math:`\omega_n^2 = (K + k_o)/M`, :math:`2\zeta\omega_n = C/M` and the
    static gain :math:`g = K/(K + k_o)`, so

    .. math:: M_{TL} = \frac{K}{g\,\omega_n^2},\qquad C_{TL} = 2\zeta\omega_n M_{TL}

    (:math:`g = 1`, the paper's conversion, when the loop is the only stiffness).

    Parameters
    ----------
    omega_n : float
        Natural frequency (rad/s).
    zeta : float
        Damping ratio (-).
    loop_gain : float
        :math:`K = K_p K_{SV}` (N/m), e.g. :math:`K_p` in V/m and :math:`K_{SV}` in N/V.
    log_covariance : ndarray, shape (2, 2) or (3, 3), optional
        Covariance of :math:`(\ln\omega_n, \ln\zeta[, g])` (the fit's); then
        :math:`\mathrm{Var}\ln M = \nabla^T\Sigma\nabla` with
        :math:`\nabla\ln M = (-2, 0, -1/g)`, :math:`\nabla\ln C = (-1, 1, -1/g)`.
    static_gain : float
        :math:`g` (> 0).

    Returns
    -------
    PhysicalParameters
    """
    if not (np.isfinite(loop_gain) and loop_gain > 0.0):
        raise ConfigurationError(f"loop gain K = Kp K_SV must be > 0 N/m, got {loop_gain!r}")
    if not (np.isfinite(static_gain) and static_gain > 0.0):
        raise ConfigurationError(f"static gain g must be > 0, got {static_gain!r}")
    m_tl = loop_gain / (static_gain * omega_n**2)
    c_tl = 2.0 * zeta * omega_n * m_tl
    if log_covariance is None:
        return PhysicalParameters(float(m_tl), float(c_tl), np.nan, np.nan, float(loop_gain),
                                  float(static_gain))
    cov = np.asarray(log_covariance, dtype=float)
    n = cov.shape[0]
    grad_m = np.array([-2.0, 0.0, -1.0 / static_gain])[:n]
    grad_c = np.array([-1.0, 1.0, -1.0 / static_gain])[:n]
    var_m, var_c = grad_m @ cov @ grad_m, grad_c @ cov @ grad_c
    return PhysicalParameters(float(m_tl), float(c_tl), float(m_tl * np.sqrt(max(var_m, 0.0))),
                              float(c_tl * np.sqrt(max(var_c, 0.0))), float(loop_gain),
                              float(static_gain))

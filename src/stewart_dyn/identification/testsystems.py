r"""Test systems: P-controlled cylinders with the paper's Table 1 parameters.

Each cylinder obeys (Eq. 25 with :math:`F = 0`, Eq. 26)

.. math::

    M_d\,\ddot y + C_d\,\dot y = K_{SV,d}\,U_A, \qquad U_A = K_p (r - y_s),

with direction-dependent parameters :math:`d` (an asymmetric cylinder) by the project's
one criterion, :func:`~stewart_dyn.hydraulics.direction.motion_direction`: the direction of
motion with 2 mm/s hysteresis, decided at each sample and held over it; reference :math:`r` held
(ZOH) over each sample period and the sensor :math:`y_s` sampled at :math:`f_s` with white
Gaussian noise (and optionally a delay of :math:`d` samples). ``loop="continuous"`` closes
the P loop in continuous time on the true position; ``loop="sampled"`` closes it with a
digital controller at :math:`f_s` on the noisy sensor. Integration is exact (matrix
exponential) within a direction.

The module also holds Table 1 as printed and the loop gains it implies,
:math:`K = M_{TL}\omega_n^2 \approx 23245` N/m (expansion) and 15497 N/m (retraction).
Note that several printed retraction rows are not self-consistent (their :math:`C_{TL}`
does not equal :math:`2\zeta\omega_n M_{TL}`, and row 5's :math:`M_{TL}` does not equal
:math:`K/\omega_n^2`); :func:`table1_parameters` therefore builds the system either from the
printed :math:`(M_{TL}, C_{TL})` or from the printed :math:`(\omega_n, \zeta)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import expm

from ..core.exceptions import ConfigurationError
from ..hydraulics.direction import EXPANSION, motion_direction
from ..model.nominal import DIRECTIONS, N_LEGS

__all__ = ["K_TABLE1", "TABLE1", "LoopParameters", "CylinderLoop", "table1_parameters",
           "table1_factory", "TABLE1_KP", "TABLE1_K_SV"]

#: Loop gains :math:`K = K_p K_{SV}` (N/m) implied by Table 1, ``{direction: K}``.
K_TABLE1: dict[str, float] = {"expansion": 23245.0, "retraction": 15497.0}
#: Proportional gain of the built-in ``table1`` system (V/m); with :data:`TABLE1_K_SV` it
#: gives :data:`K_TABLE1`.
TABLE1_KP: float = 100.0
#: Spool constants :math:`K_{SV}` (N/V) of the ``table1`` system, ``{direction: K_SV}``.
TABLE1_K_SV: dict[str, float] = {d: k / TABLE1_KP for d, k in K_TABLE1.items()}

#: Table 1 as printed: ``{(leg 1..6, direction): (omega_n, zeta, M_TL, C_TL)}``.
TABLE1: dict[tuple[int, str], tuple[float, float, float, float]] = {
    (1, "expansion"): (16.0, 0.7, 90.8, 2034.1), (1, "retraction"): (13.0, 0.8, 91.7, 2024.8),
    (2, "expansion"): (15.0, 0.7, 103.3, 2169.7), (2, "retraction"): (13.0, 0.8, 91.7, 2024.4),
    (3, "expansion"): (15.0, 0.7, 103.3, 2169.7), (3, "retraction"): (14.0, 0.7, 79.1, 1771.3),
    (4, "expansion"): (15.0, 0.7, 103.3, 2169.7), (4, "retraction"): (14.5, 0.8, 73.7, 2024.4),
    (5, "expansion"): (15.5, 0.7, 96.8, 2099.7), (5, "retraction"): (14.5, 0.8, 85.0, 1959.1),
    (6, "expansion"): (15.0, 0.7, 103.3, 2169.7), (6, "retraction"): (13.0, 0.8, 91.7, 2024.8),
}


@dataclass(frozen=True)
class LoopParameters:
    r"""One direction of a P-controlled cylinder.

    Attributes
    ----------
    mass : float
        :math:`M` (kg).
    damping : float
        :math:`C` (N s/m).
    stiffness : float
        Loop gain :math:`K = K_p K_{SV}` (N/m).
    """

    mass: float
    damping: float
    stiffness: float

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"loop parameter {name} must be > 0, got {value!r}")

    @classmethod
    def from_modal(cls, omega_n: float, zeta: float, stiffness: float) -> "LoopParameters":
        r"""Parameters with :math:`M = K/\omega_n^2`, :math:`C = 2\zeta\omega_n M`."""
        mass = stiffness / omega_n**2
        return cls(mass, 2.0 * zeta * omega_n * mass, stiffness)

    @property
    def omega_n(self) -> float:
        r""":math:`\omega_n = \sqrt{K/M}` (rad/s)."""
        return float(np.sqrt(self.stiffness / self.mass))

    @property
    def zeta(self) -> float:
        r""":math:`\zeta = C / (2\sqrt{K M})` (-)."""
        return float(self.damping / (2.0 * np.sqrt(self.stiffness * self.mass)))


def table1_parameters(leg: int, direction: str, parametrization: str = "physical"
                      ) -> LoopParameters:
    """Loop parameters of Table 1 for ``leg`` (1..6) and ``direction``.

    Parameters
    ----------
    leg : int
        Cylinder number 1..6 as printed.
    direction : {"expansion", "retraction"}
    parametrization : {"physical", "modal"}
        Build from the printed :math:`(M_{TL}, C_{TL})` or from the printed
        :math:`(\\omega_n, \\zeta)`, with :data:`K_TABLE1` in both cases.
    """
    if (leg, direction) not in TABLE1:
        raise ConfigurationError(f"Table 1 has no row for leg {leg!r}, direction {direction!r}")
    omega_n, zeta, m_tl, c_tl = TABLE1[(leg, direction)]
    k = K_TABLE1[direction]
    if parametrization == "physical":
        return LoopParameters(m_tl, c_tl, k)
    if parametrization == "modal":
        return LoopParameters.from_modal(omega_n, zeta, k)
    raise ConfigurationError(f"parametrization must be 'physical' or 'modal', got "
                             f"{parametrization!r}")


class CylinderLoop:
    """A sampled experiment on a P-controlled cylinder: ``y = loop(u)``.

    Parameters
    ----------
    expansion : LoopParameters
        Parameters while the rod extends (:math:`\\dot y > 0`).
    retraction : LoopParameters, optional
        Parameters while it retracts; defaults to ``expansion`` (a linear system).
    fs : float
        Sample rate (Hz).
    noise_rms : float
        Position noise (m RMS), e.g. ``2e-5`` (0.02 mm).
    loop : {"continuous", "sampled"}
        Analog P loop on the true position, or digital P controller on the sensor.
    delay : int
        Sensor delay (samples).
    substeps : int
        Exact sub-steps per sample (the direction is held over the sample).
    seed : int or None
        Noise seed; every call draws fresh noise from the same generator.
    """

    def __init__(self, expansion: LoopParameters, retraction: LoopParameters | None = None,
                 *, fs: float = 100.0, noise_rms: float = 2e-5, loop: str = "continuous",
                 delay: int = 0, substeps: int = 8, seed: int | None = 0) -> None:
        if loop not in ("continuous", "sampled"):
            raise ConfigurationError(f"loop must be 'continuous' or 'sampled', got {loop!r}")
        self.params = (expansion, retraction if retraction is not None else expansion)
        self.fs, self.noise_rms, self.loop, self.delay = float(fs), float(noise_rms), loop, delay
        self.substeps = 1 if self.params[0] == self.params[1] else int(substeps)
        self._rng = np.random.default_rng(seed)
        self._steps = [self._discretize(p) for p in self.params]

    def _discretize(self, p: LoopParameters) -> tuple[np.ndarray, np.ndarray]:
        stiff = p.stiffness / p.mass
        a = np.zeros((3, 3))
        a[0, 1] = 1.0
        a[1, 0] = -stiff if self.loop == "continuous" else 0.0
        a[1, 1] = -p.damping / p.mass
        a[1, 2] = stiff
        phi = expm(a / (self.fs * self.substeps))
        return phi[:2, :2], phi[:2, 2]

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Run one experiment: command ``u`` (m) -> measured position (m), same length."""
        u = np.asarray(u, dtype=float)
        n = u.size
        noise = self._rng.normal(0.0, self.noise_rms, n) if self.noise_rms > 0 else np.zeros(n)
        (a0, b0), (a1, b1) = self._steps
        a0, b0, a1, b1 = a0.tolist(), b0.tolist(), a1.tolist(), b1.tolist()
        sensor = np.empty(n)
        true = np.empty(n)
        y, v, sigma = 0.0, 0.0, EXPANSION
        for i in range(n):
            true[i] = y
            sensor[i] = (true[i - self.delay] if i >= self.delay else 0.0) + noise[i]
            w = u[i] - sensor[i] if self.loop == "sampled" else u[i]
            sigma = float(motion_direction(sigma, v))
            a, b = (a0, b0) if sigma == EXPANSION else (a1, b1)
            for _ in range(self.substeps):
                y, v = (a[0][0] * y + a[0][1] * v + b[0] * w,
                        a[1][0] * y + a[1][1] * v + b[1] * w)
        return sensor


def table1_factory(*, parametrization: str = "physical", fs: float = 100.0,
                   noise_rms: float = 2e-5, loop: str = "continuous", delay: int = 0,
                   seed: int = 0) -> Callable[[int, str], CylinderLoop]:
    """A respond factory ``(j, direction) -> respond`` over the 6 cylinders of Table 1.

    ``j`` is the 0-based leg index (arrays) and the cylinder is asymmetric: its expansion
    and retraction rows of Table 1 both apply, chosen by the sign of the rod velocity, so
    the experiment must keep the rod moving in ``direction``.
    """

    def factory(j: int, direction: str) -> CylinderLoop:
        if not (0 <= j < N_LEGS) or direction not in DIRECTIONS:
            raise ConfigurationError(f"no Table 1 cylinder for leg index {j!r}, {direction!r}")
        exp, ret = (table1_parameters(j + 1, d, parametrization) for d in DIRECTIONS)
        return CylinderLoop(exp, ret, fs=fs, noise_rms=noise_rms, loop=loop, delay=delay,
                            seed=seed + 2 * j + DIRECTIONS.index(direction))

    return factory

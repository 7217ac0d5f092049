r"""The nominal per-leg model of Eq. 25 that controller design and tuning use.

For leg :math:`j` and motion direction :math:`d \in \{\text{expansion}, \text{retraction}\}`

.. math::

    M_{TL,jd}\,\ddot l_j + C_{TL,jd}\,\dot l_j + F_j = K_{SV,jd}\,U_{A,j}

with :math:`M_{TL}` in kg, :math:`C_{TL}` in N s/m, :math:`K_{SV}` in N/V and the valve
command :math:`U_A` in V. The nominal model comes either from the analytic split of the
multibody model (:mod:`stewart_dyn.model.symbolic`) or from signal-compression identification
(:mod:`stewart_dyn.identification`, file ``identification.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import options
from ..core.options import Direction
from ..core.exceptions import ConfigurationError

#: Motion directions, in the column order of every ``(6, 2)`` array of this module.
DIRECTIONS: tuple[Direction, ...] = options.DIRECTIONS
N_LEGS = 6


def _as_leg_table(name: str, value) -> np.ndarray:
    """Return ``value`` as a positive, finite ``(6, 2)`` float array or raise."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == (N_LEGS,):
        arr = np.repeat(arr[:, None], 2, axis=1)
    if arr.shape != (N_LEGS, 2):
        raise ConfigurationError(
            f"nominal model field '{name}' must have shape (6, 2) (legs x "
            f"[expansion, retraction]) or (6,), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ConfigurationError(
            f"nominal model field '{name}' must be finite and > 0, got {arr.tolist()}"
        )
    return arr


@dataclass(frozen=True)
class NominalModel:
    """Per-leg, per-direction nominal parameters of Eq. 25.

    Attributes
    ----------
    m_tl : ndarray, shape (6, 2)
        Equivalent mass :math:`M_{TL}` (kg); columns ``[expansion, retraction]``.
    c_tl : ndarray, shape (6, 2)
        Equivalent damping :math:`C_{TL}` (N s/m).
    k_sv : ndarray, shape (6, 2)
        Spool constant :math:`K_{SV}` (N/V).
    source : str
        Where the numbers come from (``"analytic split"``, ``"identification"``, ...).
    """

    m_tl: np.ndarray
    c_tl: np.ndarray
    k_sv: np.ndarray
    source: str = field(default="unspecified")

    def __post_init__(self) -> None:
        for name in ("m_tl", "c_tl", "k_sv"):
            object.__setattr__(self, name, _as_leg_table(name, getattr(self, name)))

    @classmethod
    def uniform(cls, m_tl: float, c_tl: float, k_sv_expansion: float,
                k_sv_retraction: float, source: str = "uniform") -> "NominalModel":
        """The same nominal model on every leg (e.g. Table 2: M_eq = 100 kg, B_eq = 2000 N s/m).

        >>> m = NominalModel.uniform(100.0, 2000.0, 6546.0, 4409.0, source="Table 2")
        >>> m.m_tl.shape, m.k_sv[0].tolist()
        ((6, 2), [6546.0, 4409.0])
        """
        ones = np.ones((N_LEGS, 2))
        k_sv = np.column_stack([np.full(N_LEGS, k_sv_expansion), np.full(N_LEGS, k_sv_retraction)])
        return cls(m_tl * ones, c_tl * ones, k_sv, source)

    def direction_mean(self) -> "NominalModel":
        """The model with both directions replaced by their mean (a symmetric design)."""
        avg = lambda a: np.repeat(a.mean(axis=1, keepdims=True), 2, axis=1)  # noqa: E731
        return NominalModel(avg(self.m_tl), avg(self.c_tl), avg(self.k_sv), self.source)

    def to_dict(self) -> dict:
        """A TOML-ready dictionary ``{"leg1": {"expansion": {...}, ...}, ...}``."""
        out: dict = {"source": self.source}
        for j in range(N_LEGS):
            out[f"leg{j + 1}"] = {
                d: {"m_tl": float(self.m_tl[j, k]), "c_tl": float(self.c_tl[j, k]),
                    "k_sv": float(self.k_sv[j, k])}
                for k, d in enumerate(DIRECTIONS)
            }
        return out

    @classmethod
    def from_dict(cls, data: dict, where: str = "nominal model") -> "NominalModel":
        """Inverse of :meth:`to_dict`; extra keys inside a direction table are allowed
        (identification adds ``omega_n``, ``zeta``, fit quality), missing ones are errors."""
        tables = {k: np.zeros((N_LEGS, 2)) for k in ("m_tl", "c_tl", "k_sv")}
        for j in range(N_LEGS):
            leg = data.get(f"leg{j + 1}")
            if not isinstance(leg, dict):
                raise ConfigurationError(f"{where}: missing table [leg{j + 1}]")
            for k, d in enumerate(DIRECTIONS):
                entry = leg.get(d)
                if not isinstance(entry, dict):
                    raise ConfigurationError(f"{where}: missing table [leg{j + 1}.{d}]")
                for name, table in tables.items():
                    if name not in entry:
                        raise ConfigurationError(f"{where}: missing field leg{j + 1}.{d}.{name}")
                    table[j, k] = entry[name]
        return cls(**tables, source=str(data.get("source", where)))

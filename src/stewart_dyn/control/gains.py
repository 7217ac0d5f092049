r"""The gain set of one SMCSPO design: :class:`Gains`, its checks and its TOML storage.

A :class:`Gains` holds the observer gains :math:`k_1, k_2, \alpha_1, \alpha_2, \alpha_3,
\varepsilon_o` (Eqs. 7-9, 16), the controller gains :math:`K, \varepsilon_s, c, \beta`
(Eqs. 10-15, 27), the valve limit, the sample period and the nominal model of Eq. 25, each
validated on construction. It checks the robustness condition of Section 3.1,
:math:`K \ge k_1^2/\varepsilon_o` (:meth:`Gains.check_robustness`, a
:class:`RobustnessWarning`), and the sampling rule :math:`\lambda_d\Delta t \le`
:data:`MAX_LAMBDA_DT` (:meth:`Gains.check_sampling`); the reasons for both, and the Eq. 18
design that produces the gains from :math:`\lambda_d`, are in :mod:`stewart_dyn.control.design`.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import tomli_w

from ..core.atomic import atomic_write_text
from ..core.exceptions import ConfigurationError
from ..hydraulics import ServoHydraulicCylinder
from ..hydraulics.direction import DEFAULT_HYSTERESIS
from ..model.nominal import NominalModel
from .base import PARAM_SCALARS
from .deadband import valve_deadband_v
from .limits import MAX_LAMBDA_DT


class RobustnessWarning(UserWarning):
    """The robust gain violates :math:`K \\ge k_1^2/\\varepsilon_o` (Section 3.1)."""


_POSITIVE = ("k1", "k2", "alpha3", "eps_o", "K", "eps_s", "c", "u_max", "dt")
_NONNEGATIVE = ("alpha1", "alpha2", "beta", "tau_v", "v_h", "deadband_v")


@dataclass(frozen=True)
class Gains:
    """Observer and controller gains of one SMCSPO design (same for all six legs).

    Attributes
    ----------
    lambda_d : float
        Design pole magnitude :math:`\\lambda_d` (rad/s); ``nan`` when not designed by Eq. 18.
    k1, k2 : float
        Observer switching gains (m/s, m/s^2), Eq. 8.
    alpha1, alpha2 : float
        Observer linear gains (1/s, 1/s^2), Eq. 8 (zero in the Eq. 18 design).
    alpha3 : float
        Perturbation observer / decoupling gain (s^-1/2), Eqs. 4, 7-9.
    eps_o : float
        Observer boundary layer (m), Eq. 16.
    K : float
        Robust control gain (m/s^2), Eqs. 11, 27.
    eps_s : float
        Controller boundary layer (m/s), Eq. 12.
    c : float
        Sliding surface slope (1/s), Eq. 10.
    beta : float
        Perturbation compensation gain (-), Eq. 15.
    u_max : float
        Valve command limit (V).
    tau_v : float
        Time constant (s) of the SMC's first-order velocity filter; 0 = raw backward difference.
    v_h : float
        Hysteresis (m/s) of the direction estimate that selects the nominal column
        (:func:`~stewart_dyn.control.decoupling.estimated_direction`); 2 mm/s.
    gravity_ff : bool
        The valve command adds the reference's gravity holding force :math:`f_g` (Eq. 5 with
        the nominal load's gravity part, :mod:`stewart_dyn.control.decoupling`); ``False``
        (default): the paper's Eqs. 5, 15 and 27 without a load term.
    deadband_v : float
        Valve dead band (V) that the command compensates (inverse dead band,
        :mod:`stewart_dyn.control.deadband`); 0 (default): none. :meth:`with_valve_deadband`
        sets it from a valve's overlap.
    dt : float
        Sample period (s).
    nominal : NominalModel
        Nominal leg model of Eq. 25 used by the decoupling of Eqs. 4-5.
    """

    lambda_d: float
    k1: float
    k2: float
    alpha1: float
    alpha2: float
    alpha3: float
    eps_o: float
    K: float
    eps_s: float
    c: float
    beta: float
    u_max: float = 10.0
    tau_v: float = 0.0
    v_h: float = DEFAULT_HYSTERESIS
    gravity_ff: bool = False
    deadband_v: float = 0.0
    dt: float = 0.01
    nominal: NominalModel = field(default_factory=lambda: NominalModel.uniform(
        100.0, 2000.0, 3000.0, 2000.0, source="Table 2 (M_eq, B_eq), K_SV 3000/2000 N/V"))

    def __post_init__(self) -> None:
        for name in _POSITIVE + _NONNEGATIVE:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigurationError(f"gain '{name}' must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
            if name in _POSITIVE and value <= 0.0:
                raise ConfigurationError(f"gain '{name}' must be > 0, got {value}")
            if name in _NONNEGATIVE and value < 0.0:
                raise ConfigurationError(f"gain '{name}' must be >= 0, got {value}")
        if not isinstance(self.gravity_ff, bool):
            raise ConfigurationError(f"gain 'gravity_ff' must be true or false, got {self.gravity_ff!r}")
        if not isinstance(self.nominal, NominalModel):
            raise ConfigurationError(f"'nominal' must be a NominalModel, got {type(self.nominal)}")

    # -- derived quantities -----------------------------------------------------------
    @property
    def bandwidth(self) -> float:
        r"""Fastest design pole (rad/s): :math:`\max(\lambda_d, (k_1/\varepsilon_o+\alpha_1)/3,
        c, K/\varepsilon_s)`, equal to :math:`\lambda_d` for an Eq. 18 design."""
        cands = [(self.k1 / self.eps_o + self.alpha1) / 3.0, self.c, self.K / self.eps_s]
        if math.isfinite(self.lambda_d):
            cands.append(self.lambda_d)
        return max(cands)

    @property
    def robustness_ratio(self) -> float:
        r""":math:`K \varepsilon_o / k_1^2`; the condition :math:`K \ge k_1^2/\varepsilon_o`
        holds when it is >= 1."""
        return self.K * self.eps_o / self.k1 ** 2

    def check_robustness(self, strict: bool = False) -> None:
        """Warn (:class:`RobustnessWarning`) or, if ``strict``, raise ConfigurationError
        when :math:`K < k_1^2/\\varepsilon_o`."""
        if self.robustness_ratio >= 1.0 - 1e-12:
            return
        need = self.k1 ** 2 / self.eps_o
        msg = (f"robust gain K = {self.K:.6g} m/s^2 < k1^2/eps_o = {need:.6g} m/s^2 "
               f"(Section 3.1): raise eps_s to >= {need / self.K * self.eps_s:.6g} m/s "
               f"or lower eps_o to <= {self.eps_o * self.robustness_ratio:.6g} m")
        if strict:
            raise ConfigurationError(msg)
        warnings.warn(msg, RobustnessWarning, stacklevel=3)

    def check_sampling(self) -> None:
        r"""Raise ConfigurationError unless :math:`\lambda\,\Delta t \le` :data:`MAX_LAMBDA_DT`
        for the fastest design pole (the sampling rule of
        :mod:`stewart_dyn.control.design`)."""
        if self.bandwidth * self.dt > MAX_LAMBDA_DT:
            raise ConfigurationError(
                f"sampling too slow for the design: lambda_d * dt = {self.bandwidth:.6g} rad/s "
                f"x {self.dt:.6g} s = {self.bandwidth * self.dt:.4g} > {MAX_LAMBDA_DT}; "
                f"use lambda_d <= {MAX_LAMBDA_DT / self.dt:.6g} rad/s or dt <= "
                f"{MAX_LAMBDA_DT / self.bandwidth:.6g} s")

    def param_vector(self) -> np.ndarray:
        """The parameter vector ``p`` of :mod:`stewart_dyn.control.base` (``N_PARAMS``
        entries; ``gravity_ff`` as 0 or 1)."""
        head = [float(getattr(self, n)) for n in PARAM_SCALARS]
        tables = [getattr(self.nominal, t).reshape(-1) for t in ("m_tl", "c_tl", "k_sv")]
        return np.concatenate([np.asarray(head, dtype=float), *tables])

    def with_changes(self, **changes) -> "Gains":
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    def with_valve_deadband(self, valve: ServoHydraulicCylinder) -> "Gains":
        r"""A copy that compensates the dead band of ``valve``'s land overlap,
        ``deadband_v`` :math:`= o\,U_{max}` (:func:`~stewart_dyn.control.deadband.valve_deadband_v`;
        0.3 V for the proportional rig's 3 %)."""
        return replace(self, deadband_v=valve_deadband_v(valve))

    # -- TOML -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """``{"gains": {...scalars...}, "nominal": NominalModel.to_dict()}``."""
        scalars = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "nominal"}
        return {"gains": scalars, "nominal": self.nominal.to_dict()}

    @classmethod
    def from_dict(cls, data: dict, where: str = "gains") -> "Gains":
        """Inverse of :meth:`to_dict`; unknown or missing fields are errors."""
        table = data.get("gains")
        if not isinstance(table, dict):
            raise ConfigurationError(f"{where}: missing table [gains]")
        names = {f.name for f in fields(cls)} - {"nominal"}
        unknown = set(table) - names
        if unknown:
            raise ConfigurationError(f"{where}: unknown field(s) {sorted(unknown)} in [gains]")
        if "nominal" not in data:
            raise ConfigurationError(f"{where}: missing table [nominal]")
        nominal = NominalModel.from_dict(data["nominal"], where=f"{where} [nominal]")
        try:
            return cls(**table, nominal=nominal)
        except TypeError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None

    def save(self, path: str | Path) -> Path:
        """Write the gains as TOML; returns the path."""
        return atomic_write_text(Path(path), tomli_w.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> "Gains":
        """Read gains written by :meth:`save`."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigurationError(f"cannot read gains file '{path}': {exc}") from None
        return cls.from_dict(data, where=str(path))


__all__ = ["Gains", "MAX_LAMBDA_DT", "RobustnessWarning"]

"""One set of elementary operations for numeric (numpy) and symbolic (CasADi) inputs.

The cylinder equations are written once against the small namespace returned by
:func:`backend`. For CasADi inputs (``SX``, ``MX``, ``DM``) every operation is the CasADi
one (``fmax``, ``if_else``, ...), so the result is an expression that can be differentiated,
code-generated and mapped; for numpy arrays and Python/numpy floats the same code runs on
numpy and returns numpy arrays. Only operations that are continuous or piecewise smooth
with finite derivatives are offered (no ``sign``, no comparisons returning booleans).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

CASADI_TYPES = (ca.SX, ca.MX, ca.DM)

_NUMPY = SimpleNamespace(
    symbolic=False,
    fmax=np.maximum,
    fmin=np.minimum,
    tanh=np.tanh,
    exp=np.exp,
    sqrt=np.sqrt,
    fabs=np.abs,
    clip=np.clip,
    where_nonneg=lambda x, a, b: np.where(np.asarray(x) >= 0.0, a, b),
)

_CASADI = SimpleNamespace(
    symbolic=True,
    fmax=ca.fmax,
    fmin=ca.fmin,
    tanh=ca.tanh,
    exp=ca.exp,
    sqrt=ca.sqrt,
    fabs=ca.fabs,
    clip=lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi),
    where_nonneg=lambda x, a, b: ca.if_else(x >= 0, a, b),
)


def is_casadi(*values: Any) -> bool:
    """True if any of ``values`` is a CasADi matrix (``SX``, ``MX`` or ``DM``)."""
    return any(isinstance(v, CASADI_TYPES) for v in values)


def backend(*values: Any) -> SimpleNamespace:
    """The CasADi namespace if any input is a CasADi matrix, else the numpy namespace."""
    return _CASADI if is_casadi(*values) else _NUMPY

r"""The bound of the sampling rule, importable without CasADi (the command line's ranges).

:data:`MAX_LAMBDA_DT` is the largest admissible :math:`\lambda_d \Delta t` of the Eq. 18 design
(:mod:`stewart_dyn.control.design`, whose docstring derives it; 50 rad/s at 100 Hz).
"""

from __future__ import annotations

#: Largest admissible :math:`\lambda_d \Delta t` (dimensionless; :mod:`stewart_dyn.control.design`).
MAX_LAMBDA_DT = 0.5

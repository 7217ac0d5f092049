r"""The platform model: the URDF and its checks, the :class:`~stewart_dyn.model.platform.Platform`
(Pinocchio model and data), kinematics and the closed-chain dynamics of Eqs. 21-22 as free
functions over it, the CasADi formulation (:mod:`~stewart_dyn.model.symbolic`,
:mod:`~stewart_dyn.model.leg_dynamics`), the nominal per-leg model and the linear/nonlinear
split of Eqs. 24-25, leg-space reference motions, MJCF export and the model summary.

May import: :mod:`stewart_dyn.core` and :mod:`stewart_dyn.hydraulics`.
"""

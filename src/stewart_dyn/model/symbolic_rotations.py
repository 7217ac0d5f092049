r"""Rotation matrices as CasADi ``SX`` expressions, for the symbolic models
(:mod:`~stewart_dyn.model.symbolic`, :mod:`~stewart_dyn.model.leg_dynamics`) and the drawn
payload (:mod:`~stewart_dyn.sim.drawn_parameters`); the numpy versions are
:mod:`~stewart_dyn.model.rotations`. Angles in rad."""

from __future__ import annotations

import casadi as ca


def rotation_about(axis: int, angle):
    """Rotation matrix (3x3 SX) about coordinate ``axis`` (0, 1, 2) by ``angle`` (rad)."""
    c, s = ca.cos(angle), ca.sin(angle)
    R = ca.SX.eye(3)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def euler_rotation(q):
    r""":math:`R = R_z(\gamma) R_y(\beta) R_x(\alpha)` of the pose ``q`` (SX)."""
    return rotation_about(2, q[5]) @ rotation_about(1, q[4]) @ rotation_about(0, q[3])

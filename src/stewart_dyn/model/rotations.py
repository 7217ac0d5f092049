r"""Fixed-axis Euler angles of the platform pose (docs/design.md, Conventions).

The orientation part of the pose :math:`q = [x, y, z, \alpha, \beta, \gamma]` (m, rad)
gives

.. math::

    R = R_z(\gamma)\,R_y(\beta)\,R_x(\alpha), \qquad
    \omega = E(q)\,[\dot\alpha, \dot\beta, \dot\gamma]^T,\qquad
    E = [R_z R_y e_x,\; R_z e_y,\; e_z]

with :math:`\omega` the angular velocity in the base frame (rad/s). Every function takes
a single pose ``(6,)`` or a batch ``(N, 6)`` and returns arrays with the batch first.
"""

from __future__ import annotations

import numpy as np


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    r"""Rotation :math:`R = R_z(\gamma) R_y(\beta) R_x(\alpha)`, shape ``(..., 3, 3)``.

    >>> import numpy as np
    >>> R = rotation_matrix(np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2]))  # yaw 90 deg
    >>> (R @ [1.0, 0.0, 0.0]).round(12).tolist()
    [0.0, 1.0, 0.0]
    """
    a, b, g = (q[..., k] for k in (3, 4, 5))
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = cg * cb
    R[..., 0, 1] = cg * sb * sa - sg * ca
    R[..., 0, 2] = cg * sb * ca + sg * sa
    R[..., 1, 0] = sg * cb
    R[..., 1, 1] = sg * sb * sa + cg * ca
    R[..., 1, 2] = sg * sb * ca - cg * sa
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sa
    R[..., 2, 2] = cb * ca
    return R


def euler_rate_matrix(q: np.ndarray) -> np.ndarray:
    r"""Map :math:`E(q)` from Euler rates to base-frame angular velocity, ``(..., 3, 3)``."""
    b, g = q[..., 4], q[..., 5]
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    E = np.zeros(q.shape[:-1] + (3, 3))
    E[..., 0, 0], E[..., 1, 0], E[..., 2, 0] = cg * cb, sg * cb, -sb
    E[..., 0, 1], E[..., 1, 1] = -sg, cg
    E[..., 2, 2] = 1.0
    return E


def euler_rate_matrix_dot(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    r""":math:`\dot E(q, \dot q)`, so that :math:`\dot\omega = E\ddot\theta + \dot E\dot\theta`."""
    b, g = q[..., 4], q[..., 5]
    bd, gd = qd[..., 4], qd[..., 5]
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    Ed = np.zeros(q.shape[:-1] + (3, 3))
    Ed[..., 0, 0] = -sg * cb * gd - cg * sb * bd
    Ed[..., 1, 0] = cg * cb * gd - sg * sb * bd
    Ed[..., 2, 0] = -cb * bd
    Ed[..., 0, 1] = -cg * gd
    Ed[..., 1, 1] = -sg * gd
    return Ed


def skew(v: np.ndarray) -> np.ndarray:
    r"""Cross-product matrix :math:`[v]_\times` with :math:`[v]_\times w = v \times w`."""
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis with broadcasting (faster than ``np.cross`` on small arrays)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out

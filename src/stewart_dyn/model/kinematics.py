r"""Kinematics of the 6-UPS platform: inverse, forward, Jacobian, leg joint map.

Leg :math:`j` runs from the base anchor :math:`a_j` to the platform anchor :math:`b_j`:

.. math::

    d_j = p + R\,b_j - a_j,\qquad l_j = \lVert d_j \rVert,\qquad u_j = d_j / l_j .

With :math:`\omega = E\dot\theta` (see :mod:`stewart_dyn.model.rotations`) the leg rates are
:math:`\dot l = J\dot q` with rows

.. math::

    J_j = \big[\,u_j^T,\; ((R b_j)\times u_j)^T E\,\big]

(m/m and m/rad). All functions take one pose ``(6,)`` or a batch ``(N, 6)``; they are
pure numpy (no Pinocchio workspace) and safe to call from several threads.

The numerical thresholds (FK tolerance, iteration cap, singularity threshold) are read
from :data:`stewart_dyn.core.defaults.defaults` at each call unless given as keywords.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..core.arrays import as_array, finite_result, matching_batches, solve
from ..core.defaults import FACTORY, resolve
from ..core.exceptions import ForwardKinematicsError, InputError, SingularityError, WorkspaceError
from .rotations import cross, euler_rate_matrix, euler_rate_matrix_dot, rotation_matrix, skew

if TYPE_CHECKING:
    from .platform import Platform

#: Factory condition number of J above which a configuration is treated as singular; the
#: value in force is ``defaults["kinematics.singular_condition"]``.
SINGULAR_CONDITION = FACTORY["kinematics.singular_condition"]
#: Forward kinematics runs an SVD only where Weyl bounds do not certify
#: cond(J) <= CERTIFY_FRACTION * singular_condition (a margin for rounding).
CERTIFY_FRACTION = 0.5
#: Factory leg-length residual (m) at which Newton's forward kinematics stops
#: (in force: ``defaults["kinematics.fk_tolerance"]``).
FK_TOLERANCE = FACTORY["kinematics.fk_tolerance"]
#: Factory iteration cap (in force: ``defaults["kinematics.fk_max_iterations"]``).
FK_MAX_ITERATIONS = FACTORY["kinematics.fk_max_iterations"]


class FKReport(NamedTuple):
    r"""Result of :func:`forward_kinematics_report`.

    Attributes
    ----------
    pose : ndarray (6,) or (N, 6)
        The pose(s) (m, rad).
    iterations : int or ndarray (N,) of int
        Newton iterations each pose took.
    residual : float or ndarray (N,)
        :math:`\max_j |l_j(q) - l_j^*|` (m) at the returned pose(s), below the tolerance.
    """

    pose: np.ndarray
    iterations: int | np.ndarray
    residual: float | np.ndarray


def leg_vectors(plat: Platform, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leg vectors :math:`d_j` (..., 6, 3) in the base frame and :math:`R b_j` (..., 6, 3)."""
    R = rotation_matrix(q)
    Rb = np.einsum("...ik,jk->...ji", R, plat.platform_anchors)
    d = q[..., None, :3] + Rb - plat.base_anchors
    return d, Rb


def inverse_kinematics(plat: Platform, q: np.ndarray, *, check: bool = False) -> np.ndarray:
    """Leg lengths :math:`l_j = \\lVert p + R b_j - a_j\\rVert` (m), shape ``(..., 6)``.

    With ``check`` a leg length outside its stroke raises :class:`WorkspaceError` naming
    the leg, its length and the stroke (the :class:`Platform` method checks by default).
    """
    q = as_array(q, "pose q")
    with np.errstate(all="ignore"):
        d, _ = leg_vectors(plat, q)
        l = finite_result(np.linalg.norm(d, axis=-1), "inverse kinematics", q)
    if check:
        check_stroke(plat, l, name="inverse kinematics of pose q")
    return l


def _jacobian_parts(plat, q):
    d, Rb = leg_vectors(plat, q)
    l = np.linalg.norm(d, axis=-1)
    u = d / l[..., None]
    E = euler_rate_matrix(q)
    return d, Rb, l, u, E


def jacobian(plat: Platform, q: np.ndarray) -> np.ndarray:
    r"""Platform Jacobian :math:`J = \partial l / \partial q`, shape ``(..., 6, 6)``."""
    q = as_array(q, "pose q")
    with np.errstate(all="ignore"):
        _, Rb, _, u, E = _jacobian_parts(plat, q)
        rot = np.einsum("...jk,...kl->...jl", cross(Rb, u), E)
        return finite_result(np.concatenate([u, rot], axis=-1), "the platform Jacobian", q)


def _anchor_velocity(Rb, E, qd):
    """Velocity of each platform anchor, :math:`\\dot p + \\omega \\times R b_j`, (..., 6, 3)."""
    omega = np.einsum("...ik,...k->...i", E, qd[..., 3:])
    return qd[..., None, :3] + cross(omega[..., None, :], Rb)


def jacobian_dot_times_qd(plat: Platform, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    r"""Velocity-product term :math:`\dot J \dot q` (m/s^2): :math:`\ddot l` at :math:`\ddot q = 0`.

    .. math::

        \ddot l_j = u_j^T \ddot d_j + (\lVert\dot d_j\rVert^2 - (u_j^T\dot d_j)^2)/l_j,\quad
        \ddot d_j = \dot\omega\times Rb_j + \omega\times(\omega\times Rb_j),\quad
        \dot\omega = \dot E\dot\theta .
    """
    q, qd = as_array(q, "pose q"), as_array(qd, "pose rate qd")
    matching_batches("pose q", q, "pose rate qd", qd)
    if q.shape != qd.shape:                   # one state, or a batch of one, broadcast
        lengths = [len(a) for a in (q, qd) if a.ndim == 2]
        n = 0 if 0 in lengths else max(lengths)
        q, qd = np.broadcast_to(q, (n, 6)), np.broadcast_to(qd, (n, 6))
    with np.errstate(all="ignore"):
        _, Rb, l, u, E = _jacobian_parts(plat, q)
        omega = np.einsum("...ik,...k->...i", E, qd[..., 3:])
        omega_dot = np.einsum("...ik,...k->...i", euler_rate_matrix_dot(q, qd), qd[..., 3:])
        dd = _anchor_velocity(Rb, E, qd)
        w = omega[..., None, :]
        ddd = cross(omega_dot[..., None, :], Rb) + cross(w, cross(w, Rb))
        ud = np.sum(u * dd, axis=-1)
        out = np.sum(u * ddd, axis=-1) + (np.sum(dd * dd, axis=-1) - ud**2) / l
    return finite_result(out, "Jdot qd", q)


def check_stroke(plat: Platform, l: np.ndarray, *, name: str = "leg lengths") -> None:
    """Raise :class:`WorkspaceError` if any leg length lies outside its stroke."""
    lo, hi = plat.stroke[:, 0], plat.stroke[:, 1]
    bad = (l < lo - 1e-12) | (l > hi + 1e-12)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        j = idx[-1]
        raise WorkspaceError(f"{name}: leg{j + 1} length {l[tuple(idx)]:.6g} m is outside its "
                             f"stroke [{lo[j]:.6g}, {hi[j]:.6g}] m")


# Forward kinematics works batch-last: pose (6, n), leg vectors (3, 6, n), Jacobian
# (6, 6, n), so that every elementwise operation runs over contiguous rows of n poses.

def _leg_geometry(plat, q: np.ndarray):
    """Anchor offsets :math:`Rb_j` and leg vectors :math:`d_j` (3, 6, n) (m), lengths (6, n) (m)."""
    R = rotation_matrix(q.T).transpose(1, 2, 0)                 # (3, 3, n)
    Rb = np.matmul(plat.platform_anchors, R)                    # Rb[i, j] = R[i, :] . b_j
    d = Rb + (q[:3, None, :] - plat.base_anchors.T[:, :, None])
    return Rb, d, np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _jacobian_from_legs(q: np.ndarray, Rb: np.ndarray, d: np.ndarray, l: np.ndarray) -> np.ndarray:
    """:func:`jacobian`, batch-last (6, 6, n), from the output of :func:`_leg_geometry`."""
    u = d / l
    c = (Rb[1] * u[2] - Rb[2] * u[1], Rb[2] * u[0] - Rb[0] * u[2], Rb[0] * u[1] - Rb[1] * u[0])
    E = euler_rate_matrix(q.T).transpose(1, 2, 0)               # (3, 3, n)
    J = np.empty((6, 6) + l.shape[1:])
    J[:, :3] = u.transpose(1, 0, 2)
    for m in range(3):                                          # ((R b_j) x u_j)^T E
        J[:, 3 + m] = c[0] * E[0, m] + c[1] * E[1, m] + c[2] * E[2, m]
    return J


def _exact_singular_range(J: np.ndarray, q: np.ndarray, condition: float | None = None) -> np.ndarray:
    r"""``[sigma_max, sigma_min]`` (2, n) of each J (6, 6, n) by SVD.

    Raises SingularityError if their ratio :math:`\mathrm{cond}_2 J` exceeds ``condition``
    (default ``defaults["kinematics.singular_condition"]``) for any of the poses ``q`` (6, n).
    """
    condition = resolve("kinematics.singular_condition", condition)
    if not np.all(np.isfinite(J)):
        k = int(np.argwhere(~np.isfinite(J).all(axis=(0, 1)))[0, 0])
        raise ForwardKinematicsError(f"forward kinematics diverged: the platform Jacobian is not "
                                     f"finite at the iterate {q[:, k].tolist()}")
    s = np.linalg.svd(J.transpose(2, 0, 1), compute_uv=False)[:, [0, -1]].T
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = s[0] / s[1]
    if np.any(cond > condition):
        k = int(np.nanargmax(cond))
        raise SingularityError(f"platform Jacobian is singular (cond {cond[k]:.3g} > "
                               f"{condition:.0e}) near pose {q[:, k].tolist()}")
    return s


def _certified_singular_range(J, J_prev, bounds, q, condition: float | None = None) -> np.ndarray:
    r"""Bounds ``[ub >= sigma_max, lb <= sigma_min]`` (2, n) of J (6, 6, n) from J_prev's.

    Weyl: :math:`|\sigma_i(J) - \sigma_i(J_{prev})| \le \lVert J - J_{prev}\rVert_2 \le
    \lVert J - J_{prev}\rVert_F`. Where ``ub / lb`` does not certify
    :math:`\mathrm{cond}_2 J \le` :data:`CERTIFY_FRACTION` x ``condition`` (default
    ``defaults["kinematics.singular_condition"]``), the SVD decides
    (:func:`_exact_singular_range`) and resets the bounds.
    """
    condition = resolve("kinematics.singular_condition", condition)
    D = J - J_prev
    step = np.sqrt((D * D).sum(axis=(0, 1)))
    b = np.stack([bounds[0] + step, bounds[1] - step])
    unsure = ~(b[0] <= CERTIFY_FRACTION * condition * b[1])   # NaN: unsure
    if unsure.any():
        b[:, unsure] = _exact_singular_range(J[..., unsure], q[:, unsure], condition)
    return b


def _start(plat, L: np.ndarray, q0):
    """Initial iterates (N, 6) and whether they are all one pose (default: home)."""
    q0 = plat.home_pose if q0 is None else as_array(q0, "initial pose q0")
    if q0.ndim == 2 and len(q0) not in (1, len(L)):
        raise InputError(f"initial pose q0 has shape {q0.shape} for {len(L)} leg-length vectors: "
                         f"it must have shape (6,), (1, 6) or ({len(L)}, 6)")
    return np.broadcast_to(q0, L.shape).copy(), q0.ndim == 1 or len(q0) == 1


def _not_converged(L, res, it):
    """ForwardKinematicsError for the first pose (column of L, res) still iterating."""
    return ForwardKinematicsError(
        f"forward kinematics did not converge in {it} iterations for "
        f"l = {L[:, 0].tolist()} (residual {np.max(np.abs(res[:, 0])):.3g} m)")


def _common_first_step(q, Rb, d, l, res, condition: float):
    """Newton step (6, n) from n copies of one pose: one Jacobian, one LU, n right-hand sides."""
    J0 = _jacobian_from_legs(q[:, :1], Rb[..., :1], d[..., :1], l[:, :1])
    bounds = np.repeat(_exact_singular_range(J0, q[:, :1], condition), q.shape[1], axis=1)
    return solve(J0[..., 0], res, "platform Jacobian", q[:, 0]), np.broadcast_to(J0, (6, 6, q.shape[1])), bounds


def _newton_step(q, Rb, d, l, res, J_prev, bounds, condition: float):
    """Newton step (6, n), Jacobian (6, 6, n) and its singular-value bounds (2, n)."""
    J = _jacobian_from_legs(q, Rb, d, l)
    bounds = (_exact_singular_range(J, q, condition) if J_prev is None
              else _certified_singular_range(J, J_prev, bounds, q, condition))
    step = solve(J.transpose(2, 0, 1), res.T[..., None], "platform Jacobian", q[:, 0].T)
    return step[..., 0].T, J, bounds


def forward_kinematics(plat: Platform, l: np.ndarray, *, q0: np.ndarray | None = None,
                       tol: float | None = None, max_iterations: int | None = None,
                       singular_condition: float | None = None) -> np.ndarray:
    r"""Pose(s) with leg lengths ``l`` (m) by Newton-Raphson on :math:`l(q) = l^*`.

    Iterates :math:`q \leftarrow q - J(q)^{-1}(l(q) - l^*)` from ``q0`` (default: the
    home pose) until :math:`\max_j |l_j(q) - l_j^*| <` ``tol`` (typically 4-5 iterations
    in the workspace), vectorized over the poses still iterating. From a common start
    (``q0`` one pose) the first step uses one Jacobian for all poses.

    Singularity test: raise when :math:`\mathrm{cond}_2 J = \sigma_{max}/\sigma_{min} >`
    ``singular_condition`` at an iterate, the same rule as an SVD at every iterate, but
    the SVD runs only at the start (once for a common start) and where the Weyl bounds
    carried from the last SVD (:func:`_certified_singular_range`, one Frobenius norm per
    iterate) fail to certify :math:`\mathrm{cond}_2 J \le` :data:`CERTIFY_FRACTION` x
    ``singular_condition``.

    Parameters
    ----------
    plat : Platform
    l : ndarray (6,) or (N, 6)
        Leg lengths (m), inside the stroke.
    q0 : ndarray (6,), (1, 6) or (N, 6), optional
        Starting pose(s) (m, rad); default ``plat.home_pose``.
    tol : float, optional
        Leg-length residual (m) at which a pose is converged; default
        ``defaults["kinematics.fk_tolerance"]`` (1e-12, :mod:`stewart_dyn.core.defaults`).
    max_iterations : int, optional
        Iteration cap; default ``defaults["kinematics.fk_max_iterations"]`` (25).
    singular_condition : float, optional
        Condition-number threshold; default ``defaults["kinematics.singular_condition"]``
        (1e6).

    Returns
    -------
    ndarray (6,) or (N, 6)
        The pose(s) (m, rad). :func:`forward_kinematics_report` also returns the iteration
        counts and residuals.

    Raises
    ------
    WorkspaceError
        A leg length is outside its stroke.
    SingularityError
        :math:`\mathrm{cond}_2(J) >` ``singular_condition`` at an iterate.
    ForwardKinematicsError
        No convergence within ``max_iterations`` iterations.
    """
    return forward_kinematics_report(plat, l, q0=q0, tol=tol, max_iterations=max_iterations,
                                     singular_condition=singular_condition).pose


def forward_kinematics_report(plat: Platform, l: np.ndarray, *, q0: np.ndarray | None = None,
                              tol: float | None = None, max_iterations: int | None = None,
                              singular_condition: float | None = None) -> FKReport:
    """:func:`forward_kinematics` with its iteration counts and residuals.

    Same parameters and exceptions as :func:`forward_kinematics`.

    Returns
    -------
    FKReport
        ``(pose, iterations, residual)``: pose(s) (m, rad), Newton iterations per pose
        (int, or (N,) for a batch) and the leg-length residual (m) at each returned pose.
    """
    limits = (resolve("kinematics.fk_tolerance", tol, "tol"),
              resolve("kinematics.fk_max_iterations", max_iterations, "max_iterations"),
              resolve("kinematics.singular_condition", singular_condition, "singular_condition"))
    l = as_array(l, "leg lengths l")
    check_stroke(plat, l)
    L = np.atleast_2d(l)
    q, shared = _start(plat, L, q0)
    with np.errstate(all="ignore"):
        q, iterations, residual = _newton(plat, L, q, shared, *limits)
    if l.ndim == 1:
        return FKReport(q[0], int(iterations[0]), float(residual[0]))
    return FKReport(q, iterations, residual)


def _newton(plat, L, q, shared, tol: float, max_iterations: int, condition: float):
    """The Newton iterations of :func:`forward_kinematics` from the starts ``q`` (N, 6):
    the poses (N, 6), iteration counts (N,) and residuals (N,) (m)."""
    iterations, residual = np.zeros(len(L), dtype=int), np.zeros(len(L))
    idx, qa, La, J_prev, bounds = np.arange(len(L)), q.T.copy(), L.T.copy(), None, None
    for it in range(max_iterations + 1):
        Rb, d, la = _leg_geometry(plat, qa)
        res = la - La
        worst = np.abs(res).max(axis=0)
        done = worst < tol
        if done.any():
            iterations[idx[done]], residual[idx[done]], q[idx[done]] = it, worst[done], qa[:, done].T
            keep = ~done
            idx, qa, La, res, Rb, d, la = (x[..., keep] for x in (idx, qa, La, res, Rb, d, la))
            if J_prev is not None:
                assert bounds is not None                 # set together with J_prev
                J_prev, bounds = J_prev[..., keep], bounds[:, keep]
        if not len(idx):
            break
        if it == max_iterations:
            raise _not_converged(La, res, it)
        if J_prev is None and shared:
            step, J_prev, bounds = _common_first_step(qa, Rb, d, la, res, condition)
        else:
            step, J_prev, bounds = _newton_step(qa, Rb, d, la, res, J_prev, bounds, condition)
        qa = qa - step
    return q, iterations, residual


def leg_joint_positions(plat: Platform, q: np.ndarray) -> np.ndarray:
    r"""Closed-form loop closure :math:`\theta = \phi(q)`: U angles and prismatic displacement.

    In the U frame (rotation :math:`R_{0j}`) the leg direction is
    :math:`w = R_{0j}^T u_j = R_x(\theta_1)R_y(\theta_2)e_z
    = [\sin\theta_2, -\sin\theta_1\cos\theta_2, \cos\theta_1\cos\theta_2]`, so
    :math:`\theta_2 = \arcsin w_x`, :math:`\theta_1 = \operatorname{atan2}(-w_y, w_z)` and the
    prismatic displacement is :math:`l_j - l_{mid,j}`. Returns ``(..., 6, 3)`` (rad, rad, m).
    """
    q = as_array(q, "pose q")
    d, _ = leg_vectors(plat, q)
    l = np.linalg.norm(d, axis=-1)
    w = np.einsum("jki,...jk->...ji", plat.anchor_rotations, d) / l[..., None]
    theta1 = np.arctan2(-w[..., 1], w[..., 2])
    theta2 = np.arcsin(np.clip(w[..., 0], -1.0, 1.0))
    return np.stack([theta1, theta2, l - plat.mid_stroke_lengths], axis=-1)


def leg_joint_jacobian(plat: Platform, q: np.ndarray) -> np.ndarray:
    r"""Tangent map :math:`S_j = \partial\theta_j/\partial q` of each leg, ``(..., 6, 3, 6)``.

    With :math:`P_j = I - u_j u_j^T`, :math:`\dot w = R_{0j}^T P_j \dot d_j / l_j` and
    :math:`\dot d_j = [I, -[Rb_j]_\times E]\dot q`:
    :math:`\dot\theta_1 = (w_y\dot w_z - w_z\dot w_y)/(w_y^2 + w_z^2)`,
    :math:`\dot\theta_2 = \dot w_x/\cos\theta_2`, :math:`\dot l_j = u_j^T\dot d_j`.
    """
    q = as_array(q, "pose q")
    d, Rb, l, u, E = _jacobian_parts(plat, q)
    R0 = plat.anchor_rotations
    w = np.einsum("jki,...jk->...ji", R0, u)
    eye = np.eye(3)
    P = eye - u[..., :, None] * u[..., None, :]
    Wd = np.einsum("jki,...jkl->...jil", R0, P) / l[..., None, None]   # dw/dd_j
    g1 = np.stack([np.zeros_like(w[..., 0]), -w[..., 2], w[..., 1]], axis=-1)
    g1 /= (w[..., 1] ** 2 + w[..., 2] ** 2)[..., None]
    g2 = np.zeros_like(w)
    g2[..., 0] = 1.0 / np.sqrt(1.0 - w[..., 0] ** 2)
    A = np.stack([np.einsum("...ji,...jik->...jk", g1, Wd),
                  np.einsum("...ji,...jik->...jk", g2, Wd), u], axis=-2)  # (..., 6, 3, 3)
    Dq = np.concatenate([np.broadcast_to(eye, Rb.shape[:-1] + (3, 3)),
                         -skew(Rb) @ E[..., None, :, :]], axis=-1)
    return A @ Dq

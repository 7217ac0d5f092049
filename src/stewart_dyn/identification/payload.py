r"""The platform's payload from recorded poses and leg forces: Pinocchio's regressor, closed chain.

The payload is a rigid body fixed to the platform (the URDF's ``cockpit``, merged by
Pinocchio into the platform body, joint ``platform_roll``). Its 10 standard inertial
parameters, in the platform frame (Pinocchio's order and convention,
``pin.Inertia.toDynamicParameters``):

.. math::

    \pi = [m,\; m c_x,\; m c_y,\; m c_z,\; I_{xx},\; I_{xy},\; I_{yy},\; I_{xz},\; I_{yz},\; I_{zz}]

(kg, kg m, kg m^2), the inertia :math:`I = I_c - m[c]_\times^2` about the platform origin.

Model. The pose chain ``platform_x, _y, _z, _yaw, _pitch, _roll`` has the pose coordinates
:math:`q = [x, y, z, \alpha, \beta, \gamma]` (m, rad) as its joint coordinates, so its joint
velocities are the Euler rates :math:`\dot q` themselves (no free flyer, no map
:math:`\omega = E\dot q` to apply: the chain of 1-DOF joints *is* that map,
:mod:`stewart_dyn.model.rotations`). Eq. 21 with a payload splits into the known mechanism
(platform structure + six legs, :mod:`stewart_dyn.model.dynamics`) and the payload, which is
linear in :math:`\pi`:

.. math::

    J(q)^T f = M_0(q)\ddot q + C_0(q,\dot q)\dot q + G_0(q) + Y(q,\dot q,\ddot q)\,\pi

with :math:`f` the leg forces (N, positive pushing the legs apart), :math:`J = \partial l/\partial q`
and :math:`Y` the platform body's 10 columns of Pinocchio's joint-torque regressor
(``pin.computeJointTorqueRegressor``) at the pose rows: the closed chain's projection
:math:`S^T` (docs/design.md) is the identity on the pose rows and the platform's columns
have no leg rows (the legs are not its ancestors), so :math:`S^T Y_{tree}` is these rows
alone. Stacking the samples, :math:`W\pi = b` with
:math:`b_k = J_k^T f_k - (M_0\ddot q_k + C_0\dot q_k + G_0)`, the known legs' and
structure's terms taken off.

Identifiability. The platform moves in all six coordinates, so the payload is a free body
seen through its full twist and gravity: :math:`W` has full column rank 10 on a trajectory
that rotates about three independent axes and translates, and the base parameters are the
10 standard ones (no regrouping). :func:`identify_payload` checks this on the
column-equilibrated :math:`W` (rank at a relative tolerance :data:`RANK_TOLERANCE`) and, if
it is short, raises :class:`~stewart_dyn.core.exceptions.IdentificationError` naming the
condition number and the parameters a pivoted QR leaves unexcited (a pure heave gives rank
3: :math:`m` from the vertical force, :math:`m c_x, m c_y` from the tilting moments of the
weight and the inertial force).

Estimate: weighted least squares, each pose row (N for x, y, z; N m for the angles)
weighted by :math:`1/\hat\sigma_i`, its residual standard deviation of a first ordinary
fit; standard deviations :math:`\sqrt{\mathrm{diag}(\kappa\hat s^2 (W^T\Omega W)^{-1})}`
with :math:`\kappa` the residual's :func:`integrated_correlation` (samples per independent one).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin
import scipy.linalg

from ..core.exceptions import IdentificationError, InputError
from ..hydraulics import NominalCylinder, ServoHydraulicCylinder
from ..model.split import LinearSplit, linear_split
from ..model.symbolic import SymbolicModel, build_symbolic_model

if TYPE_CHECKING:
    from ..model.platform import Platform

#: Names and units of the 10 standard inertial parameters, Pinocchio's order.
PARAMETERS: tuple[tuple[str, str], ...] = (
    ("mass", "kg"), ("mc_x", "kg m"), ("mc_y", "kg m"), ("mc_z", "kg m"), ("I_xx", "kg m^2"),
    ("I_xy", "kg m^2"), ("I_yy", "kg m^2"), ("I_xz", "kg m^2"), ("I_yz", "kg m^2"), ("I_zz", "kg m^2"))
#: Relative singular-value tolerance of the rank test (pivoted QR of the equilibrated W).
RANK_TOLERANCE = 1.0e-6
#: Frame of the payload in the packaged URDF (the fixed joint to the platform).
PAYLOAD_FRAME = "cockpit_mount"


def payload_inertia(plat: Platform, frame: str = PAYLOAD_FRAME) -> pin.Inertia:
    """The URDF's payload as a ``pin.Inertia`` in the platform frame (the body merged onto
    ``platform_roll`` by the fixed joint ``frame``); InputError if the frame is missing or
    not on the platform."""
    model = plat.model
    if not model.existFrame(frame):
        raise InputError(f"payload frame {frame!r} is not in {plat.urdf_path}; name the fixed joint "
                         "that mounts the payload on the platform")
    fr = model.frames[model.getFrameId(frame)]
    if fr.parentJoint != plat.platform_joint_id:
        raise InputError(f"payload frame {frame!r} hangs on joint {model.names[fr.parentJoint]}, "
                         f"not on the platform ({model.names[plat.platform_joint_id]})")
    return fr.placement.act(fr.inertia)


def _with_platform_body(plat: Platform, body: np.ndarray, payload: np.ndarray, frame: str) -> Platform:
    """A copy of ``plat`` whose platform body has the parameters ``body`` and whose payload
    frame carries ``payload`` (both (10,) in the platform frame)."""
    model = pin.Model(plat.model)
    model.inertias[plat.platform_joint_id] = pin.Inertia.FromDynamicParameters(np.asarray(body, float))
    fid = model.getFrameId(frame)
    fr = model.frames[fid]
    fr.inertia = fr.placement.actInv(pin.Inertia.FromDynamicParameters(np.asarray(payload, float)))
    model.frames[fid] = fr
    return replace(plat, model=model)


def platform_without_payload(plat: Platform, frame: str = PAYLOAD_FRAME) -> Platform:
    r"""The known mechanism: ``plat`` with the payload's :math:`\pi` taken off the platform body
    (the body's parameters are additive; the payload frame then carries nothing)."""
    body = plat.model.inertias[plat.platform_joint_id].toDynamicParameters()
    return _with_platform_body(plat, body - payload_inertia(plat, frame).toDynamicParameters(),
                               np.zeros(10), frame)


def with_payload(plat: Platform, parameters: np.ndarray, frame: str = PAYLOAD_FRAME) -> Platform:
    r"""``plat`` with its payload replaced by the one of ``parameters`` :math:`\pi` (10,), e.g.
    :attr:`PayloadEstimate.parameters`: the model the symbolic model
    (:func:`~stewart_dyn.model.symbolic.build_symbolic_model`), the Eq. 25 split
    (:func:`~stewart_dyn.model.split.linear_split`) and the controllers are built from; the payload
    frame carries the new payload, so :func:`~stewart_dyn.sim.drawn_parameters.payload_reference`
    reads its mass and centre of mass.

    Raises
    ------
    InputError
        If ``parameters`` is not 10 finite numbers or the body would not be physical
        (platform body mass <= 0 or an inertia about the centre of mass that is not
        positive semi-definite).
    """
    pi = np.asarray(parameters, dtype=float)
    if pi.shape != (10,) or not np.all(np.isfinite(pi)):
        raise InputError(f"payload parameters must be 10 finite numbers {[n for n, _ in PARAMETERS]}, "
                         f"got shape {pi.shape}")
    bare = platform_without_payload(plat, frame)
    body = bare.model.inertias[plat.platform_joint_id].toDynamicParameters() + pi
    _check_physical(body, "platform body with the payload")
    return _with_platform_body(bare, body, pi, frame)


def payload_model(plat: Platform, parameters: np.ndarray, cylinder: NominalCylinder, *,
                  hydraulics: ServoHydraulicCylinder | None = None,
                  frame: str = PAYLOAD_FRAME) -> tuple[Platform, SymbolicModel, LinearSplit]:
    r"""The models the controller is designed from, with the payload :math:`\pi` (10,):
    the platform (:func:`with_payload`), its symbolic model (Eq. 21/22) and the Eq. 25 split
    (:func:`~stewart_dyn.model.split.linear_split` with ``cylinder`` and, for its seal friction in
    :math:`F`, ``hydraulics``), whose ``nominal`` (:math:`M_{TL}, C_{TL}, K_{SV}`) the
    controller design reads. A payload change :math:`\Delta\pi` changes
    :math:`M_{TL,j}` by :math:`[J^{-T}\Delta M_P J^{-1}]_{jj}` at the home pose."""
    updated = with_payload(plat, parameters, frame)
    sym = build_symbolic_model(updated)
    return updated, sym, linear_split(updated, sym, cylinder, hydraulics)


def _check_physical(pi: np.ndarray, what: str) -> None:
    if not pi[0] > 0:
        raise InputError(f"{what}: mass {pi[0]:.6g} kg must be > 0")
    eig = np.linalg.eigvalsh(np.asarray(pin.Inertia.FromDynamicParameters(pi).inertia))
    if eig.min() < -1e-9 * max(1.0, abs(eig).max()):
        raise InputError(f"{what}: inertia about the centre of mass has eigenvalue {eig.min():.6g} kg m^2 < 0")


def _pose_batch(x: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 6 or len(arr) == 0:
        raise InputError(f"{name} must have shape (N, 6) with N >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} has non-finite entries (first at sample {np.argwhere(~np.isfinite(arr))[0, 0]})")
    return arr


def payload_regressor(plat: Platform, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    r""":math:`Y(q, \dot q, \ddot q)`, shape ``(N, 6, 10)``: the generalized forces (N, N m) at
    the pose coordinates per unit :math:`\pi` (module docstring), from
    ``pin.computeJointTorqueRegressor`` of the tree, the platform body's columns at the pose
    rows. The legs' joints stay at zero: they are not the platform's ancestors, its columns
    do not depend on them. Gravity is the model's."""
    q, qd, qdd = (_pose_batch(a, n) for a, n in ((q, "pose q"), (qd, "pose rate qd"),
                                                 (qdd, "pose acceleration qdd")))
    if not len(q) == len(qd) == len(qdd):
        raise InputError(f"q, qd, qdd must have one length, got {len(q)}, {len(qd)}, {len(qdd)}")
    model, data = plat.model, plat.create_data()
    rows, k = plat.pose_v_index, plat.platform_joint_id - 1
    theta, v, a = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    out = np.empty((len(q), 6, 10))
    for n in range(len(q)):
        theta[rows], v[rows], a[rows] = q[n], qd[n], qdd[n]
        out[n] = pin.computeJointTorqueRegressor(model, data, theta, v, a)[rows, 10 * k:10 * k + 10]
    return out


def payload_forces(bare: Platform, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   leg_forces: np.ndarray) -> np.ndarray:
    r""":math:`b = J^T f - (M_0\ddot q + C_0\dot q + G_0)` (N, N m), shape ``(N, 6)``: what the
    leg forces ``leg_forces`` :math:`f` (N) do at the pose coordinates beyond the known
    mechanism ``bare`` (:func:`platform_without_payload`), whose Eq. 21 terms come from its
    symbolic model (:func:`~stewart_dyn.model.symbolic.build_symbolic_model`, mapped over the samples)."""
    q, qd, qdd, f = (_pose_batch(a, n) for a, n in ((q, "pose q"), (qd, "pose rate qd"),
                                                    (qdd, "pose acceleration qdd"), (leg_forces, "leg forces")))
    sym = build_symbolic_model(bare)
    x, xd, xdd, u = (ca.SX.sym(n, 6) for n in ("q", "qd", "qdd", "f"))
    rhs = sym["jacobian"](x).T @ u - sym["mass_matrix"](x) @ xdd - sym["bias"](x, xd) - sym["gravity"](x)
    fn = ca.Function("payload_forces", [x, xd, xdd, u], [rhs]).map(len(q))
    return np.asarray(fn(q.T, qd.T, qdd.T, f.T)).T


@dataclass(frozen=True)
class PayloadEstimate:
    r"""An identified payload (platform frame, SI units).

    Attributes
    ----------
    parameters, std : ndarray (10,)
        :math:`\pi` (:data:`PARAMETERS`) and its standard deviations.
    condition : float
        Condition number of the column-equilibrated, row-weighted regressor :math:`W`.
    condition_raw : float
        Condition number of :math:`W` as it is (mixed units, for comparison).
    rank : int
        Numerical rank of :math:`W` (10: every standard parameter identifiable).
    relative_residual : float
        :math:`\lVert W\hat\pi - b\rVert / \lVert b\rVert` (weighted).
    row_sigma : ndarray (6,)
        Residual standard deviation per pose row (N, N, N, N m, N m, N m), the weights' inverse.
    samples : int
    extra : dict
        ``{name: (value, std)}`` of the ``extra`` columns of :func:`identify_payload`.
    correlation : float
        :func:`integrated_correlation` of the residual, applied to the standard deviations.
    """

    parameters: np.ndarray
    std: np.ndarray
    condition: float
    condition_raw: float
    rank: int
    relative_residual: float
    row_sigma: np.ndarray
    samples: int
    extra: dict[str, tuple[float, float]] = field(default_factory=dict)
    correlation: float = 1.0

    @property
    def mass(self) -> float:
        """Payload mass (kg)."""
        return float(self.parameters[0])

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (m, platform frame), :math:`(mc)/m`."""
        return self.parameters[1:4] / self.parameters[0]

    @property
    def inertia(self) -> pin.Inertia:
        """The payload as a ``pin.Inertia`` (``.inertia`` about its centre of mass, kg m^2)."""
        return pin.Inertia.FromDynamicParameters(np.asarray(self.parameters, float))

    def as_dict(self) -> dict[str, float]:
        """``{name_unit: value, name_unit_std: std}`` plus the fit's figures, plain floats."""
        out: dict[str, float] = {}
        for (name, unit), value, std in zip(PARAMETERS, self.parameters, self.std):
            key = f"{name}_{unit.replace(' ', '_').replace('^', '')}"
            out[key], out[f"{key}_std"] = float(value), float(std)
        out.update(condition=self.condition, condition_raw=self.condition_raw, rank=float(self.rank),
                   relative_residual=self.relative_residual, samples=float(self.samples))
        return out


def regressor_condition(Y: np.ndarray, weights: np.ndarray | None = None) -> tuple[float, float, int]:
    r"""``(cond, cond_raw, rank)`` of the stacked :math:`W` (``Y`` (N, 6, k)): ``cond`` after
    weighting the rows by ``weights`` (6,) and scaling each column to unit norm (the
    condition number that does not depend on the parameters' units), ``rank`` at
    :data:`RANK_TOLERANCE` of its largest singular value (a column below 1e-8 of the largest
    counts as zero); ``cond`` is infinite when the rank is short."""
    w = np.ones(6) if weights is None else np.asarray(weights, float)
    W = (Y * w[None, :, None]).reshape(-1, Y.shape[-1])
    norms = _column_norms(W)
    s_raw = np.linalg.svd(W, compute_uv=False)
    s = np.linalg.svd(W / np.where(norms > 0, norms, 1.0) * (norms > 0), compute_uv=False)
    rank = int(np.sum(s > RANK_TOLERANCE * s[0]))
    if rank < W.shape[1]:
        return np.inf, float(s_raw[0] / s_raw[-1]) if s_raw[-1] > 0 else np.inf, rank
    return (float(s[0] / s[-1]) if s[-1] > 0 else np.inf,
            float(s_raw[0] / s_raw[-1]) if s_raw[-1] > 0 else np.inf, rank)


def _column_norms(W: np.ndarray) -> np.ndarray:
    """Column norms of ``W``, those below 1e-8 of the largest (rounding: unexcited) as 0."""
    norms = np.linalg.norm(W, axis=0)
    return np.where(norms > 1e-8 * norms.max(), norms, 0.0)


def _unexcited(W: np.ndarray, rank: int, names: list[str]) -> list[str]:
    """The parameters the motion leaves unexcited or dependent: those a pivoted QR of the
    equilibrated ``W`` puts after its rank, or (full rank, ill-conditioned) the largest entry
    of the weakest right singular vector."""
    norms = _column_norms(W)
    Wn = W / np.where(norms > 0, norms, 1.0) * (norms > 0)
    if rank < W.shape[1]:
        _, _, piv = scipy.linalg.qr(Wn, mode="economic", pivoting=True)
        return [names[i] for i in sorted(piv[rank:])]
    return [names[int(np.argmax(np.abs(np.linalg.svd(Wn)[2][-1])))]]


def integrated_correlation(residual: np.ndarray) -> float:
    r""":math:`\kappa = 1 + 2\sum_{k\ge1}\rho_k` of a residual ``(N, 6)`` (its autocorrelation
    summed up to the first negative lag, averaged over the six rows, at least 1): the number
    of consecutive samples per independent one, by which the white-residual covariance of a
    least-squares estimate is too small."""
    r = residual - residual.mean(axis=0)
    n = len(r)
    spec = np.fft.rfft(r, 2 * n, axis=0)
    acf = np.fft.irfft(spec * np.conj(spec), axis=0)[:n]
    acf = acf / np.where(acf[0] > 0, acf[0], 1.0)
    kappas = []
    for col in acf.T:
        negative = np.flatnonzero(col[1:] < 0)
        stop = int(negative[0]) + 1 if len(negative) else n
        kappas.append(1.0 + 2.0 * float(col[1:stop].sum()))
    return max(1.0, float(np.mean(kappas)))


def identify_payload(plat: Platform, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     leg_forces: np.ndarray, *, bare: Platform | None = None,
                     extra: np.ndarray | None = None, extra_names: tuple[str, ...] = (),
                     max_condition: float = 1.0e4) -> PayloadEstimate:
    r"""Identify the payload's :math:`\pi` from samples of the pose ``q`` (m, rad), its rates
    ``qd``, accelerations ``qdd`` and the leg forces ``leg_forces`` (N), each ``(N, 6)``
    (module docstring: :math:`W\pi = b`, weighted least squares).

    ``plat`` is the model whose payload is replaced (its mechanism without the payload,
    :func:`platform_without_payload`, is the known part; or give ``bare``). ``extra``
    ``(N, 6, k)``: further unknown-coefficient columns of generalized force (N, N m per unit
    coefficient, e.g. the legs' friction levels mapped by :math:`J^T`), estimated with
    :math:`\pi` and named ``extra_names`` (:attr:`PayloadEstimate.extra`). The standard
    deviations are those of a white residual times :func:`integrated_correlation` of the
    residual (filtered or otherwise correlated samples).

    Raises
    ------
    IdentificationError
        If :math:`W` is rank deficient or its (equilibrated) condition number exceeds
        ``max_condition``: the message names the condition number, the rank and the
        parameters the motion does not excite.
    """
    bare = platform_without_payload(plat) if bare is None else bare
    Y = payload_regressor(bare, q, qd, qdd)
    names = [n for n, _ in PARAMETERS] + list(extra_names)
    if extra is not None:
        extra = np.asarray(extra, float)
        if extra.shape[:2] != Y.shape[:2] or extra.ndim != 3 or len(extra_names) != extra.shape[2]:
            raise InputError(f"identify_payload: extra must be (N, 6, k) = ({len(Y)}, 6, {len(extra_names)}) "
                             f"with one name per column, got {extra.shape}")
        Y = np.concatenate([Y, extra], axis=2)
    k = Y.shape[2]
    b = payload_forces(bare, q, qd, qdd, leg_forces)
    cond, cond_raw, rank = regressor_condition(Y)
    if rank < k or not cond <= max_condition:
        missing = _unexcited(Y.reshape(-1, k), rank, names)
        raise IdentificationError(
            f"payload regressor: rank {rank} of {k}, condition number {cond:.3g} (limit {max_condition:.3g}); "
            f"the motion does not excite {', '.join(missing)}: rotate about all three axes and translate "
            "(e.g. design_excitation)")
    sigma = _row_sigma(Y, b, np.ones(6))
    sigma = _row_sigma(Y, b, 1.0 / sigma)       # a second pass: the weights from the weighted fit
    w = 1.0 / sigma
    W, rhs = (Y * w[None, :, None]).reshape(-1, k), (b * w).reshape(-1)
    theta, *_ = np.linalg.lstsq(W, rhs, rcond=None)
    r = W @ theta - rhs
    kappa = integrated_correlation(r.reshape(-1, 6))
    std = np.sqrt(np.diag(kappa * (r @ r / max(len(rhs) - k, 1)) * np.linalg.inv(W.T @ W)))
    cond_w, _, _ = regressor_condition(Y, w)
    return PayloadEstimate(theta[:10], std[:10], cond_w, cond_raw, rank,
                           float(np.linalg.norm(r) / np.linalg.norm(rhs)), sigma, len(q),
                           extra=dict(zip(extra_names, zip(theta[10:].tolist(), std[10:].tolist()))),
                           correlation=kappa)


def _row_sigma(Y: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Residual standard deviation per pose row of the fit weighted by ``w`` (6,)."""
    W, rhs = (Y * w[None, :, None]).reshape(-1, Y.shape[2]), (b * w).reshape(-1)
    theta, *_ = np.linalg.lstsq(W, rhs, rcond=None)
    res = np.einsum("nik,k->ni", Y, theta) - b
    return np.maximum(res.std(axis=0), 1e-12 * max(1.0, float(np.abs(b).max())))


__all__ = ["PARAMETERS", "RANK_TOLERANCE", "PAYLOAD_FRAME", "PayloadEstimate", "payload_inertia",
           "platform_without_payload", "with_payload", "payload_model", "payload_regressor", "payload_forces",
           "regressor_condition", "integrated_correlation", "identify_payload"]

r"""The complete model of Eq. 24 and its linear/nonlinear split, Eq. 25.

With the leg-space dynamics of Eq. 22 (:mod:`stewart_dyn.model.symbolic`) and the nominal
cylinder of Eq. 23 (:class:`~stewart_dyn.hydraulics.NominalCylinder`):

.. math::

    M_T(q)\ddot l + C_T(q,\dot q)\dot l + G_T(q) = K_{SV}U_A,\qquad
    M_T = \tilde M_P + M_A,\; C_T = \tilde C_P + C_A,\; G_T = \tilde G_P \quad (24)

    M_{TL}\ddot l + C_{TL}\dot l + F = K_{SV}U_A \quad (25)

:math:`M_{TL}, C_{TL}` are the constant, decoupled part at the home pose:
:math:`M_{TL} = \mathrm{diag}(\tilde M_P(q_0)) + M_A` and
:math:`C_{TL} = \mathrm{diag}(\tilde C_P(q_0, 0)) + C_A = C_A` (the mechanism has no
velocity-proportional term at rest). :math:`F` is all the rest: configuration-dependent
and coupling inertia :math:`(M_T(q) - M_{TL})\ddot l`, Coriolis/centrifugal
:math:`\tilde C_P\dot l`, gravity :math:`G_T` and, for the servo-hydraulic cylinder, seal
friction. The mechanism does not depend on the direction of motion, so
:math:`M_{TL}, C_{TL}` are the same for expansion and retraction; so is :math:`K_{SV}` for
Eq. 26 (the default cylinder), for which the split is exact in both directions.

Direction convention (Table 1's: one :math:`C_A`, the direction's velocity gain in
:math:`K_{SV}`): a cylinder whose retraction velocity gain is :math:`r` times the
expansion one (the flow-switched cylinder of :mod:`stewart_dyn.hydraulics.linear`, and the
valve's equivalent, :attr:`~stewart_dyn.sim.plant_config.PlantConfig.equivalent_cylinder`) gets
:math:`K_{SV,r} = r K_{SV}` at the same :math:`M_{TL}, C_{TL}`. That is the valve loop
identification measures (a flow source behind the main-stage lag: :math:`C_{TL}/M_{TL}` the
main stage's pole and :math:`K_{SV}/C_{TL}` the velocity gain, per direction). For the
flow-switched *simulation* cylinder, whose retraction row is
:math:`M\ddot l + (C_A/r)\dot l = K_{SV}U_A`, it matches damping and velocity gain but
gives :math:`M_{TL}/K_{SV,r}` :math:`1/r` (23 %) above the plant's.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..hydraulics import NominalCylinder, ServoHydraulicCylinder, friction_force
from .nominal import DIRECTIONS, NominalModel

#: Proportional gain (V/m) of the identification loop of the default platform: with
#: the Eq. 26 cylinder's K_SV = 90.9 N/V it gives the loop stiffness K = 23.3 kN/m that the
#: paper's Table 1 implies (M_TL omega_n^2 = 90.8 x 16^2).
IDENTIFICATION_GAIN = 256.0
#: Proportional gain (V/m) of the identification loop on the experiment plant's
#: proportional-valve rig: with its velocity gain of 0.045 (m/s)/V a loop gain of 10 1/s,
#: which puts the P loop at omega_n = 14.5 rad/s, zeta = 0.69 expanding
#: (:mod:`stewart_dyn.hydraulics.valves`).
EXPERIMENT_GAIN = 220.0


def complete_model(sym, cylinder: NominalCylinder) -> ca.Function:
    r"""Eq. 24: ``(q, qd) -> (M_T, C_T ld, G_T)`` (kg, N, N)."""
    q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    Mt, Ct_ld, Gt = sym["leg_space"](q, qd)
    ld = sym["jacobian"](q) @ qd
    return ca.Function("complete_model", [q, qd],
                       [Mt + cylinder.m_a * ca.DM.eye(6), Ct_ld + cylinder.c_a * ld, Gt],
                       ["q", "qd"], ["M_T", "C_T_ld", "G_T"])


@dataclass(frozen=True)
class LinearSplit:
    """The split of Eq. 25 for one platform and cylinder.

    Attributes
    ----------
    nominal : NominalModel
        Per-leg, per-direction :math:`M_{TL}` (kg), :math:`C_{TL}` (N s/m), :math:`K_{SV}` (N/V).
    F : casadi.Function
        ``(q, qd, ldd) -> F`` (N), the disturbance term of Eq. 25.
    coupling_inertia : ndarray (6, 6)
        :math:`M_T(q_0) - M_{TL}`: the off-diagonal inertia at home that goes into F (kg).
    """

    nominal: NominalModel
    F: ca.Function
    coupling_inertia: np.ndarray

    def reference(self, gain: float = IDENTIFICATION_GAIN) -> dict:
        """``{(cylinder 1..6, direction): (omega_n, zeta, M_TL, C_TL)}`` of :meth:`table`:
        what an identification at loop gain ``gain`` should find (its comparison input)."""
        return {(r["cylinder"], r["direction"]): (r["omega_n"], r["zeta"], r["m_tl"], r["c_tl"])
                for r in self.table(gain)}

    def table(self, gain: float = IDENTIFICATION_GAIN) -> list[dict]:
        r"""Rows like the paper's Table 1 for a P loop of gain ``gain`` (V/m):
        :math:`\omega_n = \sqrt{K/M_{TL}}`, :math:`\zeta = C_{TL}/(2\sqrt{K M_{TL}})`,
        :math:`K = gain\cdot K_{SV}`."""
        rows = []
        nm = self.nominal
        for j in range(6):
            for k, d in enumerate(DIRECTIONS):
                K = gain * nm.k_sv[j, k]
                m, c = nm.m_tl[j, k], nm.c_tl[j, k]
                rows.append({"cylinder": j + 1, "direction": d, "omega_n": np.sqrt(K / m),
                             "zeta": c / (2 * np.sqrt(K * m)), "m_tl": m, "c_tl": c, "k_sv": nm.k_sv[j, k]})
        return rows


def linear_split(plat, sym, cylinder: NominalCylinder,
                 hydraulics: ServoHydraulicCylinder | None = None) -> LinearSplit:
    """Compute the split of Eq. 25 at the platform's home pose (see the module docstring).

    ``hydraulics``, if given, adds its seal friction to F.
    """
    q0, zero = plat.home_pose, np.zeros(6)
    M_T, C_T_ld, G_T = complete_model(sym, cylinder)(q0, zero)
    M_T = np.array(M_T)
    m_tl = np.diag(M_T).copy()
    Ct = np.array(sym["leg_space_coriolis"](q0, zero))
    c_tl = np.diag(Ct) + cylinder.c_a
    r = cylinder.retraction_velocity_ratio
    k_sv = np.column_stack([np.full(6, cylinder.k_sv), np.full(6, r * cylinder.k_sv)])
    nominal = NominalModel(np.repeat(m_tl[:, None], 2, 1), np.repeat(c_tl[:, None], 2, 1), k_sv,
                           source="analytic split of Eq. 25 at the home pose")
    q, qd, ldd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("ldd", 6)
    Mq, Cq_ld, Gq = complete_model(sym, cylinder)(q, qd)
    ld = sym["jacobian"](q) @ qd
    F = Mq @ ldd + Cq_ld + Gq - ca.DM(m_tl) * ldd - ca.DM(c_tl) * ld
    if hydraulics is not None:
        F = F + friction_force(hydraulics, ld)
    F_fun = ca.Function("F", [q, qd, ldd], [F], ["q", "qd", "ldd"], ["F"])
    return LinearSplit(nominal, F_fun, M_T - np.diag(m_tl))


def format_table(rows: list[dict]) -> str:
    """A markdown table in the layout of the paper's Table 1."""
    lines = ["| cylinder | direction | omega_n (rad/s), zeta | M_TL (kg), C_TL (N s/m) |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['cylinder'] if r['direction'] == 'expansion' else ''} | {r['direction']} "
                     f"| {r['omega_n']:.1f}, {r['zeta']:.2f} | {r['m_tl']:.1f}, {r['c_tl']:.1f} |")
    return "\n".join(lines)


#: Field names (units in the name) of :func:`table_records`, from the keys of :meth:`LinearSplit.table`.
RECORD_FIELDS = {"cylinder": "cylinder", "direction": "direction", "omega_n": "omega_n_rad_per_s",
                 "zeta": "zeta", "m_tl": "m_tl_kg", "c_tl": "c_tl_n_s_per_m", "k_sv": "k_sv_n_per_v"}


def table_records(rows: list[dict], gain: float) -> list[dict]:
    """The rows of :meth:`LinearSplit.table` with units in the field names and the loop
    gain ``gain`` (V/m) in each row (``kp_v_per_m``), plain Python numbers."""
    out = []
    for r in rows:
        rec: dict[str, str | int | float] = {"kp_v_per_m": float(gain)}
        for key, name in RECORD_FIELDS.items():
            v = r[key]
            rec[name] = v if isinstance(v, str) else (int(v) if key == "cylinder" else float(v))
        out.append(rec)
    return out


def format_csv(rows: list[dict], gain: float) -> str:
    """:func:`table_records` as CSV (header line, one row per cylinder and direction)."""
    records = table_records(rows, gain)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(records[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(records)
    return buf.getvalue().rstrip("\n")


def format_json(rows: list[dict], gain: float) -> str:
    """:func:`table_records` as JSON: ``{"pose": "home", "kp_v_per_m": gain, "rows": [...]}``."""
    return json.dumps({"pose": "home", "kp_v_per_m": float(gain),
                       "rows": table_records(rows, gain)}, indent=2)

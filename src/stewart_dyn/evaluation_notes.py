"""Report text of the evaluation's spread, offsets and robustness condition.

Every sentence is built from a :class:`~stewart_dyn.evaluation.PlantEvaluation`: medians
over the noise seeds, differences stated against the paired per-seed spread
(:func:`~stewart_dyn.metrics.compared`), and the SMCSPO designs that violate Section 3.1's
robustness condition :math:`K \\ge k_1^2/\\varepsilon_o` named.
"""

from __future__ import annotations

from .evaluation import PlantEvaluation
from .metrics import compared


def difference(ev: PlantEvaluation, a: str, b: str, metric: str = "rms_error_mm", unit: str = "mm",
               digits: int = 2) -> str:
    """Run ``a`` against run ``b`` of ``ev`` in ``metric``: the medians over the noise seeds,
    the paired difference's 90 % interval and whether it exceeds the spread
    (:func:`~stewart_dyn.metrics.compared`)."""
    return compared(ev.per_seed[a][metric], ev.per_seed[b][metric], unit=unit, digits=digits)


def spread_note(evs: dict[str, PlantEvaluation]) -> str:
    """How many seeds each run has and how wide the spread of the RMS error is."""
    parts = []
    for kind, ev in evs.items():
        widths = [m["rms_error_mm_p95"] - m["rms_error_mm_p05"] for m in ev.metrics.values()]
        parts.append(f"{kind} plant widest 90 % interval of the RMS error {max(widths):.3g} mm")
    return (f"Every run over {next(iter(evs.values())).seeds} sensor-noise seeds (one batch; a noise-free "
            "sensor is deterministic and runs once): the table gives medians and, with _p05/_p95, the "
            "5th-95th percentiles over seeds; offset = the mean error per leg over the motion (leg mean of "
            "|offset| and the worst leg), dynamic = the RMS of the error minus its per-leg mean; a difference "
            "between two runs is stated as beyond the noise spread only where the 90 % interval of the paired "
            "per-seed differences excludes 0. " + "; ".join(parts) + ".")


def robustness_note(evs: dict[str, PlantEvaluation]) -> str:
    """The SMCSPO designs that violate Sec. 3.1's K >= k1^2/eps_o (column robust_condition)."""
    bad = sorted({f"{label} (K eps_o/k1^2 = {m['robustness_ratio']:.2g})" for ev in evs.values()
                  for label, m in ev.metrics.items() if m.get("robust_condition") == 0.0})
    if not bad:
        return "Every SMCSPO design meets the robustness condition K >= k1^2/eps_o (Section 3.1)."
    return ("Designs that VIOLATE the robustness condition K >= k1^2/eps_o of Section 3.1 (column "
            "robust_condition = 0; evaluated as designed): " + ", ".join(bad) + ".")


def display_rows(rows: list[dict], plant: str) -> list[dict]:
    """The tracking table's rows of ``plant`` for the report: each metric with a 90 %
    interval as one cell ``"median [p05, p95]"`` (the CSV keeps the three columns)."""
    out = []
    for row in rows:
        if row["plant"] != plant:
            continue
        cells: dict = {}
        for key, value in row.items():
            if key.endswith(("_p05", "_p95")) and key[:-4] in row:
                continue
            if f"{key}_p05" in row:
                cells[f"{key} [90 %]"] = f"{value:.4g} [{row[key + '_p05']:.4g}, {row[key + '_p95']:.4g}]"
            else:
                cells[key] = value
        out.append(cells)
    return out


def ga_robustness_note(ev: PlantEvaluation | None, run: str) -> str:
    """Whether the GA's design (evaluated as ``run``) meets K >= k1^2/eps_o (Section 3.1)."""
    m = ev.metrics.get(run) if ev is not None else None
    if m is None or m.get("robust_condition") is None:
        return ""
    verdict = "meets" if m["robust_condition"] == 1.0 else "VIOLATES"
    return (f"The design at this lambda_d {verdict} the robustness condition K >= k1^2/eps_o of Section 3.1 "
            f"(K eps_o/k1^2 = {m['robustness_ratio']:.2g}).")


__all__ = ["difference", "display_rows", "ga_robustness_note", "robustness_note", "spread_note"]

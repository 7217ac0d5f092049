"""Report text of the evaluation's spread, offsets and robustness condition.

Every sentence is built from a :class:`~stewart_dyn.evaluation.PlantEvaluation`: medians
over the noise seeds, differences stated against the paired per-seed spread
(:func:`~stewart_dyn.metrics.compared`), and the SMCSPO designs that violate Section 3.1's
robustness condition :math:`K \\ge k_1^2/\\varepsilon_o` named.
"""

from __future__ import annotations


from .evaluation import PAPER_SMC, PlantEvaluation
from .metrics import compared, paired_difference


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


#: The rows a verdict compares: the practitioner's SMC baselines and the Eq. 18 SMCSPO designs.
SMC_ROWS = ("SMC", "SMC filtered", PAPER_SMC)
SMCSPO_ROWS = ("SMCSPO", "SMCSPO paper design")
#: Diagnostic rows whose effect on SMCSPO's RMS error the verdict ranks (the modelling
#: choices the result rests on).
CHOICE_ROWS = ("SMCSPO no delay", "SMCSPO delay 1.5 periods", "SMCSPO stale sensor",
               "SMCSPO stale sensor, unpaired", "SMCSPO without dead-band compensation", "SMCSPO zero-lap valve",
               "SMCSPO ideal sensor", "SMCSPO flow-switched valve", "SMCSPO analytic nominal", "SMCSPO beta=0")


#: The modelling alternatives under which SMCSPO is compared with the filtered SMC (rows
#: ``"SMCSPO <choice>"`` and ``"SMC filtered <choice>"``).
ALTERNATIVES = ("no delay", "delay 1.5 periods", "without dead-band compensation", "zero-lap valve",
                "flow-switched valve")


def _best(ev: PlantEvaluation, labels, metric: str) -> str:
    present = [k for k in labels if k in ev.metrics]
    return min(present, key=lambda k: ev.metrics[k][metric])


def verdict_row(ev: PlantEvaluation) -> dict:
    """One plant's verdict from its tracking table: the best controller on RMS error and on
    input activity (total variation per leg), SMCSPO against the best SMC baseline (medians
    over the noise seeds, the paired difference's 90 % interval), and the modelling choices
    that move SMCSPO's error most (the diagnostic rows of :data:`CHOICE_ROWS`)."""
    m = ev.metrics
    ga = tuple(k for k in m if k.startswith("SMCSPO") and k.endswith("GA"))
    candidates = SMC_ROWS + SMCSPO_ROWS + ga
    smc = _best(ev, SMC_ROWS, "rms_error_mm")
    mid, lo, hi = paired_difference(ev.per_seed["SMCSPO"]["rms_error_mm"], ev.per_seed[smc]["rms_error_mm"])
    beyond = lo > 0.0 or hi < 0.0
    effects = sorted(((k, m[k]["rms_error_mm"] - m["SMCSPO"]["rms_error_mm"]) for k in CHOICE_ROWS if k in m),
                     key=lambda kv: -abs(kv[1]))[:3]
    best_err, best_tv = _best(ev, candidates, "rms_error_mm"), _best(ev, candidates, "input_total_variation_V")
    return {"plant": ev.plant,
            "best on RMS error": f"{best_err} ({m[best_err]['rms_error_mm']:.3f} mm)",
            "best on input activity": f"{best_tv} ({m[best_tv]['input_total_variation_V']:.0f} V)",
            "SMCSPO (lambda_d design)": f"{m['SMCSPO']['rms_error_mm']:.3f} mm, {m['SMCSPO']['input_total_variation_V']:.0f} V",
            "best SMC": f"{smc}: {m[smc]['rms_error_mm']:.3f} mm, {m[smc]['input_total_variation_V']:.0f} V",
            "SMCSPO - best SMC (RMS)": (f"{mid:+.3f} mm [{lo:+.3f}, {hi:+.3f}], "
                                        f"{'beyond' if beyond else 'within'} the noise spread"),
            "largest effects on SMCSPO (RMS change)": "; ".join(f"{k.removeprefix('SMCSPO ')} {d:+.3f} mm"
                                                                for k, d in effects),
            "SMCSPO - SMC filtered under alternatives (RMS)": "; ".join(
                f"{c}: {m[f'SMCSPO {c}']['rms_error_mm'] - m[f'SMC filtered {c}']['rms_error_mm']:+.3f} mm"
                for c in ALTERNATIVES if f"SMCSPO {c}" in m and f"SMC filtered {c}" in m)}


def verdict_note(rows: list[dict]) -> str:
    """One sentence per plant from :func:`verdict_row`."""
    parts = []
    for r in rows:
        better = "SMCSPO" if r["SMCSPO - best SMC (RMS)"].startswith("-") else "the best SMC"
        parts.append(f"{r['plant']}: {better} tracks better (SMCSPO - best SMC {r['SMCSPO - best SMC (RMS)']}); "
                     f"best on error {r['best on RMS error']}, on input activity {r['best on input activity']}; "
                     f"what moves SMCSPO most: {r['largest effects on SMCSPO (RMS change)']}"
                     + (f"; SMCSPO - SMC filtered under the alternatives: "
                        f"{r['SMCSPO - SMC filtered under alternatives (RMS)']}"
                        if r["SMCSPO - SMC filtered under alternatives (RMS)"] else ""))
    return ("Which controller is better, by how much, and on what it rests (generated from the tracking table; "
            "medians over the noise seeds, every controller designed on its plant's identified model at the "
            "scenario's lambda_d unless the label names a GA): " + ". ".join(parts) + ".")


__all__ = ["verdict_row", "verdict_note", "difference", "display_rows", "ga_robustness_note", "robustness_note", "spread_note"]

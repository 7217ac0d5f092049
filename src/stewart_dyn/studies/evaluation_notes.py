"""Report text of the evaluation: the verdict, the spread, offsets and robustness
condition, and the notes on each modelling choice (delay, gravity feed-forward, valve lap,
direction, chattering, design, compensation).

Every sentence is built from a :class:`~stewart_dyn.studies.evaluation.PlantEvaluation`: medians
over the noise seeds, differences stated against the paired per-seed spread
(:func:`~stewart_dyn.sim.metrics.compared`), and the SMCSPO designs that violate Section 3.1's
robustness condition :math:`K \\ge k_1^2/\\varepsilon_o` named.
"""

from __future__ import annotations

import numpy as np

from .evaluation import PAPER_SMC, PlantEvaluation, lead_coefficient
from ..sim.metrics import SPREAD_PERCENTILES, compared, paired_difference, percentiles


def difference(ev: PlantEvaluation, a: str, b: str, metric: str = "rms_error_mm", unit: str = "mm",
               digits: int = 2) -> str:
    """Run ``a`` against run ``b`` of ``ev`` in ``metric``: the medians over the noise seeds,
    the paired difference's 90 % interval and whether it exceeds the spread
    (:func:`~stewart_dyn.sim.metrics.compared`)."""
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


def _seed_spread(ev: PlantEvaluation, label: str, key: str = "rms_error_mm") -> str:
    """``", seeds 5-95 % lo-hi"`` of run ``label``'s per-seed ``key`` (mm), ``""`` for one seed."""
    values = ev.per_seed.get(label, {}).get(key)
    if values is None or np.size(values) < 2:
        return ""
    lo, hi = percentiles(values, SPREAD_PERCENTILES)
    return f", seeds {SPREAD_PERCENTILES[0]:g}-{SPREAD_PERCENTILES[1]:g} % {lo:.3f}-{hi:.3f}"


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
            "best on RMS error": f"{best_err} ({m[best_err]['rms_error_mm']:.3f} mm{_seed_spread(ev, best_err)})",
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


def direction_note(ev: PlantEvaluation) -> str:
    """What the direction of the cylinders does: on the simulation plant the flow-switched
    variant against Eq. 26 (which has none), on the experiment plant the retraction column of
    the nominal model."""
    m = ev.metrics
    if "SMCSPO flow-switched valve" in m:
        return (f"Eq. 26 has one spool constant, so the simulation plant has no direction switch; with the "
                f"flow-switched variant (the velocity gain per direction, the holding force continuous) SMCSPO "
                f"{difference(ev, 'SMCSPO flow-switched valve', 'SMCSPO', digits=3)} against Eq. 26, SMC "
                f"{difference(ev, 'SMC flow-switched valve', 'SMC', digits=3)}.")
    text = (f"The plant retracts in {100 * m['SMCSPO']['retraction_fraction']:.0f} % of the motion's samples; "
            f"SMCSPO's direction estimate agrees with the plant's in "
            f"{100 * m['SMCSPO']['direction_agreement']:.0f} %")
    if "SMCSPO expansion only" in m:
        text += (f"; with the expansion column in both directions SMCSPO "
                 f"{difference(ev, 'SMCSPO expansion only', 'SMCSPO', digits=3)} against the identified columns")
    return text + "."


def gravity_note(ev: PlantEvaluation) -> str:
    """The practitioner's SMC (gravity feed-forward where the cylinders are force sources)
    against the paper's bare Eq. 27: offset and dynamic error apart."""
    m = ev.metrics
    if PAPER_SMC not in m:
        return ""

    def split(label: str) -> str:
        return f"{m[label]['offset_mean_mm']:.3f} / {m[label]['dynamic_rms_mm']:.3f} mm"

    ff = ev.gains["SMC"].gravity_ff
    text = (f"{ev.plant} plant, offset (legs' mean |mean error|) / dynamic RMS: SMC as built here "
            f"({'with' if ff else 'without'} the model's gravity feed-forward) {split('SMC')}, the paper's bare "
            f"Eq. 27 {split(PAPER_SMC)}, SMCSPO {split('SMCSPO')}")
    if "SMC gravity feed-forward" in m:
        text += (f"; the feed-forward forced on {split('SMC gravity feed-forward')}: a valve-driven cylinder holds "
                 "the weight with its chamber pressures at a centred spool, so f_g/K_SV drives the legs")
    return text + "."


def lap_note(ev: PlantEvaluation, lap: float, dead_band: float) -> str:
    """The valve's land overlap: the rig's, compensated (the default) and not, and a
    zero-lapped valve."""
    m = ev.metrics
    if "SMCSPO zero-lap valve" not in m:
        return ""
    return (f"Valve lap {100 * lap:.0f} % of the spool stroke, a dead band of {dead_band:.2f} V that every "
            f"controller compensates by default (inverse dead band, control.deadband): SMC "
            f"{m['SMC']['rms_error_mm']:.3f} mm, SMCSPO {m['SMCSPO']['rms_error_mm']:.3f} mm RMS. Without the "
            f"compensation SMC {difference(ev, 'SMC without dead-band compensation', 'SMC', digits=3)}, SMCSPO "
            f"{difference(ev, 'SMCSPO without dead-band compensation', 'SMCSPO', digits=3)}; with a zero-lapped "
            f"valve SMC {difference(ev, 'SMC zero-lap valve', 'SMC', digits=3)}, SMCSPO "
            f"{difference(ev, 'SMCSPO zero-lap valve', 'SMCSPO', digits=3)}.")


def chattering_note(ev: PlantEvaluation) -> str:
    """The SMC's input activity, attributed by the ideal-sensor and filtered-velocity runs."""
    m = ev.metrics
    tv = {k: m[k]["input_total_variation_V"] for k in ("SMC", "SMC ideal sensor", "SMC filtered", "SMCSPO")}
    text = (f"Input total variation per leg: SMC (raw backward difference) {tv['SMC']:.0f} V; the same with "
            f"an ideal sensor (no noise or quantization) {tv['SMC ideal sensor']:.0f} V; with the filtered "
            f"velocity estimate {tv['SMC filtered']:.0f} V (RMS error filtered vs raw "
            f"{difference(ev, 'SMC filtered', 'SMC', digits=3)}); SMCSPO {tv['SMCSPO']:.0f} V, "
            f"{m['SMCSPO']['rms_error_mm']:.2f} mm. ")
    if tv["SMC ideal sensor"] < 0.5 * tv["SMC"]:
        return text + ("The ideal sensor removes most of the SMC's extra input activity: it is the sensor noise "
                       "amplified by the raw difference (1/T = 100 1/s), not a limit cycle; the valve's slow "
                       "main stage filters it, so there is no chattering of the rod.")
    return text + ("The ideal sensor does not remove it, so it is not caused by sensor noise: the raw "
                   "difference's gain at high frequency acting on the valve dynamics makes a limit cycle.")


def servo_note(ev: PlantEvaluation) -> str:
    """The second rig: the same SMC with a high-bandwidth servo valve (second table)."""
    m = ev.metrics
    return (f"Second table, the {ev.plant} rig (a 80 Hz servo valve, nominal from the analytic split): SMC "
            f"{m['SMC']['rms_error_mm']:.2f} mm RMS with input total variation {m['SMC']['input_total_variation_V']:.0f} V "
            f"({m['SMC ideal sensor']['input_total_variation_V']:.0f} V with an ideal sensor), filtered "
            f"{m['SMC filtered']['rms_error_mm']:.2f} mm / {m['SMC filtered']['input_total_variation_V']:.0f} V, SMCSPO "
            f"{m['SMCSPO']['rms_error_mm']:.2f} mm / {m['SMCSPO']['input_total_variation_V']:.0f} V: "
            + ("the raw-difference SMC chatters with the fast valve (the paper's Fig. 9 picture), not with the "
               "slow one." if m["SMC ideal sensor"]["input_total_variation_V"] > 5 * m["SMCSPO"]["input_total_variation_V"]
               else "no chattering on this rig either."))


def delay_note(evs: dict[str, PlantEvaluation], delay: int, dt: float) -> str:
    """The effect of the loop delay and its placement on tracking: the lead an unpaired stale
    reading causes, both plants."""
    parts = []
    for kind, ev in evs.items():
        def rms(label: str, m: dict = ev.metrics) -> str:
            return f"{m[label]['rms_error_mm']:.2f}"

        unpaired = ev.results["SMCSPO stale sensor, unpaired"]
        parts.append(f"{kind} plant SMCSPO {rms('SMCSPO')} mm RMS with the plant's delay, "
                     f"{rms('SMCSPO no delay')} mm without; as a stale sensor {rms('SMCSPO stale sensor')} mm "
                     f"(reference paired, one-step predictor), {rms('SMCSPO stale sensor, no predictor')} mm "
                     f"paired only, {rms('SMCSPO stale sensor, unpaired')} mm unpaired (lead coefficient "
                     f"{lead_coefficient(unpaired, delay, dt):.2f}); with a half-period computation delay on top "
                     f"{rms('SMCSPO delay 1.5 periods')} mm; SMC {rms('SMC')} mm, {rms('SMC no delay')} mm without "
                     f"the delay, {rms('SMC delay 1.5 periods')} mm with 1.5 periods, stale sensor "
                     f"{rms('SMC stale sensor')} mm paired, {rms('SMC stale sensor, unpaired')} mm unpaired")
    return ("The loop delay (docs/design.md, 'The loop delay'): by default the command computed from the reading "
            "at a tick acts one period later; a stale sensor instead delivers the previous sample. A loop that "
            "drives a reading one period old to the current reference (unpaired) leads the motion by one period, "
            "an error e = c ldot_d T with c = 1 if that is all of it (the lead coefficient, least squares over "
            "the motion). " + "; ".join(parts) + ".")


def design_note(evs: dict[str, PlantEvaluation]) -> str:
    """The compensated design against the paper's (Table 2) on both plants."""
    return "Design, SMCSPO RMS error with the compensated design vs the paper's: " + "; ".join(
        f"{kind} plant {difference(ev, 'SMCSPO', 'SMCSPO paper design', digits=3)}"
        for kind, ev in evs.items()) + "."


def compensation_note(ev: PlantEvaluation) -> str:
    """Fig. 8 measured: beta = 1 against beta = 0."""
    m = ev.metrics
    return (f"{ev.plant} plant, beta = 1 vs beta = 0: RMS {difference(ev, 'SMCSPO', 'SMCSPO beta=0', digits=3)}; "
            f"offset (leg mean of |mean error|) {m['SMCSPO']['offset_mean_mm']:.3f} vs "
            f"{m['SMCSPO beta=0']['offset_mean_mm']:.3f} mm, dynamic RMS {m['SMCSPO']['dynamic_rms_mm']:.3f} vs "
            f"{m['SMCSPO beta=0']['dynamic_rms_mm']:.3f} mm.")

__all__ = ["chattering_note", "compensation_note", "delay_note", "design_note", "difference", "direction_note",
           "display_rows", "ga_robustness_note", "gravity_note", "lap_note", "robustness_note", "servo_note",
           "spread_note", "verdict_note", "verdict_row"]

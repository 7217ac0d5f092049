r"""The example recorded experiment: Table 1's leg-1 expansion loop as a rig would record it.

A P-controlled cylinder with Table 1's leg-1 rows (expansion: :math:`M_{TL}` = 90.8 kg,
:math:`C_{TL}` = 2034.1 N s/m, :math:`K = K_p K_{SV}` = 23245 N/m; the retraction row applies
if the rod ever reverses) driven by the default TSP experiment on a 15 mm/s ramp, sampled at
100 Hz with 0.02 mm RMS position noise, written in the format of :mod:`.recorded` with its
metadata and an extra ``valve_v`` column (the P controller's output :math:`K_p (r - y)`, V).
``identification/data/example_leg1_expansion.csv`` is this file with the default seed; a
notebook opened outside the repository writes it afresh (:func:`example_csv`).
"""

from __future__ import annotations

from pathlib import Path

from .recorded import write_recorded_csv
from .signal import ExperimentDesign
from .testsystems import K_TABLE1, TABLE1_KP, CylinderLoop, table1_parameters

__all__ = ["EXAMPLE_CSV", "example_csv", "write_example_recording"]

#: Where the example lies in a clone of the repository (relative to its root).
EXAMPLE_CSV = Path("identification", "data", "example_leg1_expansion.csv")


def write_example_recording(path: str | Path, seed: int = 2002) -> Path:
    """Write the example experiment (module docstring) to ``path``; returns the path."""
    design = ExperimentDesign().for_direction("expansion", 0.015)
    system = CylinderLoop(table1_parameters(1, "expansion"), table1_parameters(1, "retraction"),
                          fs=design.fs, noise_rms=2e-5, seed=seed)
    u = design.command()
    y = system(u)
    meta = {"description": "Table 1 leg 1, 2nd-order P loop, 0.02 mm RMS noise (synthetic)",
            "fs_hz": design.fs, "n_period": design.n_period, "n_settle": design.n_settle,
            "direction": "expansion", "loop_gain_n_per_m": K_TABLE1["expansion"],
            "kp_v_per_m": TABLE1_KP, "true_m_tl_kg": 90.8, "true_c_tl_n_s_m": 2034.1}
    return write_recorded_csv(path, design.time(), u, y, meta, extra={"valve_v": TABLE1_KP * (u - y)})


def example_csv(start: str | Path, fallback: str | Path) -> Path:
    """The example CSV of the clone that ``start`` (a folder) lies in, found by walking up to
    :data:`EXAMPLE_CSV`; outside a clone, the same recording written to ``fallback``."""
    start = Path(start).resolve()
    for root in (start, *start.parents):
        if (root / EXAMPLE_CSV).is_file():
            return root / EXAMPLE_CSV
    return write_example_recording(fallback)

"""Soak: the Monte-Carlo study over thousands of drawn plants under memory and
file-descriptor accounting (issue 27, item 3).

After every unit (one compiled batch of plants) the study's per-unit callback samples the
process's resident set (``VmRSS`` of /proc/self/status), the Python heap traced by
:mod:`tracemalloc` and the open descriptors (/proc/self/fd). After a warm-up (the first
units build and load the compiled rollout) none may grow beyond a stated bound: the heap
by no more than the study's own results (15 float64 metrics per plant and run, kept for
the summary and the checkpoint) plus 4 MiB, the resident set by 32 MiB, the descriptors
not at all. The reference is shortened (0.3 s hold + 1 s motion) so that 2000 plants run
in minutes; the per-unit work is otherwise the study's.

``STEWART_DYN_SOAK_PLANTS`` sets the number of plants (default 2000).
"""

from __future__ import annotations

import os
import time
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from stewart_dyn.model.platform import Platform
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import paper_roll_translation
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.studies.robustness.spread import PlantSpread
from stewart_dyn.studies.robustness.study import METRICS, StudyInputs, run_study, study_runs

PLANTS = int(os.environ.get("STEWART_DYN_SOAK_PLANTS", "2000"))
BATCH = 40
WARMUP = 3                  # units before the baseline
HEAP_SLACK = 4 * 2**20      # bytes
RSS_BOUND = 32 * 2**20      # bytes


def rss_bytes() -> int:
    """The resident set of this process (VmRSS, /proc/self/status)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def study_inputs(n_plants: int) -> StudyInputs:
    """The robustness stage's inputs (experiment plant, analytic nominal, SMCSPO at the
    scenario's design) on a short reference."""
    scenario = load_scenario().with_changes("reference", duration=1.0, hold=0.3, ramp=0.3)
    plat = Platform.from_urdf()
    spread = PlantSpread.from_toml(None)
    config = replace(PlantConfig.for_evaluation("experiment", scenario.plant.delay, valve=scenario.plant.valve),
                     spread=spread)
    nominal = linear_split(plat, build_symbolic_model(plat), config.equivalent_cylinder).nominal
    runs = {"SMCSPO": study_runs(scenario.design, scenario.design.lambda_d, scenario.design.mode)["SMCSPO"]}
    plants = spread.draw(n_plants, 13, hydraulics=config.hydraulics, platform=plat)
    return StudyInputs(config, spread, plants, nominal, scenario.design,
                       paper_roll_translation(plat, **scenario.reference.as_kwargs()), runs, seed=1)


@pytest.mark.slow
def test_a_long_study_does_not_grow_in_memory_or_descriptors(tmp_path):
    inputs = study_inputs(PLANTS)
    samples: list[tuple[float, int, int, int]] = []      # (time, rss, traced heap, fds) after each unit
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        result = run_study(inputs, scenarios=("fig6",), batch=BATCH, out=tmp_path, platform=None,
                           log=lambda line: samples.append((time.perf_counter() - t0, rss_bytes(),
                                                            tracemalloc.get_traced_memory()[0], open_fds())))
    finally:
        tracemalloc.stop()
    units = -(-PLANTS // BATCH)
    assert len(samples) == units and len(result.metrics[("SMCSPO", "fig6")]["rms_mm"]) == PLANTS
    t, rss, heap, fds = (np.array(c) for c in zip(*samples))
    results_bytes = 8 * len(METRICS) * PLANTS
    heap_growth, rss_growth = heap[-1] - heap[WARMUP - 1], rss.max() - rss[WARMUP - 1]
    print(f"\nsoak: {PLANTS} plants, {units} units of {BATCH} in {t[-1]:.0f} s "
          f"({np.median(np.diff(t[WARMUP - 1:])):.2f} s per unit); after unit {WARMUP}: RSS "
          f"{rss[WARMUP - 1] / 2**20:.1f} MiB -> max {rss.max() / 2**20:.1f} MiB (+{rss_growth / 2**20:.2f}), "
          f"traced heap {heap[WARMUP - 1] / 2**20:.2f} -> {heap[-1] / 2**20:.2f} MiB "
          f"(+{heap_growth / 2**10:.0f} KiB, results {results_bytes / 2**10:.0f} KiB), fds {fds.min()}..{fds.max()}")
    assert heap_growth <= results_bytes + HEAP_SLACK
    assert rss_growth <= RSS_BOUND
    assert fds[WARMUP - 1:].max() <= fds[WARMUP - 1]

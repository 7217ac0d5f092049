"""The Monte-Carlo study locally, in two number formats, and on a dask cluster of separate
processes: throughput, agreement and bit-identical results.

    python benchmarks/robustness_cluster.py [--plants 40] [--batch 40] [--workers 2]
                                            [--hydraulic-step rk4] [--port 8799]

Draws ``--plants`` experiment plants (``data/robustness.toml``, the scenario's seed), builds
the study's inputs as ``stewart-dyn robustness`` does (without its GA pair: SMC raw and
filtered, SMCSPO at Eq. 18 and at the scenario's lambda_d), and runs
:func:`stewart_dyn.studies.robustness.study.run_study`:

* locally (one process, its rollouts on the loop's threads) in float64 at 4 lanes (the
  study's lanes before this release), in float64 as wide as the CPU's registers
  (:func:`~stewart_dyn.studies.robustness.study.study_lanes`, the packaged ``[robustness]
  precision``) and in mixed lanes (the plant's right-hand side in float32,
  :mod:`stewart_dyn.sim.mixed`), each once to compile or load and once timed; printed: the
  wall times, their ratios and whether the two float64 widths agree to the bit, and the
  largest per-plant difference of each metric between mixed and float64 (RMS, peak, input
  TV, status) against the plant-to-plant spread (its 10-90 % range);
* on a cluster started as a user would, ``dask scheduler --host 127.0.0.1`` and
  ``--workers`` processes ``dask worker tcp://127.0.0.1:PORT --nthreads 1`` (separate
  processes, each loading the compiled rollouts from the shared cache), in the packaged
  format;

and prints the wall time of each, the units' compute seconds per worker process (the
``seconds`` each unit measured where it ran) as plants per second per worker, the
extrapolation to 10,000 plants (linear in the plants: every unit is one batch of the same
size; for these four runs and for the six of ``reproduce``'s study, whose GA pair adds two
SMCSPO runs), and whether every metric of every run and scenario is bit-identical between
the cluster and the local run (NaN where both are NaN). The processes it starts are stopped
at the end (by their pid). ``--hydraulic-step`` runs the plant with another step of the held
hydraulics (:attr:`stewart_dyn.sim.plant_config.PlantConfig.hydraulic_step`, ``ros2`` at 1 ms).

Measured numbers are in the README's benchmark section (regenerated with this script).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import time
import warnings

import numpy as np

from stewart_dyn import Platform
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.control import RobustnessWarning
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.studies.robustness.spread import PlantSpread
from stewart_dyn.studies.robustness import study as study_module
from stewart_dyn.studies.robustness.study import SCENARIOS, StudyInputs, run_study, study_runs
from stewart_dyn.model.trajectory import paper_roll_translation

#: The study size the target is stated for.
TARGET_PLANTS = 10_000


def study_inputs(plat, n_plants: int, hydraulic_step: str, precision: str = "float64") -> StudyInputs:
    """The study's inputs as :func:`stewart_dyn.studies.robustness.stage.robustness_stage` builds
    them, on ``n_plants`` drawn plants, the GA pair left out; the controllers' nominal model the
    Eq. 25 split of the plant's equivalent cylinder (``stewart-dyn robustness`` without
    ``--identification``)."""
    scenario = load_scenario()
    spread = PlantSpread.from_toml(scenario.robustness.spread or None)
    config = dataclasses.replace(PlantConfig.for_evaluation("experiment", scenario.plant.delay,
                                                            valve=scenario.plant.valve), spread=spread)
    if hydraulic_step != "rk4":
        config = dataclasses.replace(config, plant_dt=config.multibody_dt, hydraulic_step=hydraulic_step)
    reference = paper_roll_translation(plat, **scenario.reference.as_kwargs())
    runs = study_runs(scenario.design, float(scenario.design.lambda_d), scenario.tuning.design_mode)
    plants = spread.draw(n_plants, scenario.robustness.seed, hydraulics=config.hydraulics, platform=plat)
    nominal = linear_split(plat, build_symbolic_model(plat), config.equivalent_cylinder).nominal
    return StudyInputs(config, spread, plants, nominal, scenario.design, reference, runs,
                       seed=int(scenario.tuning.seed), precision=precision)


def start_cluster(port: int, workers: int) -> list[subprocess.Popen]:
    """A scheduler and ``workers`` single-thread worker processes on 127.0.0.1."""
    env = os.environ | {"PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    time.sleep(3.0)
    procs += [subprocess.Popen(["dask", "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--host",
                                "127.0.0.1", "--no-dashboard", "--name", f"w{i}"], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for i in range(workers)]
    from distributed import Client        # optional dependency (the benchmark needs it)
    with Client(f"tcp://127.0.0.1:{port}", timeout="30s") as client:
        client.wait_for_workers(workers, timeout=60)
    return procs


def timed_study(inputs: StudyInputs, batch: int, scheduler: str | None):
    """``(result, wall seconds)`` of the study's both scenarios."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobustnessWarning)     # the study counts them
        result = run_study(inputs, scenarios=SCENARIOS, batch=batch, scheduler=scheduler)
    return result, time.perf_counter() - t0


def identical(a, b) -> bool:
    """Every metric of every (run, scenario) bit-identical (NaN where both are NaN)."""
    return all(np.array_equal(a.metrics[k][m], b.metrics[k][m], equal_nan=True)
               for k in a.metrics for m in a.metrics[k])


def format_differences(a, b) -> str:
    """The largest per-plant difference of each metric between two studies, over every run
    and scenario, beside the plants' 10-90 % range of that metric in ``a``."""
    parts = []
    for m, unit in (("rms_mm", "mm"), ("peak_mm", "mm"), ("tv_V", "V")):
        diff = max(float(np.nanmax(np.abs(a.metrics[k][m] - b.metrics[k][m]))) for k in a.metrics)
        spread = min(float(np.subtract(*np.nanpercentile(a.metrics[k][m], [90, 10]))) for k in a.metrics)
        parts.append(f"{m} {diff:.2e} {unit} (smallest 10-90 % range over the plants {spread:.3g} {unit})")
    status = sum(int(np.sum(a.metrics[k]["status"] != b.metrics[k]["status"])) for k in a.metrics)
    return "; ".join(parts) + f"; status differs in {status} runs"


def extrapolated(seconds: float, n_plants: int, n_runs: int) -> str:
    """Minutes for 10,000 plants, with these runs and with reproduce's six."""
    per_plant = seconds / n_plants
    return (f"{TARGET_PLANTS} plants {TARGET_PLANTS * per_plant / 60:.1f} min with these {n_runs} runs, "
            f"{TARGET_PLANTS * per_plant * 6 / n_runs / 60:.1f} min with reproduce's 6 (extrapolated, linear)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plants", type=int, default=40)
    ap.add_argument("--batch", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--port", type=int, default=8799)
    ap.add_argument("--hydraulic-step", choices=("rk4", "ros2", "rodas3"), default="rk4")
    args = ap.parse_args()
    plat = Platform.from_urdf()
    precision = load_scenario().robustness.precision
    inputs = {p: study_inputs(plat, args.plants, args.hydraulic_step, p) for p in ("float64", "mixed")}
    base = inputs["float64"]
    n_runs = len(base.runs)
    n_traj = args.plants * n_runs * 2                      # the disturbance units run a twin
    print(f"load average {os.getloadavg()[0]:.1f} at start, {os.cpu_count()} cores; {args.plants} plants, "
          f"{n_runs} runs x {len(SCENARIOS)} scenarios ({n_traj} trajectories of "
          f"{base.reference.t[-1]:.1f} s), batch {args.batch}, hydraulic step {base.config.hydraulic_step} at "
          f"{base.config.plant_dt * 1e3:g} ms; the packaged precision {precision!r}, float64 at "
          f"{study_module.study_lanes('float64')} lanes")
    rows = {"float64 x4 (the former width)": ("float64", 4),         # distinct names on any CPU
            f"float64 x{study_module.study_lanes('float64')} (the default)": ("float64", None), "mixed": ("mixed", None)}
    local = {}
    for name, (p, lanes) in rows.items():
        native = study_module.study_lanes
        study_module._LOOPS.clear()                        # the loops of the previous row's width
        if lanes is not None:                              # the former width, for the comparison
            study_module.study_lanes = lambda precision, lanes=lanes: lanes
        try:
            timed_study(inputs[p], args.batch, None)       # compile or load before timing
            local[name] = timed_study(inputs[p], args.batch, None)
        finally:
            study_module.study_lanes = native
        print(f"local, {name}: {local[name][1]:.1f} s wall, {args.plants / local[name][1]:.2f} plants/s -> "
              + extrapolated(local[name][1], args.plants, n_runs))
    (a4, t4), (an, tn), (am, tm) = local.values()
    print(f"float64 at {study_module.study_lanes('float64')} lanes against 4: {t4 / tn:.2f}x faster, results "
          f"bit-identical: {identical(a4, an)}; mixed against float64 x4: {t4 / tm:.2f}x faster, largest per-plant "
          f"difference: {format_differences(a4, am)}")
    default = an if precision == "float64" else am
    procs = start_cluster(args.port, args.workers)
    try:
        address = f"tcp://127.0.0.1:{args.port}"
        timed_study(inputs[precision], args.batch, address)     # the workers compile or load
        remote, t_remote = timed_study(inputs[precision], args.batch, address)
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    compute = remote.seconds
    print(f"cluster ({args.workers} worker processes, 1 thread each, {precision}): {t_remote:.1f} s wall, "
          f"{args.plants / t_remote:.2f} plants/s -> {extrapolated(t_remote, args.plants, n_runs)}; unit compute "
          f"{compute:.1f} s over {remote.timed_units} units: {args.plants / compute:.2f} plants/s per worker")
    print(f"results bit-identical to the local run: {identical(default, remote)}")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()

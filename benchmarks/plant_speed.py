"""Closed-loop plant speed against MuJoCo's batched rollout of the exported MJCF.

    python benchmarks/plant_speed.py [--trajectories 40] [--seconds 10]

Prints, for one run on this machine: microseconds per plant step per trajectory for a
batch of trajectories at 1 kHz (simulation plant: multibody with leg inertia + nominal
cylinders, RK4; experiment plant: + servo-hydraulics, RK4 at its own step), the compile
time, and MuJoCo's ``rollout`` of the same mechanism (exported MJCF, RK4 at 1 kHz, 2
threads, open-loop leg forces) with the ratio. Our plants also run the 100 Hz leg-space
PD controller in the loop; MuJoCo's rollout runs open loop.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from stewart_dyn import Platform
from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.plant import PlantConfig
from stewart_dyn.simulate import ClosedLoop
from stewart_dyn.trajectory import pose_sine


def reference(plat, n: int, seconds: float):
    t = np.arange(0.0, seconds, 0.01)
    rng = np.random.default_rng(0)
    amp = rng.uniform(0.0, 1.0, (n, 6)) * np.array([0.03, 0.03, 0.03, 0.05, 0.05, 0.05])
    return pose_sine(plat, t, amp, rng.uniform(0.1, 0.5, (n, 6)))


def time_plant(plat, config, ref, n_steps: int) -> tuple[float, float]:
    hold = plat.leg_space_dynamics(plat.home_pose, np.zeros(6))[2] / 6546.0
    kp, kd = (20.0, 0.5) if config.kind == "simulation" else (20.0, 0.0)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["STEWART_DYN_CACHE"] = cache  # measure a cold compile
        loop = ClosedLoop(plat, config, leg_pd_controller(kp, kd, feedforward=hold), block=8)
        loop.compiled
        compile_s = loop.compile_seconds
        t0 = time.perf_counter()
        res = loop.run(ref)
        run_s = time.perf_counter() - t0
    assert np.all(res.status == 0), res.status
    return run_s / (n_steps * ref.n_trajectories) * 1e6, compile_s


def time_mujoco(plat, n: int, n_steps: int, threads: int = 2, tolerance: float | None = None) -> float:
    import mujoco
    from mujoco import rollout
    from stewart_dyn.mjcf import mjcf_string
    model = mujoco.MjModel.from_xml_string(mjcf_string(plat, timestep=1e-3, integrator="RK4"))
    if tolerance is not None:
        model.opt.tolerance = tolerance
    data = [mujoco.MjData(model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data[0], state0, spec)
    hold = plat.inverse_dynamics(plat.home_pose, np.zeros(6), np.zeros(6))
    t = np.arange(n_steps) * 1e-3
    ctrl = hold + 50.0 * np.sin(2 * np.pi * 0.5 * t)[None, :, None] * np.ones((n, 1, 6))
    rollout.rollout(model, data, np.tile(state0, (n, 1)), ctrl[:, :10], persistent_pool=True)
    t0 = time.perf_counter()
    rollout.rollout(model, data, np.tile(state0, (n, 1)), ctrl, persistent_pool=True)
    return (time.perf_counter() - t0) / (n * n_steps) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    plat = Platform.from_urdf()
    ref = reference(plat, args.trajectories, args.seconds)
    n_steps = int(round(args.seconds * 1000))
    mj = time_mujoco(plat, args.trajectories, n_steps)
    mj_default = time_mujoco(plat, args.trajectories, n_steps, tolerance=1e-8)
    print(f"batch: {args.trajectories} trajectories x {args.seconds:g} s at 1 kHz "
          f"({n_steps} steps each), {os.cpu_count()} cores")
    print(f"MuJoCo rollout (RK4, 2 threads, open loop), exported MJCF (tolerance 1e-12): "
          f"{mj:8.2f} us/step/trajectory")
    print(f"MuJoCo rollout, MuJoCo's default solver tolerance 1e-8:                    "
          f"{mj_default:8.2f} us/step/trajectory (ratios below use this one)")
    mj = mj_default
    for config in (PlantConfig.simulation(), PlantConfig.experiment()):
        us, compile_s = time_plant(plat, config, ref, n_steps)
        sub = config.substeps // 10
        print(f"stewart-dyn {config.kind:10s} plant (RK4 at {1 / config.plant_dt:.0f} Hz, "
              f"{sub} substep(s) per ms): {us:8.2f} us/ms-step/trajectory, compile {compile_s:5.1f} s, "
              f"MuJoCo/ours = {mj / us:5.2f}")


if __name__ == "__main__":
    main()

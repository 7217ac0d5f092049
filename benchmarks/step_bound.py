"""What bounds the experiment plant's hydraulic sub-step (issue 26, item 1), measured.

    python benchmarks/step_bound.py [--variant default] [--valve proportional] [--steps 0.2 0.25 0.333 0.5 1]
                                    [--runs 8] [--seconds 10] [--no-fig6] [--spectrum] [--ga 16]

For a seal-friction variant of the experiment plant (``default``: the tanh model;
``veps10``: its smoothing velocity x10; ``no-stribeck``: F_S = F_C; ``lugre``: the LuGre seal,
``PlantConfig.seal_friction``; ``lugre-no-stribeck``), the multirate plant (multibody terms
held over 1 ms, RK4 sub-steps, or the exponential step with LuGre: ETDRK4, or Lawson's RK6 with
``--hydraulic-step rk6``) at each sub-step (ms)
against the single-rate plant of the same variant at 0.05 ms:

* the PD runs of ``benchmarks/plant_speed.py``'s closed-loop accuracy rows (leg PD, kp 20,
  100 Hz, sinusoidal pose references, noise seed 0): whether every run ran to the end and the
  largest leg-length deviation at the 100 Hz instants, per run;
* the Fig. 6 SMCSPO run of ``tests/test_step_convergence.py`` (the evaluation plant);
* with ``--ga N``, a GA population of N designs of the experiment plant's tuning;
* with ``--spectrum``, the reference's legs between the 100 Hz instants (each period
  re-integrated at 0.05 ms from the recorded state and command, checked against the next
  recorded state): the rms and peak of their content above 50 Hz (a 4th-order Butterworth
  high-pass, forward-backward), per 1 s window, and the largest spectral lines; and from three
  of its states, the command held (no controller, no noise) for 1.5 s: whether that content
  stays (an oscillation that sustains itself) or decays.

Numbers measured with it (load 4-7 on 2 cores) are in ``PlantConfig.experiment``'s docstring.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
import warnings

import casadi as ca
import numpy as np
from scipy.signal import butter, sosfiltfilt

sys.path.insert(0, os.path.dirname(__file__))
import plant_speed  # noqa: E402  (the PD runs of its accuracy rows)

from stewart_dyn import Platform  # noqa: E402
from stewart_dyn.control import build_controller  # noqa: E402
from stewart_dyn.hydraulics.lugre import LuGreFriction  # noqa: E402
from stewart_dyn.model.split import linear_split  # noqa: E402
from stewart_dyn.model.symbolic import build_symbolic_model  # noqa: E402
from stewart_dyn.model.trajectory import paper_roll_translation  # noqa: E402
from stewart_dyn.scenario.loader import load_scenario  # noqa: E402
from stewart_dyn.sim.integrators import rk_step  # noqa: E402
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics  # noqa: E402
from stewart_dyn.sim.simulate import ClosedLoop  # noqa: E402
from stewart_dyn.studies.evaluation import RUNS, run_gains  # noqa: E402
from stewart_dyn.control import RobustnessWarning  # noqa: E402
from stewart_dyn.tuning.fitness import RolloutFitness  # noqa: E402
from stewart_dyn.tuning.settings import TuningSettings  # noqa: E402

REFERENCE_DT = 5e-5
VARIANTS = ("default", "veps10", "no-stribeck", "lugre", "lugre-no-stribeck")


def variant(config: PlantConfig, name: str, step: str = "rk4", friction: float = 1.0) -> PlantConfig:
    """``config`` with the seal friction of the variant ``name`` (module docstring), its Coulomb
    and static levels times ``friction`` (1.3: the spread's upper bound), and the held
    hydraulics' method ``step`` (``PlantConfig.hydraulic_step``: "rk4" or "rk6")."""
    hyd = config.hydraulics
    hyd = dataclasses.replace(hyd, coulomb_friction=friction * hyd.coulomb_friction,
                              static_friction=friction * hyd.static_friction)
    if name == "veps10":
        hyd = dataclasses.replace(hyd, friction_smoothing_velocity=10 * hyd.friction_smoothing_velocity)
    if name.endswith("no-stribeck"):
        hyd = dataclasses.replace(hyd, static_friction=hyd.coulomb_friction)
    seal = LuGreFriction() if name.startswith("lugre") else None
    return dataclasses.replace(config, hydraulics=hyd, seal_friction=seal, hydraulic_step=step)


def pd_runs(plat, config: PlantConfig, steps: list[float], runs: int, seconds: float):
    """The reference rollout and, per sub-step, ``(status, per-run deviation)``."""
    ref = plant_speed.closed_loop_reference(plat, runs, seconds)
    single = dataclasses.replace(config, plant_dt=REFERENCE_DT, multibody_dt=None, hydraulic_step="rk4")
    fine = plant_speed.closed_loop(plat, single, 2, 4).run(ref, seed=0)
    out = {}
    for h in steps:
        res = plant_speed.closed_loop(plat, dataclasses.replace(config, plant_dt=h), 2, 4).run(ref, seed=0)
        out[h] = (res.status, np.abs(res.l - fine.l).max(axis=(1, 2)))
    return fine, out


def fig6_run(plat, name: str, steps: list[float], valve: str = "proportional",
             step: str = "rk4") -> dict[float, float | str]:
    """Per sub-step the Fig. 6 SMCSPO run's largest leg-length deviation from 0.05 ms (m), or
    the outcome of a run that stopped."""
    scenario = load_scenario()
    base = variant(PlantConfig.for_evaluation("experiment", scenario.plant.delay, valve=valve), name, step)
    nominal = linear_split(plat, build_symbolic_model(plat), base.equivalent_cylinder).nominal
    ref = paper_roll_translation(plat, **{**scenario.reference.as_kwargs(), "hold": 1.0})
    gains = run_gains(RUNS["SMCSPO"], scenario.design, nominal, base.control_dt)

    def lengths(cfg):
        res = ClosedLoop(plat, cfg, build_controller("smcspo", gains), block=1).run(ref, seed=1)
        return res.l[0] if res.status[0] == 0 else res.status_text()[0]

    fine = lengths(dataclasses.replace(base, plant_dt=REFERENCE_DT, multibody_dt=None, hydraulic_step="rk4"))
    assert not isinstance(fine, str), f"the reference stopped: {fine}"
    out: dict[float, float | str] = {}
    for h in steps:
        legs = lengths(dataclasses.replace(base, plant_dt=h))
        out[h] = legs if isinstance(legs, str) else float(np.abs(legs - fine).max())
    return out


def ga_population(plat, name: str, steps: list[float], designs: int, seed: int, step: str = "rk4") -> None:
    """A GA population of the experiment plant's tuning (SMCSPO designs uniform over the GA's
    bounds, its 13 s reference) at each sub-step against the single-rate plant at 0.05 ms:
    outcomes, leg-length deviations and the fitness' relative difference, the best design."""
    settings = TuningSettings(plant="experiment")
    lo, hi = settings.bounds
    X = np.random.default_rng(seed).uniform(lo, hi, (designs, len(lo)))
    rows = {}
    for h in [REFERENCE_DT, *steps]:
        fitness = RolloutFitness(settings, platform=plat)
        config = variant(dataclasses.replace(fitness.config, plant_dt=h), name, step)
        if h == REFERENCE_DT:
            config = dataclasses.replace(config, multibody_dt=None, hydraulic_step="rk4")
        fitness = RolloutFitness(settings, platform=plat, loop=ClosedLoop(plat, config, fitness.loop.controller))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RobustnessWarning)      # judged by the fitness, as in the GA
            gains, _ = fitness.population_gains(X)
        res = fitness.rollout(gains)
        rows[h] = (res, np.asarray(fitness.score(res), dtype=float))
    ref, ref_score = rows.pop(REFERENCE_DT)
    for h, (res, score) in rows.items():
        both = (res.status == 0) & (ref.status == 0)
        dev = np.abs(res.l - ref.l).max(axis=(1, 2))[both]
        rel = np.abs(score - ref_score) / np.abs(ref_score)
        print(f"GA population, {h * 1e3:.4g} ms: outcomes {'the same' if np.all(res.status == ref.status) else 'differ'}; "
              f"{both.sum()} running: |l - l_ref| median {np.median(dev):.2e} m, max {dev.max():.2e} m; fitness "
              f"rel. diff median {np.nanmedian(rel):.1e}, max {np.nanmax(rel):.1e}; best design "
              f"{'the same' if np.nanargmin(score) == np.nanargmin(ref_score) else 'differs'}")


def dense_legs(plat, config: PlantConfig, res, run: int) -> np.ndarray:
    """Leg lengths (m) of ``run`` every 0.05 ms, re-integrated period by period from the
    recorded states and the commands acting there (one period late, ``LoopDelay()``)."""
    sym = build_symbolic_model(plat)
    fine = dataclasses.replace(config, plant_dt=REFERENCE_DT, multibody_dt=None, hydraulic_step="rk4")
    per = int(round(fine.control_dt / REFERENCE_DT))
    step = rk_step(continuous_dynamics(sym, plat, fine), REFERENCE_DT, 1).mapaccum(per)
    q = ca.SX.sym("q", 6)
    ik = ca.Function("ik", [q], [sym["ik"](q)]).map(per)
    legs = []
    for k in range(1, res.x.shape[1] - 1):
        xs = np.array(step(res.x[run, k], np.tile(res.u[run, k - 1][:, None], (1, per)))[0])
        assert np.abs(xs[:6, -1] - res.x[run, k + 1, :6]).max() < 1e-12
        legs.append(np.array(ik(xs[:6])).T)
    return np.concatenate(legs)


def held_command_text(plat, config: PlantConfig, res, run: int, k: int, seconds: float = 1.5) -> str:
    """From the reference's state of ``run`` at sample ``k``, the command of that period held
    (no controller, no noise) for ``seconds`` at 0.05 ms: the legs' content above 50 Hz per
    0.25 s window (worst leg, um): constant if the oscillation sustains itself."""
    sym = build_symbolic_model(plat)
    fine = dataclasses.replace(config, plant_dt=REFERENCE_DT, multibody_dt=None, hydraulic_step="rk4")
    step = rk_step(continuous_dynamics(sym, plat, fine), REFERENCE_DT, 1).mapaccum(200)
    q = ca.SX.sym("q", 6)
    ik = ca.Function("ik", [q], [sym["ik"](q)]).map(200)
    x, u, legs = res.x[run, k], np.tile(res.u[run, k - 1][:, None], (1, 200)), []
    for _ in range(int(round(seconds / (200 * REFERENCE_DT)))):
        xs = np.array(step(x, u)[0])
        x = xs[:, -1]
        legs.append(np.array(ik(xs[:6])).T)
    hp = sosfiltfilt(butter(4, 50.0, "highpass", fs=1.0 / REFERENCE_DT, output="sos"), np.concatenate(legs), axis=0)
    w = int(0.25 / REFERENCE_DT)
    return np.array2string(np.array([hp[a:a + w].std(axis=0).max() for a in range(0, len(hp) - w + 1, w)]) * 1e6,
                           precision=3)


def spectrum_text(legs: np.ndarray) -> str:
    """The legs' content above 50 Hz: per 1 s window the worst leg's rms, overall peak, top line."""
    fs = 1.0 / REFERENCE_DT
    hp = sosfiltfilt(butter(4, 50.0, "highpass", fs=fs, output="sos"), legs, axis=0)
    w = int(fs)
    windows = [hp[a:a + w].std(axis=0).max() for a in range(0, len(hp) - w + 1, w)]
    amp = np.abs(np.fft.rfft((legs - legs.mean(0)) * np.hanning(len(legs))[:, None], axis=0)) * 4 / len(legs)
    freq = np.fft.rfftfreq(len(legs), REFERENCE_DT)
    band = (freq > 50.0) & (freq < 1000.0)
    i, leg = np.unravel_index(np.argmax(np.where(band[:, None], amp, 0.0)), amp.shape)
    return (f"> 50 Hz rms per 1 s window (worst leg, um) {np.array2string(np.array(windows) * 1e6, precision=2)}; "
            f"peak after 1 s {np.abs(hp[w:]).max() * 1e6:.2f} um; largest line {freq[i]:.1f} Hz "
            f"({2 * np.pi * freq[i]:.0f} rad/s) on leg {leg + 1}, {amp[i, leg] * 1e6:.2f} um")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", choices=VARIANTS, default="default")
    ap.add_argument("--steps", type=float, nargs="+", default=[0.2, 0.25, 1 / 3, 0.5, 1.0], help="ms")
    ap.add_argument("--valve", choices=("proportional", "servo"), default="proportional")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--no-fig6", action="store_true")
    ap.add_argument("--spectrum", action="store_true", help="the reference's legs above 50 Hz (runs 1 and 4)")
    ap.add_argument("--ga", type=int, default=0, help="designs of a GA population (0: none)")
    ap.add_argument("--ga-seed", type=int, default=1)
    ap.add_argument("--hydraulic-step", choices=("rk4", "rk6"), default="rk4",
                    help="the held hydraulics' explicit method (PlantConfig.hydraulic_step)")
    ap.add_argument("--friction-scale", type=float, default=1.0,
                    help="Coulomb and static seal friction times this (PD runs only; 1.3: the spread's bound)")
    args = ap.parse_args()
    steps = [s * 1e-3 for s in args.steps]
    plat = Platform.from_urdf()
    config = variant(PlantConfig.experiment(valve=args.valve), args.variant, args.hydraulic_step, args.friction_scale)
    print(f"variant {args.variant}, {args.valve} valve, {args.hydraulic_step}; load average {os.getloadavg()[0]:.1f} at start")
    t0 = time.perf_counter()
    fine, rows = pd_runs(plat, config, steps, args.runs, args.seconds)
    for h, (status, dev) in rows.items():
        print(f"PD runs, {h * 1e3:.4g} ms: {'stable' if np.all(status == 0) else f'status {status.tolist()}'}, "
              f"max {dev.max():.3e} m, per run (um) {np.array2string(dev * 1e6, precision=2)}")
    if not args.no_fig6:
        for h, dev in fig6_run(plat, args.variant, steps, args.valve, args.hydraulic_step).items():
            print(f"Fig. 6 SMCSPO run, {h * 1e3:.4g} ms: " + (dev if isinstance(dev, str) else f"max {dev:.3e} m"))
    if args.ga:
        ga_population(plat, args.variant, steps, args.ga, args.ga_seed, args.hydraulic_step)
    if args.spectrum:
        for run in sorted({1, min(4, args.runs - 1)}):
            print(f"reference run {run}: {spectrum_text(dense_legs(plat, config, fine, run))}")
        for run, k in ((4, 500), (1, 300), (2, 700)):
            if run < args.runs and k < fine.x.shape[1]:
                print(f"reference run {run} from {k / 100:g} s, its command held: > 50 Hz rms per 0.25 s "
                      f"window (worst leg, um) {held_command_text(plat, config, fine, run, k)}")
    print(f"({time.perf_counter() - t0:.0f} s; load average {os.getloadavg()[0]:.1f} at the end)")


if __name__ == "__main__":
    main()

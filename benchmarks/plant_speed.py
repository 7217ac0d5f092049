"""Plant speed and accuracy against MuJoCo's batched rollout of the exported MJCF.

    python benchmarks/plant_speed.py [--quick] [--trajectories 40] [--seconds 10]
                                     [--open-seconds 2] [--repeats 5] [--threads 2]

What runs (all rows timed in one process, interleaved, ``--repeats`` times; the figure
is microseconds of wall time per simulated millisecond per trajectory):

* MuJoCo (``mujoco.rollout``, ``--threads`` threads) of the exported MJCF
  (:func:`stewart_dyn.model.mjcf.mjcf_string`), with MuJoCo's **default** options (Euler,
  Newton, tolerance 1e-8, 100 iterations, ...) copied from an empty model, at 1 ms (the
  baseline of the ratios) and at 2 ms (MuJoCo's default timestep); beside them the
  exported MJCF's own RK4 / tolerance 1e-12. The slide joints get the nominal cylinders'
  damping :math:`C_A` and armature :math:`M_A` and the motor input is the cylinder force
  :math:`K_{SV,e} U_A`, so that the model is the simulation plant's Eq. 23 mechanism.
* stewart-dyn's simulation plant, open loop on the same forces (same batch and horizon):
  the compiled Eq. 23 dynamics (``continuous_dynamics``), integrated as the plant does
  (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`: 6th-order Runge-Kutta at the default
  5 ms, and one step per 10 ms controller period beside it), SIMD across trajectories
  (:mod:`stewart_dyn.sim.simd`) and scalar; and, as the GA runs them,
  the simulation and experiment plants in closed loop with a 100 Hz leg PD controller
  (``ClosedLoop.run``, 10 s references, loaded start: the time includes everything a run
  does, initial equilibria, noise, records), SIMD and scalar; the experiment plant at its
  default multirate step (:mod:`stewart_dyn.sim.multirate`), single rate, and with the
  linearly implicit ROS2 step of the held hydraulics at 1 ms (:mod:`stewart_dyn.sim.rosenbrock`,
  ``PlantConfig.hydraulic_step="ros2"``, not the default: it misses the accuracy guard);
  and both plants at their default step with float32 SIMD lanes (``ClosedLoop(...,
  precision="float32")``, 8 floats per AVX2 vector) and mixed lanes (``precision="mixed"``,
  :mod:`stewart_dyn.sim.mixed`: the right-hand side in 8 float32 lanes, states and step sums
  in float64), neither the default, beside the float64 lanes (the lane formats and widths
  alone, many rounds, wall and CPU time: ``benchmarks/lane_precision.py``).
* The cost per step of each closed-loop SIMD row: the wall time inside the compiled
  rollout (:func:`stewart_dyn.sim.batch.run_batch`) and outside it (Python: initial equilibria,
  noise, records, threads), the compiled part split by the CasADi instructions of one
  controller period (multibody terms, hydraulics with the held mechanism, controller,
  sensor/kinematics/status).

Open-loop input: the leg forces that hold the platform at home plus per-leg sinusoids
(20-60 N, 0.2-1 Hz, random phase), held over 10 ms (what a 100 Hz controller does).
Constant leg forces leave the mechanism unstable (largest real eigenvalue about 0.9 1/s
with the cylinder damping), so open-loop trajectories are short (2 s), long enough for
the platform to move a few cm in all six coordinates.

Accuracy, each against a fine-step reference of the same model and input:

* open loop: leg lengths of each row against the simulation plant integrated at 0.1 ms
  (its own method) on the same forces; MuJoCo rows also against MuJoCo's own fine reference (RK4,
  0.1 ms, tolerance 1e-12), which separates its step error from the model difference
  (soft loop closures). Leg lengths come from the platform pose (ours: :math:`q`;
  MuJoCo: the free joint's position and quaternion),
  :math:`l_j = \\lVert p + R b_j - a_j \\rVert`, every 10 ms; the figure is the maximum
  over samples, legs and trajectories;
* closed loop (ours only; MuJoCo has no servo-hydraulics): leg lengths at the controller
  instants at the default step against the same run at a finer step, single rate
  (simulation plant 0.1 ms, experiment plant RK4 at 0.05 ms), same controller,
  references and noise;
  on the simulation plant also the runs whose Eq. 23 direction decisions moved
  (``benchmarks/step_decisions.py``); the float32 and mixed rows also against the float64
  SIMD run of the same step;
* the Fig. 6 SMCSPO run (the guard of ``tests/test_step_convergence.py``) at each plant's
  default step, float64, float32 and mixed lanes, against the fine single-rate float64 run
  (simulation plant 0.1 ms, experiment plant 0.05 ms).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import casadi as ca
import mujoco
import numpy as np
from mujoco import rollout

import stewart_dyn.sim.simulate as simulate_module
from stewart_dyn import Platform
from stewart_dyn.sim.batch import run_batch
from stewart_dyn.sim.compiled import compile_native, cpu_model
from stewart_dyn.control import build_controller
from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.trajectory import paper_roll_translation
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.studies.evaluation import RUNS, run_gains
from stewart_dyn.sim.integrators import PLANT_METHOD, TABLEAUX, rk_step
from stewart_dyn.sim.multirate import held_dynamics, held_multibody_terms
from stewart_dyn.model.mjcf import mjcf_string
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics, control_period, delayed_plant_step
from stewart_dyn.sim.rosenbrock import rosenbrock_dynamics
from stewart_dyn.sim.simd import native_lanes
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import pose_sine

#: Sample period (s) of the open-loop forces (zero-order hold), the controller's period:
#: a multiple of every step.
FORCE_DT = 1e-2
#: MuJoCo options that the rows set (and print).
MJ_OPTIONS = ("integrator", "solver", "iterations", "tolerance", "ls_iterations",
              "ls_tolerance", "cone", "jacobian", "noslip_iterations")
#: SIMD width of the SIMD rows (doubles per vector: AVX2).
LANES = 4
#: SIMD width of the float32 and mixed rows (floats per vector: AVX2).
LANES_F32 = 8
#: The widest float64 vector of this CPU (8 with AVX-512: the robustness study's width), rows beside LANES.
WIDE = native_lanes("float64")
#: Lane formats beside float64 (stewart_dyn.sim.simd.PRECISIONS).
REDUCED = ("float32", "mixed")
#: The experiment plant's single-rate reference step (s) of the closed-loop accuracy rows.
EXPERIMENT_REFERENCE_DT = 5e-5


# ---------------------------------------------------------------------------- MuJoCo

def mujoco_defaults() -> dict:
    """MuJoCo's default values of :data:`MJ_OPTIONS` (from an empty model)."""
    opt = mujoco.MjModel.from_xml_string("<mujoco/>").opt
    return {k: getattr(opt, k) for k in MJ_OPTIONS} | {"timestep": opt.timestep}


def mujoco_model(plat, cylinder, timestep: float, **options) -> mujoco.MjModel:
    """The exported MJCF with the cylinders' damping (N s/m) and armature (kg) on the
    slides, MuJoCo's default options overridden by ``options``, step ``timestep`` (s)."""
    model = mujoco.MjModel.from_xml_string(mjcf_string(plat, timestep=timestep))
    for k, v in (mujoco_defaults() | options).items():
        setattr(model.opt, k, v)
    model.opt.timestep = timestep
    for j in range(6):
        dof = model.joint(f"leg{j + 1}_prismatic").dofadr[0]
        model.dof_damping[dof], model.dof_armature[dof] = cylinder.c_a, cylinder.m_a
    return model


def describe_mujoco(model) -> str:
    """The options of ``model`` that matter here, as one line."""
    o = model.opt
    integ = mujoco.mjtIntegrator(o.integrator).name.removeprefix("mjINT_")
    solver = mujoco.mjtSolver(o.solver).name.removeprefix("mjSOL_")
    cone = mujoco.mjtCone(o.cone).name.removeprefix("mjCONE_")
    return (f"timestep {o.timestep * 1e3:g} ms, integrator {integ}, solver {solver}, "
            f"tolerance {o.tolerance:g}, iterations {o.iterations}, ls_iterations "
            f"{o.ls_iterations}, ls_tolerance {o.ls_tolerance:g}, cone {cone}, "
            f"noslip {o.noslip_iterations}")


def quaternion_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions ``[w, x, y, z]`` (MuJoCo's order)."""
    w, x, y, z = np.moveaxis(quat, -1, 0)
    R = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)
    return R.reshape(quat.shape[:-1] + (3, 3))


class MujocoRollout:
    """Batched open-loop rollouts of one MuJoCo model from the home pose at rest."""

    def __init__(self, model, n: int, n_samples: int, threads: int) -> None:
        self.model = model
        self.per_sample = int(round(FORCE_DT / model.opt.timestep))
        self.pool = rollout.Rollout(nthread=threads)
        self.data = [mujoco.MjData(model) for _ in range(threads)]
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        s0 = np.zeros(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, self.data[0], s0, spec)
        self.state0 = np.tile(s0, (n, 1))
        self.state = np.empty((n, n_samples * self.per_sample, len(s0)))
        self.qpos = slice(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME),
                          mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME) + model.nq)

    def controls(self, forces: np.ndarray) -> np.ndarray:
        """Per-step controls (n, steps, 6) (N) from forces held over FORCE_DT."""
        return np.repeat(forces, self.per_sample, axis=1)

    def run(self, ctrl: np.ndarray) -> None:
        self.pool.rollout(self.model, self.data, self.state0, ctrl, state=self.state)

    def leg_lengths(self, plat, n: int) -> np.ndarray:
        """Leg lengths (n, samples, 6) (m) at the force sample instants, from the pose."""
        qpos = self.state[:n, self.per_sample - 1::self.per_sample, self.qpos]
        R = quaternion_matrix(qpos[..., 3:7])
        d = qpos[..., None, :3] + np.einsum("...ik,jk->...ji", R, plat.platform_anchors) - plat.base_anchors
        return np.linalg.norm(d, axis=-1)

    def mean_solver_iterations(self, ctrl: np.ndarray) -> float:
        """Mean solver iterations per step over the first trajectory (serial mj_step)."""
        data = mujoco.MjData(self.model)
        its = []
        for u in ctrl[0]:
            data.ctrl[:] = u
            mujoco.mj_step(self.model, data)
            its.append(data.solver_niter[0])
        return float(np.mean(its))


# ------------------------------------------------------------------------- our plant

class OpenLoopPlant:
    """The simulation plant's compiled dynamics, its Runge-Kutta method at ``dt`` on forces
    held over FORCE_DT,
    run as ``ClosedLoop.run`` runs its rollouts (:func:`stewart_dyn.sim.batch.run_batch`).

    The directions of Eq. 23 stay at expansion (``K_SV,e``), as MuJoCo's motor gain.
    """

    def __init__(self, plat, config: PlantConfig, dt: float, n_samples: int, threads: int,
                 lanes: int) -> None:
        self.plat, self.config, self.threads, self.lanes = plat, config, threads, lanes
        self.dynamics = continuous_dynamics(build_symbolic_model(plat), plat, config)
        per_sample = int(round(FORCE_DT / dt))
        step = rk_step(self.dynamics, dt, per_sample, PLANT_METHOD[config.kind])
        nx = self.dynamics.size1_in(0)
        x, u = ca.MX.sym("x", nx), ca.MX.sym("u", 6)
        sample = ca.Function("open_loop_sample", [x, u], [step(x, u)[0]])
        U = ca.MX.sym("U", 6, n_samples)
        X = sample.mapaccum(n_samples)(x, U)
        fn = ca.Function(f"open_loop_{config.kind}_{per_sample}_{n_samples}", [x, U], [X[:, -1], X])
        t0 = time.perf_counter()
        self.fns = {1: compile_native(fn), lanes: compile_native(fn, lanes=lanes)}
        self.compile_seconds = time.perf_counter() - t0
        self.x0 = np.concatenate([plat.home_pose, np.zeros(6), np.ones(config.n_cylinder_states)])
        self.n_samples, self.X = n_samples, None

    def inputs(self, forces: np.ndarray) -> np.ndarray:
        """Valve commands (n, samples, 6) (V) giving the forces ``K_SV,e U_A`` (N)."""
        return np.ascontiguousarray(forces / self.config.cylinder.k_sv_expansion)

    def run(self, U: np.ndarray) -> None:
        n = len(U)
        self.X = np.empty((n, self.n_samples, len(self.x0)))
        vector = (lambda: self.fns[self.lanes]) if self.lanes > 1 else None
        run_batch(lambda: self.fns[1], vector, self.lanes, self.threads, np.tile(self.x0, (n, 1)),
                  U, self.X, self.n_samples)

    def leg_lengths(self, n: int) -> np.ndarray:
        """Leg lengths (n, samples, 6) (m) at the force sample instants."""
        X = self.X[:n, :, :6]
        return self.plat.inverse_kinematics(X.reshape(-1, 6)).reshape(X.shape)


def open_loop_forces(plat, n: int, seconds: float, seed: int = 0) -> np.ndarray:
    """Holding forces plus per-leg sinusoids, (n, samples, 6) (N) at FORCE_DT."""
    t = np.arange(int(round(seconds / FORCE_DT))) * FORCE_DT
    rng = np.random.default_rng(seed)
    amp, freq, phase = (rng.uniform(lo, hi, (n, 1, 6)) for lo, hi in ((20, 60), (0.2, 1.0), (0, 2 * np.pi)))
    hold = plat.inverse_dynamics(plat.home_pose, np.zeros(6), np.zeros(6))
    return hold + amp * np.sin(2 * np.pi * freq * t[None, :, None] + phase)


def closed_loop_reference(plat, n: int, seconds: float):
    """Sinusoidal pose references at 100 Hz (up to 3 cm, 0.05 rad; 0.1-0.5 Hz)."""
    t = np.arange(0.0, seconds, 0.01)
    rng = np.random.default_rng(0)
    amp = rng.uniform(0.0, 1.0, (n, 6)) * np.array([0.03, 0.03, 0.03, 0.05, 0.05, 0.05])
    return pose_sine(plat, t, amp, rng.uniform(0.1, 0.5, (n, 6)))


def closed_loop(plat, config: PlantConfig, threads: int, lanes: int | None, precision: str = "float64") -> ClosedLoop:
    """The plant ``config`` with a leg PD controller holding the static load, compiled
    (SIMD lanes of ``precision``; ``None``: the default width and, for large batches, the
    widest)."""
    # the same loop stiffness (131 kN/m) and damping on the Eq. 26 cylinders as with the former
    # 6546 N/V spool constant: gains scaled by 6546 / K_SV; the experiment plant's as before
    scale = 6546.0 / config.cylinder.k_sv if config.kind == "simulation" else 1.0
    hold = scale * plat.leg_space_dynamics(plat.home_pose, np.zeros(6))[2] / 6546.0
    kp, kd = (20.0 * scale, 0.5 * scale) if config.kind == "simulation" else (20.0, 0.0)
    loop = ClosedLoop(plat, config, leg_pd_controller(kp, kd, feedforward=hold), threads=threads,
                      lanes=lanes, precision=precision)
    loop.compiled  # noqa: B018  (compile or load before timing)
    if loop.lanes > 1:
        loop.compiled_lanes  # noqa: B018
    if loop.wide_lanes is not None:
        loop.lane_build(loop.wide_lanes)
    return loop


# ---------------------------------------------------------------------------- timing

def interleaved(rows: dict, repeats: int) -> dict:
    """``{name: [seconds, ...]}``: every row's callable timed in turn, ``repeats`` rounds."""
    out = {name: [] for name in rows}
    for _ in range(repeats):
        for name, fn in rows.items():
            t0 = time.perf_counter()
            fn()
            out[name].append(time.perf_counter() - t0)
    return out


def check_closed_loop(res) -> None:
    assert np.all(res.status == 0), res.status_text()


def print_timing(times: dict, sim_ms: dict, baselines: tuple[str, str]) -> None:
    """us per simulated ms per trajectory (min, median) and MuJoCo-default / row ratios."""
    per = {k: np.array(v) / sim_ms[k] * 1e6 for k, v in times.items()}
    b1, b2 = per[baselines[0]], per[baselines[1]]
    print("\nus of wall time per simulated ms per trajectory; ratio = MuJoCo defaults / row "
          "(> 1: ours faster), from the min and the median of the rounds")
    print(f"{'row':66s} {'min':>6s} {'median':>7s} | {'vs MJ 1 ms':>10s} {'median':>7s} | "
          f"{'vs MJ 2 ms':>10s} {'median':>7s}")
    for name, us in per.items():
        print(f"{name:66s} {us.min():6.3f} {np.median(us):7.3f} | {b1.min() / us.min():10.2f} "
              f"{np.median(b1) / np.median(us):7.2f} | {b2.min() / us.min():10.2f} "
              f"{np.median(b2) / np.median(us):7.2f}")


def max_dev(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)))


def closed_loop_accuracy(plat, config: PlantConfig, fine_dt: float, ref, threads: int,
                         precision: str = "float64") -> str:
    """Leg-length deviation (m) of ``config``'s step from ``fine_dt`` (s) (single rate:
    every stage evaluates the whole model; float64), and on the simulation plant the runs
    whose Eq. 23 direction decisions moved (a switch at a controller instant,
    :mod:`stewart_dyn.hydraulics.direction`); float32 or mixed lanes: also from the float64 lanes."""
    fine = dataclasses.replace(config, plant_dt=fine_dt, multibody_dt=None, hydraulic_step="rk4")
    lanes = LANES if precision == "float64" else LANES_F32
    runs = [closed_loop(plat, config, threads, lanes, precision).run(ref, seed=0),
            closed_loop(plat, fine, threads, LANES).run(ref, seed=0)]
    if precision != "float64":
        runs.append(closed_loop(plat, config, threads, LANES).run(ref, seed=0))
    for res in runs:
        check_closed_loop(res)
    dev = np.abs(runs[0].l - runs[1].l).max(axis=(1, 2))
    text = f"{dev.max():19.2e}   (vs {fine_dt * 1e3:g} ms, single rate)"
    if precision != "float64":
        text += f"; vs the float64 lanes {np.abs(runs[0].l - runs[2].l).max():.2e}"
    if config.kind == "simulation":
        sigma = slice(12, 18)
        moved = (runs[0].x[..., sigma] != runs[1].x[..., sigma]).any(axis=(1, 2))
        others = dev[~moved].max() if (~moved).any() else 0.0
        text += f"; {moved.sum()} of {len(dev)} runs decide a direction at another instant, the others {others:.2e}"
    return text


def period_instructions(plat, config: PlantConfig, controller) -> dict[str, int]:
    """CasADi instructions of one controller period (expanded to scalar operations) by
    part: the plant step split between the multibody terms and the hydraulics with the held
    mechanism in proportion to their functions' instructions (the held terms of
    :mod:`stewart_dyn.sim.multirate` times their evaluations and the stages of the held model;
    on the single-rate plants every stage is the whole model, counted as multibody), the
    controller, and the rest of the period (sensor, kinematics of the readings, status)."""
    sym = build_symbolic_model(plat)
    f = continuous_dynamics(sym, plat, config)
    total = control_period(sym, plat, config, controller, f).expand().n_instructions()
    plant = delayed_plant_step(sym, plat, config, f).expand().n_instructions()
    control = controller.step.n_instructions()
    if config.multibody_dt is None:
        multibody, hydraulics = plant, 0
    else:
        per = int(round(config.control_dt / config.multibody_dt))
        inner = int(round(config.multibody_dt / config.plant_dt))
        slow = per * held_multibody_terms(sym, plat, config, config.multibody_dt).n_instructions()
        fast = per * inner * (len(TABLEAUX[config.hydraulic_step][1]) * held_dynamics(config).n_instructions()
                              if config.hydraulic_step in TABLEAUX
                              else rosenbrock_dynamics(config, config.plant_dt, config.hydraulic_step).n_instructions())
        multibody = round(plant * slow / (slow + fast))
        hydraulics = plant - multibody
    return {"multibody terms": multibody, "hydraulics + held mechanism": hydraulics, "controller": control,
            "sensor, kinematics, status": total - plant - control}


def timed_call(fn, seconds: list):
    """``fn`` that appends the wall time of each call to ``seconds``."""
    def timed(*a, **k):
        t0 = time.perf_counter()
        fn(*a, **k)
        seconds.append(time.perf_counter() - t0)
    return timed


def print_cost_breakdown(plat, loops: dict, ref, repeats: int) -> None:
    """Per closed-loop SIMD row: the compiled share of a run's wall time (the time inside
    :func:`stewart_dyn.sim.batch.run_batch`, timed around it) and the rest (Python: initial
    equilibria, noise, records), and the compiled share split by the CasADi instruction
    counts of :func:`period_instructions` (us per simulated ms per trajectory)."""
    print("\ncost per step, closed loop (PD), SIMD rows: us of wall time per simulated ms per trajectory "
          "(min over rounds); the compiled part split by CasADi instructions per period")
    original = simulate_module.run_batch
    for key, lp in loops.items():
        inside: list[float] = []
        simulate_module.run_batch = timed_call(original, inside)
        try:
            totals = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                lp.run(ref)
                totals.append(time.perf_counter() - t0)
        finally:
            simulate_module.run_batch = original
        k = int(np.argmin(totals))
        ms = ref.n_trajectories * (ref.t[-1] - ref.t[0] + lp.config.control_dt) * 1e3
        compiled, python = inside[k] / ms * 1e6, (totals[k] - inside[k]) / ms * 1e6
        parts = period_instructions(plat, lp.config, lp.controller)
        total = sum(parts.values())
        split = ", ".join(f"{name} {compiled * n / total:.3f} ({n} instr.)" for name, n in parts.items())
        rate = f"multibody held {key[2] * 1e3:g} ms" if key[2] else "single rate"
        method = key[3] if key[3] != "rk4" else PLANT_METHOD[key[0]]
        print(f"  {key[0]} plant, {rate}, {method} {key[1] * 1e3:g} ms, {key[5]} x{key[4]}: "
              f"total {(totals[k]) / ms * 1e6:.3f} = Python and "
              f"batching {python:.3f} + compiled {compiled:.3f}: {split}")


def fig6_accuracy(plat, kind: str, fine_dt: float) -> str:
    """Leg-length deviation (m) of the Fig. 6 SMCSPO run (the scenario's reference, plant
    and design: ``tests/test_step_convergence.py``) at ``kind``'s default step, float64,
    float32 and mixed lanes, from the single-rate float64 run at ``fine_dt`` (s)."""
    scenario = load_scenario()
    base = PlantConfig.for_evaluation(kind, scenario.plant.delay)
    nominal = linear_split(plat, build_symbolic_model(plat), base.equivalent_cylinder).nominal
    ref = paper_roll_translation(plat, **{**scenario.reference.as_kwargs(), "hold": 1.0})
    controller = build_controller("smcspo", run_gains(RUNS["SMCSPO"], scenario.design, nominal, base.control_dt))
    fine = dataclasses.replace(base, plant_dt=fine_dt, multibody_dt=None, hydraulic_step="rk4")
    runs = {}
    for name, cfg, lanes in (("fine", fine, LANES), ("float64", base, LANES), *((p, base, LANES_F32) for p in REDUCED)):
        res = ClosedLoop(plat, cfg, controller, lanes=lanes, precision="float64" if name == "fine" else name).run(ref, seed=1)
        check_closed_loop(res)
        runs[name] = res.l[0]
    reduced = "; ".join(f"{p} lanes {max_dev(runs[p], runs['fine']):.2e} (vs float64 lanes "
                        f"{max_dev(runs[p], runs['float64']):.2e})" for p in REDUCED)
    return f"{max_dev(runs['float64'], runs['fine']):19.2e}   float64 lanes; {reduced}; vs {fine_dt * 1e3:g} ms, single rate"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trajectories", type=int, default=40, help="batch size (all rows)")
    ap.add_argument("--seconds", type=float, default=10.0, help="closed-loop trajectory length (s)")
    ap.add_argument("--open-seconds", type=float, default=2.0, help="open-loop trajectory length (s)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing rounds (>= 3)")
    ap.add_argument("--threads", type=int, default=2, help="threads of MuJoCo and of ours")
    ap.add_argument("--accuracy-trajectories", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="8 trajectories, 2 s closed loop, 1 s open loop, 3 rounds")
    args = ap.parse_args()
    if args.quick:
        args.trajectories, args.seconds, args.open_seconds, args.repeats = 8, 2.0, 1.0, 3
    n, n_acc, th = args.trajectories, min(args.accuracy_trajectories, args.trajectories), args.threads
    plat = Platform.from_urdf()
    sim, exp = PlantConfig.simulation(), PlantConfig.experiment()
    forces = open_loop_forces(plat, n, args.open_seconds)
    ns = forces.shape[1]
    open_ms, closed_ms = n * args.open_seconds * 1e3, n * args.seconds * 1e3

    mj = {"MuJoCo defaults, timestep 1 ms": mujoco_model(plat, sim.cylinder, 1e-3),
          "MuJoCo defaults, timestep 2 ms (its default)": mujoco_model(plat, sim.cylinder, 2e-3),
          "MuJoCo RK4, tolerance 1e-12 (exported MJCF), 1 ms": mujoco_model(
              plat, sim.cylinder, 1e-3, integrator=mujoco.mjtIntegrator.mjINT_RK4, tolerance=1e-12)}
    mj_runs = {k: MujocoRollout(m, n, ns, th) for k, m in mj.items()}
    mj_ctrl = {k: r.controls(forces) for k, r in mj_runs.items()}
    one_step = dataclasses.replace(sim, plant_dt=sim.control_dt)        # one step per period
    opens = {(sim.plant_dt, lanes): OpenLoopPlant(plat, sim, sim.plant_dt, ns, th, lanes) for lanes in (LANES, 1)}
    opens[(one_step.plant_dt, LANES)] = OpenLoopPlant(plat, sim, one_step.plant_dt, ns, th, LANES)
    U = opens[(sim.plant_dt, 1)].inputs(forces)
    single_rate = dataclasses.replace(exp, multibody_dt=None)
    implicit = dataclasses.replace(exp, plant_dt=exp.multibody_dt, hydraulic_step="ros2")
    configs = {(cfg.kind, cfg.plant_dt, cfg.multibody_dt, cfg.hydraulic_step, lanes, "float64"): cfg
               for cfg in (sim, exp, single_rate, implicit) for lanes in (LANES, 1)}
    configs[(sim.kind, one_step.plant_dt, None, "rk4", LANES, "float64")] = one_step
    for cfg in (sim, exp):                              # float32 and mixed lanes beside the defaults
        for precision in REDUCED:
            configs[(cfg.kind, cfg.plant_dt, cfg.multibody_dt, cfg.hydraulic_step, LANES_F32, precision)] = cfg
        if WIDE > LANES:                                # float64 as wide as the registers (AVX-512)
            configs[(cfg.kind, cfg.plant_dt, cfg.multibody_dt, cfg.hydraulic_step, WIDE, "float64")] = cfg
    loops = {key: closed_loop(plat, cfg, th, key[4], key[5]) for key, cfg in configs.items()}
    ref = closed_loop_reference(plat, n, args.seconds)

    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    print(f"threads: MuJoCo rollout nthread={th}; ours {th} threads (ClosedLoop threads=), SIMD rows "
          f"{LANES} trajectories per vector (AVX2; float32 rows {LANES_F32}), generated C -O3 -march=native "
          "-ffp-contract=off")
    print(f"batch: {n} trajectories; open loop {args.open_seconds:g} s ({ns} force samples held "
          f"{FORCE_DT * 1e3:g} ms); closed loop {args.seconds:g} s, 100 Hz control; "
          f"{args.repeats} interleaved rounds")
    print(f"MuJoCo {mujoco.__version__} model: exported MJCF ({mj_runs[next(iter(mj))].model.nv} dof, "
          f"6 connect loop closures), slides with damping C_A = {sim.cylinder.c_a:g} N s/m and armature "
          f"M_A = {sim.cylinder.m_a:g} kg, ctrl = leg force (N), contacts disabled")
    for name, r in mj_runs.items():
        print(f"  {name}: {describe_mujoco(r.model)}; mean solver iterations/step "
              f"{r.mean_solver_iterations(mj_ctrl[name]):.2f}")
    print(f"ours: simulation plant = Eq. 26 cylinders + multibody, "
          f"{opens[(sim.plant_dt, 1)].dynamics.n_instructions()} CasADi instructions per evaluation, "
          f"{PLANT_METHOD['simulation']} at {sim.plant_dt * 1e3:g} ms (PlantConfig.simulation(); also one "
          f"step per {sim.control_dt * 1e3:g} ms period, below); experiment "
          f"plant (servo-hydraulics, {exp.n_cylinder_states} cylinder states): multibody terms held over "
          f"{exp.multibody_dt * 1e3:g} ms (stewart_dyn.sim.multirate), {PLANT_METHOD['experiment']} at "
          f"{exp.plant_dt * 1e3:g} ms, single rate and linearly implicit (ROS2, stewart_dyn.sim.rosenbrock, at "
          f"{implicit.plant_dt * 1e3:g} ms) beside it; compile/load "
          f"{sum(o.compile_seconds for o in opens.values()):.1f} s "
          f"(open loop), {sum(lp.compile_seconds for lp in loops.values()):.1f} s (closed loop)")

    rows = {name: (lambda r=r, c=mj_ctrl[name]: r.run(c)) for name, r in mj_runs.items()}
    def label(dt: float, lanes: int, kind: str = "simulation", multibody_dt: float | None = None,
              step: str = "rk4", precision: str = "float64") -> str:
        held = f"multibody held {multibody_dt * 1e3:g} ms + " if multibody_dt else ""
        method = step if step != "rk4" else PLANT_METHOD[kind]
        f32 = "" if precision == "float64" else f" {precision}"
        return f"{held}{method} {dt * 1e3:g} ms, {f'SIMD x{lanes}{f32}' if lanes > 1 else 'scalar'}"

    for (dt, lanes), o in opens.items():
        rows[f"ours: simulation plant, open loop, {label(dt, lanes)}"] = lambda o=o: o.run(U)
    for (kind, dt, held, step, lanes, precision), lp in loops.items():
        rows[f"ours: {kind} plant, closed loop (PD), {label(dt, lanes, kind, held, step, precision)}"] = \
            lambda lp=lp: check_closed_loop(lp.run(ref))
    sim_ms = {k: (closed_ms if "closed loop" in k else open_ms) for k in rows}
    times = interleaved(rows, args.repeats)
    print_timing(times, sim_ms, baselines=tuple(list(mj)[:2]))
    print_cost_breakdown(plat, {key: lp for key, lp in loops.items() if key[4] > 1}, ref, args.repeats)

    fine = OpenLoopPlant(plat, sim, 1e-4, ns, th, LANES)
    fine.run(U[:n_acc])
    l_ref = fine.leg_lengths(n_acc)
    mj_fine = MujocoRollout(mujoco_model(plat, sim.cylinder, 1e-4, integrator=mujoco.mjtIntegrator.mjINT_RK4,
                                         tolerance=1e-12), n_acc, ns, th)
    mj_fine.run(mj_fine.controls(forces[:n_acc]))
    l_mj_ref = mj_fine.leg_lengths(plat, n_acc)
    print(f"\n{'accuracy: max |l - l_ref| (m)':66s} {'vs ours 0.1 ms':>19s} {'vs MuJoCo 0.1 ms':>17s}")
    for name, r in mj_runs.items():
        l = r.leg_lengths(plat, n_acc)
        print(f"{'open loop, ' + name:66s} {max_dev(l, l_ref):19.2e} {max_dev(l, l_mj_ref):17.2e}")
    for (dt, lanes), o in opens.items():
        print(f"{'open loop, ours ' + label(dt, lanes):66s} {max_dev(o.leg_lengths(n_acc), l_ref):19.2e}")
    print(f"{'open loop, MuJoCo RK4 0.1 ms, tolerance 1e-12 (model difference)':66s} {max_dev(l_mj_ref, l_ref):19.2e}")
    ref_acc = closed_loop_reference(plat, n_acc, args.seconds)
    for cfg, fine_dt, precision in ((sim, 1e-4, "float64"), (one_step, 1e-4, "float64"),
                                    *((sim, 1e-4, p) for p in REDUCED), (exp, EXPERIMENT_REFERENCE_DT, "float64"),
                                    *((exp, EXPERIMENT_REFERENCE_DT, p) for p in REDUCED),
                                    (single_rate, EXPERIMENT_REFERENCE_DT, "float64"),
                                    (implicit, EXPERIMENT_REFERENCE_DT, "float64")):
        lanes = LANES if precision == "float64" else LANES_F32
        name = label(cfg.plant_dt, lanes, cfg.kind, cfg.multibody_dt, cfg.hydraulic_step, precision)
        print(f"{'closed loop, ours ' + cfg.kind + ', ' + name:66s} "
              f"{closed_loop_accuracy(plat, cfg, fine_dt, ref_acc, th, precision)}")
    for cfg, fine_dt in ((sim, 1e-4), (exp, EXPERIMENT_REFERENCE_DT)):
        print(f"{'Fig. 6 SMCSPO, ours ' + cfg.kind + ', default step':66s} {fig6_accuracy(plat, cfg.kind, fine_dt)}")
        wide = (cfg.kind, cfg.plant_dt, cfg.multibody_dt, cfg.hydraulic_step, WIDE, "float64")
        if wide in loops:
            a, b = (loops[(*wide[:4], lanes, "float64")].run(ref_acc, seed=0) for lanes in (LANES, WIDE))
            print(f"{'closed loop, ours ' + cfg.kind + f', SIMD x{WIDE} against x{LANES}':66s} bit-identical: "
                  f"{all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ('l', 'u', 'x'))}")
    print(f"(open loop: first {n_acc} trajectories, {args.open_seconds:g} s, leg lengths every "
          f"{FORCE_DT * 1e3:g} ms from the platform pose, legs up to "
          f"{np.abs(l_ref - plat.mid_stroke_lengths).max() * 1e3:.1f} mm from mid-stroke; closed loop: "
          f"{n_acc} PD runs of {args.seconds:g} s, leg lengths at the 100 Hz instants, same noise)")


if __name__ == "__main__":
    main()

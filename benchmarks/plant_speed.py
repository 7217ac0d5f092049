"""Plant speed and accuracy against MuJoCo's batched rollout of the exported MJCF.

    python benchmarks/plant_speed.py [--quick] [--trajectories 40] [--seconds 10]
                                     [--open-seconds 2] [--repeats 5]

What runs (all rows timed in one process, interleaved, ``--repeats`` times):

* MuJoCo (``mujoco.rollout``, 2 threads) of the exported MJCF
  (:func:`stewart_dyn.mjcf.mjcf_string`), with MuJoCo's **default** options (Euler,
  Newton, tolerance 1e-8, 100 iterations, ...) copied from an empty model, at 1 ms (our
  plant's step) and at 2 ms (MuJoCo's default timestep); beside them the exported
  MJCF's own RK4 / tolerance 1e-12. The slide joints get the nominal cylinders'
  damping :math:`C_A` and armature :math:`M_A` and the motor input is the cylinder force
  :math:`K_{SV,e} U_A`, so that the model is the simulation plant's Eq. 23 mechanism.
* stewart-dyn's simulation plant, open loop on the same forces (same batch and horizon):
  the compiled Eq. 23 dynamics (``continuous_dynamics``), RK4 at 1 ms, OpenMP over 2
  threads; and, as the GA runs them, the simulation and experiment plants in closed loop
  with a 100 Hz leg PD controller (``ClosedLoop.run``, 10 s references).

Open-loop input: the leg forces that hold the platform at home plus per-leg sinusoids
(20-60 N, 0.2-1 Hz, random phase), held over 2 ms. Constant leg forces leave the
mechanism unstable (largest real eigenvalue about 0.9 1/s with the cylinder damping),
so open-loop trajectories are short (2 s), long enough for the platform to move a few
cm in all six coordinates.

Accuracy: each open-loop row's leg lengths are compared with a fine-step reference, the
simulation plant integrated by RK4 at 0.1 ms (10x finer) on the same forces; MuJoCo rows
also against MuJoCo's own fine reference (RK4, 0.1 ms, tolerance 1e-12), which separates
its step error from the model difference (soft loop closures). Leg lengths come from
the platform pose (ours: :math:`q`; MuJoCo: the free joint's position and quaternion),
:math:`l_j = \\lVert p + R b_j - a_j \\rVert`, every 2 ms; the figure is the maximum over
samples, legs and trajectories.
"""

from __future__ import annotations

import argparse
import os
import time

import casadi as ca
import mujoco
import numpy as np
from mujoco import rollout

from stewart_dyn import Platform
from stewart_dyn.compiled import compile_function, cpu_model
from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.mjcf import mjcf_string
from stewart_dyn.plant import PlantConfig, continuous_dynamics, rk4_step
from stewart_dyn.simulate import ClosedLoop, silenced_stderr
from stewart_dyn.symbolic import build_symbolic_model
from stewart_dyn.trajectory import pose_sine

#: Sample period (s) of the open-loop forces (zero-order hold): a multiple of every step.
FORCE_DT = 2e-3
#: MuJoCo options that the rows set (and print).
MJ_OPTIONS = ("integrator", "solver", "iterations", "tolerance", "ls_iterations",
              "ls_tolerance", "cone", "jacobian", "noslip_iterations")
THREADS = 2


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

    def __init__(self, model, n: int, n_samples: int) -> None:
        self.model = model
        self.per_sample = int(round(FORCE_DT / model.opt.timestep))
        self.pool = rollout.Rollout(nthread=THREADS)
        self.data = [mujoco.MjData(model) for _ in range(THREADS)]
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
    """The simulation plant's compiled dynamics, RK4 at ``dt`` on forces held over FORCE_DT.

    The directions of Eq. 23 stay at expansion (``K_SV,e``), as MuJoCo's motor gain.
    """

    def __init__(self, plat, config: PlantConfig, dt: float, n: int, n_samples: int) -> None:
        self.plat, self.config, self.n = plat, config, n
        self.dynamics = continuous_dynamics(build_symbolic_model(plat), plat, config)
        per_sample = int(round(FORCE_DT / dt))
        step = rk4_step(self.dynamics, dt)
        x, u = ca.MX.sym("x", self.dynamics.size1_in(0)), ca.MX.sym("u", 6)
        y = x
        for _ in range(per_sample):
            y = step(y, u)
        sample = ca.Function(f"open_loop_sample_{per_sample}", [x, u], [y])
        with silenced_stderr():
            fn = sample.mapaccum(n_samples).map(f"open_loop_{config.kind}_{per_sample}", "openmp", n, [], [])
        t0 = time.perf_counter()
        self.fn = compile_function(fn)
        self.compile_seconds = time.perf_counter() - t0
        x0 = np.concatenate([plat.home_pose, np.zeros(6), np.ones(config.n_cylinder_states)])
        self.x0 = np.tile(x0[:, None], (1, n))
        self.X = None

    def inputs(self, forces: np.ndarray) -> np.ndarray:
        """Valve commands (6, n * samples) (V) giving the forces ``K_SV,e U_A`` (N)."""
        return np.concatenate(list(forces / self.config.cylinder.k_sv_expansion), axis=0).T

    def run(self, U: np.ndarray) -> None:
        self.X = np.asarray(self.fn(self.x0, U))

    def leg_lengths(self, n: int) -> np.ndarray:
        """Leg lengths (n, samples, 6) (m) at the force sample instants."""
        X = self.X.reshape(self.X.shape[0], self.n, -1)[:6, :n].transpose(1, 2, 0)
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


def closed_loop(plat, config: PlantConfig) -> ClosedLoop:
    """The plant ``config`` with a leg PD controller holding the static load, compiled."""
    hold = plat.leg_space_dynamics(plat.home_pose, np.zeros(6))[2] / 6546.0
    kp, kd = (20.0, 0.5) if config.kind == "simulation" else (20.0, 0.0)
    loop = ClosedLoop(plat, config, leg_pd_controller(kp, kd, feedforward=hold), block=8)
    loop.compiled  # noqa: B018  (compile or load before timing)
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


def print_timing(times: dict, sim_ms: dict, baseline: str) -> None:
    """us per simulated ms per trajectory (min, median) and MuJoCo-default / row ratios."""
    per = {k: np.array(v) / sim_ms[k] * 1e6 for k, v in times.items()}
    base = per[baseline]
    print(f"\nus per simulated ms per trajectory (= per 1 ms step), and the ratio "
          f"'{baseline}' / row")
    print(f"{'row':62s} {'min':>7s} {'median':>7s} | {'ratio min':>9s} {'median':>7s} {'rounds':>11s}")
    for name, us in per.items():
        rounds = base / us
        print(f"{name:62s} {us.min():7.2f} {np.median(us):7.2f} | {base.min() / us.min():9.2f} "
              f"{np.median(base) / np.median(us):7.2f} {rounds.min():5.2f}-{rounds.max():5.2f}")


def print_accuracy(errors: dict) -> None:
    print(f"\n{'accuracy: max |l - l_ref| over the horizon (m)':62s} {'vs ours 0.1 ms':>15s} "
          f"{'vs MuJoCo 0.1 ms':>17s}")
    for name, (ours, own) in errors.items():
        own_txt = "" if own is None else f"{own:.2e}"
        print(f"{name:62s} {ours:15.2e} {own_txt:>17s}")


def max_dev(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trajectories", type=int, default=40, help="batch size (all rows)")
    ap.add_argument("--seconds", type=float, default=10.0, help="closed-loop trajectory length (s)")
    ap.add_argument("--open-seconds", type=float, default=2.0, help="open-loop trajectory length (s)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing rounds (>= 3)")
    ap.add_argument("--accuracy-trajectories", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="8 trajectories, 2 s closed loop, 1 s open loop, 3 rounds")
    args = ap.parse_args()
    if args.quick:
        args.trajectories, args.seconds, args.open_seconds, args.repeats = 8, 2.0, 1.0, 3
    n, n_acc = args.trajectories, min(args.accuracy_trajectories, args.trajectories)
    plat = Platform.from_urdf()
    sim, exp = PlantConfig.simulation(), PlantConfig.experiment()
    forces = open_loop_forces(plat, n, args.open_seconds)
    ns = forces.shape[1]
    open_ms, closed_ms = n * args.open_seconds * 1e3, n * args.seconds * 1e3

    mj = {"MuJoCo defaults, timestep 1 ms (= our step)": mujoco_model(plat, sim.cylinder, 1e-3),
          "MuJoCo defaults, timestep 2 ms (MuJoCo's default)": mujoco_model(plat, sim.cylinder, 2e-3),
          "MuJoCo RK4, tolerance 1e-12 (exported MJCF), 1 ms": mujoco_model(
              plat, sim.cylinder, 1e-3, integrator=mujoco.mjtIntegrator.mjINT_RK4, tolerance=1e-12)}
    mj_runs = {k: MujocoRollout(m, n, ns) for k, m in mj.items()}
    mj_ctrl = {k: r.controls(forces) for k, r in mj_runs.items()}
    ours_open = OpenLoopPlant(plat, sim, 1e-3, n, ns)
    U = ours_open.inputs(forces)
    loops = {sim.kind: closed_loop(plat, sim), exp.kind: closed_loop(plat, exp)}
    ref = closed_loop_reference(plat, n, args.seconds)

    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; MuJoCo {mujoco.__version__} rollout with "
          f"nthread={THREADS}; ours: generated C (-O3 -march=native), OpenMP map over "
          f"{os.environ.get('OMP_NUM_THREADS', os.cpu_count())} threads")
    print(f"batch: {n} trajectories; open loop {args.open_seconds:g} s ({ns} force samples held "
          f"{FORCE_DT * 1e3:g} ms); closed loop {args.seconds:g} s at 1 kHz, 100 Hz control; "
          f"{args.repeats} interleaved rounds")
    print(f"MuJoCo model: exported MJCF ({mj_runs[next(iter(mj))].model.nv} dof, 6 connect "
          f"loop closures), slides with damping C_A = {sim.cylinder.c_a:g} N s/m and armature "
          f"M_A = {sim.cylinder.m_a:g} kg, ctrl = leg force (N), contacts disabled")
    for name, r in mj_runs.items():
        print(f"  {name}: {describe_mujoco(r.model)}; mean solver iterations/step "
              f"{r.mean_solver_iterations(mj_ctrl[name]):.2f}")
    print(f"ours: simulation plant = Eq. 23 cylinders + multibody, "
          f"{ours_open.dynamics.n_instructions()} CasADi instructions per evaluation, fixed-step "
          f"RK4 (4 evaluations per step) at 1 ms; experiment plant: RK4 at "
          f"{exp.plant_dt * 1e3:g} ms; compile/load {ours_open.compile_seconds:.1f} s (open loop), "
          f"{loops[sim.kind].compile_seconds:.1f} s / {loops[exp.kind].compile_seconds:.1f} s (closed loop)")

    rows = {name: (lambda r=r, c=mj_ctrl[name]: r.run(c)) for name, r in mj_runs.items()}
    rows["ours: simulation plant, open loop, RK4 1 ms (same forces)"] = lambda: ours_open.run(U)
    rows[f"ours: simulation plant, closed loop (PD), RK4 1 ms, {args.seconds:g} s"] = \
        lambda: check_closed_loop(loops[sim.kind].run(ref))
    rows[f"ours: experiment plant, closed loop (PD), RK4 {exp.plant_dt * 1e3:g} ms, {args.seconds:g} s"] = \
        lambda: check_closed_loop(loops[exp.kind].run(ref))
    sim_ms = {k: (closed_ms if "closed loop" in k else open_ms) for k in rows}
    times = interleaved(rows, args.repeats)
    print_timing(times, sim_ms, baseline=next(iter(mj)))

    fine = OpenLoopPlant(plat, sim, 1e-4, n_acc, ns)
    fine.run(U[:, :n_acc * ns])
    l_ref = fine.leg_lengths(n_acc)
    mj_fine = MujocoRollout(mujoco_model(plat, sim.cylinder, 1e-4, integrator=mujoco.mjtIntegrator.mjINT_RK4,
                                         tolerance=1e-12), n_acc, ns)
    mj_fine.run(mj_fine.controls(forces[:n_acc]))
    l_mj_ref = mj_fine.leg_lengths(plat, n_acc)
    errors = {name: (max_dev(r.leg_lengths(plat, n_acc), l_ref), max_dev(r.leg_lengths(plat, n_acc), l_mj_ref))
              for name, r in mj_runs.items()}
    errors["ours: simulation plant, RK4 1 ms"] = (max_dev(ours_open.leg_lengths(n_acc), l_ref), None)
    errors["MuJoCo RK4 0.1 ms, tolerance 1e-12 (model difference)"] = (max_dev(l_mj_ref, l_ref), None)
    print_accuracy(errors)
    print(f"(first {n_acc} trajectories, {args.open_seconds:g} s, leg lengths every "
          f"{FORCE_DT * 1e3:g} ms from the platform pose; motion: legs move up to "
          f"{np.abs(l_ref - plat.mid_stroke_lengths).max() * 1e3:.1f} mm from mid-stroke). The closed-"
          f"loop simulation plant integrates the same dynamics with the same step as its open-loop "
          f"row; the experiment plant's servo-hydraulics have no counterpart in the MJCF")


if __name__ == "__main__":
    main()

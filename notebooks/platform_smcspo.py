# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The platform, its nominal split and SMCSPO in the compiled closed loop
#
# From the URDF to a closed-loop run: kinematics and Eq. 22 at home, the Eq. 25 split
# (the Table 1-like values), and SMC vs SMCSPO on the "experiment" plant (cylinders driven by
# a pilot-operated proportional valve, noisy delayed position sensors) for the first
# seconds of the Fig. 6 motion.

# %%
import matplotlib.pyplot as plt
import numpy as np

from stewart_dyn import Platform
from stewart_dyn.control import build_controller, gains_from_lambda
from stewart_dyn.hydraulics import NominalCylinder
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.info import format_pose
from stewart_dyn.model.split import format_table, linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import paper_roll_translation

plat = Platform.from_urdf()
Mt, Ct, Gt = plat.leg_space_dynamics(plat.home_pose, np.zeros(6))
print("home pose", format_pose(plat.home_pose), "\nequivalent mass per leg (kg)", np.diag(Mt).round(1))

# %% [markdown]
# ## Eq. 25 at home (the analytic counterpart of Table 1)

# %%
sym = build_symbolic_model(plat)
split = linear_split(plat, sym, NominalCylinder())
print(format_table(split.table()))

# %% [markdown]
# ## SMC vs SMCSPO on the experiment plant
# The nominal model of a valve-driven cylinder: the Eq. 23 cylinder matched to the valve's
# no-load velocity (`config.equivalent_cylinder`; `stewart-dyn reproduce` identifies it
# instead, within 5 %). Same Eq. 18 gains (lambda_d = 20) for both controllers, the
# evaluation protocol's plant (one-sample delay, unloaded start) and a 3 s hold at home
# before the first 4 s of the Fig. 6 motion. On this rig the slow valve filters the
# switching of the SMC (no chattering), SMCSPO's input is the smoother one (lower total
# variation), and the one-sample delay limits both: its error is of the same order for
# the two. With the default design mode ('compensated': observer
# poles placed with the nominal damping) these boundary layers satisfy the robustness
# condition K >= k1^2/eps_o (the ratio K eps_o / k1^2 is printed); the paper's Table 2
# design (`mode="paper"`) does not, and `gains_from_lambda` then warns (RobustnessWarning).
# Neither controller adds a gravity feed-forward here (`gravity_ff=False`): the valve-driven
# cylinders hold the weight with their chamber pressures at a centred spool, and the
# valve-cylinder integrates any steady command away (the evaluation's rule,
# `stewart_dyn.studies.evaluation.Run.feeds_gravity_forward`).

# %%
config = PlantConfig.for_evaluation("experiment")  # the command one period late (LoopDelay())
nominal = linear_split(plat, sym, config.equivalent_cylinder).nominal
reference = paper_roll_translation(plat, duration=4.0, hold=3.0)
motion = reference.motion
results = {}
for name in ("smc", "smcspo"):
    gains = gains_from_lambda(20.0, eps_o=0.0135, eps_s=0.5, beta=1.0, nominal=nominal)
    results[name] = ClosedLoop(plat, config, build_controller(name, gains), block=1).run(reference)
    e, u = results[name].error[0][motion], results[name].u[0][motion]
    tv = np.abs(np.diff(u, axis=0)).sum(axis=0).mean()
    print(f"{name:7s} RMS error {1e3 * np.sqrt(np.mean(e**2)):.2f} mm, peak {1e3 * np.abs(e).max():.2f} mm, "
          f"input total variation {tv:.1f} V")
print(f"robustness ratio K eps_o / k1^2 = {gains.robustness_ratio:.2f} (condition: >= 1)")

# %%
fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
for col, name in enumerate(results):
    r = results[name]
    axes[0, col].plot(r.t[motion], 1e3 * r.error[0][motion], label=[f"leg {j + 1}" for j in range(6)])
    axes[0, col].set_title(f"{name}: leg errors (mm)")
    axes[1, col].plot(r.t[motion], r.u[0][motion])
    axes[1, col].set_title(f"{name}: valve commands (V)")
    axes[1, col].set_xlabel("t (s), after the 3 s hold")
axes[0, 0].legend(fontsize=7, ncol=3)
fig.tight_layout()
plt.show()

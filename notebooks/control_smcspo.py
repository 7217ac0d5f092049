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
# # SMCSPO: frequency-domain analysis (Figs. 3-4) and a single-cylinder loop (Figs. 7-8)
#
# The boundary-layer transfer functions of the sliding observer (SO), the sliding
# perturbation observer (SPO), SMC and SMCSPO for the Eq. 18 design, their crossover
# frequencies, and the three controllers on one hydraulic cylinder (Eq. 26 with gravity
# load, Coulomb friction and a sinusoidal disturbance). Derivation:
# `docs/smcspo_derivation.md`.

# %%
import matplotlib.pyplot as plt

from stewart_dyn.control import gains_from_lambda, table2_ratios
from stewart_dyn.control.frequency import crossover_frequencies
from stewart_dyn.control.plots import plot_fig3, plot_fig4, plot_runs
from stewart_dyn.control.single_cylinder import CylinderPlant, compare_controllers, metrics

LAMBDA_D = 20.0

# %% [markdown]
# ## Eq. 18 gains (Table 2)

# %%
plant = CylinderPlant(sensor_noise=5e-5)
gains = gains_from_lambda(LAMBDA_D, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=plant.nominal())
print({k: round(v, 3) for k, v in table2_ratios(gains).items()})

# %% [markdown]
# ## Figs. 3 and 4 and the crossover frequencies

# %%
for name, value in crossover_frequencies(LAMBDA_D).items():
    unit = "dB" if name.endswith("_db") else "x lambda_d"
    print(f"{name:28s} {value if unit == 'dB' else value / LAMBDA_D:8.4f} {unit}")

# %%
fig3 = plot_fig3(LAMBDA_D)
plt.show()

# %%
fig4 = plot_fig4(LAMBDA_D)
plt.show()

# %% [markdown]
# ## Single cylinder: SMC, SMCSPO beta = 0 and beta = 1 (50 um position noise)

# %%
runs = compare_controllers(gains, plant, t_end=6.0)
for label, res in runs.items():
    m = metrics(res)
    print(f"{label:15s} RMS {1e3 * m['rms_error']:6.2f} mm  peak {1e3 * m['peak_error']:6.2f} mm"
          f"  TV {m['input_tv']:6.2f} V")

# %%
fig_runs = plot_runs(runs)
plt.show()

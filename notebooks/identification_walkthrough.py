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
# # Signal-compression identification (Sec. 4.1, Table 1): a walk-through
#
# One cylinder loop identified as `stewart-dyn reproduce` does it for all twelve:
#
# 1. design the time-stretched pulse (TSP) test signal;
# 2. run it, on a slow ramp, on leg 1 of the simulation plant closed by a digital P loop
#    (the other five legs hold the platform with their own loops), in both directions;
# 3. compress the periodic response into the equivalent impulse response and fit the
#    2nd-order model, which gives $\omega_n, \zeta$ and, with the loop gain
#    $K = K_p K_{SV}$, $M_{TL} = K/\omega_n^2$ and $C_{TL} = 2\zeta\omega_n M_{TL}$;
# 4. compare with the paper's Table 1 row and with the analytic values of Eq. 25;
# 5. the same from a recorded experiment (CSV), as one would with data from a rig.

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_dyn import Platform
from stewart_dyn.identification.example import example_csv
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.identification import (ExperimentDesign, FitOptions, identify, identify_recorded,
                                        read_recorded_csv)
from stewart_dyn.identification.on_plant import plant_respond_factory, spool_constants
from stewart_dyn.identification.plots import result_figure, test_signal_figure
from stewart_dyn.identification.testsystems import TABLE1
from stewart_dyn.model.nominal import DIRECTIONS
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model

LEG = 1  # 1..6, as in Table 1
scenario = load_scenario()  # the settings `stewart-dyn reproduce` uses
idn = scenario.identification
print({k: getattr(idn, k) for k in ("kp", "hold_gain", "hold_damping", "ramp_mm_s", "amplitude_mm",
                           "delay_samples")})

# %% [markdown]
# ## 1. The test signal
# A TSP period of $N$ samples has a flat magnitude over the excited band and a group delay
# that sweeps it linearly; the experiment repeats it (settling periods first, then the
# periods that are averaged) on top of a slow ramp that keeps the cylinder moving one way,
# so that one spool constant ($K_{SV}$ of expansion or of retraction) applies throughout.

# %%
ramp = 1e-3 * idn.ramp_mm_s
design = ExperimentDesign(amplitude=1e-3 * idn.amplitude_mm)
print(f"N = {design.n_period} at {design.fs:g} Hz ({design.period_s:.2f} s per period), "
      f"{design.n_settle} settling + {design.n_periods} periods = {design.duration_s:.1f} s, "
      f"resolution {design.resolution_hz:.3f} Hz")
fig_signal = test_signal_figure(design.for_direction(DIRECTIONS[0], ramp))
plt.show()

# %% [markdown]
# ## 2. The experiment on the simulation plant
# `plant_respond_factory` turns the plant into `respond(u) -> y` per leg and direction: the
# P loop ($K_p$) on the leg under test, stiffer holding loops on the others, every leg on
# the ramp; `identify` runs the experiment, compresses and fits. The fit models the
# sampled loop (zero-order hold and the loop's delay, wherever it sits).

# %%
plat = Platform.from_urdf()
config = PlantConfig.for_evaluation("simulation", scenario.plant.identification_delay(idn.delay_samples))
factory = plant_respond_factory(plat, config, idn.kp, ramp_speed=ramp, hold_gain=idn.hold_gain,
                                hold_damping=idn.hold_damping,
                                start_offset=0.5 * ramp * design.duration_s)
k_sv = spool_constants(config)
options = FitOptions(loop="sampled", delay=config.delay.loop_samples)
results = {}
for i, direction in enumerate(DIRECTIONS):
    results[direction] = identify(factory(LEG - 1, direction), design.for_direction(direction, ramp),
                                  loop_gain=idn.kp * k_sv[LEG - 1, i], direction=direction,
                                  options=options)
    print(f"leg {LEG} {direction:10s} {results[direction].summary()}")

# %% [markdown]
# ## 3. Compressed impulse response and 2nd-order fit
# Panel (c): the mean over the averaged periods of the compressed response (with its
# spread) against the fitted model; (d)-(f): the frequency response, the model and the
# coherence over periods in the excited band.

# %%
fig_expansion = result_figure(results["expansion"], f"simulation plant, leg {LEG}, expansion")
plt.show()

# %%
fig_retraction = result_figure(results["retraction"], f"simulation plant, leg {LEG}, retraction")
plt.show()

# %% [markdown]
# ## 4. Against Table 1
# The paper's row for this leg (its rig), the analytic value of our plant (Eq. 25 at home
# with the identification's loop gain: what an ideal identification of this plant should
# find) and our identified value. Our plant is not the paper's rig, so the paper's row is
# the order of magnitude to expect, the analytic row the value to match. A fit is flagged
# "uncertain" when the 2-sigma relative uncertainty of $\omega_n$ or $\zeta$ exceeds
# `FitOptions.tolerance` (2 %); the verdict line prints both.

# %%
sym = build_symbolic_model(plat)
analytic = linear_split(plat, sym, config.cylinder).reference(idn.kp)


def row(label, values):
    return f"{label:34s}" + "".join(f"{v:11.3f}" for v in values)


print(f"{'':34s}{'omega_n':>11s}{'zeta':>11s}{'M_TL (kg)':>11s}{'C_TL':>11s}")
for direction, r in results.items():
    ours = (r.fit.omega_n, r.fit.zeta, r.physical.m_tl, r.physical.c_tl)
    print(row(f"leg {LEG} {direction}: paper Table 1", TABLE1[(LEG, direction)]))
    print(row("  our plant, analytic (Eq. 25)", analytic[(LEG, direction)]))
    print(row("  our plant, identified", ours))
    print(row("  identified / analytic - 1 (%)",
              100 * (np.array(ours) / np.array(analytic[(LEG, direction)]) - 1)))
    print(f"  2-sigma relative uncertainty: omega_n {200 * r.fit.omega_n_std / r.fit.omega_n:.1f} %, "
          f"zeta {200 * r.fit.zeta_std / r.fit.zeta:.1f} % (tolerance {100 * options.tolerance:g} %); "
          f"verdict: {'ok' if r.ok else 'FLAGGED: ' + ', '.join(r.flags)}")

# %% [markdown]
# ## 5. From a recorded experiment (CSV)
# `identification/data/example_leg1_expansion.csv` is a synthetic record of the Table 1
# leg-1 expansion loop with 0.02 mm RMS sensor noise: columns `time_s, command,
# position_m, valve_v` and `# key = value` metadata (period, settling periods, direction,
# loop gain) that `identify_recorded` uses. Its true parameters are the paper's, so here
# the Table 1 row is the value to match.

# %%
# the clone's identification/data/example_leg1_expansion.csv (found from the folder the notebook
# runs in, up); opened outside a clone, the same recording written to a temporary folder
CSV = example_csv(Path.cwd(), Path(tempfile.mkdtemp()) / "example_leg1_expansion.csv")
rec = read_recorded_csv(CSV)
print(f"{rec.time_s.size} samples at {rec.fs:g} Hz;",
      ", ".join(f"{k} = {v}" for k, v in rec.metadata.items()))
from_csv = identify_recorded(rec)
print(from_csv.summary())
ours = (from_csv.fit.omega_n, from_csv.fit.zeta, from_csv.physical.m_tl, from_csv.physical.c_tl)
paper = TABLE1[(1, "expansion")]
print(f"\n{'':34s}{'omega_n':>11s}{'zeta':>11s}{'M_TL (kg)':>11s}{'C_TL':>11s}")
print(row("leg 1 expansion: paper Table 1", paper))
print(row("  identified from the CSV", ours))
print(row("  identified / paper - 1 (%)", 100 * (np.array(ours) / np.array(paper) - 1)))

# %%
fig_csv = result_figure(from_csv, CSV.name)
plt.show()

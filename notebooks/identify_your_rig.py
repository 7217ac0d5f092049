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
# # Identify your own rig: a recording in, the controller's model out
#
# One position-controlled cylinder, identified from an ordinary closed-loop recording (no
# special test signal), with the model
#
# $$m\,\ddot x + c\,\dot x + f_c\,\mathrm{sign}(\dot x) + f_0 = k\,u(t - d\,T_s)$$
#
# ($m = M_{TL}$ in kg, $c = C_{TL}$ in N s/m, $k = K_{SV}$ in N/V for a cylinder of Eq. 25):
#
# 1. a recording: here made on leg 1 of the project's simulation plant in its P loop and
#    written as CSV to a temporary folder (with your rig: your CSV or MATLAB `.mat` log);
# 2. `stewart-dyn identify` on it: inverse-dynamics least squares, then the output-error
#    refinement, with standard deviations, condition number and residuals;
# 3. validation on a second recording: simulated vs measured position and force;
# 4. the parameters handed to the controller design (`identification.toml` ->
#    `load_identification` -> `gains_from_lambda`).
#
# The notebook makes its own data, so it runs wherever it is opened.

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.signal import butter, sosfiltfilt

from stewart_dyn.cli import build_parser
from stewart_dyn.control import gains_from_lambda
from stewart_dyn.identification import load_identification
from stewart_dyn.identification.axis_command import identify_axis
from stewart_dyn.identification.axis_plots import axis_figure
from stewart_dyn.identification.axis_sim import Controller, validate
from stewart_dyn.identification.linearized import linearized_loop_prediction
from stewart_dyn.identification.on_plant import plant_respond_factory, spool_constants
from stewart_dyn.identification.recordings import read_recording
from stewart_dyn.model.platform import Platform
from stewart_dyn.model.split import IDENTIFICATION_GAIN
from stewart_dyn.sim.plant import PlantConfig

WORK = Path(tempfile.mkdtemp(prefix="identify-rig-"))
KP = IDENTIFICATION_GAIN           # the rig's P gain (V/m)
HOLD, DAMP, RAMP = 4320.0, 43.2, 0.015

# %% [markdown]
# ## 1. Two recordings
# The reference is a slow ramp (the rod moves out) plus a random 2 Hz-band motion of 3 mm RMS:
# any excitation that moves the rod at varied speeds and accelerations will do. The log has the
# columns a rig's controller would write: time, set-point, measured position (valve voltage
# omitted on purpose: the command is rebuilt from the stated P gain).

# %%
plat = Platform.from_urdf()
config = PlantConfig.simulation()
respond = plant_respond_factory(plat, config, KP, ramp_speed=RAMP, hold_gain=HOLD, hold_damping=DAMP,
                                start_offset=0.1)(0, "expansion")


def record(path: Path, seed: int, n: int = 1500) -> Path:
    t = np.arange(n) * config.control_dt
    r = sosfiltfilt(butter(2, 2.0, fs=1 / config.control_dt, output="sos"),
                    np.random.default_rng(seed).normal(size=n))
    r = 0.003 * r / r.std() + RAMP * t
    y = respond(r)
    rows = "\n".join(f"{a:.4f},{b:.9g},{c:.9g}" for a, b, c in zip(t, r, y))
    path.write_text("# leg 1, P loop, Kp = 256 V/m\nt,setpoint,length\n" + rows + "\n", encoding="utf-8")
    return path


fit_csv, val_csv = record(WORK / "run1.csv", 0), record(WORK / "run2.csv", 1)
print(fit_csv, val_csv)

# %% [markdown]
# ## 2. `stewart-dyn identify`
# The command line (here its parser and command, in-process). `--input-gain` is the valve's $K_{SV}$ (N/V);
# without it the values would be per unit gain ($m/k$, $c/k$), which is all the controller
# needs. `--all-legs` also writes an `identification.toml` with this cylinder for every leg.

# %%
k_sv = float(spool_constants(config)[0, 0])
OUT = WORK / "out"
args = build_parser().parse_args(["identify", str(fit_csv), "--columns", "time=t,reference=setpoint,position=length",
             "--controller", f"p:{KP}", "--input-gain", f"{k_sv}", "--validate", str(val_csv),
             "--out", str(OUT), "--all-legs"])
print("exit status", args.func(args))  # what `stewart-dyn identify ...` runs (main() would switch to Agg)

# %% [markdown]
# ## 3. Fit and validation
# The same through the library, to draw the figure here: the model simulated in the P loop
# with the recorded set-point against the measured length (top), and the force the model
# predicts from the measured motion against $k u$ (bottom); left the fitted record, right the
# second one. Against the plant's own linear prediction (the leg in its loop, the other five
# holding, `linearized_loop_prediction`).

# %%
columns = {"time": "t", "reference": "setpoint", "position": "length"}
ctrl = Controller(KP)
rec, other = read_recording(fit_csv, columns), read_recording(val_csv, columns)
ident = identify_axis(rec, input_gain=k_sv, controller=ctrl)
own = validate(ident.best, rec, ident.force, controller=ctrl)
check = validate(ident.best, other, ctrl.kp * (other.reference - other.position), controller=ctrl)
fig = axis_figure(own, check, per_unit_gain=False, title="leg 1, simulation plant")
plt.show()
wn, z, g = linearized_loop_prediction(plat, config, KP, 0, "expansion", hold_gain=HOLD, hold_damping=DAMP)
m_pred = KP * k_sv / (g * wn**2)
c_pred = 2 * z * wn * m_pred
for name, pred in (("m", m_pred), ("c", c_pred)):
    fit = ident.best
    print(f"{name}: identified {fit.theta[name]:9.2f} +- {fit.std[name]:.2f}, plant's prediction "
          f"{pred:9.2f}, difference {100 * (fit.theta[name] / pred - 1):+.1f} %")

# %% [markdown]
# ## 4. Into the controller design
# `identification.toml` is what `stewart-dyn tune --identification`, `robustness
# --identification` and the Python API read: the loader validates it and gives the
# `NominalModel` ($M_{TL}, C_{TL}, K_{SV}$ per leg and direction) that Eq. 18 designs with.

# %%
table = load_identification(OUT / "identification.toml")
nominal = table.nominal
print(f"M_TL = {nominal.m_tl[0, 0]:.1f} kg, C_TL = {nominal.c_tl[0, 0]:.0f} N s/m, "
      f"K_SV = {nominal.k_sv[0, 0]:.2f} N/V (all legs)")
gains = gains_from_lambda(20.0, eps_o=0.0135, eps_s=0.5, beta=1.0, nominal=nominal)
print(f"SMCSPO at lambda_d = 20 rad/s: alpha3 = {gains.alpha3:.3f}, k1 = {gains.k1:.4f} m/s, "
      f"k2 = {gains.k2:.3f} m/s^2, K = {gains.K:.1f} m/s^2")

"""The README's payload-identification numbers ("Identify the payload"): the excitation's
condition number and the errors on drawn Monte-Carlo payloads, on the rigid-body model and
on the experiment plant (closed loop, 500 Hz recording, 0.1 bar pressure noise).

    python benchmarks/payload_identification.py [--plants 8] [--rigid-plants 20] [--seed 13]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stewart_dyn import Platform
from stewart_dyn.hydraulics.valves import valve_preset
from stewart_dyn.identification.payload_excitation import design_excitation
from stewart_dyn.identification.payload_validation import (PayloadErrors, drawn_payload, identify_from_recording,
                                                           payload_spread, rigid_body_recording, rollout_recording,
                                                           simulate_experiment)
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.studies.robustness import PlantSpread

PRESSURE_NOISE = 1.0e4      # Pa


def summary(name: str, errors: list[PayloadErrors]) -> None:
    a = np.array([(e.mass, e.com, e.inertia) for e in errors])
    print(f"{name}: mass max {100 * a[:, 0].max():.2f} % (median {100 * np.median(a[:, 0]):.2f}), centre of mass "
          f"max {1e3 * a[:, 1].max():.1f} mm (median {1e3 * np.median(a[:, 1]):.1f}), inertia "
          f"{100 * a[:, 2].min():.0f}-{100 * a[:, 2].max():.0f} % (median {100 * np.median(a[:, 2]):.0f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plants", type=int, default=8)
    ap.add_argument("--rigid-plants", type=int, default=20)
    ap.add_argument("--seed", type=int, default=13)
    args = ap.parse_args()
    plat, hyd = Platform.from_urdf(), valve_preset("proportional")
    t0 = time.perf_counter()
    design = design_excitation(plat)
    print(f"design_excitation: cond(W) {design.condition_raw:.3g} SI ({design.candidates[:, 1].min():.3g}.."
          f"{design.candidates[:, 1].max():.3g} over {len(design.candidates)} candidates), "
          f"{design.condition:.3g} equilibrated, {time.perf_counter() - t0:.1f} s")
    spread = PlantSpread.from_toml()
    sym = build_symbolic_model(plat)
    rigid = spread.draw(args.rigid_plants, args.seed, hydraulics=hyd, platform=plat)
    t = np.arange(0.0, 30.0, 0.01)
    errors = []
    for k in range(rigid.n):
        rec = rigid_body_recording(plat, sym, rigid.parameters[k], design.trajectory, t, pose_noise=2e-5,
                                   force_noise=PRESSURE_NOISE * np.hypot(hyd.piston_area, hyd.annulus_area), seed=k)
        est = identify_from_recording(plat, rec, cutoff=design.trajectory.cutoff)
        errors.append(PayloadErrors.of(est, drawn_payload(plat, rigid.parameters[k])))
    summary(f"rigid body, {rigid.n} plants, 30 s at 100 Hz", errors)
    for label, drawn, friction in (("payload drawn alone", payload_spread(spread), "nominal"),
                                   ("full Monte-Carlo draw", spread, "identified")):
        plants = drawn.draw(args.plants, args.seed, hydraulics=hyd, platform=plat)
        res = simulate_experiment(plat, design.trajectory, drawn, plants.parameters, duration=30.0, seed=3)
        errors = []
        for k in range(plants.n):
            rec = rollout_recording(plat, res, k, hyd, pressure_noise=PRESSURE_NOISE, seed=k)
            rec = {key: v[len(v) // 12:] for key, v in rec.items()}       # the first 2.5 s: start transient
            est = identify_from_recording(plat, rec, cutoff=design.trajectory.cutoff, hydraulics=hyd,
                                          friction=friction)
            errors.append(PayloadErrors.of(est, drawn_payload(plat, plants.parameters[k])))
        summary(f"experiment plant, {label}, friction {friction}, {plants.n} plants", errors)


if __name__ == "__main__":
    main()

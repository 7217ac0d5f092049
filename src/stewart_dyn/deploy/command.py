"""The ``stewart-dyn export-controller`` and ``stewart-dyn rig`` sub-commands (their options:
:mod:`.arguments`).

``export-controller --out DIR [--scenario F] [--identification F] [--tuning F]`` writes the
C99 project of the designed SMCSPO (:mod:`~stewart_dyn.deploy.export`); ``rig --listen
HOST:PORT [--duration S] [--view]`` serves the simulated experiment rig
(:mod:`~stewart_dyn.deploy.rig`), on 127.0.0.1:47000 unless told otherwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..core.exceptions import InputError
from .design import deployed_design
from .export import SafetyLimits, build_project, export_controller
from .rig import Rig, go_realtime, open_socket
from .rig_plant import RigPlant

def run_export(args: argparse.Namespace) -> int:
    limits = SafetyLimits(args.rate_limit, args.stroke_guard, args.watchdog, args.ramp)
    design = deployed_design(args.scenario, args.identification, args.tuning, duration=args.motion)
    out = export_controller(design, args.out, limits)
    print(f"wrote the SMCSPO controller project to {out} (lambda_d = {design.lambda_d:g} rad/s, "
          f"{design.reference.n_samples} reference periods; identification: {design.sources['identification']}; "
          f"tuning: {design.sources['tuning']})")
    if args.build:
        print(f"built {build_project(out)}")
    else:
        print(f"build it with: make -C {out}")
    return 0


def run_rig(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {args.seed}")
    design = deployed_design(args.scenario, args.identification, args.tuning, duration=args.motion)
    rig = Rig(RigPlant(design.platform, design.plant, design.reference, seed=args.seed), mode=args.mode,
              duration=args.duration, timeout=args.timeout, view=args.view)
    host, port = args.listen
    with open_socket(host, port) as sock:
        bound = sock.getsockname()
        realtime = "realtime off (--no-realtime)" if args.no_realtime else go_realtime()
        print(f"rig listening on {bound[0]}:{bound[1]} ({args.mode}, {design.plant.control_dt * 1e3:g} ms periods, "
              f"noise seed {args.seed}, {realtime}); start the controller with --rig {bound[0]}:{bound[1]}", flush=True)
        summary = rig.serve(sock)
    if args.record:
        rig.save(Path(args.record))
    print(json.dumps(summary), flush=True)
    return 0

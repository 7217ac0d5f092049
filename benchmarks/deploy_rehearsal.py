"""Rehearsal of the rig: the built C controller against the simulated rig on 127.0.0.1.

    python benchmarks/deploy_rehearsal.py [--motion 60] [--modes lockstep,wallclock] [--out DIR]

Exports the designed SMCSPO (``stewart-dyn export-controller``: the packaged scenario, the
identification and tuning files of ``results/`` where present), builds it with make, runs
the offline closed loop of the same design, reference (the Fig. 6 motion of ``--motion`` s
after the scenario's hold) and noise seed (1, stream 0), then for each mode a rig process
(``stewart-dyn rig --record``) and the controller process (``SCHED_FIFO``/``mlockall``
where permitted). Reports per mode: the agreement with the offline loop (largest
differences of the readings, the true leg lengths and the commands; periods that differ,
the first), the controller's period jitter (p50 / p99 / max), overruns (deadline misses)
and missed readings, the rig's late periods and missing commands, the reading-to-command
time and the command transit (p50 / p99 / max), the safety limits that acted, and the
machine's load (``uptime``) before and after. Writes ``rehearsal.json`` and the logs to
``--out`` (default: a new folder under the system's temporary directory).

Lock-step: the rig steps one period per command, so a late reading costs wall time and
leaves the trajectory bit for bit the offline one. Wall clock: the rig keeps its own clock
and holds the previous command when the new one is late; from the first such period the
trajectories part (the benchmark prints where).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from stewart_dyn.deploy import build_project, deployed_design, export_controller
from stewart_dyn.deploy.rehearsal import agreement, commands_by_period, offline_run, read_log


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def _rig(out: Path, mode: str, motion: float) -> tuple[subprocess.Popen, int]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[1] / "src"),
                                                         os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "stewart_dyn.cli", "rig", "--listen", "127.0.0.1:0", "--mode", mode,
                             "--motion", str(motion), "--record", str(out / f"rig_{mode}.npz")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "rig listening on" not in line:
        raise SystemExit(f"the rig did not start: {line}{proc.stderr.read() if proc.stderr else ''}")
    return proc, int(line.split("rig listening on 127.0.0.1:")[1].split()[0])


def rehearse(exe: Path, out: Path, mode: str, motion: float, offline) -> dict:
    rig, port = _rig(out, mode, motion)
    log = out / f"controller_{mode}.csv"
    t0 = time.perf_counter()
    ctl = subprocess.run([str(exe), "--rig", f"127.0.0.1:{port}", "--reference", str(exe.parent / "reference.csv"),
                          "--log", str(log), "--start-timeout", "60"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    rig_out, _ = rig.communicate(timeout=60)
    controller = json.loads([s for s in ctl.stdout.splitlines() if s.startswith("{")][-1])
    served = json.loads(rig_out.strip().splitlines()[-1])
    rec = np.load(out / f"rig_{mode}.npz")
    cols = read_log(log)
    n = offline.y.shape[1]
    agree = agreement(offline, rec["y"], rec["l"], commands_by_period(cols, n))
    limited = cols["limited"].astype(int)
    return {"mode": mode, "exit": ctl.returncode, "wall_s": wall, "realtime": ctl.stderr.strip().splitlines()[:2],
            "controller": controller, "rig": served, "agreement": agree.__dict__,
            "held_commands": int(rec["held"].sum()), "first_held": int(np.argmax(rec["held"])) if rec["held"].any() else -1,
            "limits_acted": {"saturation": int(np.sum(limited & 1 > 0)), "rate": int(np.sum(limited & 2 > 0)),
                             "stroke": int(np.sum(limited & 4 > 0))},
            "compute_us": {"p50": float(np.percentile(cols["compute_us"], 50)),
                           "p99": float(np.percentile(cols["compute_us"], 99)), "max": float(cols["compute_us"].max())}}


def _print(r: dict) -> None:
    c, g, a = r["controller"], r["rig"], r["agreement"]
    j = c["jitter_us"]
    print(f"\n[{r['mode']}] exit {r['exit']} ({c['outcome']}), {c['periods']} periods in {r['wall_s']:.1f} s; "
          f"{'; '.join(r['realtime'])}")
    print(f"  agreement over {a['periods']} periods: |dy| <= {a['dy']:.3g} m, |dl| <= {a['dl']:.3g} m, "
          f"|du| <= {a['du']:.3g} V; {a['differing']} periods differ (first {a['first']})")
    print(f"  controller: jitter p50 {j['p50']:.0f} us, p99 {j['p99']:.0f} us, max {j['max']:.0f} us; compute "
          f"p50 {r['compute_us']['p50']:.0f} us, max {r['compute_us']['max']:.0f} us; overruns {c['overruns']}, "
          f"missed readings {c['missed_readings']}, rejected packets {c['packets']['rejected']}")
    rep, tr = g["reply_us"], g["transit_us"]
    print(f"  rig: late periods {g['late_periods']}, missing commands {g['missing_commands']} (held: "
          f"{r['held_commands']}, first {r['first_held']}), resent readings {g['resent_readings']}, "
          f"rejected {g['packets']['rejected']}")
    print(f"  reading -> command (rig clock): p50 {rep['p50']:.0f} us, p99 {rep['p99']:.0f} us, max {rep['max']:.0f} us; "
          f"command transit p50 {tr['p50']:.0f} us, p99 {tr['p99']:.0f} us, max {tr['max']:.0f} us")
    print(f"  safety limits acted (periods): {r['limits_acted']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--motion", type=float, default=60.0, help="seconds of Fig. 6 motion (default 60)")
    parser.add_argument("--modes", default="lockstep,wallclock", help="rig modes, comma-separated")
    parser.add_argument("--out", default=None, help="output folder (default: a new temporary one)")
    args = parser.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="deploy-rehearsal-"))
    out.mkdir(parents=True, exist_ok=True)
    load_before = _uptime()
    design = deployed_design(duration=args.motion)
    exe = build_project(export_controller(design, out / "controller"))
    offline = offline_run(design, seed=1)
    du = np.abs(np.diff(offline.u[0], axis=0)).max()
    print(f"design: {design.sources}; {design.reference.n_samples} periods; offline max |u| "
          f"{np.abs(offline.u[0]).max():.2f} V, max step {du:.3f} V per period; load before: {load_before}")
    results = [rehearse(exe, out, mode, args.motion, offline) for mode in args.modes.split(",")]
    for r in results:
        _print(r)
    load_after = _uptime()
    print(f"\nload after: {load_after}\nwrote {out / 'rehearsal.json'}")
    (out / "rehearsal.json").write_text(json.dumps({"load_before": load_before, "load_after": load_after,
                                                    "offline_max_du_V": float(du), "results": results}, indent=1))


if __name__ == "__main__":
    main()

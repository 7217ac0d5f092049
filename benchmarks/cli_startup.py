"""Start-up time of the command line: ``stewart-dyn --help`` against a bare interpreter.

    python benchmarks/cli_startup.py [--repeats 5]

Each row is a fresh interpreter (``sys.executable``) with this checkout's ``src`` first on
``PYTHONPATH``, run ``--repeats`` times, the rows interleaved so that a change of machine load
touches all of them alike:

* ``python -c pass``: the interpreter alone (the floor of any command);
* ``import stewart_dyn``: the package's public facade;
* ``stewart-dyn --help``, ``stewart-dyn tune --help``, ``stewart-dyn robustness --help``: what the
  console script runs (``from stewart_dyn.cli import main; sys.exit(main([...]))``), without the
  launcher of the environment (a pyenv shim alone costs tens of ms);
* ``stewart-dyn info --format bogus``: an argument error (exit status 2).

Prints the min and median wall time (ms) of each row, the median minus the bare interpreter's,
and the machine load (``uptime``) before and after.

Measured on this 2-core machine, 5 runs per row, median (min) in ms, before (every package
``__init__`` and ``cli.py`` importing eagerly; load average 1.0-2.0) and after (lazy exports,
light option modules, deferred runners; load average 1.4-1.7):

================================  ============  ============
command                           before        after
================================  ============  ============
python -c pass                    61 (38)       60 (41)
import stewart_dyn                417 (243)     83 (50)
stewart-dyn --help                3603 (3260)   277 (239)
stewart-dyn tune --help           2841 (2470)   1366 (1223)
stewart-dyn robustness --help     3519 (3024)   316 (269)
stewart-dyn info --format bogus   3378 (2718)   331 (243)
================================  ============  ============

What is left of ``--help`` is numpy (``core.validate``, about 90 ms) and tqdm (``core.progress``);
``tune --help`` shows the validated scenario's GA, so it loads the scenario (CasADi, Pinocchio).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CLI = "import sys; from stewart_dyn.cli import main; sys.exit(main({argv!r}))"
ROWS = {
    "python -c pass": "pass",
    "import stewart_dyn": "import stewart_dyn",
    "stewart-dyn --help": CLI.format(argv=["--help"]),
    "stewart-dyn tune --help": CLI.format(argv=["tune", "--help"]),
    "stewart-dyn robustness --help": CLI.format(argv=["robustness", "--help"]),
    "stewart-dyn info --format bogus": CLI.format(argv=["info", "--format", "bogus"]),
}


def uptime() -> str:
    """The ``uptime`` line (load averages over 1, 5 and 15 min)."""
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def child_env() -> dict[str, str]:
    """The environment with this checkout's ``src`` first on ``PYTHONPATH``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SRC), env.get("PYTHONPATH")]))
    return env


def wall_time(code: str, env: dict[str, str]) -> float:
    """Wall time (s) of ``python -c code`` in a fresh interpreter; its output discarded."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if done.returncode not in (0, 2):        # 2: the argument error row, and argparse's usage
        raise RuntimeError(f"{code!r} exited {done.returncode}: {done.stderr.strip()}")
    return elapsed


def measure(repeats: int) -> dict[str, list[float]]:
    """``repeats`` wall times (s) of each row of :data:`ROWS`, interleaved."""
    env = child_env()
    times: dict[str, list[float]] = {name: [] for name in ROWS}
    for _ in range(repeats):
        for name, code in ROWS.items():
            times[name].append(wall_time(code, env))
    return times


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each row (default: 5)")
    args = parser.parse_args(argv)
    print(f"load before: {uptime()}")
    times = measure(max(args.repeats, 1))
    base = statistics.median(times["python -c pass"])
    print(f"{'command':34s} {'min ms':>8s} {'median ms':>10s} {'- bare ms':>10s}")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:34s} {1e3 * min(values):8.0f} {1e3 * median:10.0f} {1e3 * (median - base):10.0f}")
    print(f"load after:  {uptime()}  ({args.repeats} runs per row, {sys.executable})")


if __name__ == "__main__":
    main()

r"""``stewart-dyn export-controller``: the designed SMCSPO as a self-contained C99 project.

:func:`export_controller` writes into a folder the CasADi-generated step and init
(:func:`~stewart_dyn.control.codegen.generate_c`), ``deploy_config.h`` (the parameter
vector, the period, the safety limits), the packet code and the real-time loop
(``templates/``: ``protocol.c``, ``protocol.h``, ``main.c``, ``Makefile``), the compiled
forward kinematics (:func:`~stewart_dyn.model.fk_native.write_c`: ``stewart_fk.c``, with
which the loop logs the platform pose of every reading), the reference
rows (``reference.csv``, 17 significant digits: the doubles round-trip exactly) and a
``README.md`` documenting the loop and the packet (:mod:`stewart_dyn.deploy.protocol`).
:func:`build_project` runs ``make`` there. The program needs libc and libm only.

Safety limits (:class:`SafetyLimits`): the command saturation is the design's
:math:`u_{max}`; the rate limit :data:`RATE_LIMIT` (250 V/s, 2.5 V per 10 ms period) is four
times the largest step of the designed controller's command in the offline Fig. 6 run
(0.61 V over the 63 s run of ``benchmarks/deploy_rehearsal.py``, which counts the periods
each limit acted: none), so that it guards against a faulty step without shaping a healthy
one.
"""

from __future__ import annotations

import shutil
import string
import subprocess
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..control.codegen import find_compiler, generate_c
from ..core.exceptions import InputError, SimulationError
from ..model.fk_native import write_c as write_fk_c
from . import protocol
from .arguments import RAMP_PERIODS, RATE_LIMIT, STROKE_GUARD, WATCHDOG_PERIODS
from .design import DeployedDesign

#: Where the controller looks for the rig by default (``stewart-dyn rig``'s default).
DEFAULT_RIG = "127.0.0.1:47000"
TEMPLATES = ("main.c", "protocol.c", "protocol.h", "Makefile")
#: The controller's state groups (6 legs each) by state size (``control.controllers.smcspo``).
STATE_GROUPS = {24: ("x1_hat", "x2_hat", "x3_hat", "sigma_hat"),
                30: ("x1_hat", "x2_hat", "x3_hat", "ubar_held", "sigma_hat")}


@dataclass(frozen=True)
class SafetyLimits:
    """The exported loop's limits: ``rate_limit`` (V/s), ``stroke_guard`` (m), ``watchdog``
    and ``ramp`` (periods)."""

    rate_limit: float = RATE_LIMIT
    stroke_guard: float = STROKE_GUARD
    watchdog: int = WATCHDOG_PERIODS
    ramp: int = RAMP_PERIODS

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_limit) and self.rate_limit > 0):
            raise InputError(f"rate_limit must be a finite number > 0 V/s, got {self.rate_limit!r}")
        if not (np.isfinite(self.stroke_guard) and 0 <= self.stroke_guard < 0.25):
            raise InputError(f"stroke_guard must be in [0, 0.25) m, got {self.stroke_guard!r}")
        for name in ("watchdog", "ramp"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100000:
                raise InputError(f"{name} must be an integer in [1, 100000] periods, got {v!r}")


def _c_array(values: np.ndarray) -> str:
    return "{" + ", ".join(f"{float(v):.17g}" for v in np.ravel(values)) + "}"


def state_names(nx: int) -> list[str]:
    """Column names of the controller state in the log (``x1_hat_1`` ... by leg)."""
    groups = STATE_GROUPS.get(nx)
    if groups is None:
        return [f"xc{i}" for i in range(nx)]
    return [f"{g}_{j + 1}" for g in groups for j in range(6)]


def _template(name: str) -> str:
    return (resources.files("stewart_dyn.deploy") / "templates" / name).read_text(encoding="utf-8")


def _config_values(design: DeployedDesign, limits: SafetyLimits) -> dict[str, str]:
    ctrl, g, plat_stroke = design.controller, design.gains, design.platform.stroke
    return {"nx": str(ctrl.nx), "nd": str(ctrl.nd), "np": str(ctrl.params.size),
            "dt": f"{ctrl.dt:.17g}", "dt_ns": f"{int(round(ctrl.dt * 1e9))}LL", "u_max": f"{g.u_max:.17g}",
            "rate_limit": f"{limits.rate_limit:.17g}", "stroke_guard": f"{limits.stroke_guard:.17g}",
            "stroke_min": _c_array(plat_stroke[:, 0]), "stroke_max": _c_array(plat_stroke[:, 1]),
            "watchdog": str(limits.watchdog), "ramp": str(limits.ramp), "rig": DEFAULT_RIG,
            "params": _c_array(ctrl.params), "reading_names": ",".join(f"y{j + 1}" for j in range(6)),
            "command_names": ",".join(f"u{j + 1}" for j in range(6)), "state_names": ",".join(state_names(ctrl.nx))}


def _readme(design: DeployedDesign, limits: SafetyLimits) -> str:
    g, ref, scen = design.gains, design.reference, design.scenario
    stroke = design.platform.stroke
    doc = protocol.__doc__ or ""
    packet = "```\n" + doc[doc.index("One datagram"):].strip() + "\n```"
    groups = STATE_GROUPS.get(design.controller.nx, ("xc",))
    return string.Template(_template("README.md.in")).substitute(
        dt_ms=f"{design.controller.dt * 1e3:g}", scenario=design.sources["scenario"],
        identification=design.sources["identification"], tuning=design.sources["tuning"],
        lambda_d=f"{design.lambda_d:g}", mode=design.mode, beta=f"{g.beta:g}", eps_o=f"{g.eps_o:g}",
        eps_s=f"{g.eps_s:g}", deadband=f"{g.deadband_v:g}", n_ref=ref.n_samples, hold=f"{scen.reference.hold:g}",
        duration=f"{ref.t[-1]:g}", rig=DEFAULT_RIG, watchdog=limits.watchdog, ramp=limits.ramp,
        u_max=f"{g.u_max:g}", rate_limit=f"{limits.rate_limit:g}",
        rate_step=f"{limits.rate_limit * design.controller.dt:g}", stroke_guard=f"{limits.stroke_guard:g}",
        stroke_range=f"{stroke[:, 0].min():.4f}, {stroke[:, 1].max():.4f}", packet=packet,
        state_layout=", ".join(f"{n}_1..{n}_6" for n in groups))


def write_reference(design: DeployedDesign, path: Path) -> Path:
    """``reference.csv``: a header, then per period the 24 reference values ``l_d, ld_d,
    ldd_d, f_g`` (6 each; m, m/s, m/s^2, N), the controller's ``r`` (17 significant digits)."""
    names = [f"{s}_{j + 1}" for s in ("l_d", "ld_d", "ldd_d", "f_g") for j in range(6)]
    rows = design.reference.stacked()[0]
    body = "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows)
    path.write_text(",".join(names) + "\n" + body + "\n", encoding="ascii")
    return path


def export_controller(design: DeployedDesign, out: str | Path, limits: SafetyLimits = SafetyLimits()) -> Path:
    """Write the C99 project of ``design`` into ``out`` (module docstring); returns ``out``.
    An existing ``out`` must be a folder; files of the same names are replaced."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        generate_c(design.controller, out)
        write_fk_c(design.platform, out)      # the pose from the readings, for the log
        for name in TEMPLATES:
            (out / name).write_text(_template(name), encoding="utf-8")
        config = string.Template(_template("deploy_config.h.in")).substitute(_config_values(design, limits))
        (out / "deploy_config.h").write_text(config, encoding="utf-8")
        write_reference(design, out / "reference.csv")
        (out / "README.md").write_text(_readme(design, limits), encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write the controller project to {str(out)!r}: {exc}") from None
    return out


def build_project(folder: str | Path) -> Path:
    """Run ``make`` in an exported project; returns the path of ``smcspo_controller``. A
    SimulationError without make or a C compiler, or with the compiler's messages."""
    folder = Path(folder)
    make, cc = shutil.which("make"), find_compiler()
    if make is None or cc is None:
        raise SimulationError(f"building {folder} needs make and a C compiler (found make: {make}, cc: {cc})")
    proc = subprocess.run([make, "-s", "-C", str(folder), f"CC={cc}"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SimulationError(f"make in {folder} failed:\n{proc.stdout[-2000:]}{proc.stderr[-4000:]}")
    return folder / "smcspo_controller"

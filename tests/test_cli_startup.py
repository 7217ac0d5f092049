"""Start-up of the command line: ``--help``, every ``COMMAND --help`` and an argument error run
without importing the heavy dependencies (the runners are :class:`~stewart_dyn.core.lazy.Deferred`,
the packages re-export lazily, PEP 562); the lazy exports are the eager ones they replace.
``tune --help`` is the exception: it shows the validated scenario's GA, so it loads the scenario
(``tests/test_cli.py`` checks its text); ``tune``'s argument errors do not.

Behavioural, not timed: the modules a fresh interpreter has loaded are read from ``sys.modules``.
``benchmarks/cli_startup.py`` measures the time.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import stewart_dyn
from stewart_dyn.cli import build_parser
from stewart_dyn.core.lazy import Deferred, exported_names

#: What ``--help`` and an argument error must not load (each 0.1-1 s to import).
HEAVY = ("casadi", "pinocchio", "matplotlib", "scipy", "meshcat", "pymoo", "dask")
#: The packages whose ``__init__`` re-exports lazily (:func:`stewart_dyn.core.lazy.lazy_exports`).
LAZY = ("stewart_dyn", "stewart_dyn.hydraulics", "stewart_dyn.control", "stewart_dyn.identification",
        "stewart_dyn.scenario", "stewart_dyn.tuning", "stewart_dyn.deploy", "stewart_dyn.viz")
SRC = str(Path(stewart_dyn.__file__).parents[1])

#: Runs in a fresh interpreter: ``main`` on every argv of ``sys.argv[1]`` (JSON), in one process
#: (what the argvs load adds up); prints the exit codes and the heavy modules loaded.
CHILD = """
import io, json, sys
from contextlib import redirect_stderr, redirect_stdout
from stewart_dyn.cli import build_parser, main
argvs = json.loads(sys.argv[1])
commands = [c for c in build_parser()._subparsers._group_actions[0].choices if c != "tune"]
argvs += [[c, "--help"] for c in commands]
codes = {}
for argv in argvs:
    with redirect_stdout(io.StringIO()) as out, redirect_stderr(io.StringIO()) as err:
        try:
            codes[" ".join(argv)] = main(argv)
        except SystemExit as exc:
            codes[" ".join(argv)] = exc.code
    codes[" ".join(argv) + " output"] = bool(out.getvalue() or err.getvalue())
heavy = sorted(m for m in sys.modules if m.split(".")[0] in json.loads(sys.argv[2]))
print(json.dumps({"codes": codes, "heavy": heavy, "commands": commands}))
"""


def _child(code: str, *args: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": SRC})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def test_help_and_argument_errors_load_no_heavy_module():
    errors = [["--help"], ["info", "--format", "bogus"], ["no-such-command"], ["robustness", "--plants", "0"],
              ["export-mjcf", "--timestep", "2"], ["identify", "--max-delay", "-1"], ["rig", "--listen", "nowhere"],
              ["view", "--fps", "0"], ["tune", "--generations", "0"], ["tune", "--bogus"], []]
    found = _child(CHILD, json.dumps(errors), json.dumps(HEAVY))
    assert found["heavy"] == [], f"--help / argument errors imported {found['heavy']}"
    assert {"info", "reproduce", "robustness", "identify", "identify-payload", "split", "export-mjcf", "view",
            "export-controller", "rig"} <= set(found["commands"])
    codes = found["codes"]
    for command in found["commands"]:
        assert codes[f"{command} --help"] == 0 and codes[f"{command} --help output"], command
    assert codes["--help"] == 0
    for argv in errors[1:]:
        assert codes[" ".join(argv)] == 2 and codes[" ".join(argv) + " output"], argv


def test_the_package_loads_its_heavy_exports_on_first_use():
    code = ("import json, sys; import stewart_dyn.hydraulics, stewart_dyn.identification, stewart_dyn.tuning; "
            "before = sorted(m for m in ('casadi', 'pinocchio', 'scipy') if m in sys.modules); "
            "from stewart_dyn import Platform; "
            "print(json.dumps({'before': before, 'after': 'pinocchio' in sys.modules, "
            "'home': Platform.from_urdf().inverse_kinematics(Platform.from_urdf().home_pose).round(4).tolist()}))")
    found = _child(code)
    assert found["before"] == []
    assert found["after"] is True
    assert found["home"] == [1.2003] * 6                 # the package docstring's example


@pytest.mark.parametrize("package", LAZY)
def test_lazy_exports_are_the_names_of_all_and_the_objects_of_their_modules(package):
    pkg = importlib.import_module(package)
    names = exported_names(pkg.__file__)
    eager = {n for n in pkg.__all__ if n in vars(pkg) and n not in names}   # the facade's exceptions
    assert set(names) | eager == set(pkg.__all__), "__all__ is what the package exports"
    assert set(pkg.__all__) <= set(dir(pkg))
    for name, module in names.items():
        assert getattr(pkg, name) is getattr(importlib.import_module(module, package), name), name
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'no_such_name'"):
        pkg.no_such_name  # noqa: B018


def test_from_import_and_submodule_import_still_work():
    from stewart_dyn import Platform, StewartDynError
    from stewart_dyn.tuning import runner       # a submodule, not an export: the import system's fallback
    assert Platform.__module__ == "stewart_dyn.model.platform"
    assert issubclass(StewartDynError, Exception)
    assert runner.__name__ == "stewart_dyn.tuning.runner"


def test_every_command_runner_resolves():
    sub = build_parser()._subparsers._group_actions[0]
    runners = {name: p.get_default("func") for name, p in sub.choices.items() if name != "tune"}
    deferred = {name: f for name, f in runners.items() if isinstance(f, Deferred)}
    assert set(deferred) >= {"info", "reproduce", "robustness", "identify", "identify-payload", "split",
                             "export-mjcf", "export-controller", "rig"}
    for name, func in deferred.items():
        assert callable(func.resolve()), name
    assert callable(runners["view"])


def test_exported_names_reads_only_the_type_checking_imports(tmp_path):
    init = tmp_path / "__init__.py"
    init.write_text("from typing import TYPE_CHECKING\nfrom .eager import Loaded\n"
                    "if TYPE_CHECKING:\n    from .a import One, two as Two\n    from ..b.c import Three\n"
                    "if not TYPE_CHECKING:\n    from .d import Hidden\n")
    assert exported_names(init) == {"One": ".a", "Two": ".a", "Three": "..b.c"}

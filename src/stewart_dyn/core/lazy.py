"""Lazy re-exports of a package's public names (PEP 562), for start-up time.

A package ``__init__`` names what it re-exports once, in an ``if TYPE_CHECKING:`` block of
``from .module import Name`` statements (what type checkers and readers see), and ends with

>>> if not TYPE_CHECKING:  # doctest: +SKIP
...     __getattr__, __dir__ = lazy_exports(__name__, __file__)

Nothing of those modules is imported with the package: the first ``package.Name`` (or
``from package import Name``) imports ``package.module`` and caches ``Name`` in the package,
so ``stewart-dyn --help`` does not load Pinocchio, CasADi, scipy or matplotlib through a
package it only passes through. ``dir(package)`` lists the lazy names beside the loaded ones.
The map is read from the ``__init__``'s own source, as the Scientific Python lazy loader
(SPEC 1) reads a stub file, so the names are written once.

A sub-command's runner is a :class:`Deferred`: its parser is built from light modules and its
module (and what that imports) is loaded only when the command runs.
"""

from __future__ import annotations

import ast
import importlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable


def _is_type_checking(node: ast.stmt) -> bool:
    """``if TYPE_CHECKING:`` (not ``if not TYPE_CHECKING:``)."""
    return isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")


def exported_names(init_file: str | Path) -> dict[str, str]:
    """The ``name -> module`` map of the ``from module import name`` statements in the
    top-level ``if TYPE_CHECKING:`` blocks of ``init_file`` (relative modules keep their dots)."""
    tree = ast.parse(Path(init_file).read_text(encoding="utf-8"))
    names: dict[str, str] = {}
    for block in filter(_is_type_checking, tree.body):
        for node in ast.walk(block):
            if isinstance(node, ast.ImportFrom):
                module = "." * node.level + (node.module or "")
                names.update({alias.asname or alias.name: module for alias in node.names})
    return names


def lazy_exports(package: str, init_file: str | Path) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` whose ``__init__`` is
    ``init_file``: each name of :func:`exported_names` is imported on first access."""
    names = exported_names(init_file)

    def __getattr__(name: str) -> Any:
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(names[name], package), name)
        setattr(sys.modules[package], name, value)       # later accesses: a plain attribute
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__


@dataclass(frozen=True)
class Deferred:
    """The function ``name`` of the module ``module`` (absolute, ``stewart_dyn....``), imported
    at its first call: a sub-command's runner (``parser.set_defaults(func=Deferred(...))``), so
    that building the parser, ``--help`` and an argument error do not import it.
    ``tests/test_layout.py`` checks these targets as import edges (downward, existing)."""

    module: str
    name: str

    def resolve(self) -> Callable[..., Any]:
        """The function itself (imports :attr:`module`)."""
        return getattr(importlib.import_module(self.module), self.name)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.resolve()(*args, **kwargs)

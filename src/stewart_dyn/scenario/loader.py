"""TOML scenarios: the packaged default (``data/paper.toml``) and user overrides.

A scenario has the tables ``[design]``, ``[identification]``, ``[reference]``,
``[plant]``, ``[pareto]``, ``[tuning]`` and ``[robustness]`` (see ``data/paper.toml`` for
every field, its unit and its default); it loads as a frozen
:class:`~stewart_dyn.scenario.Scenario`. A user file may give any subset; unknown tables or fields, values
of the wrong type or outside their range, and inconsistent fields
(:mod:`stewart_dyn.scenario.schema`) raise :class:`~stewart_dyn.core.exceptions.ConfigurationError`
naming the file, the field and the value, at load, before any work starts.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..core.exceptions import ConfigurationError
from ..identification.store import identification_kind
from .packaged import default_scenario_path
from .sections import Scenario
from .schema import validate_scenario


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigurationError(f"scenario file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None


def override_items(where: str | Path, base: dict, user: dict) -> Iterator[tuple[str, str, Any]]:
    """``(table, field, value)`` of every field of the TOML tables ``user`` that override
    ``base``; an unknown table, a table that is not one, or an unknown field is a
    ConfigurationError naming ``where`` and what is allowed."""
    for table, fields in user.items():
        if table not in base:
            raise ConfigurationError(f"{where}: unknown table [{table}]; allowed: {sorted(base)}")
        if not isinstance(fields, dict):
            raise ConfigurationError(f"{where}: [{table}] must be a table")
        for key, value in fields.items():
            if key not in base[table]:
                raise ConfigurationError(f"{where}: unknown field {table}.{key}; allowed: "
                                         f"{sorted(base[table])}")
            yield table, key, value


def _reject_identification(path: Path, user: dict, base: dict) -> None:
    """An identification output given where a scenario is expected: say which file is which."""
    kind = identification_kind(user)
    if kind is not None:
        raise ConfigurationError(
            f"{path} is {'an' if kind[0] in 'aeiou' else 'a'} {kind}, not a scenario file (tables "
            f"{sorted(base)}, see the packaged data/paper.toml): an identification.toml goes to "
            "--identification of stewart-dyn tune or stewart-dyn robustness")


def load_scenario(path: str | Path | None = None) -> Scenario:
    """The default scenario, updated with the tables of ``path``, validated, as a frozen
    :class:`~stewart_dyn.scenario.Scenario`."""
    base = _read(default_scenario_path())
    if path is None:
        where = default_scenario_path()
        return Scenario.from_tables(validate_scenario(base, where), str(where))
    path = Path(path)
    user = _read(path)
    _reject_identification(path, user, base)
    out = copy.deepcopy(base)
    for table, key, value in override_items(path, base, user):
        expected = type(base[table][key])
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, expected) or (expected is not bool and isinstance(value, bool)):
            raise ConfigurationError(f"{path}: {table}.{key} = {value!r} must be "
                                     f"{expected.__name__} (default {base[table][key]!r})")
        out[table][key] = value
    out["plant"]["urdf"] = _urdf_beside(path, out["plant"]["urdf"])
    return Scenario.from_tables(validate_scenario(out, path), str(path))


def _urdf_beside(path: Path, urdf: str) -> str:
    """``[plant] urdf`` of the scenario file ``path``: absolute (a relative one is relative to the
    file's folder), ``""`` (the packaged model) as is; a missing file is a ConfigurationError."""
    if not urdf:
        return ""
    resolved = (path.parent / urdf).resolve()
    if not resolved.is_file():
        raise ConfigurationError(f"{path}: plant.urdf = {urdf!r}: no such file ({resolved}); give the "
                                 "platform's URDF, relative to the scenario's folder, or \"\" for the packaged model")
    return str(resolved)

"""URDF validation, before Pinocchio reads the file (it drops or changes bad values silently).

Used by :meth:`stewart_dyn.model.platform.Platform.from_urdf`; :func:`check_urdf` and the tables
are re-exported by :mod:`stewart_dyn.model.platform`.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
import pinocchio as pin

from ..core.exceptions import ModelError

#: Numeric attributes checked in links, joints and materials: element -> {attribute: count}.
URDF_NUMBERS = {
    "origin": {"xyz": 3, "rpy": 3}, "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "axis": {"xyz": 3}, "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1}, "mimic": {"multiplier": 1, "offset": 1},
    "calibration": {"rising": 1, "falling": 1},
    "safety_controller": {k: 1 for k in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")},
    "box": {"size": 3}, "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
    "mesh": {"scale": 3}, "color": {"rgba": 4},
}
#: Attributes that must be positive (geometry sizes, m; mass, kg).
_POSITIVE = {("box", "size"), ("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius"),
             ("mass", "value")}
_NONZERO = {("axis", "xyz"), ("mesh", "scale")}
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NOT_FINITE = re.compile(r"[+-]?(nan|inf|infinity)$", re.IGNORECASE)
#: Relative slack of the triangle inequality of principal moments (rounded URDF values).
TRIANGLE_RTOL = 1e-9


def _numbers(path: Path, owner: str, elem: ET.Element, attr: str, count: int) -> list[float]:
    """The ``count`` finite numbers of attribute ``attr`` of ``elem``."""
    raw = elem.get(attr, "")
    where = f'{path}: {owner}: <{elem.tag} {attr}="{raw}">'
    tokens = raw.split()
    if len(tokens) != count:
        raise ModelError(f"{where} must hold {count} number{'s' * (count > 1)}, has {len(tokens)}")
    for tok in tokens:
        if _NOT_FINITE.match(tok):
            raise ModelError(f"{where}: {tok} is not a finite number")
        if not _NUMBER.match(tok):
            raise ModelError(f"{where}: {tok!r} is not a number")
    values = [float(tok) for tok in tokens]
    if not all(np.isfinite(values)):
        raise ModelError(f"{where}: overflows to infinity")
    if (elem.tag, attr) in _POSITIVE and min(values) <= 0.0:
        raise ModelError(f"{where} must be positive")
    if (elem.tag, attr) in _NONZERO and not any(values):
        raise ModelError(f"{where} must not be zero")
    return values


def _check_numbers(path: Path, owner: str, top: ET.Element) -> None:
    """Every numeric attribute below ``top`` parses as the right count of finite numbers."""
    for elem in top.iter():
        for attr, count in URDF_NUMBERS.get(elem.tag, {}).items():
            if attr in elem.attrib:
                _numbers(path, owner, elem, attr, count)


def _check_inertial(path: Path, owner: str, inertial: ET.Element) -> None:
    """Positive mass; symmetric positive definite inertia whose principal moments satisfy
    the triangle inequality (kg, kg m^2)."""
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or inertia is None:
        raise ModelError(f"{path}: {owner}: <inertial> needs a <mass> and an <inertia> element")
    _numbers(path, owner, mass, "value", 1)
    i = {k: _numbers(path, owner, inertia, k, 1)[0] for k in URDF_NUMBERS["inertia"]}
    matrix = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                       [i["ixz"], i["iyz"], i["izz"]]])
    moments = np.linalg.eigvalsh(matrix)
    text = ", ".join(f"{k}={v:g}" for k, v in i.items())
    if moments[0] <= 0.0:
        raise ModelError(f"{path}: {owner}: inertia ({text}) kg m^2 is not positive definite "
                         f"(principal moments {np.array2string(moments, precision=6)})")
    if moments[0] + moments[1] < moments[2] - TRIANGLE_RTOL * moments.sum():
        raise ModelError(f"{path}: {owner}: inertia ({text}) kg m^2 violates the triangle inequality: "
                         f"principal moments {moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g} "
                         "(no rigid body has it)")


def check_urdf(path: Path, text: str | bytes) -> None:
    """Check the physics of a URDF before Pinocchio reads it.

    Every numeric attribute of links, joints and materials must be the right count of
    finite numbers (urdfdom only prints a warning and drops the element); every
    ``<inertial>`` needs a positive mass (kg) and a symmetric positive definite inertia
    (kg m^2) whose principal moments satisfy the triangle inequality; geometry sizes (m)
    must be positive.

    Raises
    ------
    ModelError
        Naming the file, the link or joint, the attribute and its value.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{path}: could not be parsed as URDF: not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: not a URDF robot description (root element <{root.tag}>)")
    for top in root:
        if top.tag in ("link", "joint", "material"):
            owner = f"{top.tag} '{top.get('name')}'"
            _check_numbers(path, owner, top)
            if top.tag == "link":
                for inertial in top.findall("inertial"):
                    _check_inertial(path, owner, inertial)


@contextmanager
def _stderr_lines() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 in the block; the yielded list
    holds its lines once the block has exited."""
    sys.stderr.flush()
    saved = os.dup(2)
    lines: list[str] = []
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def load_model(path: Path) -> pin.Model:
    """The Pinocchio model of the URDF at ``path``, checked by :func:`check_urdf` first.

    Raises
    ------
    ModelError
        A missing or malformed file, or anything the URDF parser reports.
    """
    if not path.is_file():
        raise ModelError(f"URDF file not found: {path}")
    text = path.read_text(errors="replace")
    if "<robot" not in text or "</robot>" not in text:
        raise ModelError(f"{path}: not a URDF robot description (no <robot> element)")
    check_urdf(path, path.read_bytes())
    printed: list[str] = []
    try:
        with _stderr_lines() as printed:
            model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # pinocchio raises ValueError / RuntimeError / its own
        raise ModelError(f"{path}: could not be parsed as URDF: {exc}"
                         f"{_parser_reports(printed)}") from exc
    reports = _parser_reports(printed)
    if reports:
        raise ModelError(f"{path}: the URDF parser reported{reports}")
    return model


def _parser_reports(lines: list[str]) -> str:
    """urdfdom's (console_bridge) errors and warnings as ``": msg; msg"`` ("" if none);
    other captured output is passed on to stderr."""
    reports = [ln.split(":", 1)[1].strip() for ln in lines if ln.startswith(("Error:", "Warning:"))]
    other = [ln for ln in lines if not ln.startswith(("Error:", "Warning:", "         at line"))]
    if other:
        print("\n".join(other), file=sys.stderr)
    return (": " + "; ".join(reports)) if reports else ""

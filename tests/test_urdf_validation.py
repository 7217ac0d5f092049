"""URDF physics checked at load, before Pinocchio (which drops or changes bad values
silently): positive masses, finite numbers, SPD inertias obeying the triangle inequality,
positive geometry; urdfdom's printed errors and warnings become ModelErrors."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pinocchio as pin
import pytest

from stewart_dyn.core.exceptions import ModelError
from stewart_dyn.model.platform import Platform, default_urdf_path

REPO_URDF = Path(__file__).resolve().parents[1] / "urdf" / "stewart_platform.urdf"
SOURCE = (REPO_URDF if REPO_URDF.is_file() else default_urdf_path()).read_text()

PLATFORM_MASS = '<mass value="45"/>'
PLATFORM_INERTIA = '<inertia ixx="5.526" ixy="0" ixz="0" iyy="5.526" iyz="0" izz="11.025"/>'
ROLL_ORIGIN = ('<child link="platform"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>')
CYLINDER = '<cylinder radius="0.038" length="0.75"/>'

#: name: (text replaced, replacement, regex the error must match after the file name)
BAD = {
    "zero mass": (PLATFORM_MASS, '<mass value="0"/>',
                  r"""link 'platform': <mass value="0"> must be positive"""),
    "negative mass": (PLATFORM_MASS, '<mass value="-45"/>', r"link 'platform': .*-45.* must be positive"),
    "NaN mass": (PLATFORM_MASS, '<mass value="nan"/>', r"link 'platform': .*: nan is not a finite number"),
    "infinite mass": (PLATFORM_MASS, '<mass value="inf"/>',
                      r"link 'platform': .*: inf is not a finite number"),
    "overflowing mass": (PLATFORM_MASS, '<mass value="1e400"/>',
                         r"link 'platform': .*1e400.*overflows"),
    "text mass": (PLATFORM_MASS, '<mass value="heavy"/>',
                  r"link 'platform': .*'heavy' is not a number"),
    "underscore mass": (PLATFORM_MASS, '<mass value="4_5"/>', r"'4_5' is not a number"),
    "two masses": (PLATFORM_MASS, '<mass value="45 46"/>', r"must hold 1 number, has 2"),
    "no mass": (PLATFORM_MASS, "", r"link 'platform': <inertial> needs a <mass> and an <inertia>"),
    "NaN inertia": ('ixx="5.526"', 'ixx="NaN"',
                    r"link 'platform': <inertia ixx=\"NaN\">: NaN is not a finite"),
    "infinite inertia": ('izz="11.025"', 'izz="-inf"', r"link 'platform': .*-inf is not a finite number"),
    "missing izz": ('iyz="0" izz="11.025"', 'iyz="0"',
                    r"link 'platform': <inertia izz=\"\"> must hold 1 number"),
    "non-SPD inertia": ('ixx="5.526" ixy="0"', 'ixx="5.526" ixy="10"',
                        r"link 'platform': inertia \(ixx=5.526, ixy=10.*not positive definite"),
    "negative moment": ('ixx="5.526"', 'ixx="-5.526"', r"link 'platform': .*not positive definite"),
    "zero inertia": (PLATFORM_INERTIA, '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
                     r"link 'platform': .*not positive definite"),
    "triangle inequality": ('izz="11.025"', 'izz="20"',
                            r"link 'platform': .*violates the triangle inequality: principal moments "
                            r"5.526 \+ 5.526 < 20"),
    "NaN joint origin": (ROLL_ORIGIN, ROLL_ORIGIN.replace('xyz="0 0 0"', 'xyz="0 nan 0"'),
                         r"joint 'platform_roll': <origin xyz=\"0 nan 0\">: nan is not a finite"),
    "short joint origin": (ROLL_ORIGIN, ROLL_ORIGIN.replace('xyz="0 0 0"', 'xyz="0 0"'),
                           r"joint 'platform_roll': <origin xyz=\"0 0\"> must hold 3 numbers, has 2"),
    "zero axis": ('<axis xyz="1 0 0"/>\n    <limit lower="-0.6"',
                  '<axis xyz="0 0 0"/>\n    <limit lower="-0.6"',
                  r"joint 'platform_roll': <axis xyz=\"0 0 0\"> must not be zero"),
    "text effort": ('effort="65000"', 'effort="lots"', r"joint 'leg1_prismatic': <limit effort=\"lots\">"),
    "zero radius": (CYLINDER, CYLINDER.replace('radius="0.038"', 'radius="0"'),
                    r"link 'leg1_cylinder': <cylinder radius=\"0\"> must be positive"),
    "negative box": ('<box size="0.08 0.08 0.08"/>', '<box size="0.08 -0.08 0.08"/>',
                     r"link 'leg1_cross': <box size=\"0.08 -0.08 0.08\"> must be positive"),
    "short colour": ('rgba="0.85 0.85 0.85 1"', 'rgba="0.85 0.85 1"',
                     r"<color rgba=\"0.85 0.85 1\"> must hold 4"),
    # accepted by the numbers check, only printed by urdfdom (which then drops the element):
    "colour out of range": ('rgba="0.85 0.85 0.85 1"', 'rgba="2 0.85 0.85 1"',
                            r"the URDF parser reported: Material .* malformed color rgba values"),
    "empty geometry": ('<geometry><box size="0.08 0.08 0.08"/></geometry>', "<geometry></geometry>",
                       r"the URDF parser reported: Geometry tag contains no child element.*leg1_cross"),
    "prismatic without limits": ('<limit lower="-0.25" upper="0.25" effort="65000" velocity="0.5"/>', "",
                                 r"could not be parsed as URDF: .*: Joint \[leg1_prismatic\] "
                                 r"is of type PRISMATIC without limits"),
}
#: Cases Pinocchio alone loads without raising (the values are silently dropped or kept).
SILENT_IN_PINOCCHIO = ["zero mass", "negative mass", "NaN mass", "NaN inertia", "non-SPD inertia",
                       "triangle inequality", "colour out of range", "empty geometry"]


def modified(tmp_path: Path, case: str) -> Path:
    old, new, _ = BAD[case]
    assert SOURCE.count(old) >= 1, f"{case}: the packaged URDF changed"
    path = tmp_path / f"{case.replace(' ', '_')}.urdf"
    path.write_text(SOURCE.replace(old, new, 1))
    return path


@pytest.mark.parametrize("case", list(BAD))
def test_bad_physics_is_a_model_error_naming_file_element_and_value(tmp_path, case, capfd):
    path = modified(tmp_path, case)
    with pytest.raises(ModelError) as info:
        Platform.from_urdf(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert re.search(BAD[case][2], message), message
    os.write(2, b"stderr still works\n")                        # fd 2 restored after capture
    assert capfd.readouterr().err.endswith("stderr still works\n")


@pytest.mark.parametrize("case", SILENT_IN_PINOCCHIO)
def test_pinocchio_alone_would_accept_these_files(tmp_path, case, capfd):
    """Why the checks run first: Pinocchio builds a model from each of these files."""
    model = pin.buildModelFromUrdf(str(modified(tmp_path, case)))
    assert model.nq == 24
    capfd.readouterr()


def test_the_packaged_model_and_borderline_inertias_load(tmp_path):
    Platform.from_urdf()                                     # base_link: 150 + 150 == 300 exactly
    plate = SOURCE.replace(PLATFORM_INERTIA,
                           '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.30000000000000004"/>')
    (tmp_path / "plate.urdf").write_text(plate)              # a thin plate, rounded
    model = Platform.from_urdf(tmp_path / "plate.urdf").model
    assert model.inertias[model.getJointId("platform_roll")].mass == pytest.approx(125.0)
    (tmp_path / "over.urdf").write_text(plate.replace('izz="0.30000000000000004"', 'izz="0.3001"'))
    with pytest.raises(ModelError, match="triangle inequality"):
        Platform.from_urdf(tmp_path / "over.urdf")
    rotated = SOURCE.replace(PLATFORM_INERTIA,            # SPD with products of inertia
                             '<inertia ixx="6" ixy="0.5" ixz="0.2" iyy="6" iyz="0.1" izz="11"/>')
    (tmp_path / "rotated.urdf").write_text(rotated)
    Platform.from_urdf(tmp_path / "rotated.urdf")

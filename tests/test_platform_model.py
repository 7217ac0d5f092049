"""Loading the URDF: the packaged model, and clear errors for bad descriptions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stewart_dyn.core.exceptions import ModelError
from stewart_dyn.model.platform import Platform, default_urdf_path


def test_packaged_urdf_is_the_repository_file():
    repo_file = Path(__file__).resolve().parents[1] / "urdf" / "stewart_platform.urdf"
    assert default_urdf_path().read_text() == repo_file.read_text()


def test_urdf_is_regenerated_by_its_script(tmp_path):
    """urdf/make_urdf.py documents every number: its output is the committed file."""
    import runpy
    root = Path(__file__).resolve().parents[1]
    build = runpy.run_path(str(root / "urdf" / "make_urdf.py"))["build"]
    assert build() == (root / "urdf" / "stewart_platform.urdf").read_text()


def test_leg_bodies_carry_mass(platform):
    m = platform.model
    for j in range(1, 7):
        for link in (f"leg{j}_cylinder", f"leg{j}_rod"):
            body = m.frames[m.getFrameId(link)]
            assert m.inertias[body.parentJoint].mass >= 10.0


def test_per_leg_equivalent_mass_in_table1_range(platform):
    """Diagonal of J^-T M J^-1 at home within the paper's Table 1 M_TL range (74-103 kg)."""
    Mt, _, _ = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))
    assert np.all((np.diag(Mt) > 74.0) & (np.diag(Mt) < 103.0))


def test_missing_file():
    with pytest.raises(ModelError, match="URDF file not found: .*nowhere.urdf"):
        Platform.from_urdf("/nowhere.urdf")


def test_malformed_file(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError, match="bad.urdf: could not be parsed"):
        Platform.from_urdf(bad)


def test_not_a_urdf(tmp_path):
    bad = tmp_path / "notes.urdf"
    bad.write_text("just text")
    with pytest.raises(ModelError, match="notes.urdf: not a URDF"):
        Platform.from_urdf(bad)


def _without_leg(text: str, n: int) -> str:
    """The URDF with every link and joint of leg n removed."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(text)
    for el in list(root):
        names = [el.get("name", "")] + [c.get("link", "") for c in el]
        if any(s.startswith(f"leg{n}_") for s in names):
            root.remove(el)
    return ET.tostring(root, encoding="unicode")


def test_missing_leg(tmp_path):
    path = tmp_path / "five_legs.urdf"
    path.write_text(_without_leg(default_urdf_path().read_text(), 4))
    with pytest.raises(ModelError, match="five_legs.urdf: missing joint 'leg4_u1'"):
        Platform.from_urdf(path)


def test_wrong_joint_axis(tmp_path):
    text = default_urdf_path().read_text()
    start = text.index('<joint name="leg2_u2"')
    end = text.index("</joint>", start)
    block = text[start:end].replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 1"/>')
    path = tmp_path / "axis.urdf"
    path.write_text(text[:start] + block + text[end:])
    with pytest.raises(ModelError, match="joint 'leg2_u2' is JointModelRZ, expected JointModelRY"):
        Platform.from_urdf(path)

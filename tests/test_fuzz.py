"""Property-based fuzzing (hypothesis, issue 11): every public kinematics and dynamics
function and every loader (identification CSV, URDF, pose files) returns a finite result
or raises a :class:`~stewart_dyn.core.exceptions.StewartDynError`, never another exception.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from stewart_dyn.model import dynamics as dyn  # noqa: E402
from stewart_dyn.model import kinematics as kin  # noqa: E402
from stewart_dyn.core.exceptions import StewartDynError  # noqa: E402
from stewart_dyn.model.platform import Platform, check_urdf  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "stewart_platform.urdf"
EXAMPLE_CSV = ROOT / "identification" / "data" / "example_leg1_expansion.csv"
FUZZ = settings(max_examples=50, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _finite(out) -> bool:
    return all(np.all(np.isfinite(o)) for o in (out if isinstance(out, tuple) else (out,)))


def _finite_or_project_error(fn, *args, **kwargs) -> None:
    try:
        out = fn(*args, **kwargs)
    except StewartDynError:
        return
    assert _finite(out), out


# -- strategies -------------------------------------------------------------------------
any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
wild_float = st.one_of(any_float, st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, np.pi / 2, -np.pi / 2]))
#: Arrays of any small shape (wrong ones included) and any float values.
any_array = hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7),
                       elements=wild_float)
#: Well-shaped (6,) or (N, 6) arrays of any float values.
six = st.one_of(hnp.arrays(np.float64, st.just((6,)), elements=wild_float),
                hnp.arrays(np.float64, st.tuples(st.integers(0, 3), st.just(6)), elements=wild_float))


def _near(center: np.ndarray, scale: np.ndarray):
    """(6,) arrays ``center + scale * u``, ``u`` in [-1, 1]: mostly inside the workspace."""
    return hnp.arrays(np.float64, (6,), elements=st.floats(-1, 1)).map(lambda u: center + scale * u)


HOME = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
SCALE = np.array([0.5, 0.5, 0.6, 0.8, 1.7, 3.5])
poses = st.one_of(six, any_array, _near(HOME, SCALE))
rates = st.one_of(six, any_array, _near(np.zeros(6), np.full(6, 3.0)))
forces = st.one_of(six, any_array, _near(np.zeros(6), np.full(6, 1e5)))


@pytest.fixture(scope="module")
def plat() -> Platform:
    return Platform.from_urdf()


# -- the public kinematics and dynamics functions ----------------------------------------
@FUZZ
@given(q=poses, check=st.booleans())
def test_fuzz_inverse_kinematics(plat, q, check):
    _finite_or_project_error(kin.inverse_kinematics, plat, q, check=check)


@FUZZ
@given(q=poses)
def test_fuzz_jacobian(plat, q):
    _finite_or_project_error(kin.jacobian, plat, q)


@FUZZ
@given(q=poses, qd=rates)
def test_fuzz_jacobian_dot_times_qd(plat, q, qd):
    _finite_or_project_error(kin.jacobian_dot_times_qd, plat, q, qd)


lengths = st.one_of(six, any_array,
                    hnp.arrays(np.float64, (6,), elements=st.floats(0.9, 1.5)),
                    hnp.arrays(np.float64, (6,), elements=st.floats(0.96, 1.44)))


@FUZZ
@given(l=lengths, q0=st.one_of(st.none(), poses))
def test_fuzz_forward_kinematics(plat, l, q0):
    _finite_or_project_error(kin.forward_kinematics, plat, l, q0=q0)


@FUZZ
@given(q=poses, qd=rates)
def test_fuzz_task_space_dynamics(plat, q, qd):
    _finite_or_project_error(dyn.task_space_dynamics, plat, q, qd)


@FUZZ
@given(q=poses, qd=rates)
def test_fuzz_leg_space_dynamics(plat, q, qd):
    _finite_or_project_error(dyn.leg_space_dynamics, plat, q, qd)


@FUZZ
@given(q=poses, qd=rates, f=forces)
def test_fuzz_forward_dynamics(plat, q, qd, f):
    _finite_or_project_error(dyn.forward_dynamics, plat, q, qd, f)


@FUZZ
@given(q=poses, qd=rates, qdd=rates)
def test_fuzz_inverse_dynamics(plat, q, qd, qdd):
    _finite_or_project_error(dyn.inverse_dynamics, plat, q, qd, qdd)


# -- the identification CSV loader -------------------------------------------------------
CSV_TEXT = EXAMPLE_CSV.read_text()
CSV_LINES = CSV_TEXT.splitlines(keepends=True)[:200]
cell_text = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e999", "abc", "1,2", '"', "#x=1",
                                       "\x00", "0x10", "1_0", " 3 ", "1e-320"]),
                      any_float.map(repr), st.text(max_size=8))


@st.composite
def mutated_csv(draw) -> bytes:
    kind = draw(st.sampled_from(["cell", "truncate", "bytes", "random", "line"]))
    lines = list(CSV_LINES)
    if kind == "cell":
        for _ in range(draw(st.integers(1, 3))):
            i = draw(st.integers(0, len(lines) - 1))
            cells = lines[i].rstrip("\n").split(",")
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(cell_text)
            lines[i] = ",".join(cells) + "\n"
        return "".join(lines).encode("utf-8", "surrogatepass")
    data = "".join(lines).encode()
    if kind == "truncate":
        return data[:draw(st.integers(0, len(data)))]
    if kind == "bytes":
        at = draw(st.integers(0, len(data)))
        return data[:at] + draw(st.binary(min_size=1, max_size=16)) + data[at:]
    if kind == "line":
        i = draw(st.integers(0, len(lines) - 1))
        del lines[i]
        return "".join(lines).encode()
    return draw(st.binary(max_size=512))


@FUZZ
@given(data=mutated_csv())
def test_fuzz_identification_csv_loader(tmp_path_factory, data):
    from stewart_dyn.identification import read_recorded_csv
    path = tmp_path_factory.mktemp("csv") / "rec.csv"
    path.write_bytes(data)
    try:
        rec = read_recorded_csv(path)
    except StewartDynError:
        return
    assert np.all(np.isfinite(rec.time_s)) and np.all(np.isfinite(rec.command))
    assert np.all(np.isfinite(rec.position_m)) and rec.fs > 0


# -- the URDF loader ---------------------------------------------------------------------
URDF_TEXT = URDF.read_text()
NUMERIC_ATTRS = [m.span(2) for m in re.finditer(
    r'<(?:mass|inertia|origin)\b[^>]*?\b(value|ixx|ixy|ixz|iyy|iyz|izz|xyz|rpy)="([^"]*)"', URDF_TEXT)]
number_text = st.one_of(
    any_float.map(repr),
    st.floats(-1e3, 1e3).map(lambda v: f"{v:.6g}"),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "", "abc", "1 2", "0", "-0", "-1", "1e-320",
                     "0x1p3", "+.5", "1e", "--1", "0 0 0", "0 0 nan"]))


@st.composite
def mutated_urdf(draw) -> str:
    text = URDF_TEXT
    spans = sorted(draw(st.lists(st.sampled_from(NUMERIC_ATTRS), min_size=1, max_size=3, unique=True)),
                   reverse=True)
    for a, b in spans:
        tokens = text[a:b].split()
        if tokens and draw(st.booleans()):
            k = draw(st.integers(0, len(tokens) - 1))
            tokens[k] = draw(number_text)
            new = " ".join(tokens)
        else:
            new = draw(number_text)
        text = text[:a] + new + text[b:]
    return text


def test_the_urdf_mutator_finds_mass_inertia_and_origin_attributes():
    assert len(NUMERIC_ATTRS) > 100


@FUZZ
@given(text=mutated_urdf())
def test_fuzz_check_urdf(text):
    try:
        check_urdf(URDF, text)
    except StewartDynError:
        pass


@FUZZ
@given(text=mutated_urdf())
def test_fuzz_platform_from_urdf(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("urdf") / "mutated.urdf"
    path.write_text(text)
    try:
        plat = Platform.from_urdf(path)
    except StewartDynError:
        return
    assert np.all(np.isfinite(plat.home_pose)) and np.all(np.isfinite(plat.stroke))
    assert np.all(np.isfinite(plat.base_anchors)) and np.all(np.isfinite(plat.platform_anchors))


# -- the pose files of ``stewart-dyn view`` -----------------------------------------------
viewer = pytest.importorskip("stewart_dyn.viz.viewer")
POSE_HEADER = ",".join(viewer.CSV_COLUMNS) + "\n"
@st.composite
def pose_csv_text(draw) -> str:
    """Pose CSV files with the right header and fuzzed numeric rows (text files)."""
    n = draw(st.integers(0, 6))
    rows = []
    for k in range(n):
        values = [float(k) * 0.1] + [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        cells = [repr(v) for v in values]
        if draw(st.booleans()):
            j = draw(st.integers(0, 6))
            cells[j] = draw(st.one_of(any_float.map(repr), st.sampled_from(["", "nan", "abc", "1e999"])))
        if draw(st.integers(0, 5)) == 0:
            cells = cells[:draw(st.integers(0, 6))]
        rows.append(",".join(cells))
    return POSE_HEADER + "\n".join(rows) + ("\n" if rows else "")


@FUZZ
@given(text=pose_csv_text())
@example(text=POSE_HEADER + ",0.0,0.0,1.0,0.0,0.0,0.0\n")
def test_fuzz_pose_csv_loader(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("poses") / "poses.csv"
    path.write_text(text)
    try:
        t, q = viewer.load_poses(path)
    except StewartDynError:
        return
    assert np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and q.shape == (len(t), 6)


@FUZZ
@given(t=any_array, q=any_array, key=st.sampled_from(["q", "poses", "x", "y"]))
@example(t=np.zeros(0), q=np.array(0.0), key="x")
def test_fuzz_pose_npz_loader(tmp_path_factory, t, q, key):
    path = tmp_path_factory.mktemp("poses") / "poses.npz"
    np.savez(path, t=t, **{key: q})
    try:
        t_out, q_out = viewer.load_poses(path)
    except StewartDynError:
        return
    assert np.all(np.isfinite(t_out)) and np.all(np.isfinite(q_out)) and q_out.shape == (len(t_out), 6)


@pytest.mark.parametrize("name, data", [("bin.csv", b"\xff\xfe\x00garbage"),
                                        ("head.csv", POSE_HEADER.encode() + b"\xff,1\n"),
                                        ("bin.npz", b"PK\x03\x04" + bytes(range(256)))],
                         ids=["binary-csv", "binary-row", "bad-zip-npz"])
def test_garbled_pose_files_are_project_errors(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(StewartDynError):
        viewer.load_poses(path)

"""Atomic outputs: figures and files are written to a temporary file beside the target
and renamed; a failure (or a kill) while writing leaves no partial file and no temporary."""

from __future__ import annotations

import stat
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

from stewart_dyn.core import atomic  # noqa: E402
from stewart_dyn.core.atomic import atomic_savefig, atomic_write_bytes, atomic_write_text  # noqa: E402


class Killed(BaseException):
    """Stands for a kill during the write (not an Exception: nothing may swallow it)."""


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def failing_png(monkeypatch):
    """Make every PNG write emit half a file and then die."""
    def print_png(self, fh, **kwargs):
        fh.write(b"\x89PNG\r\n\x1a\n half a picture")
        raise Killed("killed while writing the PNG")
    monkeypatch.setattr(FigureCanvasAgg, "print_png", print_png)


def test_write_bytes_and_text_replace_the_target_with_normal_permissions(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    assert atomic_write_text(target, "néw") == target
    assert target.read_bytes() == "néw".encode()
    assert atomic_write_bytes(target, b"\x00\x01") == target and target.read_bytes() == b"\x00\x01"
    assert stat.S_IMODE(target.stat().st_mode) == 0o644 & ~atomic._UMASK
    assert names(tmp_path) == ["out.txt"]


@pytest.mark.parametrize("error", [RuntimeError("disk full"), Killed("SIGTERM")])
def test_a_failure_mid_write_leaves_the_old_file_and_no_temporary(tmp_path, error):
    old = tmp_path / "keep.bin"
    old.write_bytes(b"previous complete contents")
    with pytest.raises(type(error)):
        with atomic.atomic_open(old) as fh:
            fh.write(b"partial")
            raise error
    assert old.read_bytes() == b"previous complete contents"
    new = tmp_path / "new.bin"
    with pytest.raises(type(error)):
        with atomic.atomic_open(new) as fh:
            fh.write(b"partial")
            raise error
    assert names(tmp_path) == ["keep.bin"]


def test_a_failing_rename_leaves_no_temporary(tmp_path, monkeypatch):
    def no_replace(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(atomic.os, "replace", no_replace)
    with pytest.raises(OSError, match="No space"):
        atomic_write_text(tmp_path / "a.txt", "x")
    assert names(tmp_path) == []


def test_savefig_writes_a_complete_figure_of_the_suffix_format(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    png = atomic_savefig(fig, tmp_path / "f.png", dpi=50)
    svg = atomic_savefig(fig, tmp_path / "f.svg")
    plt.close(fig)
    assert png.read_bytes().startswith(b"\x89PNG") and b"IEND" in png.read_bytes()[-16:]
    assert svg.read_text().rstrip().endswith("</svg>")
    assert names(tmp_path) == ["f.png", "f.svg"]


def test_a_kill_while_plotting_leaves_no_partial_png(tmp_path, failing_png):
    fig, ax = plt.subplots()
    with pytest.raises(Killed):
        atomic_savefig(fig, tmp_path / "f.png")
    plt.close(fig)
    assert names(tmp_path) == []


def test_paper_figures_control_and_identification_plots_write_atomically(tmp_path, failing_png):
    from stewart_dyn.control.plots import plot_fig3
    from stewart_dyn.studies.figures import save
    from stewart_dyn.identification.plots import plot_test_signal
    from stewart_dyn.identification.signal import ExperimentDesign

    fig, ax = plt.subplots()
    with pytest.raises(Killed):
        save(fig, tmp_path, "figX")          # the PNG of the paper's figures (and tuning's)
    with pytest.raises(Killed):
        plot_fig3(20.0, tmp_path / "fig3.png")
    with pytest.raises(Killed):
        plot_test_signal(ExperimentDesign(), tmp_path / "tsp.png")
    plt.close("all")
    assert names(tmp_path) == []


def test_tuning_convergence_plot_is_complete_or_absent(tmp_path, failing_png):
    from stewart_dyn.tuning import GenerationRecord, TuningResult, TuningSettings, plot_convergence
    rec = GenerationRecord(generation=1, evaluations=2, best={"lambda_d": 20.0, "beta": 1.0,
                           "eps_o": 0.0135, "eps_s": 0.5}, best_fitness=0.5, mean_fitness=0.4,
                           failures=0, seconds=0.1, x=[[20.0], [30.0]], f=[0.5, 0.3])
    result = TuningResult(TuningSettings(), dict(rec.best), 0.5, [rec])
    with pytest.raises(Killed):
        plot_convergence(result, tmp_path)
    assert names(tmp_path) == []

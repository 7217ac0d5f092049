"""Output folders under faults, the fast part: one writer per folder (the lock of
core.outlock, held by another process, refused with its pid), a full disk (an injected
ENOSPC) named in the message with no partial or temporary file, interrupts mapped to exit
codes, and the sweep of a killed writer's temporaries. The kills, the real tmpfs and
the concurrent commands are in test_safety_faults.py (slow)."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import stewart_dyn
from stewart_dyn import cli
from stewart_dyn.core import atomic, interrupts
from stewart_dyn.core.exceptions import InputError, OutputInUseError
from stewart_dyn.core.outlock import LOCK_NAME, holder, output_lock
from stewart_dyn.tuning.runner import GenerationRecord, TuningResult, write_outputs
from stewart_dyn.tuning.settings import TuningSettings

HOLD = textwrap.dedent("""
    import sys, time
    from stewart_dyn.core.outlock import output_lock
    with output_lock(sys.argv[1], "the test's holder"):
        print("held", flush=True)
        time.sleep(float(sys.argv[2]))
""")
#: The children import the package under test, whatever their working folder.
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(stewart_dyn.__file__).parents[1]),
                                                     os.environ.get("PYTHONPATH", "")])}


@pytest.fixture
def held(tmp_path):
    """A folder whose lock another process holds (for 60 s, or until killed): (folder, process)."""
    folder = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), "60"], stdout=subprocess.PIPE, text=True, env=ENV)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    yield folder, proc
    proc.kill()
    proc.wait()


def test_a_second_process_is_refused_with_the_holders_pid(held):
    folder, proc = held
    with pytest.raises(OutputInUseError, match=rf"in use by pid {proc.pid}: the test's holder on .* since "):
        with output_lock(folder, "second"):
            pass
    t0 = time.monotonic()
    with pytest.raises(OutputInUseError, match="after waiting 0.3 s"):
        with output_lock(folder, "second", wait=0.3):
            pass
    assert time.monotonic() - t0 >= 0.3


def test_the_kernel_releases_the_lock_of_a_killed_holder(held):
    folder, proc = held
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert holder(folder).startswith(f"pid {proc.pid}:")            # the file names the last holder
    with output_lock(folder, "next") as key:                         # but the lock is free
        assert holder(key).startswith(f"pid {os.getpid()}: next")


def test_waiting_takes_the_folder_when_the_holder_ends(tmp_path):
    folder = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), "1.0"], stdout=subprocess.PIPE, text=True, env=ENV)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    t0 = time.monotonic()
    with output_lock(folder, "waiter", wait=60.0) as key:
        assert time.monotonic() - t0 > 0.5                          # only after the holder's 1 s
        assert holder(key).startswith(f"pid {os.getpid()}: waiter")
    proc.wait()


def test_the_lock_is_reentrant_in_one_process_and_released_after(tmp_path):
    with output_lock(tmp_path / "a", "outer") as key:
        with output_lock(tmp_path / "a", "inner"):
            assert holder(key).startswith(f"pid {os.getpid()}: outer")
        probe = subprocess.run([sys.executable, "-c", HOLD, str(key), "0"], capture_output=True, text=True, env=ENV)
        assert probe.returncode != 0 and "OutputInUseError" in probe.stderr   # still held after the inner exit
    probe = subprocess.run([sys.executable, "-c", HOLD, str(key), "0"], capture_output=True, text=True, env=ENV)
    assert probe.returncode == 0, probe.stderr
    with pytest.raises(InputError, match="wait = -1"):
        with output_lock(tmp_path / "a", "x", wait=-1):
            pass


@pytest.mark.parametrize("argv", [
    ["reproduce", "--skip-tuning"],
    ["robustness", "--plants", "2", "--no-tuning"],
    ["tune", "--generations", "1", "--population", "2"],
])
def test_every_command_refuses_a_folder_in_use_naming_the_other_process(held, argv, capsys):
    folder, proc = held
    before = sorted(p.name for p in folder.iterdir())
    assert cli.main([*argv, "--out", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"stewart-dyn {argv[0]}: error: output folder ")
    assert f"in use by pid {proc.pid}: the test's holder" in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in folder.iterdir()) == before == [LOCK_NAME]


class _FullDisk:
    """A file object that accepts ``budget`` bytes in all, then fails as a full disk would."""

    left = 0

    def __init__(self, fh):
        self._fh = fh

    def write(self, data):
        if len(data) > _FullDisk.left:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        _FullDisk.left -= len(data)
        return self._fh.write(data)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._fh.__exit__(*exc)


@pytest.fixture
def disk_of(monkeypatch):
    """``disk_of(n)``: from now on the atomic writes of this process fit ``n`` bytes in all."""
    real = os.fdopen

    def limit(n: int) -> None:
        _FullDisk.left = n
        monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: _FullDisk(real(fd, mode)))
    return limit


def _result() -> TuningResult:
    x = [[20.0], [30.0]]
    recs = [GenerationRecord(1, 2, {"lambda_d": 20.0, "beta": 1.0, "eps_o": 0.01, "eps_s": 0.3}, 0.5, 0.4, 0, 1.0,
                             x, [0.5, 0.3])]
    return TuningResult(TuningSettings(generations=1, population=2), dict(recs[0].best), 0.5, recs)


@pytest.mark.parametrize("budget", [0, 3000, 100_000])
def test_a_full_disk_names_the_file_and_leaves_no_partial_or_temporary_file(tmp_path, disk_of, budget):
    disk_of(budget)
    with pytest.raises(OSError) as info:
        write_outputs(_result(), tmp_path)
    assert info.value.errno == errno.ENOSPC
    assert Path(info.value.filename).parent == tmp_path          # the output file, not the temporary
    assert Path(info.value.filename).name in {"tuning_convergence.png", "tuning_convergence.svg", "tuning.toml"}
    assert not Path(info.value.filename).exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    for p in tmp_path.iterdir():                                 # what exists is complete
        assert p.suffix == ".png" and p.read_bytes().endswith(b"IEND\xaeB`\x82")


def test_the_command_line_reports_a_full_disk_in_one_line(tmp_path, disk_of, capsys):
    disk_of(100)
    target = tmp_path / "model.xml"
    assert cli.main(["export-mjcf", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"stewart-dyn export-mjcf: error: No space left on device: {target}"
    assert list(tmp_path.iterdir()) == []


def test_a_killed_writers_temporaries_are_swept_when_the_folder_is_next_locked(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "other").mkdir()
    left = [tmp_path / ".tuning.toml.ab_12cd9.tmp", tmp_path / "figures" / ".fig.png.zzzzzzzz.tmp"]
    kept = [tmp_path / "tuning.toml", tmp_path / ".hidden.tmp", tmp_path / "other" / ".x.png.abcdefgh.tmp",
            tmp_path / "other" / LOCK_NAME]                      # "other" is another output folder
    for p in left + kept:
        p.write_bytes(b"partial")
    with output_lock(tmp_path, "sweeper"):
        assert all(p.exists() for p in kept) and not any(p.exists() for p in left)


def test_interrupts_end_a_command_with_a_message_and_128_plus_the_signal(capsys):
    def hit(argv):
        os.kill(os.getpid(), signal.SIGTERM)                     # delivered as Interrupted(SIGTERM)
        time.sleep(5)
        return 0
    assert cli.run_script(hit, "script.py", []) == 143
    assert "script.py: interrupted by SIGTERM; every file it wrote is complete" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL    # restored
    assert interrupts.exit_status(KeyboardInterrupt()) == 130
    assert cli.interrupted("stewart-dyn tune", KeyboardInterrupt(), cli.CONTINUE["tune"]) == 130
    err = capsys.readouterr().err
    assert "stewart-dyn tune: interrupted by SIGINT" in err and "run it again with --resume" in err


def test_atomic_writes_under_a_budget_are_all_or_nothing(tmp_path, disk_of):
    data = np.arange(1000, dtype=float).tobytes()
    disk_of(len(data) - 1)
    with pytest.raises(OSError, match="No space left"):
        atomic.atomic_write_bytes(tmp_path / "a.bin", data)
    disk_of(len(data))
    atomic.atomic_write_bytes(tmp_path / "a.bin", data)
    assert (tmp_path / "a.bin").read_bytes() == data and len(list(tmp_path.iterdir())) == 1

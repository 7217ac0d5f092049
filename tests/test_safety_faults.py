"""Output folders under real faults (slow: each runs the commands in subprocesses):
``stewart-dyn tune``, ``robustness`` and ``identify_csv.py`` killed at a random moment
(SIGKILL) or interrupted (SIGINT, SIGTERM), on a full disk (a 2 MiB tmpfs, filled), and
twice at once into one folder. Afterwards the folder never holds a half-written file, the
message is one clear line, and the re-run (``--resume``) ends with the files of an
uninterrupted run (wall times, which differ between any two runs, left out).

The budgets are small (``tune``: 4 generations of 4; ``robustness``: 8 plants, no GA; a
0.3 s hold + 1 s reference). The random moment is drawn from ``STEWART_DYN_FAULT_SEED``
(default: the clock) and printed in every assertion message.
"""

from __future__ import annotations

import csv
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import stewart_dyn
from stewart_dyn.core.atomic import TEMPORARY
from stewart_dyn.core.outlock import holder

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SEED = int(os.environ.get("STEWART_DYN_FAULT_SEED", time.time_ns() % 2**31))
SMALL = """
[reference]
duration = 1.0
hold = 0.3
ramp = 0.3

[tuning]
generations = 4
population = 4

[robustness]
plants = 8
tuning = false
batch = 8
"""
EXAMPLE_CSV = ROOT / "identification" / "data" / "example_leg1_expansion.csv"
#: Per command: its arguments, its progress lines (regex) and how many it prints; it is hit
#: after a random number of them.
COMMANDS = {
    "tune": (["-m", "stewart_dyn.cli", "tune", "--config", "{config}", "--out", "{out}"],
             r"^generation \d+/\d+:", 4),
    "robustness": (["-m", "stewart_dyn.cli", "robustness", "--config", "{config}", "--out", "{out}"],
                   r"^\s+(fig6|disturbance) ", 4),
    "identify": ([str(ROOT / "identification" / "identify_csv.py"), str(EXAMPLE_CSV), "--out", "{out}"],
                 r"^reading ", 1),
}
RESUME = {"tune": ["--resume"], "robustness": ["--resume"], "identify": []}
#: The children import the package under test, whatever their working folder.
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(stewart_dyn.__file__).parents[1]),
                                                     os.environ.get("PYTHONPATH", "")])}


def argv(command: str, out: Path, config: Path) -> list[str]:
    args = COMMANDS[command][0]
    return [sys.executable, *(a.format(out=out, config=config) for a in args)]


def run(command: str, out: Path, config: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([*argv(command, out, config), *extra], capture_output=True, text=True,
                          cwd=out.parent, env=ENV, timeout=1800)


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory, config):
    """``reference(command)``: the folder of one uninterrupted run (made once per command)."""
    done: dict[str, Path] = {}

    def get(command: str) -> Path:
        if command not in done:
            out = tmp_path_factory.mktemp(f"reference_{command}") / "out"
            proc = run(command, out, config)
            assert proc.returncode in (0, 1), proc.stderr            # identify: 1 = a flagged fit
            done[command] = out
        return done[command]
    return get


# -- what a folder holds -------------------------------------------------------------
def _strip_times(value):
    """``value`` without its wall-time entries (``seconds``, ``elapsed_s``)."""
    if isinstance(value, dict):
        return {k: _strip_times(v) for k, v in value.items() if k not in ("seconds", "elapsed_s")}
    if isinstance(value, list):
        return [_strip_times(v) for v in value]
    return value


def _content(path: Path):
    """The complete file's content, normalized; raises (fails the test) on a partial file."""
    data = path.read_bytes()
    if path.suffix == ".toml":
        return _strip_times(tomllib.loads(data.decode()))
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as files:
            arrays = {k: files[k] for k in files.files}
        meta = json.loads(arrays.pop("meta").tobytes())
        return _strip_times(meta), {k: (v.dtype.str, v.shape, v.tobytes()) for k, v in arrays.items()}  # nan == nan
    if path.suffix == ".png":
        assert data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82"), f"partial {path}"
        return data
    if path.suffix == ".svg":
        text = data.decode()
        assert text.rstrip().endswith("</svg>"), f"partial {path}"
        text = re.sub(r"<dc:date>[^<]*</dc:date>", "", text)
        return re.sub(r'(id="|#)([A-Za-z]+|C\d+_\d+_)[0-9a-f]{10}(?=[")])', r"\1\2ID", text)  # salted ids
    if path.suffix == ".csv":
        rows = list(csv.reader(data.decode().splitlines()))
        assert rows and len({len(r) for r in rows}) == 1, f"partial {path}"
        return rows
    if path.suffix == ".html":
        assert data.rstrip().endswith(b"</html>"), f"partial {path}"
        return None                        # holds the run's wall times
    raise AssertionError(f"unexpected file {path}")


def contents(folder: Path) -> dict[str, object]:
    """Every result file of ``folder`` (relative path -> normalized content); fails on a
    partial file. Hidden files (the lock, a killed writer's temporaries) are left out."""
    return {str(p.relative_to(folder)): _content(p) for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.name.startswith(".")}


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if TEMPORARY.match(p.name)]


class Lines(threading.Thread):
    """Collects a process's stdout lines and counts those matching ``pattern``."""

    def __init__(self, proc: subprocess.Popen, pattern: str) -> None:
        super().__init__(daemon=True)
        self.proc, self.pattern, self.lines, self.matched = proc, re.compile(pattern), [], 0
        self.start()

    def run(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            self.matched += bool(self.pattern.search(line))

    def wait_for(self, n: int, timeout: float = 1800) -> bool:
        deadline = time.monotonic() + timeout
        while self.matched < n and self.proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.matched >= n and self.proc.poll() is None


def start(command: str, out: Path, config: Path) -> tuple[subprocess.Popen, Lines]:
    proc = subprocess.Popen(argv(command, out, config), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=out.parent, env=ENV)
    return proc, Lines(proc, COMMANDS[command][1])


def hit_at_random(command: str, out: Path, config: Path, sig: int, rng: random.Random) -> tuple[int, str, str]:
    """Start ``command``, send ``sig`` after a random number of its progress lines plus a
    random fraction of a second; returns (exit status, stderr, where it was hit)."""
    proc, lines = start(command, out, config)
    while not holder(out).startswith(f"pid {proc.pid}:") and proc.poll() is None:
        time.sleep(0.02)                   # running: the handlers are set and the folder is locked
    n, delay = rng.randint(0, COMMANDS[command][2]), rng.uniform(0.0, 1.0)
    alive = lines.wait_for(n)
    time.sleep(delay)
    where = f"after {lines.matched} progress lines + {delay:.2f} s (seed {SEED})"
    if alive and proc.poll() is None:
        proc.send_signal(sig)
    code = proc.wait(timeout=600)
    assert proc.stderr is not None
    return code, proc.stderr.read(), where


# -- the tests -----------------------------------------------------------------------
@pytest.mark.parametrize("command, sig", [("tune", signal.SIGKILL), ("robustness", signal.SIGKILL),
                                          ("identify", signal.SIGKILL), ("tune", signal.SIGINT),
                                          ("robustness", signal.SIGTERM)])
def test_killed_or_interrupted_then_rerun_gives_the_uninterrupted_files(tmp_path, config, reference, command, sig):
    rng = random.Random(f"{SEED}-{command}-{sig}")
    out = tmp_path / "out"
    code, err, where = hit_at_random(command, out, config, sig, rng)
    if code in (0, 1):
        pytest.skip(f"{command} finished before the signal ({where})")   # the machine outran the draw
    assert code == (-sig if sig == signal.SIGKILL else 128 + sig), f"{where}: {code} {err}"
    if sig != signal.SIGKILL:
        name = signal.Signals(sig).name
        last = err.strip().splitlines()[-1]
        assert last.startswith(f"stewart-dyn {command}: interrupted by {name}; every file it wrote is complete"), where
        assert "run it again with --resume to continue" in last and "Traceback" not in err, where
        assert temporaries(out) == [], where                     # the interrupted write cleaned up
    contents(out)                                                # nothing half-written (raises if so)
    again = run(command, out, config, *RESUME[command])
    assert again.returncode in (0, 1), f"{where}: {again.stderr}"
    assert temporaries(out) == [], where
    assert contents(out) == contents(reference(command)), where


def test_two_runs_into_one_folder_the_second_is_refused_naming_the_first(tmp_path, config):
    out = tmp_path / "out"
    proc = subprocess.Popen([*argv("tune", out, config), "--generations", "400"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=out.parent, env=ENV)   # outlasts the 2nd
    lines = Lines(proc, COMMANDS["tune"][1])
    try:
        assert lines.wait_for(1), proc.stderr.read() if proc.stderr else ""
        before = contents(out)
        second = run("tune", out, config)
        assert proc.poll() is None                               # the first was running throughout
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip().splitlines()[-1].startswith(
            f"stewart-dyn tune: error: output folder {out.resolve()} is in use by pid {proc.pid}: "
            "stewart-dyn tune on ")
        assert set(contents(out)) >= set(before)                 # the refused run removed nothing
    finally:
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=600)
        assert code == 130, f"{code}: {lines.lines[-3:]} {proc.stderr.read() if proc.stderr else ''}"
    assert temporaries(out) == []
    contents(out)


@pytest.fixture
def full_disk(tmp_path):
    """A 2 MiB tmpfs (root and mount permission needed, else skipped) filled to ``free`` bytes
    left: ``(mount point, free(n))``; ``free(None)`` removes the filler."""
    point = tmp_path / "disk"
    point.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(point)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {proc.stderr.decode().strip()} (test_safety_outputs injects ENOSPC)")
    filler = point / "filler"

    def free(n: int | None) -> None:
        filler.unlink(missing_ok=True)
        if n is not None:
            st = os.statvfs(point)
            filler.write_bytes(b"\0" * (st.f_bavail * st.f_frsize - n))
    try:
        yield point, free
    finally:
        subprocess.run(["umount", "-l", str(point)], check=False)


@pytest.mark.parametrize("command, room", [("tune", 40_000), ("tune", 120_000), ("robustness", 60_000)])
def test_a_full_disk_is_named_and_the_rerun_completes_when_there_is_room(full_disk, config, reference, command, room):
    point, free = full_disk
    out = point / "out"
    free(room)
    proc = run(command, out, config)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    m = re.fullmatch(rf"stewart-dyn {command}: error: No space left on device: (.+)", last)
    assert m and Path(m.group(1)).is_relative_to(out) and not Path(m.group(1)).exists(), last
    assert temporaries(out) == [] and "Traceback" not in proc.stderr
    contents(out)                                                # what is there is complete
    free(None)
    again = run(command, out, config, *RESUME[command])
    assert again.returncode == 0, again.stderr
    assert contents(out) == contents(reference(command))
    shutil.rmtree(out)

"""The compile cache: sha256 checked before every load, rebuild on any defect, one
compile for concurrent processes, a user-only folder, clear errors for a bad path."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.sim import compiled
from stewart_dyn.sim.compiled import compile_function, file_sha256, hash_path, library_stem
from stewart_dyn.core.exceptions import CacheWarning, ConfigurationError

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "gcc")) is None
                                and shutil.which("cc") is None, reason="no C compiler")


def small(scale: float = 2.0) -> ca.Function:
    """f(x) = scale x + sin x: a function that compiles in a fraction of a second."""
    x = ca.SX.sym("x")
    return ca.Function("twice_sin", [x], [scale * x + ca.sin(x)])


def value(fn: ca.Function, x: float = 0.5) -> float:
    return float(fn(x))


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "nested" / "cache"
    monkeypatch.setenv("STEWART_DYN_CACHE", str(path))
    return path


@pytest.fixture
def loads(monkeypatch) -> list[Path]:
    """Every library handed to casadi.external; refuses (before loading) one whose bytes
    differ from its stored sha256, so a regression cannot crash the test process."""
    seen: list[Path] = []
    real = ca.external

    def checked(name: str, path: str) -> ca.Function:
        lib = Path(path)
        seen.append(lib)
        stored = hash_path(lib).read_text().split()[0]
        assert file_sha256(lib) == stored, f"{lib} would be loaded with a wrong sha256"
        return real(name, path)

    monkeypatch.setattr(compiled.ca, "external", checked)
    return seen


def library(cache: Path, fn: ca.Function) -> Path:
    return cache / f"{library_stem(fn)}.so"


def test_build_stores_the_sha256_and_later_calls_load_without_rebuilding(cache, loads):
    fn = small()
    assert value(compile_function(fn)) == pytest.approx(value(fn), rel=1e-15)
    lib = library(cache, fn)
    digest, name = hash_path(lib).read_text().split()
    assert digest == file_sha256(lib) and name == lib.name
    before = lib.stat()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        assert value(compile_function(fn)) == pytest.approx(value(fn), rel=1e-15)
    after = lib.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert loads == [lib, lib]
    assert sorted(p.name for p in cache.iterdir()) == sorted(
        [lib.name, hash_path(lib).name, lib.with_suffix(".lock").name])   # no temporaries


def _truncate(lib: Path, other: Path) -> None:
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])


def _flip_a_byte(lib: Path, other: Path) -> None:
    data = bytearray(lib.read_bytes())
    data[len(data) // 2] ^= 0xFF
    lib.write_bytes(bytes(data))


def _swap_library(lib: Path, other: Path) -> None:     # a valid library of another function
    shutil.copyfile(other, lib)


def _remove_hash(lib: Path, other: Path) -> None:
    hash_path(lib).unlink()


def _garble_hash(lib: Path, other: Path) -> None:
    hash_path(lib).write_bytes(b"\x00\xffnot a hash")


def _hash_of_other(lib: Path, other: Path) -> None:
    hash_path(lib).write_text(f"{file_sha256(other)}  {lib.name}\n")


def _remove_library(lib: Path, other: Path) -> None:
    lib.unlink()


DEFECTS = [(_truncate, "does not match its stored sha256"),
           (_flip_a_byte, "does not match its stored sha256"),
           (_swap_library, "does not match its stored sha256"),
           (_remove_hash, "has no .sha256 file"),
           (_garble_hash, "corrupted .sha256 file"),
           (_hash_of_other, "does not match its stored sha256"),
           (_remove_library, "is missing")]


@pytest.mark.parametrize("damage, reason", DEFECTS, ids=[d.__name__.strip("_") for d, _ in DEFECTS])
def test_a_damaged_entry_is_rebuilt_with_a_warning_never_loaded(cache, loads, damage, reason):
    fn, other_fn = small(2.0), small(3.0)
    compile_function(other_fn)
    compile_function(fn)
    lib = library(cache, fn)
    good = file_sha256(lib)
    damage(lib, library(cache, other_fn))
    loads.clear()
    with pytest.warns(CacheWarning, match=reason) as record:
        rebuilt = compile_function(fn)
    assert str(lib) in str(record[0].message)
    assert value(rebuilt) == pytest.approx(value(fn), rel=1e-15)       # not the 3x library
    assert loads == [lib] and file_sha256(lib) == good
    assert hash_path(lib).read_text().split()[0] == good


def test_cache_folder_is_created_user_only(cache, loads):
    compile_function(small())
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    lock = next(cache.glob("*.lock"))
    assert stat.S_IMODE(lock.stat().st_mode) & 0o077 == 0


def test_a_cache_path_that_is_a_file_is_a_configuration_error(tmp_path, monkeypatch):
    target = tmp_path / "cache-file"
    target.write_text("I am a file")
    monkeypatch.setenv("STEWART_DYN_CACHE", str(target))
    with pytest.raises(ConfigurationError, match="STEWART_DYN_CACHE") as info:
        compile_function(small())
    assert str(target) in str(info.value) and "not a directory" in str(info.value)
    monkeypatch.setenv("STEWART_DYN_CACHE", str(target / "below"))   # a file as a parent
    with pytest.raises(ConfigurationError, match=r"cannot create compile cache .*below"):
        compiled.cache_dir()
    assert target.read_text() == "I am a file"


def test_a_folder_other_users_can_write_is_refused(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("STEWART_DYN_CACHE", str(shared))
    with pytest.raises(ConfigurationError, match=r"writable by other users .*mode 0o777"):
        compile_function(small())
    assert list(shared.iterdir()) == []


WORKER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import casadi as ca
    from stewart_dyn.sim.compiled import compile_function
    Path(sys.argv[1]).touch()                     # ready
    while not Path(sys.argv[2]).exists():         # go
        time.sleep(0.005)
    x = ca.SX.sym("x")
    print(repr(float(compile_function(ca.Function("twice_sin", [x], [2.0 * x + ca.sin(x)]))(0.5))))
""")


def test_two_processes_compile_once_and_both_load(cache, tmp_path):
    log = tmp_path / "compiler_calls.log"
    cc = tmp_path / "slow_cc"
    gcc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    cc.write_text(f'#!/bin/sh\necho "$$" >> "{log}"\nsleep 1\nexec "{gcc}" "$@"\n')
    cc.chmod(0o755)
    env = {**os.environ, "CC": str(cc), "STEWART_DYN_CACHE": str(cache)}
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path / f"ready{i}"), str(go)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    try:
        deadline = time.monotonic() + 120
        while not all((tmp_path / f"ready{i}").exists() for i in range(2)):
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs)
            time.sleep(0.01)
        go.touch()
        outs = [p.communicate(timeout=180) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert [p.returncode for p in procs] == [0, 0], [err for _, err in outs]
    expected = 2.0 * 0.5 + np.sin(0.5)
    assert [float(out) for out, _ in outs] == pytest.approx([expected, expected], rel=1e-15)
    assert len(log.read_text().splitlines()) == 1                  # one compile for both
    lib = next(cache.glob("*.so"))
    assert hash_path(lib).read_text().split()[0] == file_sha256(lib)

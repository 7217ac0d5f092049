"""Progress bars for the long loops (GA generations, identification experiments).

One abstraction: :func:`progress` returns a :mod:`tqdm` bar on stderr (with rate and ETA),
or a disabled one (a no-op that still iterates and accepts ``update``/``set_postfix``).
Whether bars show is decided, in order, by the ``enabled`` argument, the process-wide
setting of :func:`configure` / :func:`quiet` (``stewart-dyn ... --quiet`` turns bars off),
and otherwise by tqdm itself: bars only when stderr is a terminal, so logs, pipes and test
captures never receive bar frames.

Lines printed while a bar is active go through :func:`echo` (``tqdm.write``), so the bar
is redrawn below them instead of being torn; :func:`line_sink` swaps ``print`` for it.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator

from tqdm import tqdm

__all__ = ["configure", "echo", "enabled", "line_sink", "progress", "quiet"]

#: ``None``: bars when stderr is a terminal; ``False``: never; ``True``: always.
_ENABLED: bool | None = None


def configure(value: bool | None) -> None:
    """Set the process-wide default (``None``: terminal only, ``False``: off, ``True``: on)."""
    global _ENABLED
    _ENABLED = value


def enabled() -> bool | None:
    """The process-wide default set by :func:`configure`."""
    return _ENABLED


@contextmanager
def quiet(flag: bool = True) -> Iterator[None]:
    """Turn bars off (``flag`` true) inside the ``with`` block, then restore the setting."""
    saved = _ENABLED
    if flag:
        configure(False)
    try:
        yield
    finally:
        configure(saved)


def progress(iterable: Iterable | None = None, *, total: int | None = None, desc: str | None = None,
             unit: str = "it", enabled: bool | None = None, initial: int = 0) -> tqdm:
    """A tqdm bar over ``iterable`` (or a manual one of ``total`` steps: call ``update``).

    ``enabled``: ``False`` gives a no-op bar; ``None`` defers to :func:`configure`, then to
    tqdm's own rule (stderr a terminal). The bar is written to stderr and removed when closed.
    """
    on = _ENABLED if enabled is None else enabled
    if on is not False and _ENABLED is False:
        on = False                     # --quiet wins over a caller that asks for a bar
    return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, file=sys.stderr,
                disable=None if on is None else not on, leave=False, dynamic_ncols=True)


def echo(line: str) -> None:
    """Print ``line`` to stdout without breaking an active bar."""
    tqdm.write(str(line), file=sys.stdout)


def line_sink(log: Callable[[str], Any] | None) -> Callable[[str], Any] | None:
    """``log`` unchanged, except ``print`` becomes :func:`echo` (bar-safe printing)."""
    return echo if log is print else log

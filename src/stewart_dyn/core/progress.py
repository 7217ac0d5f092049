"""Progress bars for the long loops (GA generations, identification experiments).

One abstraction: :func:`progress` returns a :mod:`tqdm` bar on stderr (with rate and ETA),
or a disabled one (a no-op that still iterates and accepts ``update``/``set_postfix``).
Whether bars show is decided, in order, by the ``enabled`` argument, the process-wide
setting of :func:`configure` / :func:`quiet` (``stewart-dyn ... --quiet`` turns bars off),
and otherwise by tqdm itself: bars only when stderr is a terminal, so logs, pipes and test
captures never receive bar frames.

Lines printed while a bar is active go through :func:`echo` (``tqdm.write``), so the bar
is redrawn below them instead of being torn; :func:`line_sink` swaps ``print`` for it.

Messages: a library function that reports progress takes ``log`` (or ``progress``), a
callable for its lines; ``None``, the default, sends them to the module's
:func:`logging.getLogger` logger at INFO (:func:`messages`). A library call is therefore
quiet (no handler, no bar) unless the application asks: the command line does, with
:func:`log_to_stdout` (the package's INFO lines as plain, bar-safe lines on stdout; none with
``--quiet``) and :func:`configure` (bars on a terminal).
"""

from __future__ import annotations

import logging
import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator

from tqdm import tqdm

__all__ = ["configure", "echo", "enabled", "line_sink", "log_to_stdout", "messages", "progress", "quiet"]

#: The package's logger (its modules log to children of it).
LOGGER_NAME = "stewart_dyn"

#: The library's default: a bar only where a caller asks for one (``enabled=True``).
LIBRARY = "library"
#: ``LIBRARY`` (the default), ``None``: bars when stderr is a terminal (the command line);
#: ``False``: never, even when asked (``--quiet``); ``True``: always.
_ENABLED: bool | None | str = LIBRARY


def configure(value: bool | None | str) -> None:
    """Set the process-wide default (:data:`LIBRARY`, ``None``: terminal only, ``False``:
    off, ``True``: on)."""
    global _ENABLED
    _ENABLED = value


def enabled() -> bool | None | str:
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

    ``enabled``: ``False`` gives a no-op bar; ``None`` defers to :func:`configure` (by
    default no bar in a library call; on the command line tqdm's own rule, stderr a
    terminal). The bar is written to stderr and removed when closed.
    """
    on = _ENABLED if enabled is None else enabled
    if on is not False and _ENABLED is False:
        on = False                     # --quiet wins over a caller that asks for a bar
    if on == LIBRARY:
        on = False                     # a library call shows no bar unless asked
    return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, file=sys.stderr,
                disable=None if on is None else not on, leave=False, dynamic_ncols=True)


def echo(line: str) -> None:
    """Print ``line`` to stdout without breaking an active bar."""
    tqdm.write(str(line), file=sys.stdout)


def line_sink(log: Callable[[str], Any] | None) -> Callable[[str], Any] | None:
    """``log`` unchanged (``None`` stays silent), except ``print`` becomes :func:`echo`
    (bar-safe printing); :func:`messages` is the same with the logger as the default."""
    return None if log is None else messages(log, logging.getLogger(LOGGER_NAME))


def messages(log: Callable[[str], Any] | None, logger: logging.Logger) -> Callable[[str], Any]:
    """Where a library function's progress lines go: the caller's ``log`` (``print`` made
    bar-safe, :func:`echo`), or by default (``None``) ``logger.info``, silent unless the
    application configures logging (:func:`log_to_stdout`)."""
    if log is None:
        return logger.info
    return echo if log is print else log


class _EchoHandler(logging.Handler):
    """Writes each record as one plain line through :func:`echo` (bar-safe, stdout)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            echo(self.format(record))
        except Exception:  # noqa: BLE001 - a handler must not raise (logging's contract)
            self.handleError(record)


@contextmanager
def log_to_stdout(quiet: bool = False) -> Iterator[None]:
    """The command line's reporting inside the ``with`` block: the package's INFO messages
    as plain lines on stdout and bars on a terminal; with ``quiet`` only warnings and no
    bars. The logger and the bar setting are restored afterwards (a command run in-process,
    e.g. from a notebook, leaves no setting behind)."""
    logger = logging.getLogger(LOGGER_NAME)
    handler = _EchoHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    saved_level, saved_bars = logger.level, _ENABLED
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.INFO)
    configure(False if quiet else None)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(saved_level)
        configure(saved_bars)

"""Interruptions of a command: ``SIGINT`` (Ctrl-C) and ``SIGTERM`` end it with a message.

Python turns ``SIGINT`` into :class:`KeyboardInterrupt`; :func:`terminate_as_interrupt`
does the same for ``SIGTERM`` (what ``kill`` and batch schedulers send), raising
:class:`Interrupted`, so that both unwind the stack: every atomic write in progress
removes its temporary file (:mod:`.atomic`), the output folder's lock is released
(:mod:`.outlock`) and the command prints one line and exits with ``128 + signal number``
(130 for ``SIGINT``, 143 for ``SIGTERM``, the shell's convention), see
:func:`exit_status`. ``SIGKILL`` cannot be caught: there the atomic writes and the
kernel's release of the lock keep the folder consistent.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from types import FrameType
from typing import Iterator

__all__ = ["Interrupted", "exit_status", "signal_name", "terminate_as_interrupt"]


class Interrupted(KeyboardInterrupt):
    """A catchable termination signal (``SIGTERM``) raised as an interrupt; ``signum`` names it."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


def _raise(signum: int, frame: FrameType | None) -> None:
    raise Interrupted(signum)


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Inside the block ``SIGTERM`` raises :class:`Interrupted` (in the main thread; elsewhere,
    where no handler can be set, nothing changes); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def signal_name(exc: KeyboardInterrupt) -> str:
    """``"SIGINT"`` for a plain :class:`KeyboardInterrupt`, else the signal's name."""
    return signal.Signals(getattr(exc, "signum", signal.SIGINT)).name


def exit_status(exc: KeyboardInterrupt) -> int:
    """The exit status of a command ended by ``exc``: ``128 + signal number``."""
    return 128 + int(getattr(exc, "signum", signal.SIGINT))

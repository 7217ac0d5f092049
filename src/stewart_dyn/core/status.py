"""The outcome of a closed-loop run (rollouts) and of a GA individual (tuning), one enum.

A rollout records :attr:`Status.OK`, :attr:`Status.DIVERGED` (a state beyond the divergence
bound or not finite) or :attr:`Status.STROKE_EXCEEDED` (a leg left its stroke by more than
the plant's margin), from its last real sample; the GA adds the two ways an individual can
fail before or after its rollout.
"""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Outcome codes; ``int(status)`` is what the compiled rollout stores.

    >>> Status(2).text, int(Status.DIVERGED)
    ('stroke exceeded', 1)
    """

    OK = 0
    DIVERGED = 1
    STROKE_EXCEEDED = 2
    NON_FINITE_FITNESS = 3
    INVALID_GAINS = 4

    @property
    def text(self) -> str:
        """The human-readable outcome (e.g. ``"stroke exceeded"``)."""
        return _TEXT[self]


_TEXT = {Status.OK: "ok", Status.DIVERGED: "diverged", Status.STROKE_EXCEEDED: "stroke exceeded",
         Status.NON_FINITE_FITNESS: "non-finite S_e", Status.INVALID_GAINS: "invalid gains"}

#: What a rollout can end with (the compiled plant's codes).
ROLLOUT_STATUSES = (Status.OK, Status.DIVERGED, Status.STROKE_EXCEEDED)


def status_texts(statuses: tuple[Status, ...] = tuple(Status)) -> dict[int, str]:
    """``{code: text}`` of ``statuses`` (all by default), for tables and messages."""
    return {int(s): s.text for s in statuses}


__all__ = ["Status", "ROLLOUT_STATUSES", "status_texts"]

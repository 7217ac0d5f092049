r"""The robustness-condition warnings of one command, collected and said in one line.

Every Eq. 18 design with :math:`K < k_1^2/\varepsilon_o` (Section 3.1) warns
(:class:`~.gains.RobustnessWarning`); a GA or a Monte Carlo study builds many such designs
on purpose (the paper's Table 2 design violates the condition, and so does every GA design
above :math:`\lambda_d` = 20 rad/s with the packaged boundary layers). A command
(``stewart-dyn reproduce``, ``tune``, ``robustness``) records them with :func:`collected`
and prints :func:`summary_line` once (:func:`print_summary`, on stderr, also when the
command fails) instead of one warning per call; every other warning
passes through unchanged, and the library functions themselves still warn.
"""

from __future__ import annotations

import sys
import warnings
from collections import Counter
from contextlib import contextmanager
from typing import Iterator

from .gains import RobustnessWarning

__all__ = ["collected", "summary_line", "print_summary"]


@contextmanager
def collected() -> Iterator[Counter]:
    """Record the :class:`~.gains.RobustnessWarning` messages raised inside (a ``Counter`` of
    message -> count, filled on exit, also when the block raises); every other warning is
    re-emitted as it came."""
    counts: Counter = Counter()
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield counts
    finally:
        registry: dict = {}        # the filters' "default" and "once" actions hold across the block
        for w in caught:
            if issubclass(w.category, RobustnessWarning):
                counts[str(w.message)] += 1
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, registry=registry,
                                       source=w.source)


def summary_line(counts: Counter, command: str, listed_in: str | None = None) -> str | None:
    """One line for ``counts`` (:func:`collected`): how many warnings, what they mean, what to
    do, and the distinct messages (the 3 most frequent, then how many more) or, with
    ``listed_in``, where they are listed; ``None`` when there were none."""
    n = sum(counts.values())
    if not n:
        return None
    if listed_in:
        detail = (f"the {len(counts)} distinct messages are listed in {listed_in}" if len(counts) > 1
                  else f"the message is listed in {listed_in}")
    else:
        more = f"; and {len(counts) - 3} more distinct" if len(counts) > 3 else ""
        detail = "; ".join(message for message, _ in counts.most_common(3)) + more
    return (f"{command}: note: {n} RobustnessWarning{'s' if n > 1 else ''}: designs with K < k1^2/eps_o "
            "(Section 3.1) were run as designed and judged by their results; for a design that must meet "
            f"the condition widen eps_s or narrow eps_o ({detail})")


def print_summary(counts: Counter, command: str, listed_in: str | None = None) -> None:
    """:func:`summary_line` on stderr (nothing when there were no warnings)."""
    if line := summary_line(counts, command, listed_in):
        print(line, file=sys.stderr)

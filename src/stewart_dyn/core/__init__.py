"""The core every layer may use: exceptions, option strings, numerical defaults, rollout
status codes, progress messages, atomic file writes and array checks.

Holds :mod:`~stewart_dyn.core.exceptions`, :mod:`~stewart_dyn.core.options`,
:mod:`~stewart_dyn.core.defaults`, :mod:`~stewart_dyn.core.status`,
:mod:`~stewart_dyn.core.progress`, :mod:`~stewart_dyn.core.atomic` and
:mod:`~stewart_dyn.core.arrays`.

May import: the standard library and numpy only (no other layer of the package).
"""

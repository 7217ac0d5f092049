r"""Numerical defaults in one place, in the style of python-control's ``config.defaults``.

One mapping, :data:`defaults`, keyed ``"module.param"``, holds the value each function uses
when its own keyword is ``None``; a function resolves *argument -> defaults -> factory
value* at every call (:func:`resolve`), so that a change here takes effect at the next
call:

>>> from stewart_dyn.core import defaults
>>> defaults.defaults["kinematics.fk_tolerance"]
1e-12
>>> with defaults.override("kinematics", fk_tolerance=1e-9):
...     defaults.defaults["kinematics.fk_tolerance"]
1e-09
>>> defaults.defaults["kinematics.fk_tolerance"]
1e-12

The mapping is process-wide (as python-control's is): set it before starting threads, or
pass the keyword to the call (``forward_kinematics(plat, l, tol=1e-9)``) where threads
differ. Values are checked when set; an unknown key or a bad value raises
:class:`~stewart_dyn.core.exceptions.ConfigurationError` naming a value that would pass.

Entries (units):

``kinematics.fk_tolerance``
    Leg-length residual (m) at which Newton's forward kinematics stops (1e-12).
``kinematics.fk_max_iterations``
    Newton iterations before forward kinematics gives up (25).
``kinematics.singular_condition``
    Condition number of the platform Jacobian above which a configuration is treated as
    singular (1e6); the dynamics compare the task-space mass matrix with its square.
``plant.divergence_bound``
    A plant or controller state entry beyond this magnitude (SI units of the entry)
    counts as diverged (1e9). Read when a rollout is built: a change applies to loops
    built afterwards.
``simulate.block``
    Trajectories per block of :class:`~stewart_dyn.sim.simulate.ClosedLoop` when its ``block``
    is not given (8).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator, Mapping, MutableMapping
from contextlib import contextmanager
from typing import Any, Callable

from .exceptions import ConfigurationError

__all__ = ["FACTORY", "defaults", "set_defaults", "reset_defaults", "override", "resolve"]


def _positive_float(value: Any) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value) and float(value) > 0)


def _positive_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and int(value) >= 1


def _above_one(value: Any) -> bool:
    return _positive_float(value) and float(value) > 1


#: The factory values: key -> (value, check, what a value that passes looks like).
_ENTRIES: dict[str, tuple[float | int, Callable[[Any], bool], str]] = {
    "kinematics.fk_tolerance": (1.0e-12, _positive_float, "a positive finite length in m, e.g. 1e-12"),
    "kinematics.fk_max_iterations": (25, _positive_int, "an integer >= 1, e.g. 25"),
    "kinematics.singular_condition": (1.0e6, _above_one, "a finite condition number > 1, e.g. 1e6"),
    "plant.divergence_bound": (1.0e9, _positive_float, "a positive finite magnitude, e.g. 1e9"),
    "simulate.block": (8, _positive_int, "an integer >= 1, e.g. 8"),
}
#: The factory value of every entry (what :func:`reset_defaults` restores).
FACTORY: Mapping[str, float | int] = {key: entry[0] for key, entry in _ENTRIES.items()}


def _checked(key: str, value: Any, name: str | None = None) -> Any:
    """``value`` if it is an allowed value of entry ``key``, else ConfigurationError naming
    the entry (or the argument ``name``)."""
    if key not in _ENTRIES:
        raise ConfigurationError(f"unknown default {key!r}; the defaults are {', '.join(_ENTRIES)}")
    _, check, passes = _ENTRIES[key]
    if not check(value):
        what = f"default {key!r}" if name is None else f"{name} (default {key!r})"
        raise ConfigurationError(f"{what} must be {passes}, got {value!r}")
    return value


class Defaults(MutableMapping[str, Any]):
    """The mapping ``"module.param" -> value``: only known keys, values checked when set.

    Entries cannot be deleted (:func:`reset_defaults` restores the factory values).
    """

    def __init__(self) -> None:
        self._values: dict[str, Any] = dict(FACTORY)

    def __getitem__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise ConfigurationError(f"unknown default {key!r}; the defaults are "
                                     f"{', '.join(_ENTRIES)}") from None

    def __setitem__(self, key: str, value: Any) -> None:
        self._values[key] = _checked(key, value)

    def __delitem__(self, key: str) -> None:
        raise ConfigurationError(f"default {key!r} cannot be deleted; reset_defaults() restores "
                                 "the factory values")

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Defaults({self._values!r})"


#: The defaults in force (process-wide).
defaults = Defaults()


def _keys(module: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """``{"module.param": value}``, each checked, before anything is changed."""
    return {f"{module}.{name}": _checked(f"{module}.{name}", value) for name, value in params.items()}


def set_defaults(module: str, **params: Any) -> None:
    """Set defaults of one module, e.g. ``set_defaults("kinematics", fk_tolerance=1e-10)``.

    Parameters
    ----------
    module : str
        The part of the key before the dot (``"kinematics"``, ``"plant"``, ``"simulate"``).
    **params
        ``param=value`` for each entry ``"module.param"`` to set (units: module docstring).

    Raises
    ------
    ConfigurationError
        An unknown entry or a bad value (nothing is changed then).
    """
    defaults._values.update(_keys(module, params))


def reset_defaults() -> None:
    """Restore every entry to its factory value (:data:`FACTORY`)."""
    defaults._values.update(FACTORY)


@contextmanager
def override(module: str, **params: Any) -> Iterator[Defaults]:
    """Set defaults of ``module`` inside the ``with`` block, then restore the previous values.

    Same arguments as :func:`set_defaults`; yields :data:`defaults`. The previous values
    come back also when the block raises.
    """
    new = _keys(module, params)
    saved = {key: defaults._values[key] for key in new}
    defaults._values.update(new)
    try:
        yield defaults
    finally:
        defaults._values.update(saved)


def resolve(key: str, value: Any = None, name: str | None = None) -> Any:
    """The value a function uses: ``value`` if given (checked), else ``defaults[key]``.

    Parameters
    ----------
    key : str
        ``"module.param"``.
    value : optional
        The caller's keyword argument; ``None`` means "use the default".
    name : str, optional
        The argument's name, for the error message.

    Raises
    ------
    ConfigurationError
        ``value`` is not an allowed value of the entry.
    """
    return defaults[key] if value is None else _checked(key, value, name)

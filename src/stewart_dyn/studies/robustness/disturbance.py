r"""The disturbance scenario judged over its windows.

A run of the ``"disturbance"`` scenario is paired with the same run without the disturbance
(same drawn plant, same controller, same noise stream) in one batch; the deviation
:math:`d = e_\mathrm{dist} - e_\mathrm{undist}` (m) is the disturbance's effect alone
(the tracking error the motion causes anyway cancels). Each event of the ``[disturbance]``
table gets a window from its start to the next event's start, or the motion's end:

* ``step``: the payload step (``step_mass`` kg at ``step_time`` s; it stays, so a
  controller without integral action keeps an offset and does not recover);
* ``pulse``: the leg-force pulse (``pulse_force`` N on leg ``pulse_leg`` at
  ``pulse_time`` s for ``pulse_width`` s).

Per window (:func:`~stewart_dyn.sim.metrics.window_metrics`): the peak deviation (mm), the
integral of the worst leg's :math:`|d|` (mm s), the recovery time to
:data:`~stewart_dyn.sim.metrics.RECOVERY_TOLERANCE` (s, ``inf``: not within the window), and
the fractions of samples (all legs) in which the observer (:math:`|\tilde x_1| \ge
\varepsilon_o`) and controller (:math:`|\hat s| \ge \varepsilon_s`) saturations act in the
disturbed run (``nan`` for a controller without them).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...sim.metrics import window_metrics

#: The events of the ``[disturbance]`` table: name -> its start time's field.
EVENTS = {"step": "step_time", "pulse": "pulse_time"}
#: Per event window: :func:`~stewart_dyn.sim.metrics.window_metrics` and the saturation fractions.
WINDOW_METRICS = ("peak_mm", "iae_mm_s", "recovery_s", "observer_saturated", "controller_saturated")
#: The study's metric names, ``"<event>_<metric>"``.
DISTURBANCE_METRICS = tuple(f"{event}_{m}" for event in EVENTS for m in WINDOW_METRICS)


def disturbance_windows(disturbance: dict[str, float], t_end: float) -> dict[str, tuple[float, float]]:
    """``{event: (start, stop)}`` (s from the motion's start): each event's window runs from
    its start to the next event's start (in time order) or ``t_end``."""
    starts = sorted((float(disturbance[field]), event) for event, field in EVENTS.items())
    stops = [s for s, _ in starts[1:]] + [float(t_end) + 1e-6]
    return {event: (start, stop) for (start, event), stop in zip(starts, stops)}


def _saturated(values: np.ndarray | None, layers: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per trajectory the fraction of the window's samples with ``|values| >= layer``."""
    if values is None:
        return np.full(len(layers), np.nan)
    return np.mean(np.abs(values[:, mask]) >= layers[:, None, None], axis=(1, 2))


def disturbance_metrics(res: Any, n: int, windows: dict[str, tuple[float, float]],
                        eps_o: np.ndarray, eps_s: np.ndarray) -> dict[str, np.ndarray]:
    """:data:`DISTURBANCE_METRICS` of the paired rollout ``res``: trajectories ``0..n-1``
    disturbed, ``n..2n-1`` the same without the disturbance; ``eps_o`` (m) and ``eps_s``
    (m/s), ``(n,)``, the disturbed runs' boundary layers. Arrays ``(n,)``; ``nan`` for an
    event whose window holds no sample of the reference."""
    d = res.error[:n] - res.error[n:2 * n]
    out: dict[str, np.ndarray] = {}
    for event, (start, stop) in windows.items():
        w = (res.t >= start - 1e-9) & (res.t < stop - 1e-9)
        if not w.any():                       # the event lies beyond the reference: not measured
            out |= {f"{event}_{name}": np.full(n, np.nan) for name in WINDOW_METRICS}
            continue
        for name, values in window_metrics(res.t, d, start, stop).items():
            out[f"{event}_{name}"] = values
        x1, s = res.diag.get("x1_tilde"), res.diag.get("s_hat")
        out[f"{event}_observer_saturated"] = _saturated(None if x1 is None else x1[:n], eps_o, w)
        out[f"{event}_controller_saturated"] = _saturated(None if s is None else s[:n], eps_s, w)
    return out


def event_label(event: str, disturbance: dict[str, float]) -> str:
    """The event in words, with its numbers."""
    if event == "step":
        return f"payload step +{disturbance['step_mass']:g} kg at {disturbance['step_time']:g} s"
    return (f"{disturbance['pulse_force'] / 1e3:g} kN pulse on leg {int(disturbance['pulse_leg'])} at "
            f"{disturbance['pulse_time']:g} s for {disturbance['pulse_width']:g} s")


__all__ = ["DISTURBANCE_METRICS", "EVENTS", "WINDOW_METRICS", "disturbance_metrics", "disturbance_windows",
           "event_label"]

r"""The two valves the "experiment" plant can be built with, as parameter presets.

Both drive the same 63/36 mm cylinder from the same 21 MPa supply through 4/3 metering
lands of the same rating (40 L/min at 7 MPa total drop at full opening, so the same
no-load velocity, 0.45 m/s expanding at full opening); they differ in the dynamics of
the spool, :math:`\ddot x_v = \omega_v^2 (u - x_v) - 2\zeta_v\omega_v\dot x_v` with its
slew limit, and in the lap of the lands (:func:`stewart_dyn.hydraulics.hydraulic_derivatives`):

``"proportional"`` (:func:`proportional_valve`, the default experiment rig)
    A two-stage (pilot-operated) proportional directional valve whose main spool is
    positioned by pilot flow against centring springs, without electrical main-spool
    position feedback (the architecture of, e.g., Bosch Rexroth's 4WRZ: a proportional
    pilot valve feeding the main spool's pressure chamber against a centring spring, the
    main spool moving "a distance proportional to the strength of the electrical current";
    the 4WRZE variant adds on-board electronics that close a main-spool position loop): a
    fast pilot lag (3.3 ms) in series with a slow main-stage lag (45 ms). As one
    second-order lag, :math:`\omega_v = \sqrt{p_1 p_2}` = 81.2 rad/s and
    :math:`\zeta_v = (p_1 + p_2)/(2\omega_v)` = 1.98 with the poles :math:`p_1` = 22 1/s,
    :math:`p_2` = 300 1/s. Its 0-90 % step response is about 100 ms, the order of the
    step-response times catalogues give for pilot-operated proportional valves without
    main-stage feedback (tens of ms to over 100 ms, growing with size and falling with
    pilot pressure). The datasheet value of a particular valve could not be read here
    (no network beyond package registries; the product pages found describe the
    architecture, not the step time): the 45 ms is a class magnitude chosen inside that
    range, and it is what makes the loop match Table 1 (a stated choice, not a measurement).
    Driven by the paper's digital P loop, it makes the loop second order in the band the
    paper identified: :math:`x/U = K_v / (s (1 + s/p_1)(1 + s/p_2))` with the velocity
    gain :math:`K_v` = 0.045 (m/s)/V, so that a P gain of 220 V/m (loop gain
    :math:`K_p K_v` = 10 1/s, a textbook hydraulic position-loop gain) gives
    :math:`\omega_n \approx \sqrt{K_p K_v p_1}` = 15 rad/s and
    :math:`\zeta \approx \sqrt{p_1/(4 K_p K_v)}` = 0.74 expanding, 13.5 rad/s and 0.82
    retracting (the flow gain is :math:`\sqrt{A_B/A_A}` lower retracting): Table 1's
    ranges (13-16 rad/s, 0.7-0.8), for a physical reason. With the Eq. 23 cylinder
    matched to the valve's no-load velocity (:meth:`NominalCylinder.from_servo`,
    ``basis="velocity"``, :math:`C_A` = 2000 N s/m) the conversion of Table 1 gives
    :math:`M_{TL} \approx C_A/p_1` = 91 kg and :math:`C_{TL} \approx C_A`: the paper's
    :math:`C_{TL}/M_{TL} \approx 22` 1/s is the main stage's pole.

    Lap and slew (:data:`PROPORTIONAL_OVERLAP`, :data:`PROPORTIONAL_SLEW_RATE`; stated
    assumptions, no datasheet could be read here). Proportional directional valves are
    offered with zero or small positive lap (about 0-3 % of the spool stroke) for
    closed-loop use and with 10-20 % for open-loop use (where the lap keeps the load at
    rest with the valve de-energised). The rig runs a closed position loop, and the paper
    reports sub-millimetre tracking without any dead-band compensation, which a 10 % lap
    does not allow (the project measured RMS errors of 1.4-1.9 mm with 10 %): its valve is
    taken from the closed-loop class, with the class's largest lap, **3 %** (a 0.3 V dead
    band of the 10 V command). The main stage's rate is limited by the pilot flow: **12.5
    strokes/s** (0 to full opening in no less than 80 ms, inside the 50-150 ms that
    catalogues give for full steps of pilot-operated valves without main-stage feedback).
    The two-lag spool alone reaches 17.9 1/s on a full 0-100 % step, so only steps above
    70 % of the stroke are slowed; the Fig. 6 motion's spool rates (about 1 1/s) are not.

``"servo"`` (:func:`servo_valve`, the second rig: a high-bandwidth valve)
    A two-stage flow-control servo valve with mechanical feedback: :math:`\omega_v` =
    :math:`2\pi\cdot 80` rad/s, :math:`\zeta_v` = 0.7 (the 90 deg phase point of such
    valves is 60-100 Hz). The P-controlled cylinder is then first order in the
    identification band (a flow source; the hydraulic resonance, near 540 rad/s, lies
    above the 50 Hz Nyquist frequency of the 100 Hz loop): a second-order fit of it is
    not meaningful, and identification says so. It represents a modern servo-hydraulic
    motion base, on which the controller must be designed from the valve's data. Zero
    lap (servo valves are ground critically centred) and no slew limit within its range.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable, Literal

from ..core.exceptions import ConfigurationError
from .parameters import ServoHydraulicCylinder

#: Name of a valve preset.
ValveName = Literal["proportional", "servo"]

#: Poles of the proportional valve's main stage and pilot stage (1/s).
PROPORTIONAL_MAIN_POLE = 22.0
PROPORTIONAL_PILOT_POLE = 300.0
#: Land overlap of the proportional valve (fraction of the spool stroke; module docstring).
PROPORTIONAL_OVERLAP = 0.03
#: Slew limit of the proportional valve's main stage (strokes per second; module docstring).
PROPORTIONAL_SLEW_RATE = 12.5


def proportional_valve(**changes: Any) -> ServoHydraulicCylinder:
    r"""The pilot-operated proportional valve rig (module docstring): the default
    :class:`ServoHydraulicCylinder` with the spool of two lags, 45 ms and 3.3 ms
    (:math:`\omega_v` = 81.2 rad/s, :math:`\zeta_v` = 1.98), 3 % lap and a 12.5 1/s slew
    limit; ``changes`` override fields (e.g. ``valve_overlap=0.0``)."""
    p1, p2 = PROPORTIONAL_MAIN_POLE, PROPORTIONAL_PILOT_POLE
    omega = math.sqrt(p1 * p2)
    base = replace(ServoHydraulicCylinder(), valve_natural_frequency=omega,
                   valve_damping=(p1 + p2) / (2.0 * omega), valve_overlap=PROPORTIONAL_OVERLAP,
                   valve_slew_rate=PROPORTIONAL_SLEW_RATE, source="proportional valve preset")
    return replace(base, **changes) if changes else base


def servo_valve(**changes: Any) -> ServoHydraulicCylinder:
    r"""The high-bandwidth servo valve rig (module docstring): the defaults of
    :class:`ServoHydraulicCylinder` (:math:`\omega_v = 2\pi\cdot 80` rad/s,
    :math:`\zeta_v` = 0.7); ``changes`` override fields."""
    base = replace(ServoHydraulicCylinder(), source="servo valve preset")
    return replace(base, **changes) if changes else base


#: The valve presets by name.
VALVES: dict[str, Callable[..., ServoHydraulicCylinder]] = {
    "proportional": proportional_valve, "servo": servo_valve}


def valve_preset(name: str) -> ServoHydraulicCylinder:
    """The preset ``name`` (one of :data:`VALVES`), or a ConfigurationError naming the choices.

    >>> round(valve_preset("proportional").valve_damping, 2), round(valve_preset("servo").valve_damping, 2)
    (1.98, 0.7)
    """
    if name not in VALVES:
        raise ConfigurationError(f"valve = {name!r} is not a valve preset; allowed values are "
                                 f"{sorted(VALVES)}")
    return VALVES[name]()

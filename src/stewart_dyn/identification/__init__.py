r"""Signal-compression identification of the cylinder loops (Sec. 4.1, Table 1).

Per cylinder and direction, a time-stretched pulse (:mod:`.signal`) drives the
P-controlled cylinder on a slow ramp, the periodic response is compressed into the
equivalent impulse response (:mod:`.compression`), a 2nd-order model gives
:math:`\omega_n, \zeta` (:mod:`.model`, :mod:`.fit`; its options and result :mod:`.fit_options`)
and the loop gain :math:`K = K_p K_{SV}`
gives :math:`M_{TL} = K/\omega_n^2`, :math:`C_{TL} = 2\zeta\omega_n M_{TL}` (Eq. 25).

Entry points
------------
:func:`identify`
    one experiment on any ``respond(u) -> y`` callable;
:func:`identify_recorded` / :func:`read_recorded_csv`
    recorded data (CSV format in :mod:`.recorded`);
:func:`run_platform_identification` (= :func:`identify_platform` + :func:`write_outputs`)
    6 cylinders x 2 directions from a respond factory, writing ``identification.toml``,
    Table 1-style tables and figures, with progress output;
:func:`load_identification`
    the validating loader that controller design and tuning use (:mod:`.store`);
:func:`read_recording` / :func:`identify_axis` (``stewart-dyn identify``)
    one position-controlled axis from ordinary CSV / MATLAB recordings, with friction and
    offset: inverse dynamics (:mod:`.axis_fit`) and output error (:mod:`.axis_sim`),
    ``axis.toml`` and ``identification.toml`` (:mod:`.axis_command`).

Test systems with Table 1's values live in :mod:`.testsystems`; the swept-sine
alternative used for comparison in :mod:`.swept_sine`.

May import: core, hydraulics, model, sim, viz, control (the P loop of the experiment).
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .axis_command import AxisIdentification, identify_axis
    from .axis_fit import AxisFit, fit_inverse_dynamics
    from .axis_sim import Controller, fit_output_error, validate
    from .campaign import (PlatformIdentification, RespondFactory, identify_platform,
                           run_platform_identification, write_outputs)
    from .compression import CompressedResponse, compress
    from .experiment import IdentificationResult, Respond, analyze, identify
    from .fit import FitOptions, SecondOrderFit, fit_frequency_response, fit_second_order
    from .model import PhysicalParameters, frequency_response, impulse_response, physical_parameters
    from .recorded import RecordedExperiment, identify_recorded, read_recorded_csv, write_recorded_csv
    from .recordings import AxisRecording, read_recording, recording_from_arrays
    from .signal import ExperimentDesign, time_stretched_pulse, tsp_spectrum
    from .store import IdentificationTable, load_identification

__all__ = [
    "AxisFit", "AxisIdentification", "AxisRecording", "Controller", "fit_inverse_dynamics",
    "fit_output_error", "identify_axis", "read_recording", "recording_from_arrays", "validate",
    "CompressedResponse", "ExperimentDesign", "FitOptions", "IdentificationResult",
    "IdentificationTable", "PhysicalParameters", "PlatformIdentification", "RecordedExperiment",
    "Respond", "RespondFactory", "SecondOrderFit", "analyze", "compress",
    "fit_frequency_response", "fit_second_order", "frequency_response", "identify",
    "identify_platform", "identify_recorded", "impulse_response", "load_identification",
    "physical_parameters", "read_recorded_csv", "run_platform_identification",
    "time_stretched_pulse", "tsp_spectrum", "write_outputs", "write_recorded_csv",
]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)

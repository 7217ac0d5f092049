"""Table 1 in the paper's closed-loop definition, the assumption-free ratios and the
model-mismatch rule (issue 21, item 4): stewart_dyn.identification.closed_loop, .fit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from stewart_dyn.identification import ExperimentDesign, FitOptions, identify
from stewart_dyn.identification.closed_loop import (assumption_free_ratios, dominant_closed_loop,
                                                    paper_definition)
from stewart_dyn.identification.fit import fit_frequency_response
from stewart_dyn.identification.model import frequency_response
from stewart_dyn.identification.testsystems import CylinderLoop, LoopParameters

FS = 100.0
SAMPLED = FitOptions(loop="sampled", delay=1)


def test_analog_closed_loop_fit_recovers_a_known_analog_second_order_system():
    """An analog P loop (M y'' + C y' + K y = K r, simulated exactly, with noise) read in
    the paper's definition recovers omega_n, zeta and M, C."""
    omega, zeta, k = 13.3, 0.535, 20000.0
    params = LoopParameters.from_modal(omega, zeta, k)
    respond = CylinderLoop(params, fs=FS, noise_rms=2e-6, loop="continuous", delay=0, seed=4)
    result = identify(respond, ExperimentDesign(), loop_gain=k, options=SAMPLED)
    analog = result.paper_definition()["analog_fit"]
    assert analog.omega_n == pytest.approx(omega, rel=5e-3)
    assert analog.zeta == pytest.approx(zeta, rel=1e-2)
    assert analog.m_tl == pytest.approx(params.mass, rel=1e-2)
    assert analog.c_tl == pytest.approx(params.damping, rel=1.5e-2)


def _independent_dominant(omega_n: float, zeta: float, fs: float) -> tuple[float, float]:
    """The digital P loop u_k = -y_{k-1} on omega_n^2/(s(s + 2 zeta omega_n)) as a 3-state
    map built with expm; its slowest complex eigenvalue pair as (|s|, -Re s/|s|)."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, -2 * zeta * omega_n, omega_n ** 2], [0.0, 0.0, 0.0]])
    e = expm(a / fs)
    phi, gam = e[:2, :2], e[:2, 2]
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2], m[2, 0] = phi, -gam, 1.0
    s = np.log(np.linalg.eigvals(m).astype(complex)) * fs
    s = s[s.imag > 0]
    dom = s[np.argmax(s.real)]
    return abs(dom), -dom.real / abs(dom)


@pytest.mark.parametrize("omega_n, zeta", [(14.53, 0.689), (13.12, 0.769), (20.0, 0.4)])
def test_dominant_poles_match_an_independent_state_space(omega_n, zeta):
    assert dominant_closed_loop(omega_n, zeta, FS, 1) == pytest.approx(_independent_dominant(omega_n, zeta, FS),
                                                                      rel=1e-9)


def test_dominant_poles_without_delay_tend_to_the_analog_loop():
    assert dominant_closed_loop(14.53, 0.689, 1e5, 0) == pytest.approx((14.53, 0.689), rel=1e-4)


def test_paper_definition_of_a_sampled_fit_and_the_ratios():
    """The experiment plant's leg 1 expansion fit (14.53 rad/s, 0.689, K = 220 x 90.88 N/m):
    dominant poles 14.34 rad/s, 0.574 (the review's measurement); ratios independent of K_SV."""
    from stewart_dyn.identification.fit import SecondOrderFit
    fit = SecondOrderFit(omega_n=14.5308, zeta=0.68922, gain=1.0, omega_n_std=0.0, zeta_std=0.0, gain_std=0.0,
                         log_covariance=np.zeros((3, 3)), band_hz=(0.4, 9.0), n_bins=10, rel_residual=0.03,
                         normalized_residual=4.0, mean_coherence=1.0, converged=True, flags=(),
                         options=SAMPLED)
    model = paper_definition(fit, None, 220.0 * 90.88, FS)["dominant_poles"]
    assert (model.omega_n, model.zeta) == pytest.approx((14.34, 0.5736), abs=2e-3)
    assert model.m_tl == pytest.approx(220.0 * 90.88 / model.omega_n ** 2)
    m_ratio, c_ratio = assumption_free_ratios(14.5308, 0.68922, 220.0)
    m_tl = 220.0 * 90.88 / 14.5308 ** 2
    assert (m_ratio, c_ratio) == pytest.approx((m_tl / 90.88, 2 * 0.68922 * 14.5308 * m_tl / 90.88))


def _misfit_fit(eps: float, target_normalized: float):
    """A sampled loop's response with a structured misfit of relative size ``eps`` (an
    ripple in frequency that no 2nd-order model absorbs) fitted twice: the second time with a variance that
    puts the normalized residual at ``target_normalized``."""
    f = np.linspace(0.39, 9.0, 60)
    h = frequency_response(14.5, 0.69, 1.0, f, FS, "sampled", 1)
    h = h * (1.0 + eps * np.sin(2.0 * np.pi * f / 1.3))
    first = fit_frequency_response(f, h, FS, frf_var=np.full(f.size, 1e-8), options=SAMPLED)
    var = 1e-8 * first.normalized_residual / target_normalized
    return fit_frequency_response(f, h, FS, frf_var=np.full(f.size, var), options=SAMPLED)


@pytest.mark.parametrize("eps, normalized, rel_above, flagged", [(0.05, 10.0, False, False),
                                                                 (0.2, 10.0, True, True),
                                                                 (0.2, 2.0, True, False)])
def test_model_mismatch_needs_both_residuals_above_their_limits(eps, normalized, rel_above, flagged):
    """The documented AND: a misfit above the noise (normalized > 4) that is a small part of
    the response (relative < 5 %) is not a mismatch; neither is a large misfit within the
    noise; both together are."""
    fit = _misfit_fit(eps, normalized)
    assert fit.normalized_residual == pytest.approx(normalized, rel=1e-6)
    assert (fit.rel_residual > fit.options.max_rel_residual) == rel_above
    assert ("model_mismatch" in fit.flags) == flagged


def test_table1_files_carry_both_definitions_and_the_ratios(tmp_path):
    """write_outputs: identification.toml and table1.md hold ours, the paper's definition
    (both readings), the assumption-free ratios and the printed Table 1, each labelled."""
    from stewart_dyn.identification import identify_platform, write_outputs
    from stewart_dyn.identification.testsystems import K_TABLE1, TABLE1_K_SV, TABLE1_KP, table1_factory
    k_sv = np.array([[TABLE1_K_SV["expansion"], TABLE1_K_SV["retraction"]]] * 6)
    pid = identify_platform(table1_factory(loop="sampled", delay=1), TABLE1_KP, k_sv, options=SAMPLED,
                            legs=(0,), directions=("expansion",), system="table1")
    files = write_outputs(pid, tmp_path, plots=False, progress=None)
    md = files["table_md"].read_text()
    for label in ("ours: omega_n", "paper's definition, dominant poles", "paper's definition, analog fit",
                  "the paper's Table 1 (printed)", "M_TL/K_SV", "assumed C_A = 2000 N s/m"):
        assert label in md
    assert "| 1 | expansion | " in md and "16.00, 0.700; 90.8, 2034.1" in md
    import tomllib
    entry = tomllib.loads(files["toml"].read_text())["leg1"]["expansion"]
    assert entry["m_tl_per_k_sv"] == pytest.approx(entry["m_tl"] / TABLE1_K_SV["expansion"])
    assert entry["dominant_poles_omega_n"] < entry["omega_n"]
    assert entry["analog_fit_m_tl"] == pytest.approx(K_TABLE1["expansion"] / entry["analog_fit_omega_n"] ** 2,
                                                     rel=0.01)

"""Signal-compression identification: test signal, compression, fit, Table 1 recovery, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.core.exceptions import ConfigurationError, StewartDynError
from stewart_dyn.identification import (ExperimentDesign, FitOptions, analyze, compress,
                                        frequency_response, identify, impulse_response,
                                        physical_parameters, time_stretched_pulse,
                                        tsp_spectrum)
from stewart_dyn.identification.swept_sine import identify_swept_sine
from stewart_dyn.identification.testsystems import (K_TABLE1, TABLE1, CylinderLoop,
                                                    LoopParameters, table1_parameters)

NOISE = 2e-5  # 0.02 mm RMS
RAMP = 0.015  # m/s


def errors(result, truth: LoopParameters) -> np.ndarray:
    """Relative errors of omega_n, zeta, M_TL, C_TL."""
    f, p = result.fit, result.physical
    return np.array([f.omega_n / truth.omega_n, f.zeta / truth.zeta, p.m_tl / truth.mass,
                     p.c_tl / truth.damping]) - 1.0


# --- test signal ------------------------------------------------------------------------

@pytest.mark.parametrize("n, stretch, n_band", [(256, 0.5, None), (512, 1.0, None),
                                                (256, 1.0, 25), (1024, 0.3, 100)])
def test_tsp_flat_magnitude_quadratic_phase(n, stretch, n_band):
    spec = tsp_spectrum(n, stretch, n_band)
    k_max = n // 2 if n_band is None else n_band
    assert spec[0] == 0.0 and np.all(spec[k_max + 1:] == 0.0)
    np.testing.assert_allclose(np.abs(spec[1:k_max + 1]), 1.0, atol=1e-12)
    # group delay grows linearly: the second difference of the (unwrapped) phase is constant
    step = np.angle(spec[2:k_max + 1] * np.conj(spec[1:k_max]))
    np.testing.assert_allclose(np.diff(np.unwrap(step)), np.diff(np.unwrap(step))[0], atol=1e-9)
    x = time_stretched_pulse(n, stretch, 2e-3, n_band)
    assert np.max(np.abs(x)) == pytest.approx(2e-3)
    assert abs(x.mean()) < 1e-12
    # the spectrum of the time signal is the design (scaled): nothing lost in the IFFT
    np.testing.assert_allclose(np.fft.rfft(x) / np.fft.rfft(x)[1] * spec[1], spec, atol=1e-9)


def test_full_band_tsp_sweep_lasts_stretch_fraction():
    n, s = 1024, 0.5
    x = time_stretched_pulse(n, s, 1.0)
    envelope = np.abs(x) > 0.05
    assert np.count_nonzero(envelope) == pytest.approx(s * n, rel=0.05)


def test_design_command_layout_and_validation():
    d = ExperimentDesign(n_period=256, n_periods=3, n_settle=1, offset=0.1, ramp_rate=0.02)
    u = d.command()
    assert u.size == d.n_samples == 4 * 256 and d.duration_s == pytest.approx(10.24)
    np.testing.assert_allclose(u - 0.1 - 0.02 * d.time(), np.tile(d.pulse(), 4), atol=1e-15)
    assert d.direction == "expansion" and d.for_direction("retraction", 0.01).ramp_rate == -0.01
    for bad in (dict(n_period=255), dict(stretch=0.0), dict(stretch=1.5), dict(amplitude=0),
                dict(n_periods=1), dict(n_settle=0), dict(fs=-1), dict(f_max_hz=0.1)):
        with pytest.raises(ConfigurationError):
            ExperimentDesign(**bad)


def test_excitation_too_short_for_requested_resolution_raises():
    d = ExperimentDesign(n_period=128)  # 100 Hz / 128 = 0.78 Hz
    with pytest.raises(ConfigurationError, match="too short.*n_period >= 500"):
        identify(lambda u: u, d, resolution_hz=0.2)
    d.require_resolution(0.8)


# --- compression and model --------------------------------------------------------------

@pytest.mark.parametrize("loop, delay", [("continuous", 0), ("sampled", 0), ("sampled", 1),
                                         ("continuous", 2)])
def test_compression_is_exact_on_noise_free_loops(loop, delay):
    """Periodic steady state + exact ZOH model: the compressed FRF and impulse response equal
    the model to round-off, whatever the ramp, offset, loop structure and band."""
    p = table1_parameters(3, "retraction")
    design = ExperimentDesign(n_period=256, n_periods=2, ramp_rate=-RAMP, offset=0.05,
                              f_max_hz=20.0)
    system = CylinderLoop(p, noise_rms=0.0, loop=loop, delay=delay)
    c = compress(design.command(), system(design.command()), 256, 1, 100.0)
    model = frequency_response(p.omega_n, p.zeta, 1.0, c.frequencies_hz, 100.0, loop, delay)
    ex = c.excited
    np.testing.assert_allclose(c.frf[ex], model[ex], atol=1e-9)
    h = impulse_response(p.omega_n, p.zeta, 1.0, 256, 100.0, loop, delay, ex)
    np.testing.assert_allclose(c.impulse, h, atol=1e-11)
    assert c.command_trend == pytest.approx(-RAMP, rel=1e-9)
    np.testing.assert_allclose(c.coherence[ex], 1.0, atol=1e-12)


def test_model_matches_time_simulation_and_conversion_inverts():
    p = LoopParameters.from_modal(15.0, 0.7, K_TABLE1["expansion"])
    assert (p.omega_n, p.zeta) == pytest.approx((15.0, 0.7))
    phys = physical_parameters(15.0, 0.7, K_TABLE1["expansion"])
    assert (phys.m_tl, phys.c_tl) == pytest.approx((p.mass, p.damping))
    assert (phys.m_tl, phys.c_tl) == pytest.approx((103.3, 2169.7), rel=2e-3)  # Table 1 row 2
    with pytest.raises(ConfigurationError):
        physical_parameters(15.0, 0.7, 0.0)


def test_conversion_uses_the_static_gain():
    """M y'' + C y' + k_o y = K (r - y) (k_o: gravity stiffness, holding legs) has
    omega_n^2 = (K + k_o)/M and static gain g = K/(K + k_o): M = K/(g omega_n^2) exactly,
    where the paper's K/omega_n^2 is off by the factor 1/(1 + k_o/K)."""
    m, c, k, k_o = 90.0, 2000.0, K_TABLE1["expansion"], -1070.0
    wn = np.sqrt((k + k_o) / m)
    zeta, g = c / (2 * m * wn), k / (k + k_o)
    phys = physical_parameters(wn, zeta, k, static_gain=g)
    assert (phys.m_tl, phys.c_tl, phys.static_gain) == pytest.approx((m, c, g), rel=1e-12)
    plain = physical_parameters(wn, zeta, k)
    assert plain.m_tl == pytest.approx(m / (1 + k_o / k), rel=1e-12)
    cov = np.diag([1e-4, 4e-4, 1e-4])          # (ln omega_n, ln zeta, g)
    phys = physical_parameters(wn, zeta, k, cov, static_gain=g)
    assert phys.m_tl_std == pytest.approx(m * np.sqrt(4e-4 + 1e-4 / g**2), rel=1e-12)
    assert phys.c_tl_std == pytest.approx(c * np.sqrt(1e-4 + 4e-4 + 1e-4 / g**2), rel=1e-12)
    with pytest.raises(ConfigurationError, match="static gain"):
        physical_parameters(wn, zeta, k, static_gain=0.0)


def test_table1_implies_loop_gains_with_ratio_two_thirds():
    for (leg, d), (w, _zeta, m, _damping) in TABLE1.items():
        if (leg, d) != (5, "retraction"):  # that printed row is not self-consistent
            assert m * w**2 == pytest.approx(K_TABLE1[d], rel=2e-3)
    assert K_TABLE1["retraction"] / K_TABLE1["expansion"] == pytest.approx(2 / 3, rel=1e-4)


# --- recovery of Table 1 ----------------------------------------------------------------

@pytest.mark.parametrize("parametrization", ["physical", "modal"])
@pytest.mark.parametrize("leg, direction", sorted(TABLE1))
def test_recovers_table1_rows(leg, direction, parametrization):
    """Asymmetric cylinder (both Table 1 rows active by velocity sign), 100 Hz, 0.02 mm RMS
    noise, TSP on a ramp: omega_n, zeta within 2 %, M_TL, C_TL within 3 %."""
    exp, ret = (table1_parameters(leg, d, parametrization) for d in ("expansion", "retraction"))
    truth = exp if direction == "expansion" else ret
    system = CylinderLoop(exp, ret, noise_rms=NOISE, seed=100 * leg + len(direction))
    design = ExperimentDesign().for_direction(direction, RAMP)
    result = identify(system, design, loop_gain=K_TABLE1[direction])
    err = errors(result, truth)
    assert np.all(np.abs(err[:2]) < 0.02), err
    assert np.all(np.abs(err[2:]) < 0.03), err
    assert result.ok, result.flags
    assert result.direction_fraction == 1.0
    # the reported uncertainty is honest: the error lies within 4 standard errors
    assert abs(err[0]) < 4 * result.fit.omega_n_std / result.fit.omega_n
    assert abs(err[1]) < 4 * result.fit.zeta_std / result.fit.zeta


@pytest.mark.parametrize("leg, direction", [(1, "expansion"), (4, "retraction")])
def test_impulse_method_recovers_table1(leg, direction):
    truth = table1_parameters(leg, direction)
    result = identify(CylinderLoop(truth, noise_rms=NOISE, seed=7), ExperimentDesign(),
                      loop_gain=K_TABLE1[direction], options=FitOptions(method="impulse"))
    err = errors(result, truth)
    assert np.all(np.abs(err[:2]) < 0.02) and np.all(np.abs(err[2:]) < 0.03), err
    assert result.ok, result.flags


def test_sampled_loop_model_on_digital_p_controller_with_delay():
    """The project's plants close the P loop at 100 Hz with a sensor delay: the 'sampled'
    model recovers the cylinder; the analog-loop model on the same data is biased."""
    truth = table1_parameters(2, "expansion")
    system = CylinderLoop(truth, noise_rms=NOISE, loop="sampled", delay=1, seed=3)
    data = system(ExperimentDesign().command())
    good = analyze(ExperimentDesign().command(), data, 100.0, 256, 1,
                   loop_gain=K_TABLE1["expansion"], options=FitOptions(loop="sampled", delay=1))
    err = errors(good, truth)
    assert np.all(np.abs(err) < 0.02), err
    wrong = analyze(ExperimentDesign().command(), data, 100.0, 256, 1,
                    loop_gain=K_TABLE1["expansion"], options=FitOptions())
    assert not wrong.ok or np.max(np.abs(errors(wrong, truth))) > 0.05


def test_swept_sine_alternative_runs_on_same_system():
    truth = table1_parameters(1, "expansion")
    r = identify_swept_sine(CylinderLoop(truth, noise_rms=NOISE, seed=1), 100.0, 35.84, 1e-3,
                            f0_hz=0.1, sweep="logarithmic", segment_s=10.24,
                            loop_gain=K_TABLE1["expansion"])
    assert abs(r.fit.omega_n / truth.omega_n - 1) < 0.02
    assert abs(r.fit.zeta / truth.zeta - 1) < 0.03
    assert r.experiment_s == pytest.approx(35.84)


# --- bad input and failing fits ---------------------------------------------------------

def test_response_of_wrong_length_raises():
    with pytest.raises(StewartDynError, match="shape"):
        identify(lambda u: u[:-1], ExperimentDesign())


def test_nan_in_response_raises():
    def respond(u):
        y = CylinderLoop(table1_parameters(1, "expansion"))(u)
        y[500] = np.nan
        return y
    with pytest.raises(StewartDynError, match="non-finite.*index 500"):
        identify(respond, ExperimentDesign())


def test_too_few_periods_and_non_periodic_command_raise():
    d = ExperimentDesign()
    u = d.command()
    with pytest.raises(StewartDynError, match="complete periods"):
        compress(u[:600], u[:600], 256, 1, 100.0)
    with pytest.raises(StewartDynError, match="not periodic"):
        compress(u, u, 200, 1, 100.0)
    with pytest.raises(StewartDynError, match="excites only"):
        compress(np.tile(np.sin(2 * np.pi * np.arange(256) / 64), 4), np.zeros(1024), 256, 1, 100.)


def test_noise_only_response_is_flagged():
    """A disconnected sensor (noise only) must not produce a trusted number."""
    rng = np.random.default_rng(0)
    result = identify(lambda u: rng.normal(0.0, NOISE, u.size), ExperimentDesign(),
                      loop_gain=K_TABLE1["expansion"])
    assert not result.ok
    assert {"low_coherence", "uncertain"} <= set(result.flags)


def test_third_order_system_is_flagged_as_model_mismatch():
    """A valve pole at 1.5 Hz behind the cylinder loop is not 2nd order."""
    inner = CylinderLoop(table1_parameters(1, "expansion"), noise_rms=NOISE, seed=5)
    a = np.exp(-2 * np.pi * 1.5 / 100.0)

    def respond(u):
        v = np.zeros_like(u)
        for i in range(1, u.size):
            v[i] = a * v[i - 1] + (1 - a) * u[i - 1]
        return inner(v)
    result = identify(respond, ExperimentDesign(), loop_gain=K_TABLE1["expansion"])
    assert "model_mismatch" in result.flags and not result.ok


def test_direction_reversal_is_flagged():
    """Without a ramp the asymmetric cylinder switches between its two rows."""
    exp, ret = (table1_parameters(1, d) for d in ("expansion", "retraction"))
    result = identify(CylinderLoop(exp, ret, noise_rms=NOISE), ExperimentDesign(),
                      loop_gain=K_TABLE1["expansion"], direction="expansion")
    assert "direction_violated" in result.flags and result.direction_fraction < 0.7


def test_fit_options_validation():
    for bad in (dict(method="bode"), dict(loop="digital"), dict(band_factor=1.0),
                dict(weighting="magic"), dict(f_max_hz=-1.0)):
        with pytest.raises(ConfigurationError):
            FitOptions(**bad)

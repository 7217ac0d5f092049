"""Boundary-layer transfer functions (Figs. 3-4) against their closed forms and the paper."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control.frequency import (crossover_frequencies, frequency_responses,
                                           observer_error_ss, smcspo_ss, transfer_functions)
from stewart_dyn.control.plots import plot_fig3, plot_fig4


def closed_forms(lam: float, p: np.ndarray) -> dict[str, np.ndarray]:
    """The transfer functions derived by hand in docs/smcspo_derivation.md (Eq. 18 design)."""
    d3 = (p + lam) ** 3
    so = p ** 2 + 3 * lam * p + 3 * lam ** 2
    return {
        "spo_x1_error": -p / d3, "spo_x2_error": -p * (p + 3 * lam) / d3,
        "spo_psi_hat": lam ** 3 / d3, "spo_psi_error": lam ** 3 / d3 - 1.0,
        "so_x1_error": -1.0 / so, "so_x2_error": -(p + 3 * lam) / so,
        "smc_s": 1.0 / (p + lam),
        "smcspo_s": p * (p ** 2 + 5 * lam * p + 10 * lam ** 2) / (p + lam) ** 4,
        "smcspo_s_beta0": (3 * lam * p * (p + 3 * lam) + lam ** 3) / (p + lam) ** 4
        + p / (p + lam) ** 2,
        "smcspo_s_hat": 3 * lam * p * (p + 3 * lam) / (p + lam) ** 4,
    }


@pytest.mark.parametrize("lam", [5.0, 20.0, 21.43])
def test_transfer_functions_match_closed_forms(lam):
    w = lam * np.logspace(-3, 2, 200)
    got = frequency_responses(lam, w)
    want = closed_forms(lam, 1j * w)
    assert set(want) <= set(got)
    for key, ref in want.items():
        np.testing.assert_allclose(got[key], ref, rtol=1e-7, err_msg=key)


def test_all_closed_loop_poles_at_minus_lambda():
    lam = 20.0
    A = smcspo_ss(3 * lam, 3 * lam ** 2, np.sqrt(lam / 3), lam, lam, 1.0).A
    np.testing.assert_allclose(np.poly(A), np.poly([-lam] * 5), rtol=1e-9)
    A0 = smcspo_ss(3 * lam, 3 * lam ** 2, np.sqrt(lam / 3), lam, lam, 0.0).A
    np.testing.assert_allclose(np.poly(A0), np.poly([-lam] * 5), rtol=1e-9)


@pytest.mark.parametrize("damping", [0.0, 20.0])
def test_separation_observer_errors_in_closed_loop(damping):
    """In the SMCSPO loop the observer errors obey the open observer's error dynamics."""
    lam = 20.0
    w = lam * np.logspace(-2, 1, 50)
    loop = smcspo_ss(3 * lam, 3 * lam ** 2, np.sqrt(lam / 3), lam, lam, 1.0, damping)
    obs = observer_error_ss(3 * lam, 3 * lam ** 2, np.sqrt(lam / 3), True, damping)
    for i_loop, i_obs in ((2, 0), (3, 1), (4, 2)):
        np.testing.assert_allclose(loop[i_loop, 0](1j * w), obs[i_obs, 0](1j * w), rtol=1e-8)


def test_decoupling_damping_creates_slow_observer_pole():
    """Eqs. 4-5 at x2_hat put d*x~2 into the error dynamics: with Table 2 gains and
    d = C_TL/M_TL = 20 1/s one observer pole moves to -3.79 rad/s; the compensated
    design keeps all three at -lambda_d."""
    tf = transfer_functions(20.0, damping=20.0)["spo_x1_error"]
    poles = np.sort(np.roots(tf.den[0][0]).real)
    assert poles[-1] == pytest.approx(np.roots([1, 80, 2400, 8000]).real.max(), rel=1e-6)
    assert poles[-1] == pytest.approx(-3.789, abs=1e-3)
    tfc = transfer_functions(20.0, damping=20.0, compensated=True)["spo_x1_error"]
    np.testing.assert_allclose(np.roots(tfc.den[0][0]), -20.0, rtol=1e-3)


def test_crossover_frequencies():
    lam = 20.0
    c = crossover_frequencies(lam)
    # analytic: |s(s^2+3s+3)| = |s+1|^3 -> omega^2 = 1/6 ; 2u^2 + 97u - 1 = 0 for Fig. 4
    assert c["spo_vs_so_x1"] == pytest.approx(lam / np.sqrt(6.0), rel=1e-9)
    assert c["spo_vs_so_x2"] == pytest.approx(lam / np.sqrt(6.0), rel=1e-9)
    u = (-97 + np.sqrt(97 ** 2 + 8)) / 4
    assert c["smcspo_vs_smc_s"] == pytest.approx(lam * np.sqrt(u), rel=1e-9)
    # the paper's text: SPO better up to ~0.4 lambda_d, SMCSPO better up to ~0.1 lambda_d,
    # about 10 dB worse in the mid band, equal at high frequency
    assert 0.35 < c["spo_vs_so_x2"] / lam < 0.45
    assert 0.09 < c["smcspo_vs_smc_s"] / lam < 0.11
    assert 9.0 < c["smcspo_vs_smc_max_gap_db"] < 13.0
    r = frequency_responses(lam, [1e3 * lam])
    assert abs(20 * np.log10(abs(r["smcspo_s"][0] / r["smc_s"][0]))) < 0.1


def test_crossovers_scale_with_lambda():
    a, b = crossover_frequencies(10.0), crossover_frequencies(30.0)
    for key in ("spo_vs_so_x1", "smcspo_vs_smc_s"):
        assert b[key] / 30.0 == pytest.approx(a[key] / 10.0, rel=1e-8)


def test_plots_write_figures(tmp_path):
    plot_fig3(20.0, tmp_path / "fig3.png")
    plot_fig4(20.0, tmp_path / "fig4.png")
    assert (tmp_path / "fig3.png").stat().st_size > 10_000
    assert (tmp_path / "fig4.png").stat().st_size > 10_000

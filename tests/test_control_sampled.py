"""The sampled, saturating implementation against the linear boundary-layer transfer
functions (issue 4: within 1 dB up to omega = 0.5 lambda_d at lambda_d = 20, 100 Hz),
and the sampling rule lambda_d * dt <= 0.5 from the stability of the sampled loops."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control import gains_from_lambda
from stewart_dyn.control.design import observer_ratios
from stewart_dyn.control.frequency import frequency_responses
from stewart_dyn.control.sampled_response import sampled_response, spectral_radius
from stewart_dyn.model.nominal import NominalModel

LAM = 20.0


@pytest.fixture(scope="module")
def gains():
    """The paper's design (Table 2), whose transfer functions Figs. 3-4 show."""
    return gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000),
                             mode="paper")


def _amplitude(name: str, gains, w: float) -> float:
    """A perturbation amplitude (m/s^2) that keeps the run at ~30 % of the layers."""
    tf = frequency_responses(LAM, [w])
    if name == "smc":
        return 0.3 * gains.eps_s / abs(tf["smc_s"][0])
    a = 0.3 * gains.eps_o / abs(tf[f"{'so' if name == 'so' else 'spo'}_x1_error"][0])
    return min(a, 0.3 * gains.eps_s / abs(tf["smcspo_s_hat"][0])) if name == "smcspo" else a


@pytest.mark.parametrize("wn", [0.05, 0.2, 0.5])
@pytest.mark.parametrize("name", ["so", "spo", "smc", "smcspo"])
def test_sampled_response_matches_transfer_function(gains, name, wn):
    w = wn * LAM
    res = sampled_response(gains, name, w, _amplitude(name, gains, w), n_periods=2)
    assert res.x1_tilde_peak < 1.0 and res.s_hat_peak < 1.0 and res.u_peak < 1.0
    tf = frequency_responses(LAM, [w])
    for key, measured in res.gains.items():
        err_db = 20 * np.log10(abs(measured) / abs(tf[key][0]))
        err_deg = np.degrees(np.angle(measured / tf[key][0]))
        assert abs(err_db) < 1.0, f"{name} {key} at {wn} lambda_d: {err_db:.3f} dB"
        # phase: the sampled loop lags by at most about one sample period
        assert abs(err_deg) < np.degrees(w * gains.dt) + 1.0, f"{name} {key}: {err_deg:.2f} deg"


def test_sampled_response_with_nominal_damping(gains):
    """Keeping C_TL in plant and decoupling, the measured loop follows the damped model
    (slow observer pole), not the paper's decoupled one."""
    w = 0.2 * LAM
    res = sampled_response(gains, "smcspo", w, 2.0, n_periods=2, keep_damping=True)
    damped = frequency_responses(LAM, [w], damping=20.0)
    paper = frequency_responses(LAM, [w])
    for key in ("smcspo_s", "spo_x1_error", "spo_psi_hat"):
        assert abs(20 * np.log10(abs(res.gains[key] / damped[key][0]))) < 1.0
        assert abs(20 * np.log10(abs(res.gains[key] / paper[key][0]))) > 2.0


def test_damping_compensated_design_restores_observer_poles():
    g = gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000),
                          mode="compensated")
    w = 0.2 * LAM
    res = sampled_response(g, "smcspo", w, 2.0, n_periods=2, keep_damping=True)
    paper = frequency_responses(LAM, [w])
    for key in ("spo_x1_error", "spo_psi_hat"):
        assert abs(20 * np.log10(abs(res.gains[key] / paper[key][0]))) < 0.2


def _design(lam_dt: float, dt: float = 0.01):
    """Eq. 18 gains for lambda_d = lam_dt / dt, built without the sampling check."""
    base = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000))
    lam = lam_dt / dt
    l1, l2, a3 = observer_ratios(lam)
    return base.with_changes(lambda_d=lam, k1=l1 * 0.01, k2=l2 * 0.01, alpha3=a3,
                             K=lam * 2.0, c=lam)


@pytest.mark.parametrize("name", ["so", "spo", "smc", "smcspo"])
def test_sampled_loops_stable_at_the_sampling_limit(name):
    assert spectral_radius(_design(0.5), name) < 0.9
    assert spectral_radius(_design(0.2), name) < 0.97


@pytest.mark.parametrize("name, lam_dt", [("so", 0.7), ("spo", 0.7), ("smcspo", 0.75),
                                          ("smc", 0.9)])
def test_sampled_loops_unstable_beyond_the_limit(name, lam_dt):
    assert spectral_radius(_design(lam_dt), name) > 1.0

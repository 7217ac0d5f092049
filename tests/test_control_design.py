"""Eq. 18 gain design: Table 2, pole placement, checks of bad input, TOML round trip."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from stewart_dyn.control import (MAX_LAMBDA_DT, PARAM_NAMES, PARAM_SCALARS, Gains, RobustnessWarning,
                                 gains_from_lambda, table2_ratios)
from stewart_dyn.control.design import min_observer_layer, nominal_damping, observer_ratios
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.model.nominal import NominalModel

#: Table 1 of the paper (M_TL kg, C_TL N s/m per leg, [expansion, retraction]).
TABLE1_M = [[90.8, 91.7], [103.3, 91.7], [103.3, 79.1], [103.3, 73.7], [96.8, 85.0], [103.3, 91.7]]
TABLE1_C = [[2034.1, 2024.8], [2169.7, 2024.4], [2169.7, 1771.3], [2169.7, 2024.4],
            [2099.7, 1959.1], [2169.7, 2024.8]]


@pytest.fixture
def table1() -> NominalModel:
    k_sv = np.column_stack([np.full(6, 3000.0), np.full(6, 2000.0)])
    return NominalModel(np.array(TABLE1_M), np.array(TABLE1_C), k_sv, source="Table 1")


def test_table2_values_for_lambda_20(table1):
    g = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=table1, mode="paper")
    r = table2_ratios(g)
    assert r["k1/eps_o"] == pytest.approx(60.0, rel=1e-12)
    assert r["k2/k1"] == pytest.approx(20.0, rel=1e-12)
    assert round(r["alpha3"], 2) == 2.58
    assert r["K/eps_s"] == pytest.approx(20.0, rel=1e-12)
    assert r["c"] == pytest.approx(20.0, rel=1e-12)
    assert (g.alpha1, g.alpha2) == (0.0, 0.0)
    assert g.k1 == pytest.approx(0.6) and g.k2 == pytest.approx(12.0) and g.K == pytest.approx(40.0)


@pytest.mark.parametrize("lam", [1.0, 20.0, 21.43, 50.0])
def test_eq18_places_every_pole_at_minus_lambda(lam):
    g = gains_from_lambda(lam, eps_o=1e-3, eps_s=9 * lam * 1e-3, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000),
                          mode="paper")
    l1, l2, a3 = g.k1 / g.eps_o, g.k2 / g.eps_o, g.alpha3
    # boundary-layer error system of Eqs. 8-9 in (x~1, x~2, Psi^)
    A = np.array([[-l1, 1.0, 0.0], [-l2, 0.0, 1.0], [-a3 ** 2 * l2, 0.0, 0.0]])
    np.testing.assert_allclose(np.poly(A), np.poly([-lam] * 3), rtol=1e-12)
    assert g.K / g.eps_s == pytest.approx(lam) and g.c == pytest.approx(lam)


def test_damping_compensated_observer_design(table1):
    d = nominal_damping(table1)
    assert 19.0 < d < 28.0
    l1, l2, a3 = observer_ratios(20.0, d)
    A = np.array([[-l1, 1.0, 0.0], [-l2, -d, 1.0], [-a3 ** 2 * l2, 0.0, 0.0]])
    np.testing.assert_allclose(np.poly(A), np.poly([-20.0] * 3), rtol=1e-10)
    g = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=table1, mode="compensated")
    # the linear gains L1, L2 split half and half between switching and linear terms
    assert g.k1 / g.eps_o == pytest.approx(0.5 * l1) and g.alpha1 == pytest.approx(0.5 * l1)
    assert g.k2 / g.eps_o == pytest.approx(0.5 * l2) and g.alpha2 == pytest.approx(0.5 * l2)
    assert g.alpha3 == pytest.approx(a3)
    r = table2_ratios(g)
    assert r["k1/eps_o"] == pytest.approx(l1) and r["k2/k1"] == pytest.approx(l2 / l1)
    with pytest.raises(ConfigurationError, match="damping"):
        observer_ratios(5.0, 16.0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(lambda_d=0.0), "lambda_d"), (dict(lambda_d=-3.0), "lambda_d"),
    (dict(lambda_d=math.nan), "lambda_d"), (dict(eps_o=0.0), "eps_o"), (dict(eps_o=-1e-3), "eps_o"),
    (dict(eps_s=0.0), "eps_s"), (dict(beta=-0.5), "beta"), (dict(dt=0.0), "dt"),
    (dict(nominal="table1"), "nominal"),
    (dict(lambda_d=1.34e154, dt=1e-300), r"'lambda_d' = 1.34e\+154 rad/s lies outside the allowed range \(0, 1e\+06\]"),
])
def test_bad_input_gives_clear_errors(table1, kwargs, field):
    args = dict(lambda_d=20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=table1) | kwargs
    with pytest.raises(ConfigurationError, match=field):
        gains_from_lambda(**args)


def test_sampling_rule_lambda_dt(table1):
    """lambda_d * dt <= 0.5: 50 rad/s is the fastest design at 100 Hz."""
    assert MAX_LAMBDA_DT == 0.5
    gains_from_lambda(50.0, eps_o=1e-3, eps_s=0.5, beta=1.0, nominal=table1)
    with pytest.raises(ConfigurationError, match=r"lambda_d \* dt = .* > 0.5"):
        gains_from_lambda(50.5, eps_o=1e-3, eps_s=0.5, beta=1.0, nominal=table1)
    with pytest.raises(ConfigurationError, match="dt <="):
        gains_from_lambda(20.0, eps_o=1e-3, eps_s=0.5, beta=1.0, nominal=table1, dt=0.03)
    gains_from_lambda(200.0, eps_o=1e-4, eps_s=0.5, beta=1.0, nominal=table1, dt=0.0025)


def test_robustness_condition(table1):
    """K >= k1^2/eps_o, i.e. eps_s >= 9 lambda_d eps_o for Eq. 18."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g = gains_from_lambda(20.0, eps_o=0.01, eps_s=1.8, beta=1.0, nominal=table1, mode="paper")   # exactly on the bound
    assert g.robustness_ratio == pytest.approx(1.0)
    with pytest.warns(RobustnessWarning, match=r"k1\^2/eps_o = 36"):
        gains_from_lambda(20.0, eps_o=0.01, eps_s=1.0, beta=1.0, nominal=table1, mode="paper")
    with pytest.raises(ConfigurationError, match="eps_s to >= 1.8"):
        gains_from_lambda(20.0, eps_o=0.01, eps_s=1.0, beta=1.0, nominal=table1, strict=True, mode="paper")


def test_gains_validation():
    g = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000))
    with pytest.raises(ConfigurationError, match="'k1' must be > 0"):
        g.with_changes(k1=-1.0)
    with pytest.raises(ConfigurationError, match="'tau_v' must be >= 0"):
        g.with_changes(tau_v=-0.1)
    with pytest.raises(ConfigurationError, match="'u_max' must be a finite"):
        g.with_changes(u_max=math.inf)


def test_toml_round_trip(tmp_path, table1):
    g = gains_from_lambda(21.43, eps_o=0.01, eps_s=2.0, beta=0.8, nominal=table1, tau_v=0.02)
    path = g.save(tmp_path / "tuning.toml")
    back = Gains.load(path)
    np.testing.assert_array_equal(back.param_vector(), g.param_vector())
    assert back.lambda_d == g.lambda_d and back.nominal.source == "Table 1"
    text = path.read_text().replace("beta = 0.8", "beta = 0.8\ngamma = 1")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ConfigurationError, match="unknown field.*gamma"):
        Gains.load(tmp_path / "bad.toml")
    (tmp_path / "bad2.toml").write_text("[gains]\nk1 = 1.0\n")
    with pytest.raises(ConfigurationError, match=r"missing table \[nominal\]"):
        Gains.load(tmp_path / "bad2.toml")
    with pytest.raises(ConfigurationError, match="cannot read"):
        Gains.load(tmp_path / "missing.toml")


def test_gravity_feedforward_flag_round_trips_and_defaults_off(tmp_path, table1):
    """``gravity_ff`` survives TOML; a gains file written before the flag existed loads with
    the paper's bare law (False); a number instead of a boolean is refused."""
    g = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=table1, gravity_ff=True)
    back = Gains.load(g.save(tmp_path / "ff.toml"))
    assert back.gravity_ff is True
    np.testing.assert_array_equal(back.param_vector(), g.param_vector())
    old = g.with_changes(gravity_ff=False).to_dict()
    del old["gains"]["gravity_ff"]
    assert Gains.from_dict(old).gravity_ff is False
    with pytest.raises(ConfigurationError, match="'gravity_ff' must be true or false, got 1.0"):
        g.with_changes(gravity_ff=1.0)


def test_parameter_vector_layout(table1):
    g = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=table1, u_max=7.5)
    p = g.param_vector()
    n_s = len(PARAM_SCALARS)
    assert p.shape == (len(PARAM_NAMES),) == (n_s + 36,)
    for name in ("k1", "k2", "alpha3", "eps_o", "K", "eps_s", "c", "beta", "u_max", "tau_v", "v_h"):
        assert p[PARAM_NAMES.index(name)] == getattr(g, name)
    assert p[PARAM_NAMES.index("gravity_ff")] == 0.0 and p[PARAM_NAMES.index("deadband_v")] == g.deadband_v == 0.0
    assert g.with_changes(gravity_ff=True).param_vector()[PARAM_NAMES.index("gravity_ff")] == 1.0
    for j in range(6):
        for d in range(2):
            assert p[n_s + 2 * j + d] == TABLE1_M[j][d]
            assert p[PARAM_NAMES.index(f"c_tl[{j},{d}]")] == TABLE1_C[j][d]
            assert p[n_s + 24 + 2 * j + d] == (3000.0, 2000.0)[d]


def test_min_observer_layer_formula():
    assert min_observer_layer(10.0, 20.0) == pytest.approx(2 * math.exp(-2) * 10 / 400)
    with pytest.raises(ConfigurationError):
        min_observer_layer(1.0, 0.0)


def test_boundary_layer_rule_gives_the_packaged_scenario():
    """eps_o keeps a 20 m/s^2 perturbation step linear; eps_s is the thinnest layer meeting
    K >= k1^2/eps_o; the packaged scenario holds these values (for both plants' nominals)."""
    from stewart_dyn.scenario.loader import load_scenario
    from stewart_dyn.control.design import boundary_layers, robust_sliding_layer
    design = load_scenario().design
    experiment = NominalModel.uniform(89.5, 2000.0, 90.9, 73.8)      # velocity-matched split
    simulation = NominalModel.uniform(99.7, 2021.0, 6546.0, 4409.0)  # identified (Table 1 files)
    layers = [boundary_layers(20.0, n) for n in (experiment, simulation)]
    assert design.eps_o == pytest.approx(layers[0][0], rel=0.01)
    assert max(eps_s for _, eps_s in layers) <= design.eps_s <= 1.1 * max(eps_s for _, eps_s in layers)
    for nominal in (experiment, simulation):
        with warnings.catch_warnings():
            warnings.simplefilter("error")       # the rule's layers meet the robustness condition
            g = gains_from_lambda(20.0, eps_o=design.eps_o, eps_s=design.eps_s, beta=1.0, nominal=nominal)
        assert g.robustness_ratio >= 1.0
    # the paper's design needs a layer nine times lambda_d eps_o
    assert robust_sliding_layer(20.0, 0.01, experiment, mode="paper") == pytest.approx(9 * 20 * 0.01)
    assert boundary_layers(20.0, experiment, noise_std=0.01)[0] == pytest.approx(0.03)

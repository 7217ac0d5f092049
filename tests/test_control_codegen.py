"""Generated C of the step functions: compiles standalone with gcc (-Werror) and gives
the outputs of the Python (CasADi) call."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control import N_REFERENCE, build_controller, gains_from_lambda
from stewart_dyn.control.codegen import CompiledController, find_compiler, generate_c
from stewart_dyn.control.single_cylinder import CylinderPlant, SineReference, simulate
from stewart_dyn.model.nominal import NominalModel

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler (gcc) installed")


def _gains():
    k_sv = np.column_stack([np.linspace(2800, 3200, 6), np.linspace(1800, 2200, 6)])
    nom = NominalModel(np.linspace(80, 105, 12).reshape(6, 2), np.linspace(1800, 2200, 12).reshape(6, 2), k_sv)
    return gains_from_lambda(21.43, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=nom, tau_v=0.02)


@pytest.mark.parametrize("name", ["smcspo", "smc"])
def test_generated_c_matches_python(tmp_path, name):
    c = build_controller(name, _gains())
    cc = CompiledController.build(c, tmp_path)
    assert (tmp_path / f"{name}.h").exists()
    rng = np.random.default_rng(7)
    for scale in (1e-3, 1e-2, 1.0):          # inside and outside the boundary layers
        x = rng.normal(size=c.nx) * scale
        y, r = rng.normal(size=6) * scale, rng.normal(size=N_REFERENCE) * scale * 10
        for got, want in zip(cc.step(x, y, r, c.params), c.simulate_step(x, y, r)):
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(cc.init(y, r, c.params)[0], c.initial_state(y, r), atol=0)


def test_generated_c_reproduces_a_closed_loop_run(tmp_path):
    """Replay the measurements of a Python closed-loop run through the C step."""
    plant = CylinderPlant()
    c = build_controller("smcspo", gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=plant.nominal()))
    res = simulate(c, plant, SineReference(), t_end=1.0)
    cc = CompiledController.build(c, tmp_path)
    y = plant.measure(res.l[0])
    x = cc.init(y, res.r[0], c.params)[0]
    for k in range(len(res.t)):
        x, u, _ = cc.step(x, plant.measure(res.l[k]), res.r[k], c.params)
        np.testing.assert_allclose(u, res.u[k], rtol=1e-13, atol=1e-15)


def test_generate_c_writes_plain_c(tmp_path):
    path = generate_c(build_controller("spo", _gains()), tmp_path)
    text = path.read_text()
    assert "int spo(" in text and "int spo_init(" in text and "#include <math.h>" in text
    assert "casadi.hpp" not in text and "python" not in text.lower()

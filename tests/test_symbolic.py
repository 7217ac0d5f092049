"""The CasADi formulation against the Pinocchio reference (two routes, one mechanism)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_states
from stewart_dyn.model import dynamics as dyn
from stewart_dyn.model.symbolic import build_symbolic_model

N_STATES = 1000


@pytest.fixture(scope="module", params=["closed_form", "chain"])
def sym(platform, request):
    """Both formulations of the mechanism (:mod:`stewart_dyn.model.leg_dynamics`, the chain)."""
    model = build_symbolic_model(platform, formulation=request.param)
    assert model.formulation == request.param
    return model


@pytest.fixture(scope="module")
def states(platform):
    q, qd = random_states(platform, N_STATES, seed=21)
    forces = np.random.default_rng(22).normal(400.0, 1500.0, size=(N_STATES, 6))
    return q, qd, forces


def batch(fn, *args):
    """Evaluate a CasADi function on (N, k) numpy batches; outputs (N, ...)."""
    out = fn.map(len(args[0]))(*(a.T for a in args))
    outs = out if isinstance(out, tuple) else (out,)
    res = []
    for o, k in zip(outs, range(fn.n_out())):
        o = np.asarray(o)
        rows, cols = fn.size_out(k)
        res.append(o.T if cols == 1 else o.reshape(rows, len(args[0]), cols).transpose(1, 0, 2))
    return res if len(res) > 1 else res[0]


def rel(a, b):
    return np.linalg.norm(a - b, axis=tuple(range(1, a.ndim))) / np.linalg.norm(b, axis=tuple(range(1, b.ndim)))


def test_mass_bias_gravity_forward_dynamics_agree_1e10(platform, sym, states):
    q, qd, forces = states
    terms = [dyn._task_space_bias(platform, a, b) for a, b in zip(q, qd)]
    M_ref, Cqd_ref, G_ref = (np.stack(t) for t in zip(*terms))
    qdd_ref = platform.forward_dynamics(q, qd, forces)
    assert rel(batch(sym["mass_matrix"], q), M_ref).max() < 1e-10
    assert rel(batch(sym["bias"], q, qd), Cqd_ref).max() < 1e-10
    assert rel(batch(sym["gravity"], q), G_ref).max() < 1e-10
    assert rel(batch(sym["forward_dynamics"], q, qd, forces), qdd_ref).max() < 1e-10


def test_kinematics_agree(platform, sym, states):
    q, qd, _ = states
    np.testing.assert_allclose(batch(sym["ik"], q), platform.inverse_kinematics(q), atol=1e-13)
    np.testing.assert_allclose(batch(sym["jacobian"], q), platform.jacobian(q), atol=1e-12)
    np.testing.assert_allclose(batch(sym["jdot_qd"], q, qd), platform.jacobian_dot_times_qd(q, qd),
                               atol=1e-11)


def test_coriolis_and_leg_space_agree(platform, sym, states):
    """Christoffel C of CasADi equals S^T (M Sdot + C_tree S) of Pinocchio; Eq. 22 too."""
    q, qd, _ = states
    k = slice(0, 40)
    ref = [platform.task_space_dynamics(a, b) for a, b in zip(q[k], qd[k])]
    C_ref = np.stack([r[1] for r in ref])
    assert rel(batch(sym["coriolis_matrix"], q[k], qd[k]), C_ref).max() < 1e-10
    leg = [platform.leg_space_dynamics(a, b) for a, b in zip(q[k], qd[k])]
    Mt, Ct, Gt = (np.stack(x) for x in zip(*leg))
    Mt_s, Ctld_s, Gt_s = batch(sym["leg_space"], q[k], qd[k])
    ld = np.einsum("nij,nj->ni", platform.jacobian(q[k]), qd[k])
    assert rel(Mt_s, Mt).max() < 1e-10
    assert rel(Gt_s, Gt).max() < 1e-10
    assert rel(Ctld_s, np.einsum("nij,nj->ni", Ct, ld)).max() < 1e-9
    assert rel(batch(sym["leg_space_coriolis"], q[k], qd[k]), Ct).max() < 1e-10

"""The closed-form mechanism (stewart_dyn.model.leg_dynamics) against the chain formulation and
Pinocchio, its conservation laws, its assumption checks, and the unrolled SPD solver."""

from __future__ import annotations

import dataclasses
import logging

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import random_states
from stewart_dyn.model import dynamics as dyn
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.model.leg_dynamics import closed_form_parameters, closed_form_terms
from stewart_dyn.model.symbolic import build_symbolic_model, spd_solve

N_STATES = 300
TERMS = ("mass_matrix", "bias", "gravity", "jacobian", "jdot_qd", "ik")


@pytest.fixture(scope="module")
def closed(platform):
    sym = build_symbolic_model(platform)
    assert sym.formulation == "closed_form"      # the packaged URDF meets the assumptions
    return sym


@pytest.fixture(scope="module")
def chain(platform):
    return build_symbolic_model(platform, formulation="chain")


def evaluate(sym, q, qd):
    """All six terms of a model on (N, 6) batches, as numpy arrays (N, ...)."""
    out = {}
    for name in TERMS:
        fn = sym[name]
        args = (q, qd)[:fn.n_in()]
        res = np.asarray(fn.map(len(q))(*(a.T for a in args)))
        rows, cols = fn.size_out(0)
        out[name] = res.T if cols == 1 else res.reshape(rows, len(q), cols).transpose(1, 0, 2)
    return out


def rel(a, b):
    axes = tuple(range(1, a.ndim))
    return np.linalg.norm(a - b, axis=axes) / np.linalg.norm(b, axis=axes)


def pinocchio_terms(plat, q, qd):
    terms = [dyn._task_space_bias(plat, a, b) for a, b in zip(q, qd)]
    M, h, G = (np.stack(t) for t in zip(*terms))
    return {"mass_matrix": M, "bias": h, "gravity": G, "jacobian": plat.jacobian(q),
            "jdot_qd": plat.jacobian_dot_times_qd(q, qd), "ik": plat.inverse_kinematics(q)}


def test_closed_form_matches_chain_and_pinocchio(platform, closed, chain):
    q, qd = random_states(platform, N_STATES, seed=41)
    ours, theirs, ref = evaluate(closed, q, qd), evaluate(chain, q, qd), pinocchio_terms(platform, q, qd)
    for name in TERMS:
        worst_chain, worst_pin = rel(ours[name], theirs[name]).max(), rel(ours[name], ref[name]).max()
        print(f"{name}: max relative deviation {worst_chain:.1e} from the chain, {worst_pin:.1e} from Pinocchio")
        assert worst_chain < 1e-10, name
        assert worst_pin < 1e-10, name


def test_closed_form_far_from_home(platform, closed, chain):
    """Twice the random workspace, fast rates: the formulas hold everywhere, not only near home."""
    q, qd = random_states(platform, 50, seed=43)
    q = platform.home_pose + 2.0 * (q - platform.home_pose)
    qd = 5.0 * qd
    ours, theirs = evaluate(closed, q, qd), evaluate(chain, q, qd)
    for name in TERMS:
        assert rel(ours[name], theirs[name]).max() < 1e-10, name


def test_mass_matrix_spd_and_passivity(platform, closed):
    """M = M^T > 0, and Mdot - 2C is skew-symmetric (C the Christoffel matrix of M), C qd = h."""
    q, qd = random_states(platform, 20, seed=45)
    qs, qds = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    Mdot = ca.Function("Mdot", [qs, qds], [ca.jtimes(closed["mass_matrix"](qs), qs, qds)])
    for a, b in zip(q, qd):
        M = np.array(closed["mass_matrix"](a))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        C = np.array(closed["coriolis_matrix"](a, b))
        N = np.array(Mdot(a, b)) - 2 * C
        np.testing.assert_allclose(N + N.T, 0, atol=1e-11 * np.abs(C).max())
        np.testing.assert_allclose(C @ b, np.array(closed["bias"](a, b)).ravel(), rtol=1e-11, atol=1e-11)


def test_energy_conserved_in_unforced_motion(platform):
    """No gravity, no leg forces: RK4 of the closed form over 0.5 s keeps Pinocchio's kinetic
    energy to 1e-9, and 1/2 qd^T M qd equals it at every step."""
    plat = dataclasses.replace(platform, model=pin.Model(platform.model))
    plat.model.gravity.linear[:] = 0.0
    sym = build_symbolic_model(plat, formulation="closed_form")
    fwd, mass = sym["forward_dynamics"], sym["mass_matrix"]

    def f(x):
        return np.concatenate([x[6:], np.array(fwd(x[:6], x[6:], np.zeros(6))).ravel()])

    x = np.concatenate([plat.home_pose + [0.02, -0.01, 0.01, 0.03, -0.02, 0.04],
                        [0.05, -0.03, 0.04, 0.2, -0.15, 0.25]])
    e0, dt, drift = dyn.mechanical_energy(plat, x[:6], x[6:])[0], 1e-3, 0.0
    for _ in range(500):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + dt * k3))
        kin = dyn.mechanical_energy(plat, x[:6], x[6:])[0]
        assert abs(0.5 * x[6:] @ np.array(mass(x[:6])) @ x[6:] - kin) < 1e-12 * kin
        drift = max(drift, abs(kin - e0))
    assert np.abs(x[:6] - plat.home_pose).max() > 0.02          # it moved
    assert drift / e0 < 1e-9


def test_axial_mass_folded_into_mass_matrix(platform):
    par = closed_form_parameters(platform)
    q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    plain, folded = closed_form_terms(par, q, qd), closed_form_terms(par, q, qd, axial_mass=2.5)
    f = ca.Function("f", [q], [plain["M"] + 2.5 * plain["J"].T @ plain["J"], folded["M"]])
    for a in random_states(platform, 10, seed=53)[0]:
        ref, ours = (np.array(x) for x in f(a))
        assert np.abs(ours - ref).max() < 1e-12 * np.abs(ref).max()


def _modified(platform, joint: int, *, lever=None, inertia=None):
    plat = dataclasses.replace(platform, model=pin.Model(platform.model))
    old = plat.model.inertias[joint]
    plat.model.inertias[joint] = pin.Inertia(old.mass, old.lever + (0 if lever is None else np.asarray(lever)),
                                             old.inertia + (0 if inertia is None else np.asarray(inertia)))
    return plat


@pytest.mark.parametrize("part, change, message", [
    ("rod", {"lever": [0.01, 0, 0]}, "off the leg axis"),
    ("cylinder", {"inertia": np.diag([0.01, 0, 0])}, "diag\\(I_t, I_t, I_a\\)"),
    ("cylinder", {"inertia": 1e-3 * (np.ones((3, 3)) - np.eye(3))}, "diag\\(I_t, I_t, I_a\\)"),
    ("cross", {"lever": [0, 0, 0.02]}, "off its axis"),
    ("platform_x", {"inertia": np.eye(3)}, "pose chain"),
])
def test_assumptions_checked(platform, caplog, part, change, message):
    joints = {"cross": int(platform.leg_joint_ids[2, 0]), "cylinder": int(platform.leg_joint_ids[2, 1]),
              "rod": int(platform.leg_joint_ids[2, 2]), "platform_x": platform.model.getJointId("platform_x")}
    plat = _modified(platform, joints[part], **change)
    with pytest.raises(ConfigurationError, match=message):
        closed_form_parameters(plat)
    with pytest.raises(ConfigurationError, match=message):
        build_symbolic_model(plat, formulation="closed_form")
    with caplog.at_level(logging.INFO, logger="stewart_dyn.model.symbolic"):
        sym = build_symbolic_model(plat)                     # "auto": the chain, with the reason logged
    assert sym.formulation == "chain"
    assert "using the chain formulation" in caplog.text
    q, qd = random_states(platform, 5, seed=47)
    ours, ref = evaluate(sym, q, qd), pinocchio_terms(plat, q, qd)
    for name in ("mass_matrix", "bias", "gravity"):
        assert rel(ours[name], ref[name]).max() < 1e-10, name


def test_assumption_tolerance_accepts_rounding(platform):
    plat = _modified(platform, int(platform.leg_joint_ids[0, 2]), lever=[1e-15, 0, 0])
    assert build_symbolic_model(plat).formulation == "closed_form"


def test_unknown_formulation(platform):
    with pytest.raises(ConfigurationError, match="formulation"):
        build_symbolic_model(platform, formulation="lagrange")


def _random_spd(rng, n, cond):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = Q @ np.diag(np.logspace(0, np.log10(cond), n)[rng.permutation(n)]) @ Q.T
    return 0.5 * (A + A.T)


def test_spd_solve_agrees_and_is_cheaper(platform, closed):
    A, b, B = ca.SX.sym("A", 6, 6), ca.SX.sym("b", 6), ca.SX.sym("B", 6, 3)
    sym_A = ca.tril(A) + ca.tril(A, False).T
    ours = ca.Function("spd", [A, b], [ca.cse(spd_solve(sym_A, b))])
    theirs = ca.Function("lu", [A, b], [ca.cse(ca.solve(sym_A, b))])
    print(f"instructions: spd_solve {ours.n_instructions()}, ca.solve {theirs.n_instructions()}")
    assert ours.n_instructions() < 0.5 * theirs.n_instructions()
    multi = ca.Function("spd_m", [A, B], [spd_solve(sym_A, B)])
    rng = np.random.default_rng(49)
    worst = 0.0
    for _ in range(300):
        M, v = _random_spd(rng, 6, 1e3), rng.normal(size=6)
        x, ref = np.array(ours(M, v)).ravel(), np.linalg.solve(M, v)
        worst = max(worst, np.linalg.norm(x - ref) / np.linalg.norm(ref))
        V = rng.normal(size=(6, 3))
        np.testing.assert_allclose(np.array(multi(M, V)), np.linalg.solve(M, V), rtol=1e-11, atol=1e-12)
    q, qd = random_states(platform, 20, seed=51)
    for a, c in zip(q, qd):                      # the mass matrix itself (kg and kg m^2 blocks)
        M, v = np.array(closed["mass_matrix"](a)), np.array(closed["bias"](a, c)).ravel()
        ref = np.linalg.solve(M, v)
        worst = max(worst, np.linalg.norm(np.array(ours(M, v)).ravel() - ref) / np.linalg.norm(ref))
    print(f"spd_solve: max relative deviation from numpy {worst:.1e}")
    assert worst < 1e-12

"""Issue 23 item 4: the platform's payload from poses and leg forces (Pinocchio's regressor
through the closed chain), against independent references: the drawn plant's point-mass
terms (CasADi, Euler rotation), Pinocchio's body regressor through the Euler-rate map, the
inverse dynamics with and without the URDF's payload, and the analytic change of M_TL."""

from __future__ import annotations

import csv
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from stewart_dyn import Platform
from stewart_dyn.cli import main
from stewart_dyn.core.exceptions import IdentificationError, InputError
from stewart_dyn.hydraulics import NominalCylinder, friction_force
from stewart_dyn.hydraulics.valves import valve_preset
from stewart_dyn.identification.payload import (PARAMETERS, identify_payload, payload_inertia, payload_model,
                                                payload_regressor, platform_without_payload, regressor_condition,
                                                with_payload)
from stewart_dyn.identification.payload_excitation import (SumOfSines, design_excitation, excitation_margin,
                                                           recording_derivatives)
from stewart_dyn.identification.payload_validation import (PayloadErrors, drawn_payload, identify_from_recording,
                                                           payload_spread, rigid_body_recording, rollout_recording,
                                                           simulate_experiment)
from stewart_dyn.sim.drawn_parameters import payload_function, payload_reference
from stewart_dyn.studies.robustness import PlantSpread
from stewart_dyn.model.rotations import euler_rate_matrix, euler_rate_matrix_dot, rotation_matrix
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model

#: Pressure-transducer noise (Pa) of the validation: 0.1 bar, 0.05 % of a 200 bar range.
PRESSURE_NOISE = 1.0e4


@pytest.fixture(scope="module")
def plat():
    return Platform.from_urdf()


@pytest.fixture(scope="module")
def design(plat):
    return design_excitation(plat, candidates=8, seed=1)


def _states(plat, n, seed):
    rng = np.random.default_rng(seed)
    return (plat.home_pose + rng.normal(0.0, 0.05, (n, 6)), rng.normal(0.0, 0.3, (n, 6)),
            rng.normal(0.0, 2.0, (n, 6)))


def test_regressor_gives_the_drawn_plants_point_mass_terms(plat):
    """Y pi of a point mass = dM qdd + dh + dG of robustness.physics.payload_function (the
    CasADi derivative of p + R(q) c, an independent formulation)."""
    q, qd, qdd = _states(plat, 6, 1)
    m, c = 23.0, np.array([0.07, -0.05, 0.42])
    Y = payload_regressor(plat, q, qd, qdd)
    terms = payload_function(np.array(plat.model.gravity.linear))
    for n in range(len(q)):
        dM, dh, dG = (np.array(a) for a in terms(q[n], qd[n], m, c))
        expected = dM @ qdd[n] + dh.ravel() + dG.ravel()
        np.testing.assert_allclose(Y[n] @ pin.Inertia(m, c, np.zeros((3, 3))).toDynamicParameters(), expected,
                                   rtol=1e-10, atol=1e-9)


def test_regressor_is_the_body_regressor_through_the_euler_rate_map(plat):
    r"""Second formulation: the body's twist from the Euler rates (rotations.E), Pinocchio's
    ``bodyRegressor`` of that twist and its acceleration (gravity as an upward acceleration),
    mapped back by the twist's Jacobian: tau = [R w_lin; E^T R w_ang]."""
    q, qd, qdd = _states(plat, 5, 2)
    Y = payload_regressor(plat, q, qd, qdd)
    g = np.array(plat.model.gravity.linear)
    for n in range(len(q)):
        R, E, Ed = rotation_matrix(q[n]), euler_rate_matrix(q[n]), euler_rate_matrix_dot(q[n], qd[n])
        w = R.T @ E @ qd[n, 3:]
        v_lin = R.T @ qd[n, :3]
        a_ang = R.T @ (E @ qdd[n, 3:] + Ed @ qd[n, 3:])
        a_lin = R.T @ (qdd[n, :3] - g) - np.cross(w, v_lin)
        Yb = pin.bodyRegressor(pin.Motion(v_lin, w), pin.Motion(a_lin, a_ang))
        tau = np.vstack([R @ Yb[:3], E.T @ R @ Yb[3:]])
        np.testing.assert_allclose(Y[n], tau, rtol=1e-10, atol=1e-9)


def test_the_urdf_payload_is_the_difference_of_the_inverse_dynamics(plat):
    """J^T (f_full - f_bare) = Y pi_0 for the URDF's payload (Pinocchio's closed-chain
    inverse dynamics of dynamics.py, with and without the payload)."""
    q, qd, qdd = _states(plat, 4, 3)
    bare = platform_without_payload(plat)
    df = plat.inverse_dynamics(q, qd, qdd) - bare.inverse_dynamics(q, qd, qdd)
    lhs = np.einsum("nji,nj->ni", plat.jacobian(q), df)
    pi0 = payload_inertia(plat).toDynamicParameters()
    np.testing.assert_allclose(np.einsum("nik,k->ni", payload_regressor(plat, q, qd, qdd), pi0), lhs,
                               rtol=1e-9, atol=1e-8)
    assert pi0[0] == 80.0 and bare.model.inertias[bare.platform_joint_id].mass == pytest.approx(45.0)


def test_exact_samples_recover_a_drawn_payload_exactly(plat, design):
    """Analytic q, qd, qdd and noise-free forces of the drawn rigid-body plant: pi to 1e-8."""
    sym = build_symbolic_model(plat)
    plants = PlantSpread.from_toml().draw(1, 5, hydraulics=valve_preset("proportional"), platform=plat)
    t = np.arange(0.0, design.trajectory.period, 0.02)
    rec = rigid_body_recording(plat, sym, plants.parameters[0], design.trajectory, t)
    est = identify_payload(plat, *design.trajectory.sample(t), rec["leg_forces"])
    truth = drawn_payload(plat, plants.parameters[0])
    np.testing.assert_allclose(est.parameters, truth, rtol=1e-8, atol=1e-8)
    assert est.rank == 10 and est.relative_residual < 1e-10


def test_noisy_recordings_of_drawn_payloads_are_recovered_within_tolerance(plat, design):
    """Monte-Carlo payloads (robustness.toml: mass x 0.7..1.3, +-0.1 m): 30 s at 100 Hz, pose
    noise 20 um / 20 urad, force noise of 0.1 bar on both chambers; filtered and
    differentiated as a recording. Tolerances: mass 1 %, centre of mass 15 mm, inertia about
    the centre of mass 30 % (Frobenius), every parameter within 4 standard deviations (over 20
    plants: at most 0.42 %, 10.0 mm, 17 %, 2.7 sigma)."""
    sym = build_symbolic_model(plat)
    hyd = valve_preset("proportional")
    plants = PlantSpread.from_toml().draw(3, 23, hydraulics=hyd, platform=plat)
    t = np.arange(0.0, 30.0, 0.01)
    sigma_f = PRESSURE_NOISE * np.hypot(hyd.piston_area, hyd.annulus_area)
    for k in range(plants.n):
        rec = rigid_body_recording(plat, sym, plants.parameters[k], design.trajectory, t, pose_noise=2e-5,
                                   force_noise=sigma_f, seed=k)
        est = identify_from_recording(plat, rec, cutoff=design.trajectory.cutoff)
        truth = drawn_payload(plat, plants.parameters[k])
        err = PayloadErrors.of(est, truth)
        assert err.mass < 0.01 and err.com < 0.015 and err.inertia < 0.3, (k, err)
        assert np.all(np.abs(est.parameters - truth) < 4 * est.std), (k, (est.parameters - truth) / est.std)


def test_a_heave_alone_excites_three_parameters_and_is_refused(plat):
    """Pure heave: only m (vertical force) and m c_x, m c_y (tilting moments of the weight
    and inertial force) reach the legs: rank 3, and the error names the rest."""
    t = np.arange(0.0, 5.0, 0.01)
    k = np.array([1, 2])
    sine = np.zeros((6, 2))
    sine[2] = [0.03, 0.01]
    traj = SumOfSines(0.4, k, sine, np.zeros((6, 2)), np.array(plat.home_pose))
    q, qd, qdd = traj.sample(t)
    Y = payload_regressor(plat, q, qd, qdd)
    assert regressor_condition(Y)[2] == 3
    with pytest.raises(IdentificationError, match=r"rank 3 of 10.*I_xx") as info:
        identify_payload(plat, q, qd, qdd, plat.inverse_dynamics(q, qd, qdd))
    assert "mass" not in str(info.value).split("excite")[1]


def test_the_design_keeps_its_limits_and_reports_its_condition(plat, design):
    """The chosen trajectory stays within the stroke fraction, leg speed and angle limits on
    a 4x finer grid (1 % for the grid), has the smallest raw condition number of its
    candidates, and that number is the regressor's over one period."""
    tr = design.trajectory
    fine = np.arange(800) / (800 * tr.frequency)
    assert excitation_margin(plat, tr, fine, stroke_fraction=0.7, leg_speed=0.25) <= 1.01
    assert design.condition_raw == pytest.approx(design.candidates[:, 1].min())
    coarse = np.arange(200) / (200 * tr.frequency)
    cond, raw, rank = regressor_condition(payload_regressor(platform_without_payload(plat), *tr.sample(coarse)))
    assert (cond, raw, rank) == (pytest.approx(design.condition), pytest.approx(design.condition_raw), 10)
    assert raw < 30.0


def test_recording_derivatives_of_a_sine_and_bad_recordings(plat):
    """Central differences of the filtered pose match the analytic rates of a sum of sines
    (the filter's gain error below 0.1 % under its cut-off); bad recordings are refused."""
    traj = SumOfSines(0.4, np.array([1, 3]), np.full((6, 2), 0.01), np.zeros((6, 2)), np.array(plat.home_pose))
    t = np.arange(0.0, 10.0, 0.005)
    q, qd, qdd = traj.sample(t)
    d = recording_derivatives(t, q, np.zeros_like(q), cutoff=traj.cutoff)
    keep = np.isin(t, d["t"])
    np.testing.assert_allclose(d["qd"], qd[keep], atol=2e-3 * np.abs(qd).max())
    np.testing.assert_allclose(d["qdd"], qdd[keep], atol=3e-3 * np.abs(qdd).max())
    with pytest.raises(InputError, match="uniformly spaced"):
        recording_derivatives(np.r_[t[:-1], t[-1] + 0.001], q, q, cutoff=3.0)
    with pytest.raises(InputError, match="Nyquist"):
        recording_derivatives(t, q, q, cutoff=150.0)
    with pytest.raises(InputError, match="non-finite"):
        recording_derivatives(t, np.where(t[:, None] > 5, np.nan, q), q, cutoff=3.0)


def test_the_identified_payload_updates_the_split_as_the_mass_change_predicts(plat):
    """with_payload + payload_model: an added point mass dm at c changes M_TL of Eq. 25 by
    diag(J^-T dM J^-1) at home, dM = dm J_r^T J_r (payload_function); payload_reference
    reads the new payload; the URDF's own payload gives the URDF's model back."""
    cylinder = NominalCylinder()
    sym0 = build_symbolic_model(plat)
    m_tl0 = linear_split(plat, sym0, cylinder).nominal.m_tl[:, 0]
    dm, c = 25.0, np.array([0.05, -0.08, 0.45])
    pi = payload_inertia(plat).toDynamicParameters() + pin.Inertia(dm, c, np.zeros((3, 3))).toDynamicParameters()
    new, _, split = payload_model(plat, pi, cylinder)
    q0 = plat.home_pose
    dM = np.array(payload_function(np.array(plat.model.gravity.linear))(q0, np.zeros(6), dm, c)[0])
    Jinv = np.linalg.inv(plat.jacobian(q0))
    np.testing.assert_allclose(split.nominal.m_tl[:, 0] - m_tl0, np.diag(Jinv.T @ dM @ Jinv), rtol=1e-9)
    mass, com = payload_reference(new)
    assert mass == pytest.approx(105.0) and com == pytest.approx((80.0 * np.array([0, 0, 0.35]) + dm * c) / 105.0)
    same = with_payload(plat, payload_inertia(plat).toDynamicParameters())
    np.testing.assert_allclose(same.model.inertias[plat.platform_joint_id].toDynamicParameters(),
                               plat.model.inertias[plat.platform_joint_id].toDynamicParameters(), atol=1e-12)
    with pytest.raises(InputError, match="eigenvalue"):
        with_payload(plat, np.r_[80.0, 0, 0, 28.0, -50.0, 0, 7.5, 0, 0, 6.7])
    with pytest.raises(InputError, match="10 finite numbers"):
        with_payload(plat, np.zeros(9))
    assert [n for n, _ in PARAMETERS][:4] == ["mass", "mc_x", "mc_y", "mc_z"]


def test_identify_payload_cli_from_pressures_in_a_csv(plat, design, tmp_path):
    """End to end: chamber pressures (p_B fixed, p_A holding the drawn plant's rod force plus
    the nominal seal friction at the true leg rate) in the documented CSV; the command
    subtracts the friction, identifies the payload and writes payload.toml with the split."""
    hyd = valve_preset("proportional")
    sym = build_symbolic_model(plat)
    row = PlantSpread.from_toml().draw(1, 9, hydraulics=hyd, platform=plat).parameters[0]
    t = np.arange(0.0, 2 * design.trajectory.period, 0.005)
    rec = rigid_body_recording(plat, sym, row, design.trajectory, t)
    q, qd, _ = design.trajectory.sample(t)
    ld = np.einsum("nij,nj->ni", plat.jacobian(q), qd)
    p_b = np.full((len(t), 6), 5.0e6)
    p_a = (rec["leg_forces"] + np.asarray(friction_force(hyd, ld)) + p_b * hyd.annulus_area) / hyd.piston_area
    path = tmp_path / "rec.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "x", "y", "z", "alpha", "beta", "gamma"] + [f"p_a{j}" for j in range(1, 7)]
                   + [f"p_b{j}" for j in range(1, 7)])
        w.writerows(np.column_stack([t, q, p_a, p_b]).tolist())
    assert main(["identify-payload", str(path), "--cutoff", str(design.trajectory.cutoff),
                 "--out", str(tmp_path / "out")]) == 0
    out = tomllib.loads((tmp_path / "out" / "payload.toml").read_text())
    truth = drawn_payload(plat, row)
    assert out["payload"]["mass_kg"] == pytest.approx(truth[0], rel=2e-3)
    assert out["payload"]["mass_kg_std"] > 0 and out["fit"]["rank"] == 22      # 10 + 12 friction levels
    assert np.allclose(out["payload"]["com_m"], truth[1:4] / truth[0], atol=2e-3)
    assert len(out["split"]["m_tl_after_kg"]) == 6
    multipliers = [out["fit"][f"{kind}_friction_multiplier_leg{j}"] for kind in ("coulomb", "viscous")
                   for j in range(1, 7)]
    np.testing.assert_allclose(multipliers, 1.0, atol=0.02)      # the friction it was built with
    assert main(["identify-payload", str(tmp_path / "missing.npz"), "--cutoff", "3"]) == 2


@pytest.mark.slow
def test_experiment_plant_recordings_of_drawn_payloads(plat, design):
    """The experiment plant (valve-driven hydraulics, seal friction, 20 um sensors) runs the
    exciting trajectory in closed loop, recorded at 500 Hz with 0.1 bar pressure noise.
    Payloads drawn alone, the nominal friction subtracted: mass 1 %, centre of mass 25 mm.
    The full Monte-Carlo draw (friction +-30 % per leg, leakage, valves, supply), friction
    multipliers identified with the payload: mass 1 %, centre of mass 70 mm. The inertia is
    not asserted (the seal friction, 300-450 N per leg at each reversal, leaves it 30-75 %
    off: the README's measurement)."""
    hyd = valve_preset("proportional")
    for spread, friction, com_tol in ((payload_spread(PlantSpread.from_toml()), "nominal", 0.025),
                                      (PlantSpread.from_toml(), "identified", 0.07)):
        plants = spread.draw(2, 11, hydraulics=hyd, platform=plat)
        res = simulate_experiment(plat, design.trajectory, spread, plants.parameters, duration=20.0, seed=3)
        assert res.status_text() == ["ok", "ok"]
        for k in range(2):
            rec = rollout_recording(plat, res, k, hyd, pressure_noise=PRESSURE_NOISE, seed=k)
            rec = {key: v[len(v) // 8:] for key, v in rec.items()}      # the start transient
            est = identify_from_recording(plat, rec, cutoff=design.trajectory.cutoff, hydraulics=hyd,
                                          friction=friction)
            err = PayloadErrors.of(est, drawn_payload(plat, plants.parameters[k]))
            assert err.mass < 0.01 and err.com < com_tol, (friction, k, err)

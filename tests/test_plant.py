"""The compiled closed-loop plant: against a numpy/Pinocchio reference, statuses, sensors."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.model.dynamics import _task_space_bias
from stewart_dyn.core.exceptions import InputError
from stewart_dyn.sim.integrators import PLANT_METHOD, TABLEAUX
from stewart_dyn.sim.loop_delay import LoopDelay
from stewart_dyn.hydraulics import NominalCylinder, ServoHydraulicCylinder
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.sensors import SensorModel
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.trajectory import LegReference, hold, pose_sine


#: Eq. 26's spool constant (N/V) of the default simulation plant (90.9).
K_SV = NominalCylinder().k_sv
#: The P-D loop of these tests in leg-space units, 131 kN/m and 3.27 kN s/m (20 V/m and
#: 0.5 V s/m at the former stall-based 6546 N/V), as gains in V/m and V s/m.
KP, KD = 1.3091e5 / K_SV, 3.2729e3 / K_SV


@pytest.fixture(scope="module")
def hold_command(platform):
    """Valve command (V) whose Eq. 26 force holds the home pose."""
    return platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / K_SV


@pytest.fixture(scope="module")
def sim_loop(platform, hold_command):
    return ClosedLoop(platform, PlantConfig.simulation(), leg_pd_controller(KP, KD, feedforward=hold_command),
                      chunk=25, block=4)


def sine_reference(platform, seconds=1.0, n=1):
    t = np.arange(0.0, seconds, 0.01)
    amp = np.array([0.02, -0.01, 0.02, 0.04, 0.03, -0.03]) * np.linspace(1, 0.5, n)[:, None]
    return pose_sine(platform, t, amp, np.full((n, 6), 0.5))


def numpy_closed_loop(platform, controller, ref, n_samples, config):
    """Reference implementation: Pinocchio dynamics + Eq. 26 cylinders, Runge-Kutta in numpy at
    the plant's step (``config.plant_dt``, ``config.substeps`` per controller sample) and
    Runge-Kutta tableau (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`)."""
    h = config.plant_dt
    A, b = TABLEAUX[PLANT_METHOD[config.kind]]
    cyl = NominalCylinder()

    def f(x, u):
        q, qd = x[:6], x[6:12]
        M, Cqd, G = _task_space_bias(platform, q, qd)
        J = platform.jacobian(q)
        ld = J @ qd
        force = cyl.k_sv * np.clip(u, -10, 10) - cyl.c_a * ld          # Eq. 26: no direction
        jd = platform.jacobian_dot_times_qd(q, qd)
        qdd = np.linalg.solve(M + cyl.m_a * J.T @ J, J.T @ (force - cyl.m_a * jd) - Cqd - G)
        return np.concatenate([qd, qdd])

    q0 = platform.forward_kinematics(ref.position[0, 0])
    qd0 = np.linalg.solve(platform.jacobian(q0), ref.velocity[0, 0])
    x = np.concatenate([q0, qd0])
    r = ref.stacked()[0]
    xc = controller.initial_state(ref.position[0, 0], r[0])
    poses = []
    for k in range(n_samples):
        poses.append(x[:6].copy())
        xc, u, _ = controller.simulate_step(xc, platform.inverse_kinematics(x[:6]), r[k])
        for _ in range(config.substeps):      # the plant's Runge-Kutta method, in numpy
            k = []
            for row in A:
                k.append(f(x + h * sum(a * kj for a, kj in zip(row, k)), u))
            x = x + h * sum(w * kj for w, kj in zip(b, k))
    return np.array(poses)


def test_compiled_rollout_matches_numpy_pinocchio_reference(platform, sim_loop):
    ref = sine_reference(platform, seconds=0.5)
    res = sim_loop.run(ref)
    expected = numpy_closed_loop(platform, sim_loop.controller, ref, 50, sim_loop.config)
    np.testing.assert_allclose(res.x[0, :, :6], expected, atol=1e-9)
    np.testing.assert_allclose(res.l[0], platform.inverse_kinematics(expected), atol=1e-9)


def test_one_leg_of_the_default_plant_is_eq26(platform, hold_command):
    """Eq. 26 per leg, M_eq x'' + B_eq x' = K_sv u: a uniform command step du on the held
    platform moves it in heave (the symmetric mode, every leg alike), and the compiled
    plant's leg follows the analytic step response of that second-order model with
    B_eq = C_A, M_eq = 6 / (1^T M_T^-1 1) (M_T = M_P + M_A at home, Eq. 24) and the gravity
    stiffness k_g = dG/dl of the heave mode (finite differences of Pinocchio's gravity,
    -146 N/m): with the roots r1, r2 of M_eq s^2 + B_eq s + k_g,
    x(t) = (K_sv du / k_g)(1 + (r2 e^{r1 t} - r1 e^{r2 t}) / (r1 - r2))."""
    cyl, du = NominalCylinder(), 0.01
    step = leg_pd_controller(0.0, 0.0, feedforward=hold_command + du)
    loop = ClosedLoop(platform, PlantConfig.simulation(), step, chunk=25, block=1)
    t = np.arange(0.0, 0.5, 0.01)
    res = loop.run(hold(platform, t))
    zero, l0, e = np.zeros(6), platform.mid_stroke_lengths, 1e-5
    M_T = platform.leg_space_dynamics(platform.home_pose, zero)[0] + cyl.m_a * np.eye(6)
    m_eq = 6.0 / np.sum(np.linalg.inv(M_T))
    g = [platform.leg_space_dynamics(platform.forward_kinematics(l0 + d), zero)[2][0] for d in (e, -e)]
    k_g = (g[0] - g[1]) / (2 * e)
    r1, r2 = np.roots([m_eq, cyl.c_a, k_g])
    x = cyl.k_sv * du / k_g * (1.0 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2))
    dl = res.l[0] - l0
    np.testing.assert_allclose(dl, np.repeat(dl[:, :1], 6, axis=1), atol=1e-12)   # one mode
    np.testing.assert_allclose(dl[:, 0], x, rtol=1e-4, atol=1e-12)
    # about the no-load rate K_sv du / C_A (4.5e-4 m/s for 0.01 V): no valve pressure limit
    assert (dl[-1, 0] - dl[-2, 0]) / 0.01 == pytest.approx(cyl.k_sv * du / cyl.c_a, rel=0.05)


def test_pd_tracks_a_sine_in_a_batch(platform, sim_loop):
    ref = sine_reference(platform, seconds=2.0, n=6)
    res = sim_loop.run(ref)
    assert res.status.tolist() == [0] * 6
    assert np.isnan(res.t_stop).all()
    err = np.abs(res.error[:, 50:])
    assert err.max() < 5e-3                               # mm-level tracking with a P-D loop
    assert res.y.shape == res.u.shape == (6, 200, 6)
    # the leg forces are the cylinder forces of Eq. 26 at the recorded states
    assert np.all(np.abs(res.leg_force) < 5e3)


def test_bad_trajectory_stops_alone(platform, hold_command):
    """A trajectory driven out of the stroke, one diverging: the others are undisturbed."""
    pd = leg_pd_controller(KP, KD, feedforward=hold_command)
    loop = ClosedLoop(platform, PlantConfig.simulation(), pd, chunk=25, block=4)
    good = sine_reference(platform, seconds=2.0)
    t = good.t
    out = hold(platform, t)
    out_pos = out.position.copy()
    out_pos[0, 30:, 2] = platform.stroke[2, 1] + 0.1           # leg 3 ordered 10 cm past its end
    out = LegReference(t, out_pos, out.velocity, out.acceleration)
    batch = LegReference.concatenate([good, out, good])
    p = np.tile(pd.params, (3, 1))
    p[2, 0] = -20.0 * KP                                        # positive feedback: diverges
    res = loop.run(batch, params=p)
    assert res.status.tolist() == [0, 2, 2] or res.status.tolist() == [0, 2, 1]
    # from t = 0.3 s, 0.25 m to the stroke end at no more than the 0.45 m/s no-load rate
    assert 0.3 + 0.25 / 0.4544 < res.t_stop[1] < 2.0 and 0.0 < res.t_stop[2] < 1.0
    alone = loop.run(good)
    np.testing.assert_array_equal(res.x[0], alone.x[0])
    frozen = res.x[1, -1]
    assert np.all(np.isfinite(res.x[2])) and np.all(res.x[1, -5:] == frozen)


def test_bad_input_is_rejected_before_compiling(platform, hold_command):
    pd = leg_pd_controller(KP, KD, feedforward=hold_command)
    loop = ClosedLoop(platform, PlantConfig.simulation(), pd)
    ref = sine_reference(platform, seconds=0.2)
    with pytest.raises(InputError, match=r"controller 'leg_pd' parameter vector params has a non-finite entry at "
                                         r"index \[0\]"):
        loop.run(ref, params=np.r_[np.nan, pd.params[1:]])
    with pytest.raises(InputError, match="initial pose q0 has a non-finite entry"):
        loop.run(ref, q0=np.full(6, np.inf))
    with pytest.raises(InputError, match="reference position has non-finite"):
        LegReference(ref.t, np.full_like(ref.position, np.nan), ref.velocity, ref.acceleration)
    assert loop._compiled is None
    with pytest.raises(InputError, match="samples at 0.02 s"):
        ClosedLoop(platform, PlantConfig.simulation(), leg_pd_controller(dt=0.02))


def test_sensor_noise_quantization_and_delay(platform, hold_command):
    sensor = SensorModel(resolution=1e-5, noise_std=2e-5)
    loop = ClosedLoop(platform, PlantConfig.simulation(sensor=sensor, delay=LoopDelay("reading", 1)),
                      leg_pd_controller(0.0, 0.0, feedforward=hold_command), chunk=50, block=2)
    res = loop.run(hold(platform, np.arange(0, 2.0, 0.01)), seed=3)
    steps = res.y / 1e-5
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    noise = res.y[0] - res.l[0]                                 # the reading at each instant
    assert abs(noise.std() - np.sqrt(2e-5**2 + 1e-5**2 / 12)) < 3e-6
    assert abs(noise.mean()) < 3e-6
    # with the delay the controller acted on the previous reading: its velocity estimate is
    # the backward difference of the readings one sample late
    vel = res.diag["velocity"][0]
    np.testing.assert_allclose(vel[2:], (res.y[0, 1:-1] - res.y[0, :-2]) / 0.01, atol=1e-9)


def test_experiment_plant_holds_and_moves(platform):
    """Servo-hydraulic plant: starts in equilibrium, follows, pressures in [tank, supply]."""
    hyd = ServoHydraulicCylinder()
    rest = hold(platform, np.arange(0, 0.5, 0.01))
    probe = ClosedLoop(platform, PlantConfig.experiment(), leg_pd_controller(40.0, 0.0))
    spool = probe.initial_states(rest, None)[0, 12::4]          # equilibrium spool offsets
    lap = PlantConfig.experiment().hydraulics.valve_overlap      # 3 % (proportional valve)
    assert np.all((np.abs(spool) > lap) & (np.abs(spool) < lap + 0.01))   # leakage: < 1 % beyond the lap
    loop = ClosedLoop(platform, PlantConfig.experiment(),
                      leg_pd_controller(300.0, 0.0, feedforward=hyd.command_max * spool), chunk=50, block=2)
    res_hold = loop.run(rest)
    assert res_hold.status[0] == 0
    # noise level; the 3 % lap lets the leg wander inside the valve's dead band (measured 55 um)
    assert np.abs(res_hold.l[0] - platform.mid_stroke_lengths).max() < 1e-4
    ref = sine_reference(platform, seconds=2.0)
    res = loop.run(ref)
    assert res.status[0] == 0
    # a P loop on a flow-source valve lags by about v / (v_max kp / U_max) = 0.1 / 13.5 m, and
    # by v T = 1 mm more with the command acting one period late (the plant's LoopDelay)
    assert np.abs(res.error[0, 100:]).max() < 0.016
    p = res.x[0, :, 12:].reshape(-1, 6, 4)[..., 2:]
    assert p.min() >= hyd.tank_pressure - 1.0 and p.max() <= hyd.supply_pressure + 1.0


def test_status_comes_from_the_real_samples_only(platform):
    """A run's status and stop time are those at its last real sample, whatever the chunk:
    padded steps beyond the reference (to a multiple of the chunk) never count."""
    ff = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / K_SV
    q0 = platform.home_pose + np.array([0, 0, 1e-3, 0, 0, 0])
    t = np.arange(0.0, 4.0, 0.01)
    outcomes = {}
    for chunk in (100, 43):     # 301 samples: padded to 400 (4.0 s) with 100, not with 43
        # a positive-feedback P loop: the 1 mm offset grows out of the stroke at t = 3.56 s
        # (3.51 s with the former 33 m/s no-load rate; 10 V now caps it at 0.45 m/s)
        loop = ClosedLoop(platform, PlantConfig.simulation(),
                          leg_pd_controller(-0.025 * KP, 0.0, feedforward=ff), chunk=chunk, block=1)
        short, long = loop.run(hold(platform, t[:301]), q0=q0), loop.run(hold(platform, t), q0=q0)
        outcomes[chunk] = (short.status_text()[0], short.t_stop[0], long.status_text()[0], long.t_stop[0])
    for short_status, short_stop, long_status, long_stop in outcomes.values():
        assert short_status == "ok" and np.isnan(short_stop)
        assert long_status == "stroke exceeded" and long_stop == pytest.approx(3.56)


def test_a_rollout_that_cannot_fit_is_refused_up_front(platform, sim_loop, monkeypatch):
    """1e7 trajectories of 1000 samples would need terabytes: an InputError with the
    number, before any allocation."""
    need = sim_loop.rollout_bytes(10**7, 1000)
    assert need > 1e12
    t = np.arange(0.0, 10.0, 0.01)
    ref = LegReference(t, np.zeros((1, len(t), 6)) + platform.mid_stroke_lengths, np.zeros((1, len(t), 6)),
                       np.zeros((1, len(t), 6)))
    from stewart_dyn.sim import simulate
    monkeypatch.setattr(simulate, "available_memory", lambda: 1000)      # a machine with 1 kB free
    with pytest.raises(InputError, match=r"needs .* GiB of memory, .* GiB are available"):
        sim_loop.run(ref)

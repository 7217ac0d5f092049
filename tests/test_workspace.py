"""Model and workspace (issue 14, item 2): an immutable Platform, Pinocchio workspaces per
caller or per thread, never one shared across threads."""

from __future__ import annotations

import dataclasses
import sys
import threading

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_states
from stewart_dyn.model import dynamics as dyn

ITERATIONS = 60


def test_assigning_an_attribute_of_a_platform_raises(platform):
    for name, value in [("home_pose", np.zeros(6)), ("model", pin.Model()), ("stroke", None),
                        ("data", None), ("anything_new", 1)]:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(platform, name, value)
    with pytest.raises(dataclasses.FrozenInstanceError):
        del platform.home_pose


def test_the_arrays_of_a_platform_are_read_only(platform):
    for name in ("home_pose", "base_anchors", "platform_anchors", "anchor_rotations",
                 "mid_stroke_lengths", "stroke", "pose_v_index", "leg_v_index"):
        arr = getattr(platform, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = arr[0]


def test_home_pose_is_computed_at_construction(platform):
    np.testing.assert_allclose(platform.inverse_kinematics(platform.home_pose),
                               platform.mid_stroke_lengths, atol=1e-12)
    assert platform.home_pose[2] == pytest.approx(1.0, abs=1e-9)
    assert not hasattr(platform, "data")        # the model carries no shared workspace


def test_replace_gives_an_independent_platform_with_its_own_workspaces(platform):
    other = dataclasses.replace(platform, model=pin.Model(platform.model))
    other.model.gravity.linear[:] = 0.0
    assert other.thread_data() is not platform.thread_data()
    _, _, G = other.task_space_dynamics(platform.home_pose, np.zeros(6))
    np.testing.assert_allclose(G, 0.0, atol=1e-12)
    _, _, G = platform.task_space_dynamics(platform.home_pose, np.zeros(6))
    assert abs(G[2]) > 100.0                    # the original keeps its gravity
    np.testing.assert_array_equal(other.home_pose, platform.home_pose)


def test_create_data_gives_a_fresh_workspace_and_the_same_results(platform):
    a, b = platform.create_data(), platform.create_data()
    assert isinstance(a, pin.Data) and a is not b
    q, qd = random_states(platform, 3, seed=40)
    forces = np.full((3, 6), 800.0)
    for fn, args in [(dyn.task_space_dynamics, (q, qd)), (dyn.leg_space_dynamics, (q, qd)),
                     (dyn.forward_dynamics, (q, qd, forces)), (dyn.inverse_dynamics, (q, qd, forces))]:
        ref = fn(platform, *args)
        for out in (fn(platform, *args, data=a), getattr(platform, fn.__name__)(*args, data=b)):
            for x, y in zip(ref if isinstance(ref, tuple) else (ref,), out if isinstance(out, tuple) else (out,)):
                np.testing.assert_array_equal(x, y)
    assert dyn.mechanical_energy(platform, q[0], qd[0], data=a) == dyn.mechanical_energy(platform, q[0], qd[0])


def test_data_is_keyword_only(platform):
    q, qd = platform.home_pose, np.zeros(6)
    with pytest.raises(TypeError):
        dyn.task_space_dynamics(platform, q, qd, platform.create_data())
    with pytest.raises(TypeError):
        platform.forward_dynamics(q, qd, np.zeros(6), platform.create_data())


def test_each_thread_has_its_own_default_workspace(platform):
    seen = {}

    def record(key):
        seen[key] = platform.thread_data()
        assert platform.thread_data() is seen[key]   # reused within the thread

    threads = [threading.Thread(target=record, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    record("main")
    assert len({id(d) for d in seen.values()}) == 3


def _concurrent(jobs):
    """Run each job (a callable returning a list) in its own thread, started together,
    with a short switch interval so that the threads interleave between Pinocchio calls."""
    barrier = threading.Barrier(len(jobs))
    results: list = [None] * len(jobs)
    errors: list = []

    def work(k):
        try:
            barrier.wait()
            results[k] = jobs[k]()
        except BaseException as exc:   # reported in the main thread
            errors.append(exc)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(k,)) for k in range(len(jobs))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert not errors, errors
    return results


def _assert_same(got, expected):
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        for x, y in zip(g if isinstance(g, tuple) else (g,), e if isinstance(e, tuple) else (e,)):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("workspace", ["per thread (default)", "explicit data"])
def test_two_threads_computing_different_dynamics_match_sequential_calls(platform, workspace):
    """Forward dynamics in one thread, task-space dynamics (the Coriolis matrix, seven
    drift evaluations) in the other, concurrently and many times: bitwise the sequential
    results."""
    q, qd = random_states(platform, 2 * ITERATIONS, seed=41)
    forces = np.random.default_rng(42).normal(500.0, 2000.0, size=(ITERATIONS, 6))
    qa, qda, qb, qdb = q[:ITERATIONS], qd[:ITERATIONS], q[ITERATIONS:], qd[ITERATIONS:]

    def forward(data=None):
        return [platform.forward_dynamics(qa[k], qda[k], forces[k], data=data) for k in range(ITERATIONS)]

    def task_space(data=None):
        return [platform.task_space_dynamics(qb[k], qdb[k], data=data) for k in range(ITERATIONS)]

    expected = [forward(), task_space()]
    if workspace == "explicit data":
        jobs = [lambda: forward(platform.create_data()), lambda: task_space(platform.create_data())]
    else:
        jobs = [forward, task_space]
    got = _concurrent(jobs)
    _assert_same(got[0], expected[0])
    _assert_same(got[1], expected[1])


def test_two_threads_computing_the_same_function_on_different_states(platform):
    """Inverse dynamics of two different state sets from two threads at once."""
    q, qd = random_states(platform, 2 * ITERATIONS, seed=43)
    qdd = np.random.default_rng(44).normal(size=(2 * ITERATIONS, 6))
    halves = [slice(0, ITERATIONS), slice(ITERATIONS, None)]

    def job(h):
        return lambda: [dyn.inverse_dynamics(platform, a, b, c) for a, b, c in zip(q[h], qd[h], qdd[h])]

    expected = [job(h)() for h in halves]
    got = _concurrent([job(h) for h in halves])
    _assert_same(got[0], expected[0])
    _assert_same(got[1], expected[1])


def test_a_platform_copies_and_pickles_without_its_workspaces(platform):
    import copy
    import pickle
    for other in (copy.copy(platform), pickle.loads(pickle.dumps(platform))):
        assert other.thread_data() is not platform.thread_data()
        np.testing.assert_array_equal(other.home_pose, platform.home_pose)
        np.testing.assert_allclose(other.inverse_dynamics(platform.home_pose, np.zeros(6), np.zeros(6)),
                                   platform.inverse_dynamics(platform.home_pose, np.zeros(6), np.zeros(6)))

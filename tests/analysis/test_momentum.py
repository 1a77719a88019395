"""ftpf.analysis.momentum: the diagnosis residual's per-sample terms against Pinocchio, a call per
sample (tests/reference/diagnosis.py), and its filters against SciPy's, on several robot sizes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy import signal

import ftpf
from ftpf.analysis import momentum
from tests.conftest import random_chain
from tests.model.test_chain import random_tree
from tests.reference import diagnosis as reference

#: the kernels' and Pinocchio's sums differ in order only
TOL = 1e-9


def _states(model, T, seed):
    rng = np.random.default_rng(seed)
    q = np.array([pin.integrate(model, pin.neutral(model), rng.uniform(-3.0, 3.0, model.nv)) for _ in range(T)])
    return (q,) + tuple(rng.normal(size=(T, model.nv)) for _ in range(4))


@pytest.mark.parametrize("which", ["chain-2", "chain-4", "tree-5", "tree-9", "panda", "kinova"])
def test_terms_match_pinocchio(which):
    """M, C^T v - g and both body-torque series at every sample, on chains of 2, 4 and 7 joints, and
    random trees with prismatic and continuous joints (nq > nv)."""
    if which.startswith("tree"):
        model = random_tree(int(which[-1]), int(which[-1]))[0]
    elif which.startswith("chain"):
        model = ftpf.assemble(random_chain(np.random.default_rng(5), int(which[-1]))).model
    else:
        model = ftpf.Robot.from_example(which).model
    states = _states(model, 25, seed=len(which))
    got = momentum.sample_terms(model, *states)
    want = reference.sample_terms(model, *states)
    for name, a, b in zip(("M", "b", "tau_body", "tau_smooth"), got, want):
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL, err_msg=name)


@pytest.mark.parametrize("name", ["paper-a", "paper-b", "planar-4-wall", "spatial-6-circle", "ur5-table-line",
                                  "panda-table-line"])
def test_constraint_jacobians_match_the_plants_constraint(name):
    """J_Phi at every sample, one kernel call, against the constraint's own evaluation (the
    paper's joint-space rows, planes and cylinders through Pinocchio's frame Jacobians), on
    robots of 2 to 7 joints."""
    from ftpf.run.build import build_environment

    robot, constraint = build_environment(ftpf.load_scenario(name))
    q, v = _states(robot.model, 20, seed=len(name))[:2]
    frame = getattr(constraint, "frame_id", robot.tool_frame_id)
    got = momentum.sample_jacobians(robot.model, frame, constraint.record, q, v)
    data = robot.create_data()
    want = np.array([constraint.calc(data, a, b).J[0] for a, b in zip(q, v)])
    assert got.shape == (20, robot.nv)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL)


@pytest.mark.parametrize("cutoff", [0.002, 0.05, 0.4])
def test_filters_match_scipy(cutoff):
    rng = np.random.default_rng(7)
    x = rng.normal(size=(500, 3, 2)).cumsum(axis=0)
    b, a = momentum.butter2(cutoff)
    b_ref, a_ref = signal.butter(2, cutoff)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-15)
    scale = np.max(np.abs(x))
    np.testing.assert_allclose(momentum.filtfilt(b, a, x, padlen=9),
                               signal.filtfilt(b_ref, a_ref, x, axis=0, padlen=9), rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(momentum.lfilter(b, a, x), signal.lfilter(b_ref, a_ref, x, axis=0),
                               rtol=0, atol=1e-12 * scale)
    lag = 1.0 - cutoff
    zi = x[:1] * lag
    np.testing.assert_allclose(momentum.lfilter([1.0 - lag], [1.0, -lag], x, zi=zi),
                               signal.lfilter([1.0 - lag], [1.0, -lag], x, axis=0, zi=zi)[0], rtol=0,
                               atol=1e-12 * scale)


def test_filter_bad_input_is_refused():
    with pytest.raises(ValueError, match="normalised"):
        momentum.lfilter([1.0], [2.0, 0.5], np.zeros((4, 1)))
    with pytest.raises(ValueError, match="padlen"):
        momentum.filtfilt(*momentum.butter2(0.1), np.zeros((5, 1)), padlen=5)

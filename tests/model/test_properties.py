"""Property tests over random kit chains (1 to 7 joints) and example robots: the same checks
``ftpf check`` runs (M SPD, RNEA = M a + C v + G, Mdot - 2C skew, ABA inverts RNEA)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ftpf
from ftpf.model.properties import check_dynamics

from ..conftest import random_chain


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(min_value=1, max_value=7), seed=st.integers(min_value=0, max_value=2**31 - 1))
def test_dynamics_properties_of_random_chains(n, seed):
    rng = np.random.default_rng(seed)
    robot = ftpf.assemble(random_chain(rng, n))
    assert robot.nv == n
    results = check_dynamics(robot, samples=3, seed=seed)
    failed = [r for r in results if not r.passed]
    assert not failed, failed


@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_dynamics_properties_of_example_robots(name):
    results = check_dynamics(ftpf.Robot.from_example(name), samples=3)
    assert all(r.passed for r in results), results

"""The shipped n-joint scenarios hold their documented bounds (docs/assemblies.md).

Each runs for 2 s with the fault moved from 10 s to 1 s, so that the fault estimate can be
checked inside the window (errors over [0.5 s, 2 s]), and for the full 20 s against the
bounds of the 20 s table (2 to 5 s a run on the compiled backend).
"""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.analysis import metrics

SCENARIOS = ("planar-3-wall", "planar-4-wall", "spatial-6-circle", "ur5-table-line", "panda-table-line")

# (max joint error rad, max force error N, fault-estimate lock time s (ADP only)) on [0.5, 2] s,
# fault at 1 s. Measured values (docs/assemblies.md) with about 1.5x margin; every controller on
# the fair protocol's nominal model. A lock time None: the estimate is not checked (the
# corrected observer on the nominal model does not lock on spatial-6-circle; the ftc
# identifier is armed from 3 s, so a fault at 1 s is partly learned as model error, as
# documented in docs/ftc.md).
BOUNDS_2S = {
    ("planar-3-wall", "adp"): (0.01, 0.5, 0.8), ("planar-3-wall", "ftc"): (0.0065, 0.45, None),
    ("planar-3-wall", "baseline"): (0.04, 0.5, None),
    ("planar-4-wall", "adp"): (0.04, 0.4, 0.8), ("planar-4-wall", "ftc"): (0.025, 0.08, None),
    ("planar-4-wall", "baseline"): (0.12, 0.1, None),
    ("spatial-6-circle", "adp"): (0.1, 2.5, None), ("spatial-6-circle", "ftc"): (0.03, 2.3, None),
    ("spatial-6-circle", "baseline"): (0.6, 2.5, None),
    ("ur5-table-line", "adp"): (0.03, 2.0, 0.8), ("ur5-table-line", "ftc"): (0.0025, 1.8, None),
    ("ur5-table-line", "baseline"): (0.003, 2.0, None),
    ("panda-table-line", "adp"): (0.12, 4.5, 0.8), ("panda-table-line", "ftc"): (0.004, 4.8, None),
    ("panda-table-line", "baseline"): (0.006, 5.0, None),
}

# 20 s runs as shipped (fault at 10 s): (max joint error over [2, 10] s, over [11, 20] s, max
# force error over both windows, lock time s); the measured values with about 1.5x margin.
# Since the fair protocol (the corrected observer on the nominal model) the corrected ADP
# bounds of planar-4 (pre 0.04 -> 0.06) and UR5 (force 0.0045 -> 0.14, a 0.09 N transient at
# 9.05 s) are wider and spatial-6-circle's estimate no longer locks (0.71 N·m RMS error).
# Panda's corrected force bound covers one 0.2 N step where the critic's band projection stops
# the weight update (docs/assemblies.md). The ftc bounds are the targets' 2e-2 and far below.
BOUNDS_20S = {
    ("planar-3-wall", "adp"): (0.008, 0.004, 0.001, 0.8), ("planar-3-wall", "ftc"): (5e-7, 3e-5, 3e-6, 0.2),
    ("planar-3-wall", "baseline"): (1e-4, 0.036, 0.002, None),
    ("planar-4-wall", "adp"): (0.06, 0.14, 0.015, 0.8), ("planar-4-wall", "ftc"): (1.2e-6, 3e-5, 8e-7, 0.2),
    ("planar-4-wall", "baseline"): (1e-4, 0.14, 0.002, None),
    ("spatial-6-circle", "adp"): (0.08, 0.1, 0.0025, None), ("spatial-6-circle", "ftc"): (6e-5, 8e-5, 6.5e-6, 0.2),
    ("spatial-6-circle", "baseline"): (0.025, 0.66, 0.006, None),
    ("ur5-table-line", "adp"): (0.027, 0.027, 0.14, 0.8), ("ur5-table-line", "ftc"): (3e-7, 5e-6, 3e-6, 0.2),
    ("ur5-table-line", "baseline"): (0.0015, 0.0025, 0.004, None),
    ("panda-table-line", "adp"): (0.11, 0.11, 0.3, 0.8), ("panda-table-line", "ftc"): (4e-6, 1.5e-5, 1.3e-5, 0.2),
    ("panda-table-line", "baseline"): (0.0025, 0.0055, 0.005, None),
}


def test_every_shipped_n_joint_scenario_has_bounds():
    shipped = set(ftpf.scenario.shipped_scenarios()) - {"paper-a", "paper-b"}
    assert shipped == set(SCENARIOS)
    assert {s for s, _ in BOUNDS_2S} == {s for s, _ in BOUNDS_20S} == set(SCENARIOS)


def _run(name, kind, **over):
    """kind: adp (corrected mode), ftc (the ADP law's ftc mode) or baseline."""
    mode = {"kind": "adp", "mode": "ftc"} if kind == "ftc" else {"kind": kind, "mode": "corrected"}
    scenario = ftpf.load_scenario(name, overrides={"controller.kind": mode["kind"], "controller.mode": mode["mode"],
                                                   **over})
    return scenario, ftpf.simulate(scenario)


@pytest.mark.parametrize("name,kind", sorted(BOUNDS_2S))
def test_shipped_scenario_2s_within_bounds(name, kind):
    base = ftpf.load_scenario(name)
    fault = {**base.faults[0], "onset": 1.0}
    scenario, result = _run(name, kind, **{"simulation.duration": 2.0, "faults": [fault]})
    assert result.success, result.message
    assert result.t[-1] == pytest.approx(2.0)
    assert result.q.shape[1] == result.v.shape[1] == base.reference.q0.__len__()
    e_q, e_f, lock = BOUNDS_2S[(name, kind)]
    assert np.max(metrics.max_joint_error(result, 0.5)) < e_q
    assert np.max(metrics.max_force_error(result, 0.5)) < e_f
    assert np.max(np.abs(result.phi)) < 1e-6
    if lock is not None:
        t_lock = metrics.fault_lock_time(result, fault["joint"], tol=0.5)
        assert t_lock is not None and t_lock < lock


@pytest.mark.parametrize("name,kind", sorted(BOUNDS_20S))
def test_shipped_scenario_20s_within_bounds(name, kind):
    scenario, result = _run(name, kind)
    assert result.success, result.message
    pre, post, e_f, lock = BOUNDS_20S[(name, kind)]
    assert np.max(metrics.max_joint_error(result, 2.0, 10.0)) < pre
    assert np.max(metrics.max_joint_error(result, 11.0)) < post
    # the table's windows: the step of the fault itself (10 to 11 s) is left out
    assert max(np.max(metrics.max_force_error(result, 2.0, 10.0)), np.max(metrics.max_force_error(result, 11.0))) < e_f
    if lock is not None:
        t_lock = metrics.fault_lock_time(result, scenario.faults[0]["joint"], tol=0.5)
        assert t_lock is not None and t_lock < lock

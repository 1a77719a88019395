"""The real-time controller (ftpf.rt): the closed loop's torques from its logged measurements,
the safety layer's parts each on its own, bad input as a status or a clear error, and no
allocation in the loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import ftpf
from ftpf import rt
from ftpf.errors import DimensionError, ScenarioError, SimulationError

DURATION = 0.3  # s: past the start-up transient of every controller, 300 ticks
FAULT = [{"kind": "step", "joint": 0, "value": 2.0, "onset": 0.1}]  # within the run


def _replay(scenario, safety):
    """(the run, the rt torques fed the run's logged measurements, the statuses)."""
    run = ftpf.simulate(scenario)
    ctrl = rt.Controller.from_scenario(scenario, safety=safety)
    ctrl.activate(run.q[0], run.v[0])
    out, taus, statuses = np.zeros(ctrl.nv), [], []
    q, v, f_c = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k)  # the buffers of a real loop
    for i in range(len(run)):
        q[:], v[:], f_c[:] = run.q[i], run.v[i], run.f_c[i]
        statuses.append(ctrl.update(float(run.t[i]), q, v, f_c, out))
        taus.append(out.copy())
    return run, np.array(taus), statuses, ctrl


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
@pytest.mark.parametrize("kind, mode", [("adp", "paper"), ("adp", "corrected"), ("adp", "ftc"),
                                        ("baseline", "corrected")])
def test_update_gives_the_closed_loops_torques_from_its_measurements(name, kind, mode):
    """Fed the measurements a compiled run logged, update (safety off) gives that run's
    torques to 1e-12: the same law, the same model terms, the same reference grid."""
    s = ftpf.load_scenario(name, {"controller.kind": kind, "controller.mode": mode, "simulation.duration": DURATION,
                                  "simulation.backend": "compiled", "faults": FAULT})
    run, taus, statuses, ctrl = _replay(s, rt.Safety.off())
    assert run.timing["backend"] == "compiled" and len(run) >= 8  # paper mode diverges at 7 ms on A
    np.testing.assert_allclose(taus, run.tau, rtol=0, atol=1e-12)
    assert set(statuses) == {rt.Status.OK}
    assert ctrl.stats["calls"] == len(run) and ctrl.stats["statuses"]["OK"]["count"] == len(run)


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
def test_saturation_and_rate_limit_bound_the_torque(name):
    s = ftpf.load_scenario(name, {"controller.mode": "ftc", "simulation.duration": DURATION, "faults": FAULT})
    run = ftpf.simulate(s)
    free = rt.Controller.from_scenario(s, safety=rt.Safety.off())
    rate = 0.5 * np.max(np.abs(np.diff(run.tau, axis=0))) / free.period  # binds on the steepest ticks
    ctrl = rt.Controller.from_scenario(s, safety=rt.Safety(rate_limit=rate))
    limit = ftpf.model.dynamics.effort_limit(ctrl._built.controller.model)
    ctrl.activate(run.q[0], run.v[0])
    out, last, seen = np.zeros(ctrl.nv), np.zeros(ctrl.nv), set()
    for i in range(len(run)):
        seen.add(ctrl.update(float(run.t[i]), run.q[i].copy(), run.v[i].copy(), run.f_c[i].copy(), out))
        assert np.all(np.abs(out - last) <= rate * ctrl.period * (1 + 1e-12))
        assert np.all(np.abs(out) <= limit)
        last = out.copy()
    assert rt.Status.LIMITED in seen and ctrl.stats["statuses"]["LIMITED"]["count"] > 0


@pytest.mark.parametrize("bad_input, status", [("hold", rt.Status.HELD), ("damp", rt.Status.DAMPED)])
def test_a_nan_or_out_of_range_measurement_holds_or_damps_and_never_gives_nan(bad_input, status):
    s = ftpf.load_scenario("paper-b", {"controller.mode": "ftc", "simulation.duration": DURATION, "faults": FAULT})
    ctrl = rt.Controller.from_scenario(s, safety=rt.Safety(bad_input=bad_input, damping=3.0, v_max=10.0))
    run = ftpf.simulate(s)
    ctrl.activate(run.q[0], run.v[0])
    out = np.zeros(ctrl.nv)
    for i in range(20):
        assert ctrl.update(float(run.t[i]), run.q[i].copy(), run.v[i].copy(), run.f_c[i].copy(), out) in (
            rt.Status.OK, rt.Status.LIMITED)
    held, v_last = out.copy(), run.v[19].copy()
    rng = np.random.default_rng(0)
    for i in range(20, 60):
        q, v, f = run.q[i].copy(), run.v[i].copy(), run.f_c[i].copy()
        which = rng.integers(4)
        (q, v, f, v)[which][rng.integers(len((q, v, f, v)[which]))] = (np.nan, np.inf, -np.inf, 11.0)[which]
        assert ctrl.update(float(run.t[i]), q, v, f, out) == status
        assert np.all(np.isfinite(out))
        expected = held if bad_input == "hold" else -3.0 * v_last
        np.testing.assert_allclose(out, np.clip(expected, held - 1000.0 * ctrl.period * (i - 19),
                                                held + 1000.0 * ctrl.period * (i - 19)), atol=1e-12)
        if bad_input == "hold":
            held = out.copy()
    # the controller was not stepped: a good measurement goes on from where it was
    assert ctrl.update(float(run.t[60]), run.q[60].copy(), run.v[60].copy(), run.f_c[60].copy(), out) in (
        rt.Status.OK, rt.Status.LIMITED)
    assert ctrl.stats["statuses"][status.name]["count"] == 40


def test_time_that_does_not_advance_holds_the_last_torque():
    s = ftpf.load_scenario("paper-a", {"simulation.duration": DURATION})
    ctrl = rt.Controller.from_scenario(s)
    q, v, f = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k)
    ctrl.activate(q, v)
    out = np.zeros(ctrl.nv)
    ctrl.update(0.001, q, v, f, out)
    first = out.copy()
    for t in (0.001, 0.0005):  # the same time, then back in time
        assert ctrl.update(t, q, v, f, out) == rt.Status.STALE
        np.testing.assert_array_equal(out, first)


def test_wrong_use_is_a_clear_error():
    s = ftpf.load_scenario("paper-a", {"simulation.duration": DURATION})
    ctrl = rt.Controller.from_scenario(s)
    q, v, f, out = np.zeros(2), np.zeros(2), np.zeros(1), np.zeros(2)
    with pytest.raises(SimulationError, match="update before activate"):
        ctrl.update(0.0, q, v, f, out)
    with pytest.raises(DimensionError, match=r"q0 has shape \(3,\), expected \(2,\)"):
        ctrl.activate(np.zeros(3), v)
    ctrl.activate(q, v)
    with pytest.raises(DimensionError, match="v is a float32 array"):
        ctrl.update(0.0, q, v.astype(np.float32), f, out)
    with pytest.raises(DimensionError, match=r"out is a float64 array of shape \(3,\)"):
        ctrl.update(0.0, q, v, f, np.zeros(3))
    with pytest.raises(DimensionError, match="f_c is a list"):
        ctrl.update(0.0, q, v, [0.0], out)
    assert ctrl.update(0.0, q, v, f, out) in (rt.Status.OK, rt.Status.LIMITED)
    before = out.copy()
    assert ctrl.update(0.001, np.zeros(5), v, f, out) == rt.Status.BAD_SHAPE  # after the first call's check
    np.testing.assert_array_equal(out, before)
    with pytest.raises(DimensionError, match="v is a float32 array"):  # a new array after the first call
        ctrl.update(0.002, q, v.astype(np.float32), f, out)
    with pytest.raises(DimensionError, match="q is a float64 array of shape"):  # not C-contiguous
        ctrl.update(0.002, np.zeros(4)[::2], v, f, out)
    np.testing.assert_array_equal(out, before)
    ctrl.deactivate()
    with pytest.raises(SimulationError, match="update before activate"):
        ctrl.update(0.001, q, v, f, out)
    with pytest.raises(ScenarioError, match="not a scenario"):
        rt.Controller.from_scenario("paper-a")


def test_an_external_reference_replaces_the_scenarios():
    """set_reference with the grid's own values at a tick gives the grid's torque."""
    s = ftpf.load_scenario("paper-b", {"simulation.duration": DURATION})
    a, b = rt.Controller.from_scenario(s), rt.Controller.from_scenario(s)
    run = ftpf.simulate(s)
    out_a, out_b = np.zeros(a.nv), np.zeros(b.nv)
    for c in (a, b):
        c.activate(run.q[0], run.v[0])
    ref = s  # the grid of a
    for i in range(30):
        qd, vd, ad, fd = (g[i] for g in a._grid)
        b.set_reference(qd, vd, ad, fd)
        args = (float(run.t[i]), run.q[i].copy(), run.v[i].copy(), run.f_c[i].copy())
        a.update(*args, out_a)
        b.update(*args, out_b)
        np.testing.assert_array_equal(out_a, out_b)
    assert ref is s


def test_update_allocates_nothing_after_warm_up():
    """After a warm-up under tracemalloc, 20,000 more updates leave nothing allocated that a
    call keeps: a call that kept one object would leave at least 320 kB (16 B each). Only the
    memory held by allocations made inside ``ftpf.rt`` counts (the process's other threads,
    pytest-xdist's channel, allocate meanwhile). numba's dispatcher keeps a pool of some 140
    small objects (about 8 kB) made by its calls, whose size moves by up to about 1.2 kB from one
    snapshot to the next (measured: +243 B alone, +1,197 B under pytest-xdist), so the bound is
    4 kB: 80 times below one kept object per call."""
    s = ftpf.load_scenario("paper-a", {"controller.mode": "ftc", "simulation.duration": DURATION, "faults": FAULT})
    ctrl = rt.Controller.from_scenario(s)
    q, v, f, out = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k), np.zeros(ctrl.nv)
    ctrl.activate(q, v)
    times = [float(x) for x in np.arange(60_000) * ctrl.period]
    warm, measured = times[:40_000], times[40_000:]
    inside = [tracemalloc.Filter(True, rt.__file__, all_frames=True)]

    def held():
        return sum(stat.size for stat in tracemalloc.take_snapshot().filter_traces(inside).statistics("filename"))

    tracemalloc.start(2)  # the innermost frames: the allocation's Python frame is ftpf.rt's
    try:
        for t in warm:
            ctrl.update(t, q, v, f, out)
        before = held()
        for t in measured:  # the floats exist already: the loop itself allocates nothing
            ctrl.update(t, q, v, f, out)
        after = held()
    finally:
        tracemalloc.stop()
    assert after - before <= 4096, f"{after - before} bytes still allocated after 20,000 updates"


NRT_CHILD = """
import json, numpy as np, ftpf
from numba.core.runtime import rtsys
from ftpf import rt
out = {}
for name in ("paper-a", "planar-4-wall"):
    s = ftpf.load_scenario(name, {"controller.mode": "ftc", "simulation.duration": 0.3})
    ctrl = rt.Controller.from_scenario(s)
    q, v, f, tau = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k), np.zeros(ctrl.nv)
    q[:], v[:] = ctrl.initial_state
    ctrl.activate(q, v)
    ctrl.update(0.0, q, v, f, tau)  # the first call binds the arrays
    before = rtsys.get_allocation_stats()
    for i in range(1, 2001):
        q[0] += 1e-6
        ctrl.update(i * ctrl.period, q, v, f, tau)
    after = rtsys.get_allocation_stats()
    ctrl.update(0.5, np.zeros(ctrl.nq), v, f, tau)  # a new array: the dispatcher, which wraps each array
    third = rtsys.get_allocation_stats()
    out[name] = [after.alloc - before.alloc, after.mi_alloc - before.mi_alloc, third.alloc - after.alloc]
print(json.dumps(out))
"""


def test_update_makes_no_numba_allocation_on_the_first_calls_arrays():
    """numba wraps each array argument in a reference-counted record it allocates (four a call
    through rt_update); once the box holds the caller's arrays, 2,000 updates allocate nothing in
    numba's runtime, on 2 and 4 joints. Counted with NUMBA_NRT_STATS in a child interpreter (the
    switch is read when numba starts)."""
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    done = subprocess.run([sys.executable, "-c", NRT_CHILD], env=env, check=True, capture_output=True, text=True,
                          timeout=600)
    counts = json.loads(done.stdout.splitlines()[-1])
    for name, (alloc, meminfos, new_array) in counts.items():
        assert alloc == 0 and meminfos == 0, (name, counts)
        assert new_array > 0, (name, counts)  # the count would see an allocation


def test_the_fault_estimate_and_the_stats():
    s = ftpf.load_scenario("paper-a", {"controller.mode": "ftc", "simulation.duration": DURATION, "faults": FAULT})
    ctrl = rt.Controller.from_scenario(s)
    run = ftpf.simulate(s)
    ctrl.activate(run.q[0], run.v[0])
    out = np.zeros(ctrl.nv)
    for i in range(len(run)):
        ctrl.update(float(run.t[i]), run.q[i].copy(), run.v[i].copy(), run.f_c[i].copy(), out)
    np.testing.assert_allclose(ctrl.fault_estimate, run.fault_hat[-1], atol=1e-12)
    q0, v0 = ctrl.initial_state  # where the run started
    np.testing.assert_array_equal(q0, run.q[0])
    np.testing.assert_array_equal(v0, run.v[0])
    st = ctrl.stats
    assert st["calls"] == len(run) and 0 < st["p50_us"] <= st["p99_us"] <= st["p999_us"] <= st["max_us"]
    assert set(st["statuses"]) == {s.name for s in rt.Status}
    base = rt.Controller.from_scenario(ftpf.load_scenario("paper-a", {"controller.kind": "baseline"}))
    base.activate(run.q[0], run.v[0])
    assert np.all(np.isnan(base.fault_estimate))


def test_bench_rt_prints_the_percentiles_with_the_collector_off_and_on(capsys):
    from ftpf.cli import main

    assert main(["bench-rt", "paper-b", "--calls", "400", "--set", "controller.mode=ftc"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith(("| o", "| r"))]
    assert [r.split("|")[1].strip() for r in rows] == ["off", "on", "reference"], out
    for r in rows:
        p50, p99, p999, top = (float(x) for x in r.split("|")[2:6])
        assert 0 < p50 <= p99 <= p999 <= top
    # the reference is sized to the update's median: the same order of magnitude
    update_p50, reference_p50 = (float(rows[i].split("|")[2]) for i in (0, 2))
    assert 0.2 < reference_p50 / update_p50 < 5, out
    assert "its p99 is" in out

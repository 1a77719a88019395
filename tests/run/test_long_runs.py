"""Long runs: decimated logging (``simulation.log_every``), the compiled loop's streaming in
chunks, and the memory preflight that refuses what cannot fit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.results import ARRAY_NAMES
from ftpf.run.build import memory_estimate, memory_need

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def _same(a, b) -> list[str]:
    return [name for name in ARRAY_NAMES
            if getattr(a, name).shape != getattr(b, name).shape
            or not np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)]


def _decimated(result, every: int) -> np.ndarray:
    """The rows of a full log that ``log_every = every`` keeps: multiples of every, and the last."""
    return np.unique(np.append(np.arange(0, len(result), every), len(result) - 1))


@pytest.mark.parametrize("backend,name,duration", [("compiled", "paper-b", 2.0), ("python", "paper-a", 0.3),
                                                   ("compiled", "planar-4-wall", 1.0)])
def test_a_decimated_log_is_the_full_log_sampled(backend, name, duration):
    over = {"simulation.backend": backend, "simulation.duration": duration, "noise.q": 1e-4, "noise.f_c": 0.01}
    full = ftpf.simulate(ftpf.load_scenario(name, over))
    every = 7
    dec = ftpf.simulate(ftpf.load_scenario(name, {**over, "simulation.log_every": every}))
    rows = _decimated(full, every)
    assert len(dec) == len(rows) < len(full) / 6
    for array in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(dec, array), getattr(full, array)[rows], err_msg=array)
    # the checks saw every tick: the decimated run notes what the full run notes, and says so
    assert "; " in full.message and dec.message == full.message + f"; logged one tick in {every}; the checks saw every tick"


def test_a_diverging_run_logs_its_last_tick():
    """Paper mode dies within milliseconds: the decimated log still ends at the failing tick."""
    over = {"controller.mode": "paper", "simulation.duration": 0.5}
    full = ftpf.simulate(ftpf.load_scenario("paper-b", over))
    dec = ftpf.simulate(ftpf.load_scenario("paper-b", {**over, "simulation.log_every": 10}))
    assert not full.success and not dec.success and dec.message.startswith(full.message.split(";")[0])
    assert dec.t[-1] == full.t[-1] and len(full) % 10 != 1  # the last tick is not a multiple of 10
    np.testing.assert_array_equal(dec.tau[-1], full.tau[-1])


def test_the_compiled_loop_streams_chunks_without_changing_a_digit():
    """A progress callback runs the kernel in 1 % chunks (the reference and the noise drawn per
    chunk): the same arrays as one call."""
    over = {"simulation.duration": 1.0, "noise.q": 1e-4, "noise.v": 1e-3, "noise.f_c": 0.05}
    whole = ftpf.simulate(ftpf.load_scenario("paper-b", over))
    calls = []
    chunked = ftpf.simulate(ftpf.load_scenario("paper-b", over), progress=lambda i, n: calls.append(i))
    assert whole.timing["backend"] == "compiled" and len(calls) >= 50
    assert _same(whole, chunked) == []


def test_the_memory_estimate_follows_the_decimation():
    scenario = ftpf.load_scenario("paper-a", {"simulation.duration": 86400.0, "simulation.log_every": 1000})
    robot = ftpf.run.build.build(ftpf.load_scenario("paper-a", {"simulation.duration": 0.01})).robot
    day = memory_estimate(scenario, robot)
    assert day["reference"] == 0 and sum(day.values()) < 100e6  # a day at 1 kHz, one row a second
    full = memory_estimate(ftpf.load_scenario("paper-a", {"simulation.duration": 86400.0}), robot)
    assert full["log"] == pytest.approx(day["log"] * 1000, rel=1e-3)


def test_a_run_that_cannot_fit_is_refused_with_the_estimate_and_a_decimation():
    scenario = ftpf.load_scenario("paper-a", {"simulation.duration": 1e9})
    with pytest.raises(ScenarioError, match=r"would need about .* GiB \(log .* GiB.*simulation\.log_every = \d+"):
        ftpf.run.build.build(scenario)


def test_a_tool_path_is_counted_whole():
    """A line or circle reference is solved on the whole grid before the run: decimating the
    log does not shrink it, and the refusal says so."""
    scenario = ftpf.load_scenario("ur5-table-line", {"simulation.duration": 1e8, "simulation.log_every": 10**6})
    with pytest.raises(ScenarioError, match="a tool path is solved on the whole control grid"):
        ftpf.run.build.build(scenario)


def test_a_tool_path_reference_is_counted_once():
    """The estimate of a line reference is what the built reference keeps (q_d, v_d, a_d per
    tick: the IK kernel's output, nothing of the solve), and the path's samples, which live only
    while it is solved, count against the peak with the reference, not on top of the log."""
    scenario = ftpf.load_scenario("ur5-table-line", {"simulation.duration": 0.5})
    built = ftpf.run.build.build(scenario)
    robot, ref = built.robot, built.reference
    parts = memory_estimate(scenario, robot)
    ticks = 501
    kept = sum(value.nbytes for value in vars(ref).values() if isinstance(value, np.ndarray) and len(value) == ticks)
    assert kept == ticks * 8 * (robot.nq + 2 * robot.nv) == parts["reference"]
    assert parts["path"] == ticks * 8 * 9
    assert memory_need(parts) == parts["reference"] + max(parts["path"], parts["log"] + parts["chunk"])
    # the estimate before (the path's samples and a Python object per sample on top of the reference)
    assert memory_need(parts) < sum(parts.values()) < ticks * (8 * (robot.nq + 2 * robot.nv + 9) + 400) + \
        parts["log"] + parts["chunk"]
    joint = memory_estimate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.5}), robot)
    assert joint["reference"] == joint["path"] == 0


_MEASURE = """
import json, resource, sys, ftpf
duration, every = float(sys.argv[1]), int(sys.argv[2])
r = ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": duration, "simulation.log_every": every}))
print(json.dumps({"rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "rows": len(r),
                  "success": r.success, "ticks": r.timing["ticks"], "t_end": float(r.t[-1])}))
"""


def _peak(duration: float, every: int) -> dict:
    out = subprocess.run([sys.executable, "-c", _MEASURE, str(duration), str(every)], capture_output=True,
                         text=True, timeout=900, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


#: The 1 h run's peak memory may exceed a 1 s run's by at most this much (its decimated log is
#: 3601 rows, under 1 MB; the undecimated log alone would be about 0.9 GB).
HOUR_EXTRA_MB = 64


@pytest.mark.slow  # about 80 s: 3.6 million ticks
def test_an_hour_at_1khz_decimated_stays_within_a_bound():
    short = _peak(1.0, 1000)
    hour = _peak(3600.0, 1000)
    assert hour["success"] and hour["ticks"] == 3_600_001 and hour["rows"] == 3601 and hour["t_end"] == 3600.0
    extra_mb = (hour["rss_kb"] - short["rss_kb"]) / 1024
    assert extra_mb < HOUR_EXTRA_MB, f"the 1 h run took {extra_mb:.0f} MB more than a 1 s run"

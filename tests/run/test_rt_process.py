"""The real-time process helpers of ftpf.rt: realtime_process pins, schedules and locks the
process it runs in and names what it could not, and wait_until returns at its deadline."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from ftpf import rt
from ftpf.errors import RealtimeError

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the process calls are Linux's")

CHILD = """
import json, os, sys, dataclasses
from ftpf import rt
setup = rt.realtime_process(core={core}, priority={priority}, lock_memory=True)
print(json.dumps(dict(dataclasses.asdict(setup), affinity=sorted(os.sched_getaffinity(0)),
                      fifo=os.sched_getscheduler(0) == os.SCHED_FIFO,
                      param=os.sched_getparam(0).sched_priority)))
"""


def _in_a_child(core, priority) -> dict:
    """realtime_process run in a new interpreter, so that this one keeps its scheduler."""
    out = subprocess.run([sys.executable, "-c", CHILD.format(core=core, priority=priority)], check=True,
                         capture_output=True, text=True, timeout=60).stdout
    return json.loads(out.splitlines()[-1])


@linux_only
@pytest.mark.parametrize("priority", [0, 1])
def test_realtime_process_reports_what_the_system_granted(priority):
    """The setup it returns is the process's state afterwards: the one core, FIFO at the
    priority when granted, and every refusal named (nothing refused and nothing claimed)."""
    core = max(os.sched_getaffinity(0))
    got = _in_a_child(core, priority)
    assert got["core"] == core and got["affinity"] == [core]
    assert got["fifo"] == (got["priority"] > 0) and got["param"] == got["priority"]
    if priority and not got["priority"]:
        assert any("FIFO" in r for r in got["refused"])
    else:
        assert got["priority"] == priority
    assert got["memory_locked"] or any("memory" in r for r in got["refused"])


@linux_only
@pytest.mark.parametrize("kwargs, words", [({"core": 10_000}, "core 10000"), ({"core": "0"}, "core '0'"),
                                           ({"priority": -1}, "priority -1"), ({"priority": 10_000}, "maximum"),
                                           ({"priority": 2.5}, "priority 2.5")])
def test_realtime_process_refuses_a_core_or_priority_out_of_range(kwargs, words):
    """Checked before anything changes: this process keeps its cores and its scheduler."""
    before = os.sched_getaffinity(0), os.sched_getscheduler(0)
    with pytest.raises(RealtimeError, match=words) as e:
        rt.realtime_process(lock_memory=False, **kwargs)
    assert e.value.where == "ftpf.rt.realtime_process" and e.value.hint
    assert (os.sched_getaffinity(0), os.sched_getscheduler(0)) == before


@pytest.mark.parametrize("spin", [0.0, 4e-4, 0.01])
def test_wait_until_returns_at_the_deadline_not_before(spin):
    """Whether it sleeps, spins or both, it never returns early; a past deadline returns at once."""
    deadline = time.perf_counter() + 0.003
    rt.wait_until(deadline, spin=spin)
    assert time.perf_counter() >= deadline
    rt.wait_until(deadline - 1.0, spin=spin)

"""The two-process loop of examples/hardware_loop runs end to end: the robot's plant in one
process, ftpf.rt in another, over UDP on 127.0.0.1. Its real-time numbers depend on the machine
and on what else runs (docs/realtime.md gives them), so the test runs it in lockstep (the robot
waits for every torque) and without the safety layer: then the two processes are the offline
closed loop, tick for tick."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from ..conftest import REPO


@pytest.mark.slow
def test_the_two_process_loop_tracks_and_reports(tmp_path, capsys):
    path = REPO / "examples" / "hardware_loop" / "run.py"
    spec = importlib.util.spec_from_file_location("hardware_loop", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    log = tmp_path / "loop.npz"
    assert module.main(["--duration", "2", "--log", str(log), "--lockstep", "--no-safety"]) == 0
    out = capsys.readouterr().out
    assert "missed deadlines" in out and "| max |f_c - f_d| [N] |" in out
    summary = json.loads(log.with_suffix(".json").read_text())
    robot, ctrl = summary["robot"], summary["controller"]
    assert robot["ticks"] == 2001 and robot["missing_packets"] == 0 and ctrl["calls"] == 2001
    data = np.load(log)
    assert np.all(np.isfinite(data["q"])) and np.all(np.isfinite(data["tau"]))
    # ftpf.rt.Plant fed ftpf.rt over the socket against the compiled closed loop, over 2 s with
    # the fault at 1 s: the same kernels on both sides (0.0 measured)
    assert summary["max_q_difference"] < 1e-12, summary
    real, offline = summary["errors"]["real"], summary["errors"]["offline"]
    assert real == pytest.approx(offline, rel=1e-6)

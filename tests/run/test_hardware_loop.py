"""The two-process loop of examples/hardware_loop runs end to end: the robot's plant in real
time in one process, ftpf.rt in another, over UDP on 127.0.0.1. Its real-time numbers depend
on the machine (docs/realtime.md gives them); this checks the loop itself."""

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
    assert module.main(["--duration", "2", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "missed deadlines" in out and "| max |f_c - f_d| [N] |" in out
    summary = json.loads(log.with_suffix(".json").read_text())
    robot, ctrl = summary["robot"], summary["controller"]
    assert robot["ticks"] == 2001 and ctrl["calls"] >= robot["ticks"] - robot["missing_packets"]
    assert robot["missing_packets"] < robot["ticks"] / 2  # the controller answered, most of the time
    data = np.load(log)
    assert np.all(np.isfinite(data["q"])) and np.all(np.isfinite(data["tau"]))

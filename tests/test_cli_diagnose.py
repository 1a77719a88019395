"""The ftpf command line: diagnose, its JSON, its calibration and its errors."""

from __future__ import annotations

import json

import pytest

import ftpf
from ftpf.cli import main
from ftpf.scenario import load_scenario

NOISE = {"noise.q": 1e-4, "noise.v": 1e-3, "noise.f_c": 0.02, "noise.initial_offset": 0.01, "noise.mass_error": 0.05}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two fault-free runs and a run with a 2 N·m step on joint 0 at 3.5 s (paper A, baseline, 6 s)."""
    folder = tmp_path_factory.mktemp("runs")
    paths = {}
    for name, faults, seed in (("clean-1", [], 1), ("clean-2", [], 2),
                               ("step", [{"kind": "step", "joint": 0, "value": 2.0, "onset": 3.5}], 3)):
        scenario = load_scenario("paper-a", {**NOISE, "simulation.duration": 6.0, "simulation.seed": seed,
                                             "controller.kind": "baseline", "faults": faults})
        paths[name] = ftpf.simulate(scenario).save(folder / f"{name}.npz")
    return folder, paths


def test_diagnose_prints_a_table_and_json(runs, capsys):
    _, paths = runs
    assert main(["diagnose", str(paths["step"])]) == 0
    out = capsys.readouterr().out
    assert "joint1 (0)" in out and "constant" in out and "uncalibrated" in out
    assert main(["diagnose", str(paths["step"]), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["detected"] and data["faults"][0]["joint"] == 0 and data["faults"][0]["kind"] == "constant"
    assert main(["diagnose", str(paths["clean-1"])]) == 0
    assert "no fault detected" in capsys.readouterr().out


def test_calibrate_a_folder_then_use_it(runs, tmp_path, capsys):
    folder, paths = runs
    out = tmp_path / "cal.json"
    assert main(["diagnose", "--calibrate", str(folder), "-o", str(out), "--false-alarm-rate", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "calibrated on 2 fault-free runs" in text and "1 runs with faults left out" in text
    cal = json.loads(out.read_text())
    assert cal["false_alarm_rate"] == 0.5 and cal["robot"]["nv"] == 2
    assert main(["diagnose", str(paths["step"]), "--calibration", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["calibrated"] and data["calibration_source"] == str(out)


def test_diagnose_errors_are_one_line(runs, tmp_path, capsys):
    _, paths = runs
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["diagnose", str(bad)]) == 1
    assert capsys.readouterr().err.startswith("error: ")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["diagnose", str(empty)]) == 1  # a folder without runs
    assert "no run files" in capsys.readouterr().err
    assert main(["diagnose", "--calibrate", str(paths["step"])]) == 1
    assert "fault-free" in capsys.readouterr().err
    assert main(["diagnose", str(paths["step"]), "-o", str(tmp_path / "x.json")]) == 1
    assert "--calibrate" in capsys.readouterr().err


def test_diagnose_help_lists_its_flags(capsys):
    with pytest.raises(SystemExit):
        main(["diagnose", "--help"])
    out = capsys.readouterr().out
    assert "--calibrate" in out and "--calibration" in out and "--false-alarm-rate" in out and "--json" in out

"""The package's layers hold: no import runs back up a layer (the import-linter contracts in
pyproject.toml), and the configuration reads no implementation."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_no_import_runs_up_a_layer():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports is not installed: pip install -e '.[test]' (import-linter is in the test extra)")
    res = subprocess.run([exe, "--config", str(REPO / "pyproject.toml")], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 kept, 0 broken" in res.stdout, res.stdout


def test_the_scenario_schema_loads_neither_pinocchio_nor_numba():
    """A scenario file is read and checked without loading any kernel or Pinocchio: the
    settings of the plant and of the controllers live apart from their implementations."""
    code = ("import sys, ftpf; s = ftpf.load_scenario('paper-b', {'controller.mode': 'ftc'}); "
            "print(s.controller.mode, sorted(m for m in ('pinocchio', 'numba') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["ftc", "[]"], res.stdout


def test_every_controller_kind_has_a_maker_and_both_controllers_and_plants_keep_their_protocol():
    """The builder makes a controller from its kind's entry in one table, for every kind the
    scenario accepts; what it makes is a Controller, and the plants are Plants, on two robot
    sizes."""
    import ftpf
    from ftpf.control.protocol import Controller
    from ftpf.plant.protocol import Plant
    from ftpf.plant.simulator import Simulator
    from ftpf.run.build import CONTROLLERS, build
    from ftpf.scenario.schema import CONTROLLER_KINDS

    assert sorted(CONTROLLERS) == sorted(CONTROLLER_KINDS)
    for name in ("paper-b", "planar-4-wall"):
        for kind in CONTROLLER_KINDS:
            built = build(ftpf.load_scenario(name, {"controller.kind": kind, "simulation.duration": 0.01}))
            assert isinstance(built.controller, Controller), (name, kind)
            sim = Simulator(built.robot, constraint=built.constraint, faults=built.faults, params=built.sim_params)
            assert isinstance(sim, Plant)
    try:
        import mujoco  # noqa: F401

        from ftpf.plant.mujoco_engine import MujocoSimulator
    except ImportError:
        return
    built = build(ftpf.load_scenario("planar-4-wall", {"environment.contact": "unilateral",
                                                        "simulation.engine": "mujoco", "simulation.duration": 0.01}))
    assert isinstance(MujocoSimulator(built.robot, constraint=built.constraint, faults=built.faults,
                                      params=built.sim_params), Plant)

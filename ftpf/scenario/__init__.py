"""Scenarios: a tree of frozen dataclasses describing one closed-loop run (configuration only:
this package imports neither Pinocchio nor numba, nor any implementation module at import time).

``Scenario()`` with the defaults alone is a valid run (the paper's configuration A, corrected
ADP). Every field comments its unit. Plain dicts (from TOML or JSON) fill the tree with
:func:`scenario_from_dict`; unknown keys raise :class:`~ftpf.errors.ScenarioError` listing the
allowed ones; :func:`scenario_to_dict` gives the resolved scenario stored with the results.
:func:`paper_scenario` gives the paper's two configurations with Table 1's values.

:func:`ftpf.run.build.build` turns a scenario into the objects of a run: the true robot, the
constraint, the reference, the faults, the controller (with its own model) and the simulator
settings.

The package re-exports the public names of :mod:`ftpf.scenario.schema`: the tree of specs,
dict <-> scenario, overrides, scenario files and the shipped scenarios, :func:`paper_scenario`.
"""

from .schema import (
                     ADPParams,
                     BaselineParams,
                     ControllerSpec,
                     EnvironmentSpec,
                     FilterSpec,
                     FtcSpec,
                     NoiseSpec,
                     ReferenceSpec,
                     RobotSpec,
                     Scenario,
                     SensorSpec,
                     SimulationSpec,
                     from_result,
                     load_scenario,
                     paper_scenario,
                     parse_override,
                     resolve_scenario_path,
                     scenario_from_dict,
                     scenario_to_dict,
                     shipped_scenarios,
                     with_overrides,
)

__all__ = ["RobotSpec", "EnvironmentSpec", "ReferenceSpec", "ADPParams", "FtcSpec", "BaselineParams", "ControllerSpec",
           "SimulationSpec", "NoiseSpec", "FilterSpec", "SensorSpec", "Scenario", "scenario_from_dict", "scenario_to_dict",
           "paper_scenario",
           "with_overrides", "load_scenario", "resolve_scenario_path",
           "shipped_scenarios", "parse_override", "from_result"]

"""ftpf: fault-tolerant position-force control of constrained reconfigurable manipulators.

The public API is curated here; each topic lives in its own module (see docs/architecture.md).
The names are imported when first used (``ftpf.Robot`` imports Pinocchio, ``ftpf.simulate``
the compiled kernels), and so are the modules (``ftpf.run.build``, ``ftpf.plant.contact``),
so ``import ftpf`` and the command line's ``--help`` stay fast.
"""

from __future__ import annotations

import importlib

from ._lazy import submodules

__version__ = "0.1.0"

#: public name -> the module that defines it
_SOURCES = {
    "errors": None,
    "assemble": "model.assembly", "load_assembly": "model.assembly", "load_kit": "model.kit",
    "Robot": "model.robot", "validate_urdf": "model.urdf_checks",
    "Plane": "plant.constraints", "Sphere": "plant.constraints", "Cylinder": "plant.constraints",
    "ConstraintStack": "plant.constraints", "JointSpaceConstraint": "plant.constraints",
    "paper_constraint_a": "plant.constraints", "paper_constraint_b": "plant.constraints",
    "FaultSet": "plant.faults", "make_fault": "plant.faults", "paper_fault_a": "plant.faults", "paper_fault_b": "plant.faults",
    "Simulator": "plant.simulator", "SimulatorParams": "plant.simulator", "StepRecord": "plant.simulator",
    "Scenario": "scenario", "load_scenario": "scenario", "paper_scenario": "scenario",
    "with_overrides": "scenario", "shipped_scenarios": "scenario", "scenario_from_dict": "scenario",
    "scenario_to_dict": "scenario",
    "RobotSpec": "scenario", "EnvironmentSpec": "scenario", "ReferenceSpec": "scenario",
    "ControllerSpec": "scenario", "ADPParams": "control.adp", "FtcSpec": "scenario", "BaselineParams": "control.baseline",
    "SimulationSpec": "scenario", "NoiseSpec": "scenario", "FilterSpec": "scenario",
    "SensorSpec": "scenario",
    "ADP": "scenario.compose", "Baseline": "scenario.compose", "compose": "scenario.compose",
    "simulate": "closed_loop", "Result": "results", "build": "run.build", "Built": "run.build",
    "diagnose": "analysis.diagnosis", "calibrate_diagnosis": "analysis.diagnosis",
    "Diagnosis": "analysis.diagnosis", "DiagnosisSettings": "analysis.diagnosis",
    "load_campaign": "campaign", "run_campaign": "campaign", "load_table": "campaign",
}

__all__ = [*_SOURCES, "__version__"]


_modules = submodules(__name__)


def __getattr__(name: str):
    if name not in _SOURCES:
        return _modules(name)  # a module: ftpf.scenario, ftpf.plant, ...
    module = _SOURCES[name]
    value = importlib.import_module(f".{name}" if module is None else f".{module}", __name__)
    if module is not None:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_SOURCES))

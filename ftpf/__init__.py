"""ftpf: fault-tolerant position-force control of constrained reconfigurable manipulators.

The public API is curated here; each topic lives in its own module (see docs/architecture.md).
The names are imported when first used (``ftpf.Robot`` imports Pinocchio, ``ftpf.simulate``
the compiled kernels), and so are the modules (``ftpf.scenario.build``, ``ftpf.contact``),
so ``import ftpf`` and the command line's ``--help`` stay fast.
"""

from __future__ import annotations

import importlib
import importlib.util

__version__ = "0.1.0"

#: public name -> the module that defines it
_SOURCES = {
    "errors": None,
    "assemble": "assembly", "load_assembly": "assembly", "load_kit": "modules",
    "Robot": "robot", "validate_urdf": "validation",
    "Plane": "constraints", "Sphere": "constraints", "Cylinder": "constraints",
    "ConstraintStack": "constraints", "JointSpaceConstraint": "constraints",
    "paper_constraint_a": "constraints", "paper_constraint_b": "constraints",
    "FaultSet": "faults", "make_fault": "faults", "paper_fault_a": "faults", "paper_fault_b": "faults",
    "Simulator": "simulator", "SimulatorParams": "simulator", "StepRecord": "simulator",
    "Scenario": "scenario", "load_scenario": "scenario", "paper_scenario": "scenario",
    "with_overrides": "scenario", "shipped_scenarios": "scenario", "scenario_from_dict": "scenario",
    "scenario_to_dict": "scenario",
    "RobotSpec": "scenario", "EnvironmentSpec": "scenario", "ReferenceSpec": "scenario",
    "ControllerSpec": "scenario", "ADPParams": "controllers", "FtcSpec": "scenario", "BaselineParams": "baselines",
    "SimulationSpec": "scenario", "NoiseSpec": "scenario", "FilterSpec": "scenario",
    "ADP": "scenario.compose", "Baseline": "scenario.compose", "compose": "scenario.compose",
    "simulate": "closed_loop", "Result": "results",
    "load_campaign": "campaign", "run_campaign": "campaign", "load_table": "campaign",
}

__all__ = [*_SOURCES, "__version__"]


def __getattr__(name: str):
    if name not in _SOURCES:
        if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
            return importlib.import_module(f".{name}", __name__)  # a module: ftpf.scenario, ftpf.contact, ...
        raise AttributeError(f"module 'ftpf' has no attribute '{name}'")
    module = _SOURCES[name]
    value = importlib.import_module(f".{name}" if module is None else f".{module}", __name__)
    if module is not None:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_SOURCES))

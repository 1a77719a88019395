"""ftpf: fault-tolerant position-force control of constrained reconfigurable manipulators.

The public API is curated here; each topic lives in its own module (see docs/architecture.md).
"""

from . import errors
from .assembly import assemble, load_assembly
from .constraints import (ConstraintStack, Cylinder, JointSpaceConstraint, Plane, Sphere,
                          paper_constraint_a, paper_constraint_b)
from .closed_loop import simulate
from .faults import FaultSet, make_fault, paper_fault_a, paper_fault_b
from .results import Result
from .scenario import Scenario, load_scenario, paper_scenario, with_overrides
from .modules import load_kit
from .robot import Robot
from .simulator import Simulator, SimulatorParams, StepRecord
from .validation import validate_urdf

__version__ = "0.1.0"

__all__ = [
    "errors", "assemble", "load_assembly", "load_kit", "Robot", "validate_urdf",
    "Plane", "Sphere", "Cylinder", "ConstraintStack", "JointSpaceConstraint",
    "paper_constraint_a", "paper_constraint_b",
    "FaultSet", "make_fault", "paper_fault_a", "paper_fault_b",
    "Simulator", "SimulatorParams", "StepRecord",
    "Scenario", "load_scenario", "paper_scenario", "with_overrides", "simulate", "Result", "__version__",
]

"""Design for fault tolerance: rank module chains for a task by how well they survive each actuator fault.

A design task (TOML, ``docs/design.md``; :mod:`ftpf.design.task`) gives the surface and the
task-space path, the force, the duration, the kit (or a subset), the chain limits and the fault
set. :func:`run_design` enumerates the connector-compatible chains
(:mod:`ftpf.design.enumerate`), rejects the infeasible ones before any simulation
(:mod:`ftpf.design.filters`: IK on the constraint along the path, singular paths, static torque
beyond the effort limits; duplicates), simulates the survivors' fault campaign on Dask through
:mod:`ftpf.campaign` (resumable, on a running cluster too), ranks them
(:mod:`ftpf.design.rank`: worst and median post-fault errors, share survived, torque margin,
mass, joints, a Pareto front) and writes the outputs (:mod:`ftpf.design.report`). For spaces too
large to enumerate, ``search.method = "optuna"`` searches them (:mod:`ftpf.design.search`).
"""

from .enumerate import Candidate, Enumeration, enumerate_chains
from .filters import REASONS, Screening, screen
from .rank import ChainScore, loss, pareto_front, rank
from .search import DesignOutcome, run_design
from .task import DesignTask, load_task, task_from_dict

__all__ = ["DesignTask", "load_task", "task_from_dict", "Candidate", "Enumeration", "enumerate_chains",
           "Screening", "screen", "REASONS", "ChainScore", "rank", "pareto_front", "loss", "DesignOutcome",
           "run_design"]

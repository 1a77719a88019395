"""Exceptions of ftpf.

Every error a user can cause is an :class:`FtpfError` that also subclasses the matching
builtin (``ValueError`` for bad input, ``RuntimeError`` for a failure during a run), so plain
``except ValueError`` keeps working. Messages say what was wrong, where, and give a hint:
``"<where>: <what>. Hint: <hint>"``; the parts are kept as attributes too.
"""

from __future__ import annotations

__all__ = [
    "FtpfError",
    "CampaignError",
    "DesignError",
    "DiagnosisError",
    "ModelError",
    "AssemblyError",
    "DimensionError",
    "ConstraintError",
    "FaultError",
    "SimulationError",
    "ScenarioError",
    "VisualizationError",
    "OutputError",
    "RealtimeError",
]


class FtpfError(Exception):
    """Base class of every ftpf error.

    Parameters
    ----------
    what : str
        What was wrong (expected vs found).
    where : str, optional
        Where it was found: a file and element, a module index, a joint name, a time.
    hint : str, optional
        What the user can do about it.
    """

    def __init__(self, what: str, *, where: str | None = None, hint: str | None = None):
        self.what = what
        self.where = where
        self.hint = hint
        msg = what if where is None else f"{where}: {what}"
        if hint:
            msg = f"{msg}. Hint: {hint}"
        super().__init__(msg)


class ModelError(FtpfError, ValueError):
    """A robot description (URDF, module) that is unreadable or physically impossible."""


class AssemblyError(FtpfError, ValueError):
    """A chain of modules that cannot be joined into a robot."""


class DimensionError(FtpfError, ValueError):
    """An array of the wrong size or with non-finite entries at an API boundary."""


class ConstraintError(FtpfError, ValueError):
    """A constraint environment that is ill-defined (unknown frame, zero normal, ...)."""


class FaultError(FtpfError, ValueError):
    """An actuator-fault specification that is invalid (unknown kind, negative onset, ...)."""


class ScenarioError(FtpfError, ValueError):
    """A scenario file or override that does not fit the scenario schema."""


class SimulationError(FtpfError, RuntimeError):
    """A failure during a simulation (singular constraint Jacobian, non-finite state, ...)."""


class VisualizationError(FtpfError, RuntimeError):
    """The viewer could not be started or the scene could not be built."""


class CampaignError(FtpfError, ValueError):
    """A campaign file, or a campaign output folder, that cannot be used as asked."""


class DesignError(FtpfError, ValueError):
    """A design task (``ftpf design``: the chains, the path, the fault set) that cannot be searched
    as asked, or a design output folder that holds another task's search."""


class DiagnosisError(FtpfError, ValueError):
    """A run, a calibration or a setting the fault diagnosis cannot use."""


class OutputError(FtpfError, OSError):
    """An output that cannot be written where it was asked: a folder where a file is wanted (or
    the reverse), a parent that does not exist or cannot be written, a full disk."""


class RealtimeError(FtpfError, ValueError):
    """A real-time setting this process cannot be given as asked: a core it may not run on, a
    scheduler priority out of the system's range."""

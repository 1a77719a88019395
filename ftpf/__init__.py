"""ftpf: fault-tolerant position-force control of constrained reconfigurable manipulators.

The public API is curated here; each topic lives in its own module (see docs/architecture.md).
"""

from . import errors
from .assembly import assemble, load_assembly
from .modules import load_kit
from .robot import Robot
from .validation import validate_urdf

__version__ = "0.1.0"

__all__ = ["errors", "assemble", "load_assembly", "load_kit", "Robot", "validate_urdf", "__version__"]

"""What every settings class is built from: checked fields with the messages that name the
dotted key (:mod:`.fields`) and array shapes checked at the boundary (:mod:`.shapes`).
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

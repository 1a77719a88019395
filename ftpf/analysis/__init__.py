"""What a run is worth: metrics (:mod:`.metrics`), the report against the paper's claims
(:mod:`.report`) and the paper's figures (:mod:`.plots`).
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

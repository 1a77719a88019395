"""What a closed-loop run is made of, shared by both backends: the scenario's objects
(:mod:`.build`), the digital control grid and delay (:mod:`.digital`), measurement noise
(:mod:`.noise`) and filters (:mod:`.filtering`), the log and the :class:`~ftpf.results.Result`
assembly (:mod:`.log`), and the limit violations checked after a run (:mod:`.violations`).
:func:`ftpf.simulate` (:mod:`ftpf.closed_loop`) runs it, on the compiled loop
(:mod:`ftpf.compiled`) or the Python reference.
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

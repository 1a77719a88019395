"""The decorator of the compiled kernels that allocate nothing.

``kernel`` compiles without numba's reference counting (its private ``_nrt=False`` option):
with it, every array a call receives, alone or inside a tuple, costs an atomic increment
and decrement, and the loop's kernels take the model and work arrays as tuples of some
twenty arrays. Measured on paper A: the constraint call went from 685 ns to tens of ns. A
``kernel`` cannot allocate (numba refuses to compile one that does); the functions that
allocate the work arrays once per run (``chain_data``, ``plant_data``, ``run``...) keep
``njit``.
"""

from __future__ import annotations

from numba import njit

kernel = njit(cache=True, _nrt=False)

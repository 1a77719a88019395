"""The decorator of the compiled kernels that allocate nothing.

``kernel`` compiles without numba's reference counting (its private ``_nrt=False`` option):
with it, every array a call receives, alone or inside a tuple, costs an atomic increment
and decrement, and the loop's kernels take the model and work arrays as tuples of some
twenty arrays. Measured on paper A: the constraint call went from 685 ns to 31 ns. A
``kernel`` cannot allocate (numba refuses to compile one that does); the functions that
allocate the work arrays once per run (``chain_data``, ``plant_data``, ``run``...) keep
``njit``. Should a numba release drop the private option, ``kernel`` is plain ``njit``:
the same results, with the reference counting's cost.
"""

from __future__ import annotations

from numba import njit

try:
    from numba.core.cpu import CPUTargetOptions

    NO_REFCOUNT = hasattr(CPUTargetOptions, "_nrt")
except ImportError:  # numba moved its internals
    NO_REFCOUNT = False

#: error_model="numpy": a division by zero gives inf or NaN, as in numpy, which the loop's
#: finiteness checks then report, instead of raising ZeroDivisionError from inside a kernel.
kernel = njit(cache=True, _nrt=False, error_model="numpy") if NO_REFCOUNT else \
    njit(cache=True, error_model="numpy")

#: a ``kernel`` that numba inlines into its callers (its own ``inline="always"``, at the level
#: of numba's IR): for the small kernels called several times a tick with the large records
#: (the plant's work, the chain data). A call that is not inlined copies every array of every
#: record it is given (some 40 arrays of 7 to 11 words for the plant's work): 60 to 80 ns a
#: call, more than the arithmetic of most of them on a 2-joint arm.
inline_kernel = njit(cache=True, _nrt=False, error_model="numpy", inline="always") if NO_REFCOUNT else \
    njit(cache=True, error_model="numpy", inline="always")

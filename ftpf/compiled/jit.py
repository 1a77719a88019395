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

import hashlib
import os
from pathlib import Path

import numba
from numba import njit


def _cache_dir() -> str | None:
    """Where numba keeps ftpf's compiled kernels: a folder named after a hash of ftpf's
    sources, under ``$NUMBA_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/ftpf`` (default
    ``~/.cache/ftpf``). numba keys its cache by each function's own file only, so a kernel
    that inlines one from another module (the law inlines the critic's update) would load a
    stale build after that module changed, silently, and a record class that moved module
    makes the old index unreadable; a folder per version of the sources avoids both. None
    (numba's default, ``__pycache__``) when the folder cannot be created. Old folders can be
    deleted at any time."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "ftpf")
    folder = os.path.join(base, f"kernels-{digest.hexdigest()[:16]}")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK) else None


#: set before any ftpf kernel is decorated (every kernel module imports this one first);
#: numba reads it when a function's cache is created
CACHE_DIR = _cache_dir()
if CACHE_DIR is not None:
    numba.config.CACHE_DIR = CACHE_DIR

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

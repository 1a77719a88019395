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

import ast
import hashlib
import os
import re
import sys
from pathlib import Path

import numba
import numba.core.event
from numba import njit

from .._io import cache_home


def kernel_sources(root: Path | None = None) -> list[Path]:
    """The ftpf source files the compiled kernels are built from: every module that defines
    a kernel (imports this module) and, transitively, every ftpf module those import (a
    kernel freezes the globals it reads, constants included, at compile time). The command
    line, figures, viewer, reports and campaigns are not among them, so a change there does
    not recompile anything."""
    root = root or Path(__file__).resolve().parents[2]
    package = root / "ftpf"
    modules = {p.relative_to(root).with_suffix("").as_posix().replace("/", "."): p
               for p in package.rglob("*.py")}
    todo = [p for p in modules.values()
            if p.name != "jit.py" and re.search(r"^\s*from \.+(compiled\.)?jit import", p.read_text(), re.M)]
    todo.append(Path(__file__).resolve())
    seen: dict[Path, None] = {}
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen[path] = None
        name = path.relative_to(root).with_suffix("").as_posix().replace("/", ".")
        package_name = name if path.name == "__init__.py" else name.rpartition(".")[0]
        package_name = package_name.removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package_name.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                names = [f"{target}.{a.name}" for a in node.names]
                candidates = names if node.module is None else [target] + names
                for c in candidates:
                    for key in (c, f"{c}.__init__"):
                        if key in modules:
                            todo.append(modules[key])
    return sorted(seen)


def _cache_dir() -> str | None:
    """Where numba keeps ftpf's compiled kernels: a folder named after a hash of the kernels'
    sources (:func:`kernel_sources`), under ``$NUMBA_CACHE_DIR`` when set, else
    ``$XDG_CACHE_HOME/ftpf`` (default ``~/.cache/ftpf``). numba keys its cache by each
    function's own file only, so a kernel that inlines one from another module (the law
    inlines the critic's update) would load a stale build after that module changed,
    silently, and a record class that moved module makes the old index unreadable; a folder
    per version of the sources avoids both. None (numba's default, ``__pycache__``) when the
    folder cannot be created. Old folders can be deleted at any time."""
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha1()
    for path in kernel_sources(root):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or str(cache_home())
    folder = os.path.join(base, f"kernels-{digest.hexdigest()[:16]}")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK) else None


class _CompileNotice(numba.core.event.Listener):
    """Says once per process, on standard error, that the kernels are being compiled: numba
    announces a compile only on a cache miss, so a run that loads them says nothing."""

    def __init__(self):
        self.said = False

    def on_start(self, event):
        dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not self.said and module.startswith("ftpf."):
            self.said = True
            where = f" into {CACHE_DIR}" if CACHE_DIR else ""
            print(f"ftpf: compiling the kernels once{where} (about a minute per controller; "
                  f"later runs load them)", file=sys.stderr, flush=True)

    def on_end(self, event):
        pass


#: set before any ftpf kernel is decorated (every kernel module imports this one first);
#: numba reads it when a function's cache is created
CACHE_DIR = _cache_dir()
if CACHE_DIR is not None:
    numba.config.CACHE_DIR = CACHE_DIR

#: the one listener of the process (kept so that a test can reset it)
COMPILE_NOTICE = _CompileNotice()
numba.core.event.register("numba:compile", COMPILE_NOTICE)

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

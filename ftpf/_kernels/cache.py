"""The kernel cache: a folder per version of the kernels' sources (:func:`cache_dir`), found
by following the imports of the modules that define kernels (:func:`kernel_sources`), and its
upkeep (:func:`kernel_folders`, :func:`prune_kernel_folders`, ``ftpf cache``).

This module defines no kernel and imports none of ftpf's kernel modules, so that the command
line can manage the cache without becoming one of the kernels' sources.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

from .._io import cache_home

__all__ = ["kernel_sources", "cache_dir", "kernel_folders", "prune_kernel_folders", "KEEP_KERNEL_FOLDERS"]

#: a relative import (``from .x import a, b`` or with the names in parentheses over lines):
#: what :func:`kernel_sources` follows. A regular expression, not a parse: parsing every
#: module on each import cost a quarter of a second.
_RELATIVE_IMPORT = re.compile(r"^[ \t]*from[ \t]+(\.+)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)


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
            if p.name != "jit.py" and re.search(r"^\s*from \.+(_kernels\.)?jit import", p.read_text(), re.M)]
    todo.append(Path(__file__).resolve().with_name("jit.py"))
    seen: dict[Path, None] = {}
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen[path] = None
        name = path.relative_to(root).with_suffix("").as_posix().replace("/", ".")
        package_name = name if path.name == "__init__.py" else name.rpartition(".")[0]
        package_name = package_name.removesuffix(".__init__")
        text = path.read_text()
        for dots, module, names in _RELATIVE_IMPORT.findall(text):
            base = package_name.split(".")
            base = base[:len(base) - len(dots) + 1]
            target = ".".join(base + ([module] if module else []))
            names = re.sub(r"#[^\n]*", "", names).strip("() \n").split(",")
            names = [f"{target}.{n.split()[0]}" for n in names if n.strip()]
            for c in (names if not module else [target] + names):
                for key in (c, f"{c}.__init__"):
                    if key in modules:
                        todo.append(modules[key])
    return sorted(seen)


#: kernel folders (``kernels-<hash>``, one per version of the sources) kept besides the
#: current one, the most recently used first; older ones are removed when a new version
#: compiles its first kernel folder (``ftpf cache`` lists and clears them)
KEEP_KERNEL_FOLDERS = 3


def kernel_folders(base: Path | None = None) -> list[Path]:
    """The kernel folders under ``base`` (default: where :func:`cache_dir` puts them), the
    most recently used first (a run marks its folder as used when it imports the kernels)."""
    base = Path(base) if base is not None else _cache_base()
    try:
        found = [p for p in base.iterdir() if p.is_dir() and p.name.startswith("kernels-")]
    except OSError:
        return []
    return sorted(found, key=lambda p: p.stat().st_mtime, reverse=True)


def prune_kernel_folders(current: Path | None, keep: int = KEEP_KERNEL_FOLDERS, base: Path | None = None) -> list[Path]:
    """Remove the kernel folders beyond the ``keep`` most recently used, never ``current``;
    returns those removed (a folder another process still uses is only compiled again there)."""
    others = [p for p in kernel_folders(base) if current is None or p.resolve() != Path(current).resolve()]
    removed = []
    for path in others[keep:]:
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def _cache_base() -> Path:
    return Path(os.environ.get("NUMBA_CACHE_DIR") or cache_home())


def cache_dir() -> str | None:
    """Where numba keeps ftpf's compiled kernels: a folder named after a hash of the kernels'
    sources (:func:`kernel_sources`), under ``$NUMBA_CACHE_DIR`` when set, else
    ``$XDG_CACHE_HOME/ftpf`` (default ``~/.cache/ftpf``). numba keys its cache by each
    function's own file only, so a kernel that inlines one from another module (the law
    inlines the critic's update) would load a stale build after that module changed,
    silently, and a record class that moved module makes the old index unreadable; a folder
    per version of the sources avoids both. None (numba's default, ``__pycache__``) when the
    folder cannot be created. Old folders can be deleted at any time; a new one prunes all but
    the :data:`KEEP_KERNEL_FOLDERS` most recently used (:func:`prune_kernel_folders`)."""
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha1()
    for path in kernel_sources(root):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    folder = os.path.join(str(_cache_base()), f"kernels-{digest.hexdigest()[:16]}")
    new = not os.path.isdir(folder)
    try:
        os.makedirs(folder, exist_ok=True)
        os.utime(folder)  # used now: the pruning keeps the most recently used
    except OSError:
        return None
    if new:
        prune_kernel_folders(Path(folder))
    return folder if os.access(folder, os.W_OK) else None



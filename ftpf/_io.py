"""Atomic file writes: a temporary file in the same folder, then a rename (nothing half-written).

The temporary file is hidden and ends in ``.tmp`` (``.NAME.<pid>.tmp``), so a kill before the
rename leaves nothing that a glob for the real files (``*.npz``, ``*.png``) would pick up; it is
removed when the write fails, and the next write of the same file removes those a killed
process left.
"""

from __future__ import annotations

import os
from glob import escape as glob_escape
from pathlib import Path
from typing import BinaryIO, Callable

from .errors import OutputError

__all__ = ["atomic_write", "atomic_write_text", "output_folder"]


def _refused(path: Path, exc: OSError, what: str) -> OutputError:
    reason = exc.strerror or type(exc).__name__
    blocked = next((p for p in [path, *path.parents] if p.exists() and not p.is_dir()), None)
    if isinstance(exc, IsADirectoryError) or (what == "file" and path.is_dir()):
        hint = "give a file name, not a folder"
    elif blocked is not None and blocked != path:
        hint = f"{blocked} is a file, so no folder can be made inside it"
    elif isinstance(exc, PermissionError):
        hint = "choose a folder you can write to"
    else:
        hint = "check the path and the free space"
    return OutputError(f"cannot write this {what} ({reason})", where=str(path), hint=hint)


def read_toml(path, error: type) -> dict:
    """The table of the TOML file at ``path``; an ``error`` (an :mod:`ftpf.errors` class) naming
    the file when it is not valid TOML or not UTF-8 text."""
    import tomllib

    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"not valid TOML ({exc})", where=str(path), hint="check the syntax") from None
    except UnicodeDecodeError as exc:
        raise error(f"not a text file in UTF-8 (byte {exc.object[exc.start]:#04x} at offset {exc.start})",
                    where=str(path), hint="TOML files are UTF-8 text") from None


def cache_home() -> Path:
    """ftpf's cache folder: ``$XDG_CACHE_HOME/ftpf`` (default ``~/.cache/ftpf``): the compiled
    kernels (unless ``$NUMBA_CACHE_DIR``) and the robots of saved runs."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ftpf"


def output_folder(path) -> Path:
    """``path`` as a folder for outputs, made if missing; an :class:`OutputError` naming it
    when it is a file or cannot be made."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError("is a file, not a folder", where=str(path),
                          hint="give a folder for the outputs (or remove the file)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _refused(path, exc, "folder") from None
    if not os.access(path, os.W_OK):
        raise OutputError("cannot write into this folder (permission denied)", where=str(path),
                          hint="choose a folder you can write to")
    return path


def atomic_write(path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` atomically: ``write(fh)`` fills a temporary binary file beside it, which
    then replaces ``path`` in one rename; a path that cannot be written is an
    :class:`~ftpf.errors.OutputError` naming it."""
    path = Path(path)
    if path.is_dir():
        raise OutputError("is a folder; a file is wanted here", where=str(path),
                          hint="give a file name, not a folder")
    output_folder(path.parent)
    _remove_stale(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())  # the data on disk before the rename makes it visible
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _refused(path, exc, "file") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _remove_stale(path: Path) -> None:
    """Remove the temporary files a killed writer left beside ``path`` (their process is gone)."""
    for tmp in path.parent.glob(f".{glob_escape(path.name)}.*.tmp"):
        pid = tmp.name[len(path.name) + 2:-4]
        if pid.isdigit() and not _alive(int(pid)):
            tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process, or no such call: leave its file alone
        return True
    return True


def atomic_write_text(path, text: str) -> Path:
    return atomic_write(path, lambda fh: fh.write(text.encode()))

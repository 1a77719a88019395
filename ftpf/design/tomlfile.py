"""A small TOML writer for the files a design writes (scenarios, assemblies, its campaign).

Only what those files hold: tables of strings, booleans, finite numbers, lists and inline
tables. Floats are written with ``repr`` so that they read back bit for bit.
"""

from __future__ import annotations

import json
import math

from ..errors import DesignError

__all__ = ["dumps"]


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "inf" if v > 0 else "-inf" if v < 0 else "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise DesignError(f"cannot write {v!r} ({type(v).__name__}) to TOML", where="design output",
                      hint="a value of the task is not a string, number, list or table")


def dumps(data: dict, *, header: str = "") -> str:
    """TOML text of ``data``: plain keys first, then one ``[table]`` per nested dict (dotted
    names for deeper ones); ``header`` lines become comments at the top."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def emit(table: dict, prefix: str):
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        nested = {k: v for k, v in table.items() if isinstance(v, dict)}
        if prefix and (plain or not nested):
            lines.append("")
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in nested.items():
            emit(v, f"{prefix}.{_key(k)}" if prefix else _key(k))

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"

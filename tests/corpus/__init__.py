"""Shared pieces of the reliability corpus (tests/test_malformed_inputs.py,
tests/scenario/test_fuzz.py, tests/run/test_kills.py): a small TOML writer for the files the tests
make, and a valid two-joint URDF that each malformed-URDF case breaks in one place.

The TOML writer covers what the corpus writes: strings, booleans, integers, floats (``nan``,
``inf``), dates, lists and tables (nested tables as ``[a.b]`` sections, tables inside lists as
inline tables). ``tomllib`` reads back exactly what was given (checked by the fuzz tests).
"""

from __future__ import annotations

import datetime
import math

__all__ = ["ARM_URDF", "dumps", "merge", "string", "value"]


def string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters (DEL too) escaped, every
    other character as it is (TOML has no escape for a lone surrogate half)."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def value(v) -> str:
    """One TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return string(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, (datetime.date, datetime.time)):  # datetime.datetime is a date
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{string(str(k))} = {value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {v!r}")


def dumps(data: dict) -> str:
    """A TOML document for ``data``: its plain keys first, then one section per nested table."""
    lines: list[str] = []

    def section(table: dict, prefix: str) -> None:
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in table.items() if isinstance(v, dict)}
        if prefix and (plain or not tables):
            lines.append(f"[{prefix}]")
        lines.extend(f"{string(str(k))} = {value(v)}" for k, v in plain.items())
        for k, v in tables.items():
            section(v, f"{prefix}.{string(str(k))}" if prefix else string(str(k)))

    section(data, "")
    return "\n".join(lines) + "\n"


def merge(base: dict, changes: dict) -> dict:
    """``base`` with ``changes`` merged in, table by table (a value of ``None`` removes the key)."""
    out = dict(base)
    for k, v in changes.items():
        if v is None:
            out.pop(k, None)
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


#: A valid planar two-joint arm (2 kg and 1 kg links, one drawn as a cylinder); every malformed
#: URDF of the corpus is this text with one thing broken.
ARM_URDF = """<?xml version="1.0"?>
<robot name="corpus_arm">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.25 0 0"/><mass value="2"/>
      <inertia ixx="0.002" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry></visual>
    <collision><origin xyz="0.25 0 0" rpy="0 1.5708 0"/>
      <geometry><box size="0.5 0.06 0.06"/></geometry></collision>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/>
      <inertia ixx="0.001" iyy="0.013" izz="0.013" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="30" velocity="3"/>
  </joint>
</robot>
"""

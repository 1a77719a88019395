"""Checked settings: the one definition of each setting of ftpf.

Every class of settings (a controller's gains, a scenario section) is a frozen dataclass whose
fields carry their allowed form in their metadata: a range (``gt`` / ``ge``, each value of a
per-joint ``vector``), a set of ``choices``, a list of ``numbers`` (of a given ``length``, a
non-zero ``direction``), a list of ``strings``, a ``joint`` (an index or a joint name). The
trailing comment of each field gives its unit and meaning (``ftpf keys`` renders them). A
class that derives from :class:`Checked` checks and normalises every field when it is made,
from a file or in Python: a value of the wrong type or outside its range raises a
:class:`~ftpf.errors.ScenarioError` naming the setting (its dotted key when read from a
scenario file), the value and the allowed range. Fields marked ``internal`` are set by ftpf,
not by a scenario file (they are not scenario keys); a ``count`` (a size such as the number of
joints) has no default. A component's settings that hold arrays sized from the robot (a
filter's coefficients, the friction table) check them with :func:`check_array`, which raises
the same messages.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import field

import numpy as np

from ..errors import ScenarioError

__all__ = ["setting", "positive", "nonnegative", "numbers", "vector3", "joint", "names", "choice", "internal",
           "count", "coerce", "check_value", "check_array", "Checked", "is_internal"]

_HINT = "every key's unit and range: `ftpf keys` (docs/scenario-keys.md)"


def setting(default, *, gt=None, ge=None, le=None, vector: bool = False):
    """A field with its allowed range: > ``gt`` or >= ``ge``, and <= ``le`` (each value of a
    ``vector`` field, which takes a scalar or one value per joint)."""
    return field(default=default, metadata={"gt": gt, "ge": ge, "le": le, "vector": vector})


def positive(default, vector: bool = False):
    return setting(default, gt=0.0, vector=vector)


def nonnegative(default, vector: bool = False):
    return setting(default, ge=0.0, vector=vector)


def choice(default: str, options: tuple[str, ...]):
    """A field taking one of ``options``."""
    return field(default=default, metadata={"choices": tuple(options)})


def numbers(default: tuple = ()):
    """A field holding a list of numbers (a direction, a configuration, weights)."""
    return field(default=default, metadata={"numbers": True})


def vector3(default: tuple, *, direction: bool = False):
    """A field holding 3 numbers (a point or offset in m; ``direction``: a direction, not zero)."""
    return field(default=default, metadata={"numbers": True, "length": 3, "direction": direction})


def joint(default: int = 0):
    """A field naming one joint: its 0-based velocity index (>= 0) or its name in the model
    (resolved by :meth:`ftpf.model.robot.Robot.dof_index` when the scenario is built)."""
    return field(default=default, metadata={"ge": 0, "joint": True})


def names(default: tuple = ()):
    """A field holding a list of names (strings)."""
    return field(default=default, metadata={"strings": True})


def count(*, ge: int = 1):
    """A field holding a size (an integer >= ``ge``, e.g. the number of joints), with no default:
    ftpf sets it from the robot."""
    return field(metadata={"ge": ge, "count": True})


def internal(**kw):
    """A field set by ftpf, not a scenario key (``default`` or ``default_factory`` in ``kw``)."""
    return field(metadata={"internal": True}, **kw)


def is_internal(f: dataclasses.Field) -> bool:
    return bool(f.metadata.get("internal"))


def coerce(value, default, path: str, vector: bool = False, numbers: bool = False, joint: bool = False):
    """``value`` converted to the type of the field's default (``vector``: a float field that
    also takes a list of floats, one per joint; ``numbers``: a list of numbers; ``joint``: an
    index or a joint name)."""
    if vector and isinstance(value, (list, tuple)):
        return tuple(coerce(v, 0.0, f"{path}[{i}]") for i, v in enumerate(value))
    if joint and isinstance(value, str) and value:
        return value  # a joint name, resolved against the robot when built
    if isinstance(default, bool):
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise ScenarioError(f"{path} = {value!r} must be true or false", where="scenario", hint="a boolean")
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) and not (
                isinstance(value, float) and value.is_integer()):
            raise ScenarioError(f"{path} = {value!r} must be an integer", where="scenario", hint="e.g. 4")
        return int(value)
    if isinstance(default, float):
        try:
            out = float(value)
        except (TypeError, ValueError):
            raise ScenarioError(f"{path} = {value!r} must be a number", where="scenario", hint=_HINT) from None
        if isinstance(value, bool) or not math.isfinite(out):
            raise ScenarioError(f"{path} = {value!r} must be a finite number", where="scenario",
                                hint="NaN and Inf are not valid settings")
        return out
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(f"{path} = {value!r} must be a string", where="scenario", hint='quote it')
        return value
    if isinstance(default, tuple):
        if isinstance(value, dict) and not numbers:
            return tuple(sorted(value.items()))
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{path} = {value!r} must be a list", where="scenario", hint="e.g. [1, 0, 0]")
        if numbers:
            return tuple(coerce(v, 0.0, f"{path}[{i}]") for i, v in enumerate(value))
        return tuple(dict(v) if isinstance(v, dict) else v for v in value)
    return value


def check_value(value, f: dataclasses.Field, key: str) -> None:
    """Raise :class:`ScenarioError` naming ``key`` unless ``value`` has the form and lies in
    the range of the field ``f`` (its metadata)."""
    _check_shape(value, f, key)
    options = f.metadata.get("choices")
    if options is not None and value not in options:
        raise ScenarioError(f"{key} = {value!r} is not one of {list(options)}", where="scenario", hint=_HINT)
    gt, ge, le = f.metadata.get("gt"), f.metadata.get("ge"), f.metadata.get("le")
    if gt is None and ge is None and le is None:
        return
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            continue  # the type is coerce's to check
        if (gt is not None and not v > gt) or (ge is not None and not v >= ge) or (le is not None and not v <= le):
            bound = ", ".join(b for b in (f"> {gt:g}" if gt is not None else "", f">= {ge:g}" if ge is not None else "",
                                          f"<= {le:g}" if le is not None else "") if b)
            raise ScenarioError(f"{key} = {value!r} is out of range: it must be {bound}", where="scenario",
                                hint=_HINT)


def check_array(value, key: str, *, size: int | None = None, scalar: bool = False, gt=None, ge=None,
                le=None) -> np.ndarray:
    """``value`` as a finite float vector (a read-only copy), checked as a field of
    :class:`Checked` is and with its messages (:class:`ScenarioError` naming ``key``): each
    entry a finite number, ``size`` entries (``scalar``: or one, broadcast to ``size``), each
    in the range ``gt`` / ``ge`` / ``le``."""
    raw = value.tolist() if isinstance(value, np.ndarray) else value
    bounds = field(metadata={"gt": gt, "ge": ge, "le": le})
    if isinstance(raw, (list, tuple)):
        values = coerce(raw, (), key, numbers=True)
    elif scalar:
        one = coerce(raw, 0.0, key)
        check_value(one, bounds, key)  # a scalar's message shows the scalar
        values = (one,) * (size or 1)
    else:
        raise ScenarioError(f"{key} = {value!r} must be a list", where="scenario", hint="e.g. [1, 0, 0]")
    if size is not None and len(values) != size:
        expected = f"1 or {size}" if scalar else f"{size}"
        raise ScenarioError(f"{key} = {list(values)!r} has {len(values)} value(s), expected {expected}",
                            where="scenario", hint="one value per joint (or channel), sized from the robot")
    check_value(values, bounds, key)
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


def _check_shape(value, f: dataclasses.Field, key: str) -> None:
    """The checks of a field's form beyond its type (:func:`coerce`'s): a 3-vector's length and
    a direction's non-zero length (``length``, ``direction``), a list of names (``strings``),
    a table of switches (``table``), fault tables, each kind a name (``faults``)."""
    meta = f.metadata
    if not isinstance(value, tuple):
        return
    n = meta.get("length")
    if n is not None:
        if len(value) != n:
            raise ScenarioError(f"{key} = {list(value)!r} has {len(value)} value(s), expected {n}", where="scenario",
                                hint="x, y, z in m" if not meta.get("direction") else "a direction x, y, z, e.g. [0, 1, 0]")
        nums = [v for v in value if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)]
        if meta.get("direction") and len(nums) == n and not any(v != 0 for v in nums):
            raise ScenarioError(f"{key} = {list(value)!r} is a zero vector: a direction needs a length",
                                where="scenario", hint="give a direction such as [0, 1, 0] (it is normalised)")
    if meta.get("strings"):
        for i, v in enumerate(value):
            if not isinstance(v, str):
                raise ScenarioError(f"{key}[{i}] = {v!r} must be a string", where="scenario",
                                    hint='a list of names, e.g. ["panda_finger_joint1"]')
            if v in value[:i]:
                raise ScenarioError(f"{key} = {list(value)!r} names {v!r} twice", where="scenario",
                                    hint="name each one once")
    if meta.get("table") and not all(isinstance(v, tuple) and len(v) == 2 and isinstance(v[0], str) for v in value):
        raise ScenarioError(f"{key} = {list(value)!r} must be a table of name = value", where="scenario",
                            hint=f'write [{key}] then e.g. motion_ff = "nominal"')
    if meta.get("faults"):
        for i, v in enumerate(value):
            if not isinstance(v, dict):
                raise ScenarioError(f"{key}[{i}] = {v!r} must be a table", where="scenario",
                                    hint='a fault table, e.g. {kind = "step", joint = 0, value = 2.0, onset = 10.0}')
            if "kind" in v and not isinstance(v["kind"], str):
                raise ScenarioError(f"{key}[{i}].kind = {v['kind']!r} must be a string", where="scenario",
                                    hint='the name of a fault kind, e.g. kind = "step" (ftpf.plant.faults.FAULT_KINDS)')


def _default(f: dataclasses.Field):
    return f.default if f.default is not dataclasses.MISSING else (
        f.default_factory() if f.default_factory is not dataclasses.MISSING else None)


class Checked:
    """Checks and normalises every field when the settings are made (a file's values are
    checked first with their dotted keys, as they are read): its type (that of its default),
    its form and its range; a ScenarioError names ``Class.field`` otherwise."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if is_internal(f):
                continue
            value, default = getattr(self, f.name), _default(f)
            key = f"{type(self).__name__}.{f.name}"
            if dataclasses.is_dataclass(default):
                if not isinstance(value, type(default)):
                    raise ScenarioError(f"{key} = {value!r} is not a {type(default).__name__}", where="scenario",
                                        hint=_HINT)
                continue
            meta = f.metadata
            if meta.get("count"):
                default = 0
            value = coerce(value, default, key, meta.get("vector", False), meta.get("numbers", False),
                           meta.get("joint", False))
            check_value(value, f, key)
            object.__setattr__(self, f.name, value)

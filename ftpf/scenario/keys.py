"""The reference of every scenario key, generated from the schema itself.

Each section of a scenario file is a frozen dataclass of :mod:`ftpf.scenario.schema` (the
controllers' sections are their own params, :class:`~ftpf.control.adp.ADPParams` and
:class:`~ftpf.control.baseline.BaselineParams`); each key is one of its fields (internal ones left
out), whose trailing comment gives its unit and meaning (a comment-only line indented deeper
than the field continues it; one at the field's indentation introduces the
fields after it). :func:`keys_markdown` renders them, with each field's default and allowed
range, as the page ``docs/scenario-keys.md`` (``ftpf keys`` prints it; a test checks that the
page is the generator's output, so the two cannot drift apart).
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import re
import textwrap
import tokenize
from dataclasses import dataclass

from ..errors import ScenarioError
from ..settings.fields import is_internal
from .schema import Scenario

__all__ = ["Key", "scenario_keys", "keys_markdown"]

#: A Sphinx role in a docstring (:class:`~a.b.C`, :func:`x`), shown as code: C, x.
_ROLE = re.compile(r":\w+:`(~?)([^`]+)`")


@dataclass(frozen=True)
class Key:
    """One scenario key: its dotted name, default (as TOML would write it), allowed range and
    its comment in the schema (unit first, where it has one)."""

    name: str
    default: str
    range: str
    doc: str


def _comments(cls) -> tuple[dict[str, str], dict[str, str]]:
    """(field -> its comment, field -> the group comment above it) from the class source."""
    source = textwrap.dedent(inspect.getsource(cls))
    docs, groups = {}, {}
    last, pending, field_indent = None, [], None
    line_of = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        line_of.setdefault(tok.start[0], []).append(tok)
    for number in sorted(line_of):
        toks = [t for t in line_of[number] if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT,
                                                            tokenize.DEDENT)]
        if not toks:
            continue
        first = toks[0]
        if first.type == tokenize.COMMENT:
            text = first.string.lstrip("#").strip()
            if last is not None and field_indent is not None and first.start[1] > field_indent:
                docs[last] = f"{docs.get(last, '')} {text}".strip()
            else:
                pending.append(text)
                last = None
            continue
        is_field = first.type == tokenize.NAME and len(toks) > 1 and toks[1].string == ":" and first.start[1] > 0
        if is_field and first.string in {f.name for f in dataclasses.fields(cls)}:
            last, field_indent = first.string, first.start[1]
            comment = next((t.string.lstrip("#").strip() for t in toks if t.type == tokenize.COMMENT), "")
            docs[last] = comment
            if pending:
                groups[last] = " ".join(pending)
                pending = []
        elif first.start[1] > 0:
            last = None
    return docs, groups


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _range(f: dataclasses.Field) -> str:
    meta = f.metadata
    if meta.get("choices"):
        return "one of " + ", ".join(f"`{c}`" for c in meta["choices"])
    if meta.get("joint"):
        return ">= 0, or a joint name"
    parts = []
    if meta.get("gt") is not None:
        parts.append(f"> {meta['gt']:g}")
    if meta.get("ge") is not None:
        parts.append(f">= {meta['ge']:g}")
    if meta.get("le") is not None:
        parts.append(f"<= {meta['le']:g}")
    text = ", ".join(parts)
    if meta.get("vector"):
        text = (text + " " if text else "") + "(a scalar or one per joint)"
    if meta.get("length"):
        text = (text + " " if text else "") + f"({meta['length']} numbers)"
    return text


def _is_section(f: dataclasses.Field) -> bool:
    return f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(f.default_factory)


def scenario_keys(cls=Scenario, prefix: str = "") -> list[tuple[str, type, list[Key], dict[str, str]]]:
    """(section name, its class, its keys, the group comments by key) for ``cls`` and every
    section below it, in the order of the schema; the top level's section name is ''."""
    docs, groups = _comments(cls)
    keys, below = [], []
    for f in dataclasses.fields(cls):
        if is_internal(f):
            continue
        name = f"{prefix}{f.name}"
        if _is_section(f):
            below += scenario_keys(f.default_factory, f"{name}.")
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        keys.append(Key(name, _toml(default), _range(f), docs.get(f.name, "")))
    sections = [(prefix.rstrip("."), cls, keys, {f"{prefix}{k}": v for k, v in groups.items()})] if keys else []
    return sections + below


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def keys_markdown(section: str = "") -> str:
    """The page ``docs/scenario-keys.md`` (with ``section``: only the sections whose dotted name
    starts with it, e.g. ``"controller.adp"``; ``"top"`` is the top level)."""

    sections = [s for s in scenario_keys() if (s[0] or "top").startswith(section)]
    if not sections:
        names = ["top"] + [s[0] for s in scenario_keys() if s[0]]
        raise ScenarioError(f"no scenario section '{section}'", where="ftpf keys", hint=f"one of {names}")
    out = ["# Scenario keys", "",
           "Every key of a scenario file (TOML), generated by `ftpf keys` from the settings classes",
           "themselves: `ftpf/scenario/schema.py`, and the controllers' own gains (`ADPParams` in",
           "`ftpf/control/adp.py`, `BaselineParams` in `ftpf/control/baseline.py`, written once, there).",
           "A key is written in its section (`[simulation]` then `duration = 20.0`) or",
           "given on the command line as a dotted override (`--set simulation.duration=20`). A value",
           "outside its range is refused before anything runs, with the dotted key, the value and",
           "the range. Units follow the key; `rad` for a prismatic joint reads `m` (and `N·m` reads `N`).",
           ""]
    for name, cls, keys, groups in sections:
        title = f"`[{name}]`" if name else "Top level"
        about = _ROLE.sub(lambda m: f"`{m.group(2).split('.')[-1] if m.group(1) else m.group(2)}`",
                          " ".join(inspect.cleandoc(cls.__doc__ or "").split()).replace("``", "`"))
        out += [f"## {title}", "", about, "",
                "| key | default | range | unit, meaning |", "|---|---|---|---|"]
        for key in keys:
            if key.name in groups:
                out.append(f"| *{_cell(groups[key.name])}* | | | |")
            out.append(f"| `{key.name}` | `{_cell(key.default)}` | {_cell(key.range)} | {_cell(key.doc)} |")
        out.append("")
    return "\n".join(out) + "\n"

"""A griffe extension of the documentation build (mkdocs.yml: the python handler's
``extensions``): the Sphinx roles of ftpf's docstrings, written as Markdown before
mkdocstrings renders them.

``:class:`~ftpf.x.Y```, ``:func:`f```, ``:meth:`Robot.from_urdf```, ``:data:`X```,
``:mod:`ftpf.viz```, ``:attr:``, ``:exc:``, ``:obj:`` (and ``:py:class:`` and so on, and the
``:role:`title <target>``` form) become a cross-reference to the target's entry in the API
pages, its text the target as code (``~`` keeps its last part only). A name without a module
path is looked up where the docstring is, as Python would (the object's members, its class,
its module and what the module imports). The reference is an optional one: a target that no
API page shows (a private helper, numpy, Pinocchio) is drawn as code, with no link and no
warning, so ``mkdocs build --strict`` stays clean. ````literal```` is Markdown already.
"""

from __future__ import annotations

import html
import re

import griffe

#: A role: ``:class:`...```, ``:py:meth:`...```; its text, or ``title <target>``.
ROLE = re.compile(r":(?:py:)?(class|func|meth|data|attr|mod|exc|obj|const|type):`([^`]+)`")
_TITLED = re.compile(r"^(.*?)\s*<([^<>]+)>$")


def _target(obj: griffe.Object, name: str) -> str:
    """The full path of ``name`` as seen from ``obj`` (``name`` itself when it is not found)."""
    name = name.strip().rstrip("()")
    if name.startswith("."):  # Sphinx's ".name": anywhere below the current module
        name = name.lstrip(".")
    head, _, rest = name.partition(".")
    try:
        path = obj.resolve(head)
    except (griffe.NameResolutionError, KeyError, AttributeError):
        return name
    return f"{path}.{rest}" if rest else path


def _markdown(obj: griffe.Object, match: re.Match) -> str:
    text = match[2].strip()
    titled = _TITLED.match(text)
    if titled:
        title, target = titled[1], titled[2]
    else:
        short = text.startswith("~")
        target = text.lstrip("~")
        title = target.rstrip("()").rsplit(".", 1)[-1] if short else target
    identifier = html.escape(_target(obj, target), quote=True)
    return f'<autoref identifier="{identifier}" optional><code>{html.escape(title)}</code></autoref>'


def _convert(obj: griffe.Object, text: str) -> str:
    return ROLE.sub(lambda m: _markdown(obj, m), text)


class RstRoles(griffe.Extension):
    """Rewrites the roles of every docstring of a package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        seen: set[int] = set()
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = _convert(obj, obj.docstring.value)
            stack.extend(member for member in obj.members.values() if not member.is_alias)

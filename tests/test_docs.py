"""The README's Python snippets and the examples run."""

from __future__ import annotations

import ast
import importlib.util
import io
import os
import re
import tokenize
from pathlib import Path

import pytest

from .conftest import REPO


def _claims(block: str) -> dict[int, object]:
    """line -> value of each line of ``block`` whose trailing comment is a Python literal: what the
    README says the expression on that line gives (``robot.nq, robot.nv  # 2, 2``)."""
    claims = {}
    for tok in tokenize.generate_tokens(io.StringIO(block).readline):
        if tok.type == tokenize.COMMENT:
            try:
                claims[tok.start[0]] = ast.literal_eval(tok.string.lstrip("#").strip())
            except (ValueError, SyntaxError):
                pass  # a comment in words
    return claims


def test_readme_python_blocks_run_end_to_end_as_written(monkeypatch):
    """The README's Python blocks, in order, in one session from the checkout's root (a later
    block uses what an earlier one imported): each statement runs, each expression whose comment
    is a literal gives that value, and every run a block makes succeeds."""
    from ftpf.results import Result

    monkeypatch.chdir(REPO)
    blocks = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    assert len(blocks) >= 2
    session: dict = {}
    checked = 0
    for number, block in enumerate(blocks):
        claims = _claims(block)
        for stmt in ast.parse(block).body:
            where = f"README.md, Python block {number}, line {stmt.lineno}"
            if isinstance(stmt, ast.Expr) and stmt.end_lineno in claims:
                got = eval(compile(ast.Expression(stmt.value), where, "eval"), session)
                assert got == claims[stmt.end_lineno], f"{where}: {got!r}, the README says {claims[stmt.end_lineno]!r}"
                checked += 1
            else:
                exec(compile(ast.Module([stmt], type_ignores=[]), where, "exec"), session)
        runs = [value for value in session.values() if isinstance(value, Result)]
        assert all(run.success for run in runs), [run.message for run in runs]
    assert checked and "arm" in session  # the claims were read; the in-memory arm's block ran


@pytest.mark.parametrize("path", sorted((REPO / "examples").glob("*.py")), ids=lambda p: p.name)
def test_example_runs(path, capsys):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--duration", "0.2"]) == 0
    assert capsys.readouterr().out.strip()


# ------------------------------------------------------------------ docs/corrections.md anchors
CORRECTIONS = REPO / "docs" / "corrections.md"
_ANCHOR = re.compile(r'<a id="([A-Za-z0-9_-]+)"></a>')
_CITED = re.compile(r"corrections\.md#([A-Za-z0-9_-]+)")
_MD_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _ignored_patterns() -> tuple[set[str], tuple[str, ...]]:
    """Directory names and file-name suffixes the repository's .gitignore excludes (build
    output, caches, runs), plus .git itself."""
    dirs, suffixes = {".git"}, []
    for line in (REPO / ".gitignore").read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name = line.rstrip("/")
        if name.startswith("*"):
            suffixes.append(name[1:])
        else:
            dirs.add(name)
    return dirs, tuple(suffixes)


def _repo_text_files():
    """(path, text) of every text file of the repository outside .git, .venv and what
    .gitignore excludes."""
    dirs, suffixes = _ignored_patterns()
    for root, subdirs, files in os.walk(REPO):
        subdirs[:] = sorted(d for d in subdirs if d not in dirs and not d.endswith(suffixes))
        for name in sorted(files):
            if name.endswith(suffixes):
                continue
            path = Path(root) / name
            data = path.read_bytes()
            if b"\0" in data:
                continue
            try:
                yield path, data.decode("utf-8")
            except UnicodeDecodeError:
                continue


def _corrections_anchors() -> set[str]:
    return set(_ANCHOR.findall(CORRECTIONS.read_text()))


def _heading_slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped, spaces to '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _md_anchors(path) -> set[str]:
    text = _FENCE.sub("", path.read_text())
    slugs = {_heading_slug(m) for m in re.findall(r"^#{1,6} (.+)$", text, re.M)}
    return slugs | set(_ANCHOR.findall(text))


def test_corrections_anchors_are_unique_and_kebab_case():
    anchors = _ANCHOR.findall(CORRECTIONS.read_text())
    assert anchors
    assert len(anchors) == len(set(anchors)), sorted(a for a in anchors if anchors.count(a) > 1)
    assert all(re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", a) for a in anchors), anchors


def test_every_cited_corrections_anchor_exists():
    """Every ``corrections.md#<anchor>`` cited anywhere in the repository (code, docs, examples,
    tests) is an explicit anchor of docs/corrections.md."""
    anchors = _corrections_anchors()
    missing = [f"{path.relative_to(REPO)}:{text.count(chr(10), 0, m.start()) + 1}: #{m.group(1)}"
               for path, text in _repo_text_files() for m in _CITED.finditer(text)
               if m.group(1) not in anchors]
    assert not missing, "anchors not in docs/corrections.md:\n" + "\n".join(missing)


@pytest.mark.parametrize("doc", sorted([REPO / "README.md", REPO / "robots" / "README.md",
                                        *(REPO / "docs").glob("*.md")]),
                         ids=lambda p: str(p.relative_to(REPO)))
def test_markdown_relative_links_resolve(doc):
    """Relative links of the Markdown docs point to existing files, and their #anchors to an
    explicit anchor or a heading of the target."""
    text = _FENCE.sub("", doc.read_text())
    broken = []
    for target in _MD_LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):
            continue  # http:, https:, mailto:
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / file_part).resolve() if file_part else doc
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _md_anchors(dest):
            broken.append(target)
    assert not broken, f"broken links in {doc.relative_to(REPO)}: {broken}"


#: References to material outside the repository (an internal note's numbering, an earlier
#: implementation, issue numbers, paths beside the checkout). Written so that this file does
#: not match itself.
_OUTSIDE_REFERENCES = (re.compile(r"\bSPE[C]\b"),
                       re.compile(r"\.\./shared/|\bthe protot[y]pe|\bissu[e] [0-9]", re.I))


def test_no_references_outside_the_repository():
    """The repository stands alone: the paper's inconsistencies and ftpf's corrections are
    cited as docs/corrections.md#<anchor>."""
    hits = [f"{path.relative_to(REPO)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
            for path, text in _repo_text_files() for pattern in _OUTSIDE_REFERENCES
            for m in pattern.finditer(text)]
    assert not hits, "\n".join(hits)

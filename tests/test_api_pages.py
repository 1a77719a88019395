"""The API pages render the docstrings' Sphinx roles: docs/hooks/rst_roles.py (a griffe
extension of the mkdocs build) turns each ``:class:`~ftpf.x.Y``` into an optional cross-reference
whose text is code, its target looked up where the docstring is; the built site holds no raw
role (with the ``docs`` extra only)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import pytest

from .conftest import REPO

griffe = pytest.importorskip("griffe", reason="the docs extra (pip install '.[docs]') is not installed")

#: A role as it would show raw: ``:class:`...``` in a docstring, ``:class:<code>...`` in a page.
RAW = re.compile(r":(?:py:)?(?:class|func|meth|data|attr|mod|exc|obj|const|type):(?:`|<code>)")
#: The extension as mkdocs.yml names it (from the repository's root), here by its absolute path.
EXTENSION = f"{REPO / 'docs' / 'hooks' / 'rst_roles.py'}:RstRoles"
#: mkdocs beside this Python (a venv with the docs extra), else on PATH.
MKDOCS = next((m for m in (os.path.join(os.path.dirname(sys.executable), "mkdocs"), shutil.which("mkdocs"))
               if m and os.path.exists(m)), None)


@pytest.fixture(scope="module")
def package():
    """ftpf as mkdocstrings reads it (statically), with the extension."""
    return griffe.load("ftpf", search_paths=[str(REPO)], extensions=griffe.load_extensions(EXTENSION),
                       resolve_aliases=False)


def _docstrings(obj, seen=None):
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if obj.docstring is not None:
        yield obj.path, obj.docstring.value
    for member in obj.members.values():
        if not member.is_alias:
            yield from _docstrings(member, seen)


def _ref(identifier: str, text: str) -> str:
    return f'<autoref identifier="{identifier}" optional><code>{text}</code></autoref>'


def test_every_role_of_every_docstring_is_rewritten(package):
    docstrings = dict(_docstrings(package))
    assert len(docstrings) > 300  # the whole package was read
    raw = {path: RAW.findall(text) for path, text in docstrings.items() if RAW.search(text)}
    assert raw == {}
    assert sum(text.count("<autoref ") for text in docstrings.values()) > 150


def test_a_role_names_its_target_as_python_would(package):
    html = package["viz"]["html"].docstring.value
    assert _ref("ftpf.viz.html.export_html", "export_html") in html  # a name of the same module
    assert _ref("ftpf.viz.base.RecordingWindow", "RecordingWindow") in html  # ~ftpf.x.Y: Y
    viz = package["viz"].docstring.value
    assert _ref("ftpf.viz.server.stop_viewer", "stop_viewer") in viz  # imported by the package
    assert _ref("ftpf.errors.VisualizationError", "VisualizationError") in viz


def test_a_title_and_an_unknown_name_are_kept(package):
    module = sys.modules.get("rst_roles") or _load_extension_module()
    obj = package["viz"]["html"]
    text = module._convert(obj, ":class:`the export <export_html>` and :func:`numpy.linalg.norm` and ``q``")
    assert text == (_ref("ftpf.viz.html.export_html", "the export") + " and "
                    + _ref("numpy.linalg.norm", "numpy.linalg.norm") + " and ``q``")


def _load_extension_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("rst_roles", REPO / "docs" / "hooks" / "rst_roles.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(MKDOCS is None, reason="mkdocs is not installed (pip install '.[docs]')")
def test_the_built_api_pages_hold_no_raw_role(tmp_path):
    """mkdocs build --strict: a reference to an object no page shows is code, not a warning."""
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": str(REPO)}
    done = subprocess.run([MKDOCS, "build", "--strict", "--site-dir", str(site)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    pages = {p.relative_to(site / "api").as_posix(): p.read_text() for p in (site / "api").rglob("*.html")}
    assert len(pages) >= 10
    assert {name: RAW.findall(text) for name, text in pages.items() if RAW.search(text)} == {}
    viewer = pages["viewer/index.html"]
    assert ('href="#ftpf.viz.server.start_viewer"><code>start_viewer</code></a>' in viewer)  # a link
    assert '<span title="ftpf.viz.server.stop_viewer"><code>stop_viewer</code></span>' in viewer  # no page: code
    assert not (site / "hooks").exists()  # the extension is not published

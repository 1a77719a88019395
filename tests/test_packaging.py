"""The wheel ships robots/ as ftpf/_robots: every kit and assembly file matches package-data."""

from __future__ import annotations

import fnmatch
import tomllib

from .conftest import REPO


def test_every_robots_file_is_package_data():
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert cfg["package-dir"]["ftpf._robots"] == "robots"
    globs = cfg["package-data"]["ftpf._robots"]
    files = [p.relative_to(REPO / "robots").as_posix() for p in (REPO / "robots").rglob("*") if p.is_file()]
    missing = [f for f in files if not any(fnmatch.fnmatch(f, g) for g in globs)]
    assert not missing, f"not shipped in the wheel: {missing}"


def test_every_package_of_ftpf_is_in_the_wheel():
    """pyproject lists the packages by hand (robots/ and the shipped scenarios are mapped in):
    every folder of ftpf/ with an __init__.py is among them, so an install has every layer."""
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "ftpf").rglob("__init__.py")}
    assert found <= set(cfg["packages"]), sorted(found - set(cfg["packages"]))

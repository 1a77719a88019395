"""The generated reference of the scenario keys (ftpf.scenario.keys, docs/scenario-keys.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ftpf.cli import main
from ftpf.errors import ScenarioError
from ftpf.scenario import Scenario, scenario_from_dict
from ftpf.scenario.keys import keys_markdown, scenario_keys

PAGE = Path(__file__).resolve().parents[2] / "docs" / "scenario-keys.md"


def _leaves(cls, prefix=""):
    from ftpf.settings.fields import is_internal

    for f in dataclasses.fields(cls):
        if is_internal(f):
            continue
        if f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(f.default_factory):
            yield from _leaves(f.default_factory, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}"


def test_the_page_is_the_generators_output():
    assert PAGE.read_text(encoding="utf-8") == keys_markdown(), \
        "docs/scenario-keys.md is stale: regenerate it with `ftpf keys > docs/scenario-keys.md`"


def test_every_key_of_the_schema_is_listed_with_a_meaning():
    listed = {k.name: k for _, _, keys, _ in scenario_keys() for k in keys}
    assert set(listed) == set(_leaves(Scenario))
    assert [name for name, k in listed.items() if not k.doc] == []


def test_every_listed_default_is_the_schemas():
    """The page's defaults, read back as a scenario file, give the default scenario."""
    import tomllib

    data = {}
    for _, _, keys, _ in scenario_keys():
        for key in keys:
            *path, leaf = key.name.split(".")
            node = data
            for part in path:
                node = node.setdefault(part, {})
            node[leaf] = tomllib.loads(f"x = {key.default}")["x"]
    assert scenario_from_dict(data) == Scenario()


def test_ranges_are_the_checked_ones():
    listed = {k.name: k for _, _, keys, _ in scenario_keys() for k in keys}
    assert listed["simulation.duration"].range == "> 0"
    assert listed["controller.adp.k_eq"].range == "> 0 (a scalar or one per joint)"
    assert listed["simulation.seed"].range == ">= 0"


def test_ftpf_keys_prints_a_section_and_refuses_an_unknown_one(capsys):
    assert main(["keys", "controller.baseline"]) == 0
    out = capsys.readouterr().out
    assert "`controller.baseline.k_r` | `8.0` | >= 0 | N·m, robust (sliding) gain" in out and "controller.adp.Q" not in out
    assert main(["keys", "nope"]) == 1
    assert "no scenario section 'nope'" in capsys.readouterr().err
    with pytest.raises(ScenarioError, match="one of"):
        keys_markdown("nope")

"""Saved results: written atomically, and a damaged or foreign file is a clear error naming the
file and what is wrong, never a zip, EOF, key or index error from inside numpy."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ftpf
from ftpf.errors import FtpfError
from ftpf.results import ARRAY_NAMES, Result


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("result")
    result = ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.05}))
    path = result.save(folder / "run.npz")
    return path, result


def test_save_leaves_only_the_file_and_load_gives_it_back(saved):
    path, result = saved
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.npz"]
    back = Result.load(path)
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(back, name), getattr(result, name))
    assert back.scenario == result.scenario and back.success == result.success


def _arrays(path):
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _rewrite(path, target, **changes):
    arrays = {**_arrays(path), **changes}
    np.savez(target, **{k: v for k, v in arrays.items() if v is not None})
    return target


@pytest.mark.parametrize("damage,message", [
    ("truncated", "not a readable ftpf result file"),
    ("empty", "not an .npz \\(zip\\) archive at all"),
    ("text", "not an .npz \\(zip\\) archive at all"),
    ("no_q", "no q in it"),
    ("short_tau", "tau has shape"),
    ("columns", "q_d has 3 columns, q has 2"),
    ("nan_q", "q or v is NaN at every sample"),
    ("nan_t", "t holds non-finite times"),
    ("bad_meta", "metadata lacks"),
    ("folder", "is a folder"),
    ("missing", "no such file"),
])
def test_a_damaged_file_is_a_clear_error(saved, tmp_path, damage, message):
    path, result = saved
    target = tmp_path / "bad.npz"
    raw = path.read_bytes()
    T = len(result)
    if damage == "truncated":
        target.write_bytes(raw[: len(raw) // 2])
    elif damage == "empty":
        target.write_bytes(b"")
    elif damage == "text":
        target.write_text("t,q\n0,1\n")
    elif damage == "no_q":
        arrays = _arrays(path)
        del arrays["q"]
        np.savez(target, **arrays)
    elif damage == "short_tau":
        _rewrite(path, target, tau=result.tau[: T - 1])
    elif damage == "columns":
        _rewrite(path, target, q_d=np.zeros((T, 3)))
    elif damage == "nan_q":
        _rewrite(path, target, q=np.full_like(result.q, np.nan))
    elif damage == "nan_t":
        _rewrite(path, target, t=np.where(np.arange(T) == 1, np.nan, result.t))
    elif damage == "bad_meta":
        _rewrite(path, target, meta=np.array(json.dumps({"success": True})))
    elif damage == "folder":
        target.mkdir()
    with pytest.raises(FtpfError, match=message) as info:
        Result.load(target)
    assert str(target) in str(info.value)


def test_the_saved_scenario_sections_are_the_scenarios_fields():
    """Result.load checks the saved scenario's form against a table the leaf module keeps; it
    must name the fields of ftpf.scenario.Scenario exactly."""
    import dataclasses

    from ftpf.results import SCENARIO_SECTIONS
    from ftpf.scenario import Scenario, scenario_to_dict

    assert list(SCENARIO_SECTIONS) == [f.name for f in dataclasses.fields(Scenario)]
    for key, value in scenario_to_dict(Scenario()).items():
        assert isinstance(value, SCENARIO_SECTIONS[key]), key

"""Property-based fuzzing of scenario files: any TOML a user can write either loads and builds, or
is refused with an ftpf error; never another exception, and never a NaN made on the way (numpy's
RuntimeWarnings are errors here).

The keys are the schema's own: every leaf of the :class:`ftpf.scenario.Scenario` dataclass tree
(its dotted key, its default and its metadata: range, vector, list of numbers), walked from the
dataclasses themselves, so a field added to the schema is fuzzed without touching this file. Each
example sets a few keys of a short valid scenario (0.01 s) to values drawn either from the field's
own type (boundaries of its range, NaN and infinities, wrong lengths, the names the schema's
kinds use) or from any TOML value at all (strings, integers beyond int64, dates, nested lists and
tables); now and then a whole section is replaced or an unknown key added. The file is written
with the corpus's TOML writer (read back to the same document first), then loaded
(:func:`ftpf.scenario.load_scenario`) and built (:func:`ftpf.run.build.build`), which is enough:
every check before a run lives there.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import tomllib
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ftpf.errors import FtpfError
from ftpf.run.build import build
from ftpf.scenario import Scenario, load_scenario, with_overrides

from ..corpus import dumps

BASE = {"name": "fuzz", "simulation": {"duration": 0.01}}


def _leaves(cls=Scenario, prefix=""):
    """(dotted key, field, default) of every leaf of the scenario tree."""
    defaults = cls()
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(type(value), f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", f, value


def _sections(cls=Scenario, prefix=""):
    for f in dataclasses.fields(cls):
        value = getattr(cls(), f.name)
        if dataclasses.is_dataclass(value):
            yield f"{prefix}{f.name}"
            yield from _sections(type(value), f"{prefix}{f.name}.")


LEAVES = list(_leaves())
SECTIONS = list(_sections())


def _words() -> list[str]:
    """The names the scenario's settings take: every field's declared choices (the schema's own
    metadata), the fault kinds, the switches, the shipped names, and a few hostile strings."""
    from ftpf.control.adp import ADPSwitches
    from ftpf.plant.faults import FAULT_KINDS
    from ftpf.scenario import shipped_scenarios

    choices = {c for _, f, _ in LEAVES for c in f.metadata.get("choices", ())}
    words = {*choices, *FAULT_KINDS, *ADPSwitches.__dataclass_fields__, *shipped_scenarios(),
             "paper_a", "planar_3", "ur5", "joint1", "joint2", "tcp", "nominal", "learned", "projected", "literal",
             "physical", "nn", "", " ", "../x", "a/b", "..", ".", "\u00e9t\u00e9", "\U0001f916", "x" * 300, "1e3",
             "nan", "true"}
    return sorted(words)


WORDS = _words()

scalars = st.one_of(
    st.booleans(),
    st.integers(-2**63, 2**63 - 1),
    st.integers(-10, 10),
    st.sampled_from([2**64, -2**70]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-10, 10),
    st.text(max_size=12),
    st.sampled_from(WORDS),
    st.dates(),
    st.datetimes(),
    st.times(),
)
any_toml = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                         st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                        max_leaves=8)

SPECIAL = [0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 1.0, -1.0, 0.5]


def _number(f: dataclasses.Field, valid: bool):
    """Floats of a field: inside its range (the way a user would set it); unless ``valid``, also
    the specials, each side of the range's bound, or any small number."""
    gt, ge, le = f.metadata.get("gt"), f.metadata.get("ge"), f.metadata.get("le")
    low = gt if gt is not None else ge
    inside = (st.floats(low, low + 50.0 if le is None else le, exclude_min=gt is not None) if low is not None
              else st.floats(-50.0, 50.0))
    if valid:
        return inside
    edges = [b + d for b in (gt, ge, le) if b is not None for d in (-1e-9, 0.0, 1e-9, -1.0, 1.0)]
    return st.one_of(inside, st.sampled_from(SPECIAL + edges), st.floats(-100, 100), st.integers(-3, 3))


def _typed(key: str, f: dataclasses.Field, default, valid: bool):
    """Values of the field's own type: right in range, length and name when ``valid``, else
    right or wrong in any of them."""
    from ftpf.control.adp import ADPSwitches
    from ftpf.plant.faults import FAULT_KINDS

    meta = f.metadata
    number = _number(f, valid)
    if key == "faults":
        fields = ("value", "rate", "limit", "amplitude", "omega", "phase", "kappa", "on_time", "off_time", "offset")
        fault = st.fixed_dictionaries(
            {"kind": st.sampled_from(sorted(FAULT_KINDS)) if valid else st.sampled_from(WORDS),
             "joint": st.integers(0, 1) if valid else st.one_of(st.integers(-2, 7), st.floats(-1, 3))},
            optional={"onset": st.floats(0, 1) if valid else number, "end": number,
                      **{name: st.floats(0, 1) if valid else number for name in fields},
                      **({} if valid else {"colour": st.text(max_size=3)})})
        return st.lists(fault if valid else st.one_of(fault, any_toml), max_size=3)
    if key == "controller.switches":
        return st.dictionaries(st.sampled_from(sorted(ADPSwitches.__dataclass_fields__) + ([] if valid else ["nope"])),
                               st.one_of(st.sampled_from(WORDS), st.booleans()) if valid else
                               st.one_of(st.sampled_from(WORDS), st.booleans(), any_toml), max_size=3)
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        low = int(meta.get("ge") or 0) + (meta.get("gt") is not None)
        inside = st.integers(low, low + 6)
        return inside if valid else st.one_of(inside, st.integers(-3, 12), number)
    if isinstance(default, float):
        return st.one_of(number, st.lists(number, min_size=1, max_size=3 if valid else 8)) if meta.get("vector") \
            else number
    if isinstance(default, str):
        return st.sampled_from(WORDS) if valid else st.one_of(st.sampled_from(WORDS), st.text(max_size=10))
    if isinstance(default, tuple):
        if meta.get("numbers"):
            n = meta.get("length")
            exact = st.lists(number, min_size=n, max_size=n) if n else st.lists(number, max_size=8)
            return exact if valid else st.one_of(exact, st.lists(number, max_size=8))
        names = st.sampled_from(["joint1", "joint2", "joint3"]) if valid else st.sampled_from(WORDS)
        return st.lists(names, max_size=3)  # names: robot.lock, the joints of the arms of the kit
    return any_toml


def _set(doc: dict, key: str, value) -> None:
    node = doc
    *parents, last = key.split(".")
    for part in parents:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[last] = value


def _norm(x):
    """A comparable form of a TOML document (NaN equal to itself, tables unordered)."""
    if isinstance(x, dict):
        return tuple(sorted((k, _norm(v)) for k, v in x.items()))
    if isinstance(x, list):
        return ("list", tuple(_norm(v) for v in x))
    if isinstance(x, float) and math.isnan(x):
        return ("nan",)
    return (type(x).__name__, x)


def _too_long(doc: dict) -> bool:
    """A run whose reference is solved over more than 20000 control ticks (a task-space path
    solves its IK at every tick when built): slow, not wrong; the fuzz skips it."""
    sim = doc.get("simulation") if isinstance(doc.get("simulation"), dict) else {}
    duration, rate = sim.get("duration", 0.01), sim.get("control_rate", 1000.0)
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (duration, rate))
    return numbers and math.isfinite(duration * rate) and duration * rate > 2e4


@st.composite
def scenario_documents(draw):
    doc = {"name": BASE["name"], "simulation": dict(BASE["simulation"])}
    valid = draw(st.booleans())  # half the documents type every value right: they get to the build
    for i in draw(st.lists(st.integers(0, len(LEAVES) - 1), min_size=1, max_size=3, unique=True)):
        key, f, default = LEAVES[i]
        hostile = not valid and draw(st.integers(0, 3)) == 0
        _set(doc, key, draw(any_toml if hostile else _typed(key, f, default, valid)))
    if not valid and draw(st.integers(0, 4)) == 0:  # a whole section replaced by any value
        _set(doc, draw(st.sampled_from(SECTIONS)), draw(any_toml))
    if not valid and draw(st.integers(0, 4)) == 0:  # an unknown key somewhere
        _set(doc, draw(st.sampled_from(["", *[s + "." for s in SECTIONS]])) + draw(st.text(min_size=1, max_size=6)),
             draw(scalars))
    return doc


def _load_and_build(path) -> None:
    """load_scenario + build under the property: an FtpfError is a refusal; RuntimeWarnings raise."""
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error", RuntimeWarning)
        try:
            build(load_scenario(path))
        except FtpfError:
            pass


@settings(max_examples=200, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.filter_too_much, HealthCheck.data_too_large])
@given(doc=scenario_documents())
def test_any_scenario_file_builds_or_is_an_ftpf_error(doc, tmp_path):
    from hypothesis import assume

    assume(not _too_long(doc))
    text = dumps(doc)
    assert _norm(tomllib.loads(text)) == _norm(doc)  # the writer wrote the document drawn
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    _load_and_build(path)


def test_the_fuzzed_keys_are_the_schemas():
    """Every leaf of the tree is drawn from: the ranged numbers, the lists, the kinds."""
    keys = {key for key, _, _ in LEAVES}
    assert {"simulation.duration", "controller.adp.k_eq", "reference.path_dir", "faults", "robot.lock",
            "controller.switches", "filter.f_c", "noise.mass_error", "name"} <= keys
    assert len(keys) == sum(1 for _ in _leaves()) >= 90
    assert {"controller.adp", "controller.ftc", "simulation", "robot"} <= set(SECTIONS)


@settings(max_examples=100, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from([key for key, _, _ in LEAVES]), data=st.data())
def test_any_override_is_taken_or_is_an_ftpf_error(key, data):
    """The same property through ``with_overrides`` (``--set KEY=VALUE``, a campaign's axes):
    one dotted key of the schema, any value of its type or any TOML value."""
    _, f, default = next(leaf for leaf in LEAVES if leaf[0] == key)
    value = data.draw(st.one_of(_typed(key, f, default, True), _typed(key, f, default, False), any_toml))
    over = {key: value, "simulation.duration": 0.01} if key != "simulation.duration" else {key: value}
    doc: dict = {}
    for k, v in over.items():
        _set(doc, k, v)
    if _too_long(doc):
        return
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error", RuntimeWarning)
        try:
            build(with_overrides(Scenario(), over))
        except FtpfError:
            pass


@pytest.mark.parametrize("doc", [
    {"robot": {"lock": ["joint1", "joint1"]}},  # found by the fuzz: a ValueError from Pinocchio
    {"robot": {"lock": [3]}},  # a Boost.Python ArgumentError
    {"faults": [{"kind": [1], "joint": 0}]},  # TypeError: unhashable type
    {"controller": {"switches": [1, 2]}},  # TypeError in dict()
    {"reference": {"kind": "line", "path_dir": [0.0, 0.0, 0.0]}},  # a NaN from the normalisation
    {"reference": {"kind": "line", "path_offset": [0.0, 0.0]}},  # a numpy broadcast ValueError
    {"simulation": {"duration": datetime.date(2020, 1, 1)}},
    {"controller": {"adp": {"k_eq": [1.0, math.nan]}}},
    {"robot": {"lock": ["joint1", "joint2"]}},  # every joint locked: an IndexError from Robot.reduced
    {"robot": {"urdf": "u" * 300 + ".urdf"}},  # a name too long for the file system: an OSError
    {"robot": {"assembly": "a" * 300}},
    {"environment": {"l1": 5e-324, "l2": 5e-324}},  # a NaN initial state
])
def test_known_hard_cases_are_refused_cleanly(doc, tmp_path):
    """Documents that once ended in another exception than an ftpf error (the comment says
    which), kept as plain examples beside the fuzz."""
    path = tmp_path / "s.toml"
    path.write_text(dumps({**BASE, **doc}))
    with pytest.raises(FtpfError):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            build(load_scenario(path))

"""A corpus of malformed inputs, each rejected with its own ftpf error, on the command line and in
Python alike.

Every row of the corpus (``CASES``) is one broken input: an id, the class of input (URDF, kit
module, assembly file, scenario file, campaign file, command-line arguments, result .npz), how it
is made (a function writing it under the test's tmp folder), the ftpf.errors class it must raise
and a fragment of the message. Each row is run by two routes:

* ``test_cli``: ``ftpf.cli.main`` on the input (``ftpf check``, ``assemble``, ``run``, ``campaign``,
  ``view``, by class): exit code 1, stderr (file descriptor 2, so that a C++ library's own lines
  count too) exactly one line ``error: ...`` holding the fragment (and the input's path, where the
  row says the message names it), no traceback, and nothing written in the output folder;
* ``test_api``: the Python twin (``Robot.from_urdf``, ``load_assembly``,
  ``simulate(load_scenario(...))``, ``validate(load_campaign(...))``, ``Result.load``, ...) raises the
  row's class with the fragment in its message.

A usage error of argparse (a bad flag, ``--fps 0``, ``--samples 0``) is the row class ``USAGE``:
argparse's convention is exit code 2, its usage lines, then one ``ftpf ...: error: ...`` line, and
that is what is asserted (such a flag's Python twin, where there is one, raises an ftpf error of
its own, asserted by ``test_api``). Where a route does not exist the row says so (``no_cli`` /
``no_api``); ``test_cli`` then also checks the class by calling the sub-command's function
directly. Rows marked xfail are bugs outside the files this corpus may fix (the reason says what
fails and where); they are strict, so a fix makes them fail until the mark goes.
"""

from __future__ import annotations

import dataclasses
import functools
import gzip
import io
import json
import os
import re
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

import ftpf
from ftpf import errors as E
from ftpf._io import output_folder
from ftpf.cli import build_parser, load_robot, main
from ftpf.model.properties import check_dynamics
from ftpf.results import ARRAY_NAMES
from ftpf.scenario import parse_override

from .corpus import ARM_URDF, dumps, merge

REPO = Path(__file__).resolve().parents[1]
KIT = REPO / "robots" / "modules"

#: The row class of an argparse usage error (exit 2), not an ftpf error.
USAGE = "usage"


# ---------------------------------------------------------------------------- the row
@dataclasses.dataclass(frozen=True)
class Case:
    id: str
    kind: str                         # urdf | module | assembly | scenario | campaign | cli | npz
    make: Callable                    # make(tmp) -> the input's path (written under tmp)
    error: type | str                 # the ftpf.errors class, or USAGE
    fragment: str                     # in the message (CLI: the error line)
    cli: Callable | None = None       # cli(tmp, path) -> argv; None: the class's default
    api: Callable | None = None       # api(tmp, path), which must raise; None: the class's default
    api_error: type | None = None     # the Python twin's class, when it is not ``error`` (USAGE rows)
    api_fragment: str | None = None
    names: str | None = "{path}"      # the message names this ({path}, {tmp}); None: not checked
    no_cli: str = ""                  # why the case has no CLI route
    no_api: str = ""                  # why the case has no Python route
    xfail_cli: str = ""               # a known bug on this route (strict xfail)
    xfail_api: str = ""
    bug: tuple = ()                   # what an xfail route raises (default: an assertion fails)
    skip: str = ""


def _write(name: str, content):
    """make(): write ``content`` (text or bytes) to tmp/name."""
    def make(tmp: Path) -> Path:
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path
    return make


def _nothing(name: str):
    """make(): a path where nothing is."""
    return lambda tmp: tmp / name


def _folder(name: str):
    def make(tmp: Path) -> Path:
        (tmp / name).mkdir(parents=True)
        return tmp / name
    return make


def _replaced(text: str, *pairs) -> str:
    """``text`` with each (old, new) replaced, each old found exactly once (a pair that matched
    nothing would leave the input valid)."""
    for old, new in pairs:
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
        text = text.replace(old, new)
    return text


CASES: list[Case] = []


def case(*args, **kw) -> None:
    CASES.append(Case(*args, **kw))


# ---------------------------------------------------------------------------- URDF files
def urdf(id, pairs, error, fragment, **kw):
    """A URDF case: ARM_URDF with ``pairs`` replaced (or ``pairs`` itself when it is text or bytes)."""
    content = pairs if isinstance(pairs, (str, bytes)) else _replaced(ARM_URDF, *pairs)
    case(id, "urdf", kw.pop("make", _write("robot.urdf", content)), error, fragment, **kw)


M = E.ModelError
UPPER_MASS = '<mass value="2"/>'
FORE_INERTIAL = ('<inertial><origin xyz="0.2 0 0"/><mass value="1"/>\n'
                 '      <inertia ixx="0.001" iyy="0.013" izz="0.013" ixy="0" ixz="0" iyz="0"/></inertial>')
ELBOW_LIMIT = '<limit lower="-2.5" upper="2.5" effort="30" velocity="3"/>'
SHOULDER = '<joint name="shoulder" type="revolute">'
ELBOW = '<joint name="elbow" type="revolute">'
END = "</robot>"

urdf("urdf-unclosed-document", ARM_URDF[:-len(END) - 1], M, "not parsable XML")
urdf("urdf-mismatched-tag", [('<link name="base"/>', '<link name="base"></lnk>')], M, "not parsable XML")
urdf("urdf-unquoted-attribute", [(UPPER_MASS, '<mass value=2/>')], M, "not parsable XML")
urdf("urdf-binary-garbage", bytes(range(256)) * 8, M, "not parsable XML")
urdf("urdf-empty-file", b"", M, "the file is empty")
urdf("urdf-whitespace-only", "  \n\t\n", M, "the file is empty")
urdf("urdf-root-not-robot", [('<robot name="corpus_arm">', '<sdf name="corpus_arm">'), (END, "</sdf>")], M,
     "root element is <sdf>, expected <robot>")
urdf("urdf-namespaced-root", [('<robot name="corpus_arm">', '<u:robot xmlns:u="http://example.org/u" name="a">'),
                              (END, "</u:robot>")], M, "root element is <{http://example.org/u}robot>")
urdf("urdf-two-documents", ARM_URDF + '<robot name="second"/>\n', M, "not parsable XML (Extra content")
urdf("urdf-external-entity", [('<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE robot '
                                                        '[<!ENTITY secret SYSTEM "file:///etc/passwd">]>'),
                              ('<link name="base"/>', '<link name="&secret;"/>')], M, "external entity")
urdf("urdf-robot-without-name", [('<robot name="corpus_arm">', "<robot>")], M, "<robot> without a name")
urdf("urdf-no-links", '<?xml version="1.0"?>\n<robot name="r"/>\n', M, "no <link> element")
urdf("urdf-link-without-name", [('<link name="fore">', "<link>")], M, "<link> without a name")
urdf("urdf-duplicate-link", [('<link name="base"/>', '<link name="base"/><link name="upper"/>')], M,
     "link 'upper' defined twice")
urdf("urdf-duplicate-joint", [(ELBOW, '<joint name="shoulder" type="revolute">')], M,
     "joint 'shoulder' defined twice")
urdf("urdf-joint-without-name", [(ELBOW, '<joint type="revolute">')], M, "<joint> without a name")
urdf("urdf-unknown-joint-type", [(ELBOW, '<joint name="elbow" type="ball">')], M, "unknown joint type 'ball'")
urdf("urdf-joint-type-missing", [(ELBOW, '<joint name="elbow">')], M, "unknown joint type 'None'")
urdf("urdf-parent-element-missing", [('<parent link="upper"/>', "")], M, "missing <parent link='...'>")
urdf("urdf-child-element-missing", [('<child link="fore"/>', "")], M, "missing <child link='...'>")
urdf("urdf-dangling-parent", [('<parent link="upper"/>', '<parent link="uper"/>')], M,
     "parent link 'uper' is not defined")
urdf("urdf-dangling-child", [('<child link="fore"/>', '<child link="hand"/>')], M, "child link 'hand' is not defined")
urdf("urdf-link-with-two-parents", [(END, '<joint name="extra" type="fixed"><parent link="base"/>'
                                          '<child link="fore"/></joint>\n' + END)], M, "link 'fore' has two parents")
urdf("urdf-cycle", [(END, '<joint name="loop" type="fixed"><parent link="fore"/><child link="base"/></joint>\n'
                     + END)], M, "the joints form a cycle")
urdf("urdf-separate-trees", [('<link name="base"/>', '<link name="base"/><link name="island"/>')], M,
     "the links form 2 separate trees")
urdf("urdf-negative-mass", [(UPPER_MASS, '<mass value="-2"/>')], M, "negative mass -2.0 kg")
urdf("urdf-nan-mass", [(UPPER_MASS, '<mass value="nan"/>')], M, "attribute value='nan' is not finite")
urdf("urdf-text-mass", [(UPPER_MASS, '<mass value="two"/>')], M, "attribute value='two' is not a number")
urdf("urdf-mass-two-values", [(UPPER_MASS, '<mass value="2 3"/>')], M, "has 2 value(s), expected 1")
urdf("urdf-mass-without-value", [(UPPER_MASS, "<mass/>")], M, "missing attribute 'value'")
urdf("urdf-mass-absurd", [(UPPER_MASS, '<mass value="1e9"/>')], M, "mass 1e+09 kg is outside")
urdf("urdf-inertial-without-mass", [(UPPER_MASS, "")], M, "<inertial> has no <mass>")
urdf("urdf-inertial-without-inertia", [('<inertia ixx="0.002" iyy="0.04" izz="0.04" ixy="0" ixz="0" iyz="0"/>', "")],
     M, "<inertial> has no <inertia>")
urdf("urdf-inertia-negative-moment", [('ixx="0.002"', 'ixx="-0.002"')], M, "is not positive semi-definite")
urdf("urdf-inertia-triangle-inequality", [('ixx="0.002" iyy="0.04"', 'ixx="0.002" iyy="0.002"')], M,
     "breaks the triangle inequality")
urdf("urdf-inertia-overflow", [('izz="0.04"', 'izz="1e999"')], M, "attribute izz='1e999' is not finite")
urdf("urdf-zero-mass-with-inertia", [('<mass value="1"/>', '<mass value="0"/>')], M,
     "zero mass carrying a non-zero rotational inertia")
urdf("urdf-moving-link-without-inertial", [(FORE_INERTIAL, "")], M, "moving link 'fore' has no <inertial>")
urdf("urdf-nothing-downstream-has-mass",
     [(FORE_INERTIAL, '<inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
                      '</inertial>')], M, "moving joint 'elbow' carries no mass")
urdf("urdf-point-mass-on-the-axis",
     [(FORE_INERTIAL, '<inertial><mass value="1"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
                      '</inertial>')], M, "mass matrix is singular")
urdf("urdf-no-moving-joint", [(SHOULDER, '<joint name="shoulder" type="fixed">'),
                              (ELBOW, '<joint name="elbow" type="fixed">')], M, "no moving joint")
urdf("urdf-revolute-without-limit", [(ELBOW_LIMIT, "")], M, "revolute joint without <limit>")
urdf("urdf-prismatic-without-limit", [(ELBOW, '<joint name="elbow" type="prismatic">'), (ELBOW_LIMIT, "")], M,
     "prismatic joint without <limit>")
urdf("urdf-negative-effort", [('effort="30"', 'effort="-30"')], M, "negative effort limit effort='-30'")
urdf("urdf-negative-velocity", [('effort="30" velocity="3"', 'effort="30" velocity="-3"')], M,
     "negative velocity limit velocity='-3'")
urdf("urdf-text-effort", [('effort="30"', 'effort="strong"')], M, "attribute effort='strong' is not a number")
urdf("urdf-limit-without-effort", [(ELBOW_LIMIT, '<limit lower="-2.5" upper="2.5" velocity="3"/>')], M,
     "<limit> without its effort attribute")
urdf("urdf-limit-without-velocity", [(ELBOW_LIMIT, '<limit lower="-2.5" upper="2.5" effort="30"/>')], M,
     "<limit> without its velocity attribute")
urdf("urdf-lower-above-upper", [('lower="-2.5" upper="2.5"', 'lower="2.5" upper="-2.5"')], M,
     "lower limit 2.5 is above upper limit -2.5")
urdf("urdf-nan-lower-limit", [('lower="-2.5"', 'lower="nan"')], M, "attribute lower='nan' is not finite")
urdf("urdf-origin-two-values", [('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0"/>')], M,
     "attribute xyz='0.5 0' has 2 value(s), expected 3")
urdf("urdf-origin-text-rpy", [('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0" rpy="0 0 x"/>')], M,
     "attribute rpy='0 0 x' is not a number")
urdf("urdf-zero-axis", [('<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>', '<origin xyz="0.5 0 0"/><axis xyz="0 0 0"/>')],
     M, "zero joint axis xyz='0 0 0'")
urdf("urdf-nan-axis", [('<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>', '<origin xyz="0.5 0 0"/><axis xyz="0 nan 1"/>')],
     M, "attribute xyz='0 nan 1' is not finite")
urdf("urdf-negative-damping", [(ELBOW_LIMIT, ELBOW_LIMIT + '<dynamics damping="-0.5"/>')], M,
     "negative damping damping='-0.5'")
urdf("urdf-nan-friction", [(ELBOW_LIMIT, ELBOW_LIMIT + '<dynamics friction="nan"/>')], M,
     "attribute friction='nan' is not finite")
urdf("urdf-text-mimic-multiplier", [(ELBOW_LIMIT, ELBOW_LIMIT + '<mimic joint="shoulder" multiplier="double"/>')], M,
     "attribute multiplier='double' is not a number")
urdf("urdf-text-safety-controller", [(ELBOW_LIMIT, ELBOW_LIMIT + '<safety_controller k_velocity="fast"/>')], M,
     "attribute k_velocity='fast' is not a number")
urdf("urdf-box-with-two-sizes", [('<box size="0.5 0.06 0.06"/>', '<box size="0.5 0.06"/>')], M,
     "attribute size='0.5 0.06' has 2 value(s), expected 3")
urdf("urdf-cylinder-without-radius", [('<cylinder radius="0.03" length="0.5"/>', '<cylinder length="0.5"/>')], M,
     "missing attribute 'radius'")
urdf("urdf-negative-sphere", [('<cylinder radius="0.03" length="0.5"/>', '<sphere radius="-0.1"/>')], M,
     "negative size radius='-0.1'")
urdf("urdf-mesh-without-filename", [('<cylinder radius="0.03" length="0.5"/>', '<mesh scale="1 1 1"/>')], M,
     "<mesh> without a filename")
urdf("urdf-empty-geometry", [('<geometry><cylinder radius="0.03" length="0.5"/></geometry>', "<geometry/>")], M,
     "no shape: <geometry> is missing or empty")
urdf("urdf-text-visual-origin", [('<visual><origin xyz="0.25 0 0"', '<visual><origin xyz="a b c"')], M,
     "attribute xyz='a b c' is not a number")
urdf("urdf-mesh-file-missing", [('<cylinder radius="0.03" length="0.5"/>', '<mesh filename="package://nowhere/arm.stl"/>')],
     M, "geometry could not be loaded")
urdf("urdf-file-name-too-long", "", M, "file not found", make=_nothing("u" * 300 + ".urdf"))
urdf("urdf-file-not-found", "", M, "file not found", make=_nothing("missing.urdf"))
urdf("urdf-a-folder", "", M, "is a folder, not a URDF file", make=_folder("robot.urdf"))


# ---------------------------------------------------------------------------- kit modules
TOOL_URDF = (KIT / "tool.urdf").read_text()
TOOL_ENTRY = {"file": "t.urdf", "kind": "tool", "in": {"link": "in", "type": "flange-63"}, "tool_frame": "tcp"}
MODULE_CHAIN = ["base", "joint_z", "link_1m", "mytool"]


def _kit(catalog, files=None, *, chain=MODULE_CHAIN, dirs=("mods",), folder=True):
    """make(): tmp/mods (its modules.toml ``catalog``, a dict or raw text, and ``files``) and
    tmp/arm.toml, an assembly using it; returns arm.toml."""
    def make(tmp: Path) -> Path:
        mods = tmp / "mods"
        if folder:
            mods.mkdir()
            if catalog is not None:
                text = catalog if isinstance(catalog, (str, bytes)) else dumps(catalog)
                (mods / "modules.toml").write_bytes(text if isinstance(text, bytes) else text.encode())
            for name, content in ({"t.urdf": TOOL_URDF} if files is None else files).items():
                (mods / name).write_text(content)
        arm = tmp / "arm.toml"
        arm.write_text(dumps({"name": "kit-arm", "modules": list(chain), "module_dirs": list(dirs)
                              if isinstance(dirs, tuple) else dirs}))
        return arm
    return make


def module(id, entry_changes, error, fragment, *, files=None, names="{tmp}/mods", **kw):
    catalog = entry_changes if isinstance(entry_changes, (str, bytes)) or entry_changes is None \
        else {"mytool": merge(TOOL_ENTRY, entry_changes)}
    case(id, "module", kw.pop("make", _kit(catalog, files)), error, fragment, names=names, **kw)


JOINT_URDF = (KIT / "joint_z.urdf").read_text()
module("module-folder-missing", None, M, "no modules.toml catalogue", make=_kit(None, folder=False))
module("module-catalogue-missing", None, M, "no modules.toml catalogue")
module("module-catalogue-bad-toml", "[mytool\nkind = 'tool'\n", M, "not valid TOML")
module("module-catalogue-not-utf8", b'[mytool]\nkind = "to\xffol"\n', M, "not a text file in UTF-8")
module("module-entry-not-a-table", "mytool = 3\n", M, "each module is a table")
module("module-unknown-key", {"colour": "red"}, M, "unknown keys ['colour']")
module("module-unknown-kind", {"kind": "gripper"}, M, "kind 'gripper' is not one of")
module("module-kind-missing", {"kind": None}, M, "kind 'None' is not one of")
module("module-connector-not-a-table", {"in": "in"}, M, "connector must be a table with keys ['link', 'type'], got 'in'")
module("module-connector-unknown-key", {"in": {"bolts": 4}}, M, "got {'link': 'in', 'type': 'flange-63', 'bolts': 4}")
module("module-connector-without-link", {"in": {"link": None}}, M, "got {'type': 'flange-63'}")
module("module-tool-with-out-connector", {"out": {"link": "tcp", "type": "flange-63"}}, M,
       "a tool module has an 'in' connector and no 'out' connector")
module("module-tool-without-in-connector", {"in": None}, M, "a tool module has an 'in' connector and no 'out'")
module("module-tool-without-tool-frame", {"tool_frame": None}, M, "a tool module names its tool frame")
module("module-urdf-missing", {}, M, "file not found", files={}, names="{tmp}/mods/t.urdf")
module("module-urdf-unparsable", {}, M, "not parsable XML", files={"t.urdf": TOOL_URDF.replace("</robot>", "")},
       names="{tmp}/mods/t.urdf")
module("module-urdf-negative-mass", {}, M, "negative mass -1.0 kg",
       files={"t.urdf": TOOL_URDF.replace('<mass value="0"/>', '<mass value="-1"/>', 1)}, names="{tmp}/mods/t.urdf")
module("module-connector-link-not-in-urdf", {"in": {"link": "flange"}}, M,
       "connector 'in' names link 'flange', which the URDF lacks")
module("module-tool-frame-not-a-link", {"tool_frame": "tip"}, M, "tool frame 'tip' is not a link of the module")
module("module-in-connector-not-the-root", {"in": {"link": "tcp"}}, M, "the 'in' connector 'tcp' is not the root link")
module("module-tool-with-a-joint", {}, M, "a tool module with 1 moving joint(s)",
       files={"t.urdf": JOINT_URDF.replace('name="out"', 'name="tcp"').replace('link="out"', 'link="tcp"')})
module("module-link-with-a-joint", {"file": "l.urdf", "kind": "link", "out": {"link": "tcp", "type": "flange-63"},
                                    "tool_frame": None}, M, "a link module with 1 moving joint(s)",
       files={"l.urdf": JOINT_URDF.replace('name="out"', 'name="tcp"').replace('link="out"', 'link="tcp"')})
module("module-joint-without-a-joint", {"kind": "joint", "out": {"link": "tcp", "type": "flange-63"},
                                        "tool_frame": None}, M, "a joint module with 0 moving joint(s)")
module("module-connector-type-mismatch", {"in": {"type": "flange-40"}}, E.AssemblyError,
       "connector mismatch between module 2 'link_1m' (out: flange-63) and module 3 'mytool' (in: flange-40)",
       names="{tmp}/arm.toml")
module("module-dirs-a-string", {}, E.AssemblyError, "module_dirs = 'mods' is not a list of folder names",
       make=_kit({"mytool": TOOL_ENTRY}, dirs="mods"), names="{tmp}/arm.toml")
module("module-dirs-a-number", {}, E.AssemblyError, "module_dirs = [3] is not a list of folder names",
       make=_kit({"mytool": TOOL_ENTRY}, dirs=[3]), names="{tmp}/arm.toml")


# ---------------------------------------------------------------------------- assembly files
A = E.AssemblyError
GOOD_CHAIN = ["base", "joint_z", "link_1m", "joint_z", "link_0.5m", "tool"]


def assembly(id, data, error, fragment, **kw):
    """An assembly case: ``data`` is raw text/bytes, or changes merged into a valid assembly."""
    content = data if isinstance(data, (str, bytes)) else dumps(merge({"name": "corpus", "modules": GOOD_CHAIN}, data))
    case(id, "assembly", kw.pop("make", _write("arm.toml", content)), error, fragment, **kw)


def _chain(*entries):
    return {"modules": ["base", *entries, "link_1m", "tool"]}


assembly("assembly-bad-toml", 'modules = ["base",\n', A, "not valid TOML")
assembly("assembly-not-utf8", b'modules = ["base", "joint\xff_z"]\n', A, "not a text file in UTF-8 (byte 0xff")
assembly("assembly-unknown-key", {"colour": "red"}, A, "unknown keys ['colour']")
assembly("assembly-no-modules", {"modules": None}, A, "'modules' must be a list of module names")
assembly("assembly-modules-a-string", {"modules": "base joint_z tool"}, A, "'modules' must be a list of module names")
assembly("assembly-empty-chain", {"modules": []}, A, "the chain is empty")
assembly("assembly-unknown-module", _chain("joint_q"), A, "unknown module 'joint_q'")
assembly("assembly-no-base", {"modules": ["joint_z", "link_1m", "tool"]}, A, "no base: the chain starts with 'joint_z'")
assembly("assembly-no-tool", {"modules": ["base", "joint_z", "link_1m"]}, A, "no tool: the chain ends with 'link_1m'")
assembly("assembly-no-joint", {"modules": ["base", "link_1m", "tool"]}, A, "no joint at all")
assembly("assembly-tool-in-the-middle", {"modules": ["base", "joint_z", "tool", "link_1m", "tool"]}, A,
         "'tool' has no output connector")
assembly("assembly-base-in-the-middle", {"modules": ["base", "joint_z", "base", "link_1m", "tool"]}, A,
         "'base' has no input connector")
assembly("assembly-entry-unknown-key", _chain({"module": "joint_z", "spin": 1.0}), A, "has keys ['module', 'spin']")
assembly("assembly-entry-without-module", _chain({"twist": 1.0}), A, "module entry {'twist': 1.0} has keys ['twist']")
assembly("assembly-twist-text", _chain({"module": "joint_z", "twist": "ninety"}), A, "twist 'ninety' is not a number")
assembly("assembly-twist-infinite", _chain({"module": "joint_z", "twist": float("inf")}), A, "twist inf is not finite")
assembly("assembly-twist-boolean", _chain({"module": "joint_z", "twist": True}), A, "twist True is not a number")
assembly("assembly-entry-a-number", _chain(3), A, "module entry 3 is neither a name nor a table")
assembly("assembly-coaxial-joints", {"modules": ["base", "joint_z", "joint_z", "link_1m", "tool"]}, A,
         "mass matrix is singular")
assembly("assembly-joint-moving-nothing", {"modules": ["base", "joint_z", "tool"]}, A,
         "moving joint 'joint1' carries no mass")
assembly("assembly-name-a-table", {"name": {"a": 1}}, A, "name = {'a': 1} is not a string")
assembly("assembly-description-a-number", {"description": 3}, A, "description = 3 is not a string")
assembly("assembly-module-dir-missing", {"module_dirs": ["nowhere"]}, M, "no modules.toml catalogue",
         names="{tmp}/nowhere")
assembly("assembly-file-name-too-long", "", A, "assembly file not found", make=_nothing("a" * 300 + ".toml"))
assembly("assembly-file-not-found", "", A, "assembly file not found", make=_nothing("missing.toml"))


# ---------------------------------------------------------------------------- scenario files
S, F, C = E.ScenarioError, E.FaultError, E.ConstraintError
SCENARIO = {"name": "corpus", "simulation": {"duration": 0.05}}
LINE = {"environment": {"kind": "plane", "through_tool": True, "normal": [1.0, 0.0, 0.0]},
        "reference": {"kind": "line", "q0": [0.3, 1.2]}}
STEP = {"kind": "step", "joint": 0, "value": 1.0, "onset": 0.01}


def scenario(id, data, error, fragment, *, names=None, **kw):
    """A scenario case: raw text/bytes, or changes merged into a valid 0.05 s scenario."""
    make = kw.pop("make", None) or _write("scenario.toml", data if isinstance(data, (str, bytes))
                                          else dumps(merge(SCENARIO, data)))
    case(id, "scenario", make, error, fragment, names=names, **kw)


def sim(**kw):
    return {"simulation": kw}


def fault(**kw):
    return {"faults": [merge(STEP, kw)]}


scenario("scenario-bad-toml", "[simulation\nduration = 1\n", S, "not valid TOML", names="{path}")
scenario("scenario-not-utf8", b'name = "caf\xe9"\n', S, "not a text file in UTF-8 (byte 0xe9", names="{path}")
scenario("scenario-file-not-found", "", S, "scenario file not found", make=_nothing("missing.toml"), names="{path}")
scenario("scenario-file-name-too-long", "", S, "scenario file not found", make=_nothing("s" * 300 + ".toml"),
         names="{path}")
scenario("scenario-unknown-top-key", {"colour": "red"}, S, "unknown key(s) ['colour'] in [scenario]", names="{path}")
scenario("scenario-misspelt-key", sim(durration=2.0), S, "unknown key(s) ['durration'] in [simulation]", names="{path}")
scenario("scenario-unknown-gain", {"controller": {"adp": {"k_foo": 1.0}}}, S,
         "unknown key(s) ['k_foo'] in [controller.adp]", names="{path}")
scenario("scenario-section-a-string", {"robot": "ur5"}, S, "[robot] must be a table, got 'ur5'", names="{path}")
scenario("scenario-section-an-array", '[[simulation]]\nduration = 1.0\n', S, "[simulation] must be a table",
         names="{path}")
scenario("scenario-duration-text", sim(duration="long"), S, "simulation.duration = 'long' must be a number")
scenario("scenario-duration-boolean", sim(duration=True), S, "simulation.duration = True must be a finite number")
scenario("scenario-duration-nan", sim(duration=float("nan")), S, "simulation.duration = nan must be a finite number")
scenario("scenario-duration-minus-inf", sim(duration=float("-inf")), S, "simulation.duration = -inf must be a finite")
scenario("scenario-duration-a-date", '[simulation]\nduration = 1979-05-27\n', S,
         "simulation.duration = datetime.date(1979, 5, 27) must be a number")
scenario("scenario-duration-negative", sim(duration=-1.0), S, "simulation.duration = -1.0 is out of range: it must be > 0")
scenario("scenario-control-rate-zero", sim(control_rate=0), S, "simulation.control_rate = 0.0 is out of range")
scenario("scenario-substeps-fraction", sim(substeps=1.5), S, "simulation.substeps = 1.5 must be an integer")
scenario("scenario-substeps-zero", sim(substeps=0), S, "simulation.substeps = 0 is out of range: it must be > 0")
scenario("scenario-seed-negative", sim(seed=-1), S, "simulation.seed = -1 is out of range: it must be >= 0")
scenario("scenario-unknown-integrator", sim(integrator="midpoint"), S, "simulation.integrator = 'midpoint' is not one of")
scenario("scenario-unknown-backend", sim(backend="gpu"), S, "simulation.backend = 'gpu'")
scenario("scenario-unknown-joint-limit-policy", sim(joint_limits="maybe"), S, "simulation.joint_limits = 'maybe'")
scenario("scenario-unknown-effort-policy", sim(effort_limits="clip"), S, "simulation.effort_limits = 'clip'")
scenario("scenario-flag-a-string", sim(raise_on_failure="yes"), S, "simulation.raise_on_failure = 'yes' must be true or false")
scenario("scenario-gravity-two-values", sim(gravity=[0.0, -9.81]), M, "gravity (0.0, -9.81) must be a finite 3-vector")
scenario("scenario-gravity-a-string", sim(gravity="down"), S, "simulation.gravity = 'down' must be a list")
scenario("scenario-unknown-environment", {"environment": {"kind": "torus"}}, S, "environment.kind = 'torus' is not one of")
scenario("scenario-zero-plane-normal", {"environment": {"kind": "plane", "normal": [0.0, 0.0, 0.0]}}, C,
         "plane normal [0.0, 0.0, 0.0] must be a finite, non-zero 3-vector")
scenario("scenario-sphere-centre-two-values", {"environment": {"kind": "sphere", "center": [0.0, 0.0]}}, C,
         "sphere centre [0.0, 0.0] must be a finite 3-vector")
scenario("scenario-zero-cylinder-axis", {"environment": {"kind": "cylinder", "axis": [0.0, 0.0, 0.0]}}, C,
         "cylinder axis [0.0, 0.0, 0.0] must be a finite, non-zero 3-vector")
scenario("scenario-unknown-sphere-form", {"environment": {"kind": "sphere", "form": "cubic"}}, S,
         "environment.form = 'cubic' is not one of ['distance', 'squared']", names="{path}")
scenario('scenario-vanishing-link-lengths', {'environment': {'l1': 5e-324, 'l2': 5e-324, 'offset': 5e-324}}, S, 'environment.l1')
scenario("scenario-zero-radius", {"environment": {"radius": 0.0}}, S, "environment.radius = 0.0 is out of range")
scenario("scenario-centre-entry-text", {"environment": {"center": [0.0, 0.0, "a"]}}, S,
         "environment.center[2] = 'a' must be a number")
scenario("scenario-switch-a-number", {"environment": {"through_tool": 1}}, S,
         "environment.through_tool = 1 must be true or false")
scenario("scenario-through-tool-without-q0", {"environment": {"kind": "plane", "through_tool": True}}, S,
         "environment.through_tool needs reference.q0")
scenario("scenario-unknown-reference", {"reference": {"kind": "spiral"}}, S, "reference.kind = 'spiral' is not one of")
scenario("scenario-q0-wrong-length", {"reference": {"kind": "hold", "q0": [0.1, 0.2, 0.3]}}, S,
         "reference.q0 has 3 values, the robot has nv = 2 joints")
scenario("scenario-q0-nested-list", {"reference": {"kind": "hold", "q0": [[0.1], [0.2]]}}, S,
         "reference.q0[0] = [0.1] must be a number")
scenario("scenario-offset-joint-beyond-the-robot", {"reference": {"offset_joint": 5}}, S,
         "reference.offset_joint = 5 is not a joint of a 2-joint robot")
scenario("scenario-path-offset-two-values", merge(LINE, {"reference": {"path_offset": [0.0, 0.0]}}), S,
         "reference.path_offset = [0.0, 0.0] has 2 value(s), expected 3")
scenario("scenario-zero-path-direction", merge(LINE, {"reference": {"path_dir": [0.0, 0.0, 0.0]}}), S,
         "reference.path_dir = [0.0, 0.0, 0.0] is a zero vector")
scenario("scenario-circle-parallel-axes", merge(LINE, {"reference": {"kind": "circle", "path_dir": [0.0, 1.0, 0.0],
                                                                      "path_dir2": [0.0, 2.0, 0.0]}}), S,
         "are parallel: a circle needs two axes")
scenario("scenario-path-off-the-surface", merge(LINE, {"reference": {"path_dir": [1.0, 0.0, 0.0]}}), S,
         "the reference leaves the environment 'plane'")
scenario("scenario-unknown-controller", {"controller": {"kind": "pid"}}, S, "controller.kind = 'pid' is not one of")
scenario("scenario-unknown-mode", {"controller": {"mode": "literal"}}, S, "controller.mode = 'literal' is not one of")
scenario("scenario-unknown-model", {"controller": {"model": "perfect"}}, S, "controller.model = 'perfect'")
scenario("scenario-mass-error-minus-one", {"controller": {"model_mass_error": -1.0}}, S,
         "controller.model_mass_error = -1.0 is out of range: it must be > -1")
scenario("scenario-mass-errors-wrong-length", {"controller": {"model_mass_error": [0.1, 0.2, 0.3]}}, S,
         "controller.model_mass_error has 3 values, the robot has 2 links")
scenario("scenario-switches-a-list", {"controller": {"switches": [1, 2]}}, S,
         "controller.switches = [1, 2] must be a table")
scenario("scenario-unknown-switch", {"controller": {"switches": {"telepathy": True}}}, S, "unknown switch in ['telepathy']")
scenario("scenario-bad-switch-value", {"controller": {"switches": {"motion_ff": "yes"}}}, S, "switch motion_ff = 'yes'")
scenario("scenario-gains-wrong-length", {"controller": {"adp": {"k_eq": [1.0, 2.0, 3.0]}}}, S,
         "controller.adp.k_eq has 3 values, the robot has nv = 2 joints")
scenario("scenario-zero-control-weight", {"controller": {"adp": {"R": 0.0}}}, S, "controller.adp.R = 0.0 is out of range")
scenario("scenario-empty-critic-band", {"controller": {"adp": {"p_min": 500.0}}}, S,
         "controller.adp.p_min = 500 is not below controller.adp.p_max = 200")
scenario("scenario-critic-weights-wrong-length", {"controller": {"adp": {"W0": [1.0, 2.0]}}}, E.DimensionError,
         "W0 has shape (2,), expected (3,)")
scenario("scenario-no-rbf-centres", {"controller": {"adp": {"centres": []}}}, S, "centres () must be a non-empty list")
scenario("scenario-nan-critic-weight", {"controller": {"adp": {"W0": [1.0, float("nan"), 3.0]}}}, S,
         "controller.adp.W0[1] = nan must be a finite number")
scenario("scenario-unknown-gain-scaling", {"controller": {"adp": {"gain_scaling": "log"}}}, S, "gain_scaling = 'log' is not one of")
scenario("scenario-negative-warmup", {"controller": {"mode": "ftc", "ftc": {"t_warmup": -1.0}}}, S,
         "controller.ftc.t_warmup = -1.0 is out of range: it must be >= 0")
scenario("scenario-negative-noise", {"noise": {"q": -0.1}}, S, "noise.q = -0.1 is out of range: it must be >= 0")
scenario("scenario-noise-wrong-length", {"noise": {"q": [1e-3, 1e-3, 1e-3]}}, S, "noise.q has 3 values, expected 1 or 2")
scenario("scenario-random-model-error-with-exact-model", {"controller": {"model": "exact"}, "noise": {"mass_error": 0.1}},
         S, "noise.mass_error = 0.1 with controller.model = 'exact'")
scenario("scenario-filter-above-nyquist", {"filter": {"v": 600.0}}, S,
         "filter.v = 600.0 Hz is not below the Nyquist frequency 500 Hz")
scenario("scenario-filter-wrong-length", {"filter": {"q": [1.0, 2.0, 3.0]}}, S, "filter.q has 3 values, expected 1 or 2")
scenario("scenario-faults-a-number", {"faults": 3}, S, "faults = 3 must be a list")
scenario("scenario-fault-a-number", {"faults": [3]}, S, "faults[0] = 3 must be a table")
scenario("scenario-fault-without-kind", {"faults": [{"joint": 0, "value": 1.0}]}, F,
         "faults[0]: expected a table with a 'kind' key")
scenario("scenario-unknown-fault-kind", fault(kind="melt"), F, "unknown fault kind 'melt'")
scenario("scenario-fault-kind-a-list", fault(kind=[1]), S, "faults[0].kind = [1] must be a string")
scenario("scenario-unknown-fault-field", fault(colour="red"), F, "unknown field(s) ['colour'] for a step fault")
scenario("scenario-fault-field-missing", fault(value=None), F, "missing field(s) ['value'] for a step fault")
scenario("scenario-fault-joint-beyond-the-robot", fault(joint=5), F,
         "faults[0].joint = 5 is not a joint of a 2-joint robot")
scenario("scenario-fault-joint-fraction", fault(joint=0.5), F, "joint must be an int >= 0 or a joint name, got 0.5")
scenario("scenario-fault-onset-negative", fault(onset=-1.0), F, "onset must be finite and >= 0 s, got -1.0")
scenario("scenario-fault-ends-before-onset", fault(onset=2.0, end=1.0), F, "end must be > onset = 2.0 s, got end = 1.0")
scenario("scenario-fault-value-text", fault(value="big"), F, "value must be a finite number, got 'big'")
scenario("scenario-fault-kappa-above-one", {"faults": [{"kind": "loss_of_effectiveness", "joint": 0, "kappa": 2.0}]}, F,
         "kappa must be in [0, 1], got 2.0")
scenario("scenario-fault-zero-on-time", {"faults": [{"kind": "intermittent", "joint": 0, "value": 1.0,
                                                     "on_time": 0.0, "off_time": 1.0}]}, F,
         "on_time must be > 0 s, got 0.0")
scenario("scenario-fault-negative-ramp-limit", {"faults": [{"kind": "ramp", "joint": 0, "rate": 1.0, "limit": -1.0}]},
         F, "limit must be >= 0 N·m, got -1.0")
scenario("scenario-two-robot-sources", {"robot": {"assembly": "planar_3", "urdf": "arm.urdf"}}, S,
         "are both set: one would silently win", names="robot.assembly = 'planar_3' and robot.urdf = '{tmp}/arm.urdf'")
scenario("scenario-assembly-not-found", {"robot": {"assembly": "nowhere"}}, A, "assembly file not found")
scenario("scenario-urdf-not-found", {"robot": {"urdf": "missing.urdf"}}, M, "missing.urdf: file not found")
scenario("scenario-unknown-example-robot", {"robot": {"example": "no_such_robot"}}, M,
         "unknown example robot 'no_such_robot'")
scenario("scenario-unknown-tool-frame", {"robot": {"tool_frame": "fingertip"}}, M, "unknown frame 'fingertip'")
scenario("scenario-lock-unknown-joint", {"robot": {"lock": ["wrist"]}}, M, "unknown joint(s) ['wrist'] to lock")
scenario("scenario-lock-a-number", {"robot": {"lock": [3]}}, S, "robot.lock[0] = 3 must be a string")
scenario("scenario-lock-a-joint-twice", {"robot": {"lock": ["joint1", "joint1"]}}, S,
         "robot.lock = ['joint1', 'joint1'] names 'joint1' twice")
scenario('scenario-lock-every-joint', {'robot': {'lock': ['joint1', 'joint2']}}, M, 'no moving joint')
scenario('scenario-urdf-name-too-long', {'robot': {'urdf': 'u' * 300 + '.urdf'}}, M, 'file not found')
scenario('scenario-assembly-name-too-long', {'robot': {'assembly': 'a' * 300}}, A, 'assembly file not found')
scenario("scenario-unknown-robot-key", {"robot": {"model": "ur5"}}, S, "unknown key(s) ['model'] in [robot]",
         names="{path}")
scenario("scenario-name-climbs-out", {"name": "../outside"}, S, "name = '../outside' cannot name a folder of results")
scenario("scenario-name-with-a-slash", {"name": "runs/a"}, S, "name = 'runs/a' cannot name a folder of results")
scenario("scenario-name-padded", {"name": " padded "}, S, "name = ' padded ' cannot name a folder of results")
scenario("scenario-name-a-number", {"name": 3}, S, "name = 3 must be a string", names="{path}")
scenario("scenario-too-few-ticks", sim(duration=0.0005), S, "is 0.5 control ticks: a run needs at least 2")
scenario("scenario-log-beyond-memory", sim(duration=1e12), S, "simulation.duration = 1e+12 s at 1000 Hz")


def _robot_file(pairs):
    """make(): tmp/robot.urdf (ARM_URDF broken by ``pairs``) and a scenario running it."""
    def make(tmp: Path) -> Path:
        (tmp / "robot.urdf").write_text(_replaced(ARM_URDF, *pairs))
        path = tmp / "scenario.toml"
        path.write_text(dumps(merge(SCENARIO, {"robot": {"urdf": str(tmp / "robot.urdf")}})))
        return path
    return make


scenario("scenario-robot-urdf-negative-mass", None, M, "negative mass -2.0 kg",
         make=_robot_file([(UPPER_MASS, '<mass value="-2"/>')]), names="{tmp}/robot.urdf")
scenario("scenario-robot-urdf-without-joints", None, M, "no moving joint",
         make=_robot_file([(SHOULDER, '<joint name="shoulder" type="fixed">'),
                           (ELBOW, '<joint name="elbow" type="fixed">')]), names="{tmp}/robot.urdf")


# ---------------------------------------------------------------------------- campaign files
K = E.CampaignError
CAMPAIGN = {"name": "corpus", "base": "paper-a", "seeds": 1, "set": {"simulation.duration": 0.05}}


def campaign(id, data, error, fragment, **kw):
    """A campaign case: raw text/bytes, or changes merged into a valid one-run campaign."""
    content = data if isinstance(data, (str, bytes)) else dumps(merge(CAMPAIGN, data))
    case(id, "campaign", kw.pop("make", _write("campaign.toml", content)), error, fragment, **kw)


def axes(**kw):
    return {"axes": {k.replace("__", "."): v for k, v in kw.items()}}


campaign("campaign-bad-toml", "base = \n", K, "not valid TOML")
campaign('campaign-not-utf8', b'base = "paper-\xff"\n', K, 'UTF-8')
campaign("campaign-file-not-found", "", K, "campaign file not found", make=_nothing("missing.toml"))
campaign("campaign-unknown-key", {"workers": 2}, K, "unknown key(s) ['workers']")
campaign("campaign-empty-name", {"name": ""}, K, "name = '' is not valid")
campaign("campaign-name-a-number", {"name": 3}, K, "name = 3 is not valid")
campaign("campaign-name-climbs-out", {"name": "../../outside"}, K, "name = '../../outside' is not valid")
campaign("campaign-unknown-sampling", {"sampling": "latin"}, K, "sampling = 'latin' is not valid")
campaign("campaign-random-without-samples", {"sampling": "random"}, K, "sampling = 'random' needs samples >= 1")
campaign("campaign-negative-samples", {"samples": -1}, K, "samples = -1 is not valid")
campaign("campaign-zero-seeds", {"seeds": 0}, K, "seeds = 0 must be a count >= 1")
campaign("campaign-repeated-seeds", {"seeds": [1, 1]}, K, "seeds = [1, 1] must be a count >= 1 or a list of distinct")
campaign("campaign-negative-seed", {"seeds": [-1]}, K, "seeds = [-1] must be a count")
campaign("campaign-seeds-a-string", {"seeds": "3"}, K, "seeds = '3' must be a count")
campaign("campaign-set-not-a-table", {"set": 3}, K, "[set] must be a table of dotted keys")
campaign("campaign-axes-not-a-table", {"axes": [1, 2]}, K, "[axes] must be a table of dotted keys")
campaign("campaign-empty-axis", axes(noise__q=[]), K, "axis 'noise.q' = [] must be a non-empty list")
campaign("campaign-axis-a-number", axes(noise__q=0.1), K, "axis 'noise.q' = 0.1 must be a non-empty list")
campaign("campaign-range-reversed", axes(noise__q={"range": [1.0, 0.0], "num": 3}), K,
         "range [1, 0] must have low < high")
campaign("campaign-range-three-numbers", axes(noise__q={"range": [0.0, 1.0, 2.0], "num": 3}), K,
         "range = [0.0, 1.0, 2.0] must be two numbers")
campaign("campaign-range-text", axes(noise__q={"range": ["a", "b"], "num": 3}), K, "range = ['a', 'b'] must be two numbers")
campaign("campaign-log-range-from-zero", axes(noise__q={"range": [0.0, 1.0], "num": 3, "log": True}), K,
         "and low > 0 (log)")
campaign("campaign-log-not-boolean", axes(noise__q={"range": [0.1, 1.0], "num": 3, "log": "yes"}), K,
         "log = 'yes' must be true or false")
campaign("campaign-one-grid-point", axes(noise__q={"range": [0.0, 1.0], "num": 1}), K, "num = 1 must be an integer >= 2")
campaign("campaign-fractional-grid", axes(noise__q={"range": [0.0, 1.0], "num": 2.5}), K, "num = 2.5 must be an integer")
campaign("campaign-range-without-num", axes(noise__q={"range": [0.0, 1.0]}), K, "is a range without 'num'")
campaign("campaign-range-unknown-key", axes(noise__q={"range": [0.0, 1.0], "num": 3, "step": 0.1}), K,
         "a table needs 'range'")
campaign("campaign-range-nan", axes(noise__q={"range": [float("nan"), 1.0], "num": 3}), K,
         "range [nan, 1] must have low < high")
campaign("campaign-seed-as-an-axis", axes(simulation__seed=[1, 2]), K, "simulation.seed is set by the top-level 'seeds'")
campaign("campaign-seed-in-set", {"set": {"simulation.seed": 1}}, K, "simulation.seed is set by the top-level 'seeds'")
campaign("campaign-key-in-set-and-axes", merge(axes(noise__q=[0.1, 0.2]), {"set": {"noise.q": 0.1}}), K,
         "'noise.q' is both in [set] and in [axes]")
campaign("campaign-no-base", {"base": None}, K, "no base scenario")
campaign("campaign-base-not-found", {"base": "nowhere"}, K, "scenario file not found [nowhere]")
campaign("campaign-report-unknown-key", {"report": {"colour": "red"}}, K, "[report] = {'colour': 'red'} has unknown keys")
campaign("campaign-heatmap-not-axes", merge(axes(noise__q=[0.0, 0.1], noise__v=[0.0]),
                                            {"report": {"heatmap": ["noise.q", "noise.f_c"]}}), K,
         "report.heatmap = ['noise.q', 'noise.f_c'] must name two axes")
campaign("campaign-unknown-metric", {"report": {"metric": "accuracy"}}, K, "report.metric = 'accuracy' is not a metric")
campaign("campaign-negative-settle", {"settle": -1.0}, K, "settle = -1.0 is not valid")
campaign("campaign-nan-post-delay", {"post_delay": float("nan")}, K, "post_delay = nan is not valid")
campaign("campaign-save-results-a-string", {"save_results": "yes"}, K, "save_results = 'yes' is not valid")
campaign("campaign-fractional-sampling-seed", {"sampling_seed": 1.5}, K, "sampling_seed = 1.5 is not valid")
campaign("campaign-axis-value-out-of-range", axes(noise__v=[-1.0]), K,
         "noise.v = -1.0 is out of range: it must be >= 0")
campaign("campaign-axis-unknown-key", axes(simulation__colour=["red"]), K, "override 'simulation.colour': unknown key")
campaign("campaign-set-bad-value", {"set": {"simulation.duration": -5.0}}, K,
         "simulation.duration = -5.0 is out of range")
campaign("campaign-fault-field-without-fault", merge(axes(faults__joint=[0]), {"set": {"faults": []}}), K,
         "['faults.joint'] given but the run has no fault")
campaign("campaign-fault-axis-a-number", axes(faults=[3]), K, "faults = 3: a fault table or a list of fault tables")
campaign("campaign-controller-axis-a-string", axes(controller=["adp"]), K, "controller = 'adp': a table of [controller] keys")
campaign("campaign-fault-joint-beyond-the-robot", axes(faults__joint=[7]), K,
         "faults[0].joint = 7 is not a joint of a 2-joint robot")
campaign('campaign-scenario-axis-a-number', {'base': None, 'axes': {'scenario': [3]}}, K, 'scenario')


# ---------------------------------------------------------------------------- result files
@functools.cache
def _result():
    """A short run of paper-a (0.02 s, 21 samples), made once."""
    return ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.02}))


def _saved(tmp: Path) -> Path:
    return _result().save(tmp / "good.npz")


def _arrays(tmp: Path) -> dict:
    with np.load(_saved(tmp)) as npz:
        return {k: npz[k] for k in npz.files}


def _meta(**changes) -> np.ndarray:
    r = _result()
    meta = {"success": r.success, "message": r.message, "scenario": r.scenario, "wall_time": r.wall_time,
            "timing": r.timing, "identified": r.identified, "format": "ftpf-result-1"}
    meta.update(changes)
    return np.array(json.dumps(meta))


def _npz(**changes):
    """make(): the saved run with arrays replaced (None removes one; a callable gets the
    result and gives the array)."""
    def make(tmp: Path) -> Path:
        arrays = _arrays(tmp)
        for k, v in changes.items():
            v = v(_result()) if callable(v) else v
            if v is None:
                del arrays[k]
            else:
                arrays[k] = v
        path = tmp / "run.npz"
        np.savez(path, **arrays)
        return path
    return make


def _bytes(transform):
    """make(): run.npz holding ``transform(bytes of the saved run)``."""
    def make(tmp: Path) -> Path:
        path = tmp / "run.npz"
        path.write_bytes(transform(_saved(tmp).read_bytes()))
        return path
    return make


def _flip_in_data(raw: bytes) -> bytes:
    b = bytearray(raw)
    b[raw.index(b"NUMPY", raw.index(b"q.npy")) + 200] ^= 0xFF  # inside q's data: its CRC fails
    return bytes(b)


def _zip_of_text() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("readme.txt", "not a result")
    return buf.getvalue()


def _npy() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    return buf.getvalue()


def npz(id, make, error, fragment, **kw):
    case(id, "npz", make, error, fragment, **kw)


def _export(tmp, path, **kw):
    _export_to(tmp / "out" / "view.html", ftpf.Result.load(path), **kw)


def _export_to(target, result=None, **kw):
    from ftpf.viz import export_html

    export_html(_result() if result is None else result, target, **kw)


def _run_campaign(path, out, **kw):
    from ftpf.campaign import run_campaign

    run_campaign(path, out, progress=False, **kw)


R = E.FtpfError
NAN = float("nan")
npz("npz-zero-bytes", _write("run.npz", b""), R, "not an .npz (zip) archive at all")
npz("npz-random-bytes", _write("run.npz", bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8))), R,
    "not an .npz (zip) archive at all")
npz("npz-json-text", _write("run.npz", '{"t": [0, 1]}'), R, "not an .npz (zip) archive at all")
npz("npz-an-npy-file", _write("run.npz", _npy()), R, "not an .npz (zip) archive at all")
npz("npz-gzipped", _bytes(gzip.compress), R, "not an .npz (zip) archive at all")
npz("npz-zip-of-text", _write("run.npz", _zip_of_text()), R, "no meta, t, q, v, q_d")
npz("npz-truncated-to-100-bytes", _bytes(lambda raw: raw[:100]), R, "not a readable ftpf result file (BadZipFile")
npz("npz-truncated-to-90-percent", _bytes(lambda raw: raw[:len(raw) * 9 // 10]), R, "not a readable ftpf result file")
npz("npz-last-bytes-cut", _bytes(lambda raw: raw[:-10]), R, "not a readable ftpf result file")
npz("npz-corrupted-data", _bytes(_flip_in_data), R, "Bad CRC-32 for file 'q.npy'")
npz("npz-without-meta", _npz(meta=None), R, "no meta in it")
npz("npz-without-t", _npz(t=None), R, "no t in it")
npz("npz-without-phi", _npz(phi=None), R, "no phi in it")
npz("npz-meta-not-json", _npz(meta=np.array("{not json")), R, "JSONDecodeError")
npz("npz-meta-a-list", _npz(meta=np.array("[1, 2]")), R, "its metadata lacks success, message or scenario")
npz("npz-meta-scenario-a-string", _npz(meta=_meta(scenario="paper-a")), R,
    "its metadata's scenario = 'paper-a' is not a table")
npz("npz-meta-success-a-string", _npz(meta=_meta(success="no")), R, "its metadata's success = 'no' is not true or false")
npz("npz-meta-message-a-list", _npz(meta=_meta(message=[1])), R, "its metadata's message = [1] is not a string")
npz("npz-q-all-nan", _npz(q=lambda r: np.full_like(r.q, NAN)), R, "q or v is NaN at every sample")
npz("npz-v-all-nan", _npz(v=lambda r: np.full_like(r.v, NAN)), R, "q or v is NaN at every sample")
npz("npz-everything-nan", _npz(**{k: (lambda k: lambda r: np.full_like(getattr(r, k), NAN))(k)
                                  for k in ARRAY_NAMES}), R, "t holds non-finite times")
npz("npz-t-two-dimensional", _npz(t=lambda r: r.t.reshape(-1, 1)), R, "t has shape (21, 1)")
npz("npz-t-integers", _npz(t=lambda r: np.arange(len(r))), R, "t has shape (21,) and dtype int64, expected (T,) floats")
npz("npz-t-infinite", _npz(t=lambda r: np.where(np.arange(len(r)) == 3, np.inf, r.t)), R, "t holds non-finite times")
npz("npz-t-backwards", _npz(t=lambda r: r.t[::-1].copy()), R, "t is not increasing: t[0] = 0.02 s, t[1] = 0.019 s")
npz("npz-t-repeated", _npz(t=lambda r: np.zeros(len(r))), R, "t is not increasing: t[0] = 0 s, t[1] = 0 s")
npz("npz-phi-shorter", _npz(phi=lambda r: r.phi[:-2]), R, "phi has shape (19, 1)")
npz("npz-f_d-columns", _npz(f_d=lambda r: np.zeros((len(r), 3))), R, "f_d has 3 columns, f_c has 1")
npz("npz-q-one-dimensional", _npz(q=lambda r: r.q[:, 0].copy()), R, "q has shape (21,)")
npz("npz-tau-strings", _npz(tau=lambda r: np.full((len(r), 2), "x")), R, "tau has shape (21, 2) and dtype <U1")
npz("npz-q-complex", _npz(q=lambda r: r.q.astype(complex)), R, "q has shape (21, 2) and dtype complex128")
npz("npz-object-array", _npz(q=lambda r: np.array([object()] * len(r), dtype=object)), R,
    "Object arrays cannot be loaded when allow_pickle=False")
npz("npz-a-folder", _folder("run.npz"), R, "is a folder, not a result file")
npz("npz-file-name-too-long", _nothing("n" * 300 + ".npz"), R, "File name too long")
npz("npz-not-found", _nothing("run.npz"), R, "no such file")
npz("npz-scenario-not-a-scenario", _npz(meta=_meta(scenario={"colour": "red"})), S,
    "unknown key(s) ['colour'] in [scenario]", api=_export, names=None)
npz("npz-no-samples", _npz(**{k: (lambda k: lambda r: getattr(r, k)[:0])(k) for k in ARRAY_NAMES}),
    E.VisualizationError, "the run has no samples", api=_export, names=None)
npz('npz-q-wider-than-the-robot', _npz(q=lambda r: np.zeros((len(r), 5)), q_d=lambda r: np.zeros((len(r), 5))), R, 'q has 5 columns', api=_export, names=None)


# ---------------------------------------------------------------------------- command lines
def cli(id, argv, error, fragment, *, make=None, **kw):
    """A command-line case: ``argv(tmp, path)`` on the input ``make`` makes (default: none)."""
    case(id, "cli", make or (lambda tmp: tmp), error, fragment, cli=argv, names=kw.pop("names", None), **kw)


def _run(*extra):
    return lambda tmp, path: ["run", "paper-a", "--duration", "0.05", "--out", str(tmp / "out"), "-q", "--no-plots",
                              *extra]


def _run_out(out):
    return lambda tmp, path: ["run", "paper-a", "--duration", "0.05", "--out", str(out(tmp, path)), "-q"]


def _view(*extra):
    return lambda tmp, path: ["view", str(_saved(tmp)), "--html", str(tmp / "out" / "view.html"), *extra]


def _blocker(tmp: Path) -> Path:
    (tmp / "blocker").write_text("a file")
    return tmp / "blocker"


def _twin_scenario(overrides):
    return lambda tmp, path: ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.05, **overrides}))


NOT_A_FLAG = "argparse refuses it before any ftpf code runs: no Python twin"
cli("cli-no-command", lambda tmp, path: [], USAGE, "the following arguments are required: command", no_api=NOT_A_FLAG)
cli("cli-unknown-command", lambda tmp, path: ["simulate", "paper-a"], USAGE, "invalid choice: 'simulate'", no_api=NOT_A_FLAG)
cli("cli-unknown-flag", _run("--frobnicate"), USAGE, "unrecognized arguments: --frobnicate", no_api=NOT_A_FLAG)
cli("cli-fps-zero", _view("--fps", "0"), USAGE, "argument --fps: 0 is not a positive number",
    api=lambda tmp, path: _export(tmp, _saved(tmp), fps=0), api_error=E.VisualizationError,
    api_fragment="fps = 0 must be a positive number")
cli("cli-fps-negative", _view("--fps", "-5"), USAGE, "argument --fps: -5 is not a positive number",
    api=lambda tmp, path: _export(tmp, _saved(tmp), fps=-5.0), api_error=E.VisualizationError,
    api_fragment="fps = -5.0 must be a positive number")
cli("cli-fps-nan", _view("--fps", "nan"), USAGE, "argument --fps: nan is not a positive number",
    api=lambda tmp, path: _export(tmp, _saved(tmp), fps=NAN), api_error=E.VisualizationError,
    api_fragment="fps = nan must be a positive number")
cli("cli-speed-zero", _view("--speed", "0"), USAGE, "argument --speed: 0 is not a positive number",
    api=lambda tmp, path: _export(tmp, _saved(tmp), speed=0), api_error=E.VisualizationError,
    api_fragment="speed = 0 must be a positive number")
cli("cli-speed-infinite", _view("--speed", "inf"), USAGE, "argument --speed: inf is not a positive number",
    api=lambda tmp, path: _export(tmp, _saved(tmp), speed=float("inf")), api_error=E.VisualizationError,
    api_fragment="speed = inf must be a positive number")
cli("cli-samples-zero", lambda tmp, path: ["check", "planar_3", "--samples", "0"], USAGE,
    "argument --samples: 0 is not a positive integer",
    api=lambda tmp, path: check_dynamics(ftpf.load_assembly("planar_3"), samples=0),
    api_error=E.DimensionError, api_fragment="at least one state")
cli("cli-samples-fraction", lambda tmp, path: ["check", "planar_3", "--samples", "2.5"], USAGE,
    "argument --samples: '2.5' is not an integer", no_api=NOT_A_FLAG)
cli("cli-duration-text", _run("--duration", "abc"), USAGE, "argument --duration: invalid float value: 'abc'",
    no_api=NOT_A_FLAG)
cli("cli-unknown-mode-flag", _run("--mode", "literal"), USAGE, "argument --mode: invalid choice: 'literal'",
    api=_twin_scenario({"controller.mode": "literal"}), api_error=S, api_fragment="controller.mode = 'literal' is not one of")
cli("cli-unknown-controller-flag", _run("--controller", "pid"), USAGE, "argument --controller: invalid choice: 'pid'",
    api=_twin_scenario({"controller.kind": "pid"}), api_error=S, api_fragment="controller.kind = 'pid' is not one of")
cli("cli-window-one-number", _view("--window", "1"), USAGE, "argument --window: expected 2 arguments", no_api=NOT_A_FLAG)
cli("cli-window-reversed", _view("--window", "0.015", "0.005"), E.VisualizationError,
    "time window [0.015, 0.005] is empty", api=lambda tmp, path: _export(tmp, _saved(tmp), window=(0.015, 0.005)))
cli('cli-window-outside-the-run', _view('--window', '5', '6'), E.VisualizationError, 'outside the run', api=lambda tmp, path: _export(tmp, _saved(tmp), window=(5.0, 6.0)))
cli('cli-at-nan', _view('--at', 'nan'), E.VisualizationError, '--at', api=lambda tmp, path: _export(tmp, _saved(tmp), at=NAN))
cli("cli-duration-zero", _run("--duration", "0"), S, "simulation.duration = 0.0 is out of range: it must be > 0",
    api=_twin_scenario({"simulation.duration": 0.0}))
cli("cli-duration-nan", _run("--duration", "nan"), S, "simulation.duration = nan must be a finite number",
    api=_twin_scenario({"simulation.duration": NAN}))
cli("cli-set-without-equals", _run("--set", "fast"), S, "override 'fast' has no '='",
    api=lambda tmp, path: parse_override("fast"))
cli("cli-set-unknown-table", _run("--set", "solver.tol=1e-9"), S, "override 'solver.tol': 'solver' is not a table",
    api=_twin_scenario({"solver.tol": 1e-9}))
cli("cli-set-unknown-key", _run("--set", "simulation.dt=0.001"), S, "override 'simulation.dt': unknown key 'dt'",
    api=_twin_scenario({"simulation.dt": 0.001}))
cli("cli-set-bad-value", _run("--set", "simulation.control_rate=fast"), S,
    "simulation.control_rate = 'fast' must be a number", api=_twin_scenario({"simulation.control_rate": "fast"}))
cli("cli-set-name-climbs-out", _run("--set", "name=../../x"), S, "name = '../../x' cannot name a folder",
    api=_twin_scenario({"name": "../../x"}))
cli("cli-set-lock-a-number", _run("--set", "robot.lock=3"), S, "robot.lock = 3 must be a list",
    api=_twin_scenario({"robot.lock": 3}))
cli("cli-scenario-not-found", lambda tmp, path: ["run", str(tmp / "nowhere.toml"), "--out", str(tmp / "out")], S,
    "scenario file not found", names="{tmp}/nowhere.toml",
    api=lambda tmp, path: ftpf.load_scenario(tmp / "nowhere.toml"))
cli("cli-run-out-is-a-file", _run_out(lambda tmp, path: path), E.OutputError,
    "is a file, not a folder", make=_blocker, names="{path}",
    api=lambda tmp, path: output_folder(path))
cli("cli-run-out-inside-a-file", _run_out(lambda tmp, path: path / "sub"),
    E.OutputError, "is a file, so no folder can be made inside it", make=_blocker, names="{path}",
    api=lambda tmp, path: output_folder(path / "sub"))
cli("cli-run-out-under-dev-null", _run_out(lambda tmp, path: "/dev/null/run"),
    E.OutputError, "/dev/null is a file, so no folder can be made inside it",
    api=lambda tmp, path: output_folder("/dev/null/run"))


def _locked(tmp: Path) -> Path:
    (tmp / "locked").mkdir()
    (tmp / "locked").chmod(0o500)
    return tmp / "locked"


cli("cli-run-out-unwritable", _run_out(lambda tmp, path: path / "run"),
    E.OutputError, "Permission denied", make=_locked, names="{path}/run",
    api=lambda tmp, path: output_folder(path / "run"),
    skip="root writes into a read-only folder" if os.geteuid() == 0 else "")
cli("cli-assemble-into-a-folder", lambda tmp, path: ["assemble", "planar_3", "-o", str(tmp / "out")], E.OutputError,
    "is a folder; a file is wanted here", make=lambda tmp: (tmp / "out").mkdir() or tmp / "out", names="{path}",
    api=lambda tmp, path: ftpf.load_assembly("planar_3").to_urdf(path))
cli("cli-assemble-inside-a-file", lambda tmp, path: ["assemble", "planar_3", "-o", str(path / "arm.urdf")],
    E.OutputError, "is a file, not a folder", make=_blocker, names="{path}",
    api=lambda tmp, path: ftpf.load_assembly("planar_3").to_urdf(path / "arm.urdf"))
cli("cli-html-into-a-folder", lambda tmp, path: ["view", str(_saved(tmp)), "--html", str(path)], E.OutputError,
    "is a folder; a file is wanted here", make=_folder("page"), names="{path}",
    api=lambda tmp, path: _export_to(path))
cli("cli-html-inside-a-file", lambda tmp, path: ["view", str(_saved(tmp)), "--html", str(path / "v.html")],
    E.OutputError, "is a file, not a folder", make=_blocker, names="{path}",
    api=lambda tmp, path: _export_to(path / "v.html"))
cli("cli-campaign-out-is-a-file", lambda tmp, path: ["campaign", str(_small_campaign(tmp)), "--out", str(path), "-q"],
    E.OutputError, "is a file, not a folder", make=_blocker, names="{path}",
    api=lambda tmp, path: _run_campaign(_small_campaign(tmp), path, workers=1))
cli('cli-campaign-zero-workers', lambda tmp, path: ['campaign', str(_small_campaign(tmp)), '--workers', '0', '--out', str(tmp / 'out'), '-q'], K, 'workers = 0 must be an integer >= 1', api=lambda tmp, path: _run_campaign(_small_campaign(tmp), tmp / 'out', workers=0))
cli("cli-check-unknown-example", lambda tmp, path: ["check", "example:no_such_robot"], M,
    "unknown example robot 'no_such_robot'", api=lambda tmp, path: ftpf.Robot.from_example("no_such_robot"))
cli("cli-check-a-folder", lambda tmp, path: ["check", str(path)], A, "assembly file not found", make=_folder("arm"),
    names="{path}", api=lambda tmp, path: load_robot(str(path)))


def _small_campaign(tmp: Path) -> Path:
    path = tmp / "small.toml"
    path.write_text(dumps(CAMPAIGN))
    return path


# ---------------------------------------------------------------------------- the routes
def _default_cli(kind: str, tmp: Path, path: Path) -> list[str]:
    out = tmp / "out"
    return {"urdf": ["check", str(path)],
            "module": ["assemble", str(path), "-o", str(out / "arm.urdf")],
            "assembly": ["assemble", str(path), "-o", str(out / "arm.urdf")],
            "scenario": ["run", str(path), "--out", str(out), "-q", "--no-plots"],
            "campaign": ["campaign", str(path), "--out", str(out), "-q", "--no-plots", "--workers", "1"],
            "npz": ["view", str(path), "--html", str(out / "view.html")]}[kind]


def _default_api(kind: str, tmp: Path, path: Path) -> None:
    if kind == "urdf":
        ftpf.Robot.from_urdf(path)
    elif kind in ("module", "assembly"):
        ftpf.load_assembly(path)
    elif kind == "scenario":
        ftpf.simulate(ftpf.load_scenario(path))
    elif kind == "campaign":
        from ftpf.campaign import expand, load_campaign, validate

        spec = load_campaign(path)
        validate(spec, expand(spec))
    elif kind == "npz":
        ftpf.Result.load(path)
    else:  # pragma: no cover - every cli row names its twin or says why it has none
        raise AssertionError(kind)


def _files_in(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()) if folder.is_dir() else []


def _names(case: Case, tmp: Path, path: Path) -> str | None:
    return None if case.names is None else case.names.format(path=path, tmp=tmp)


def _params(route: str):
    out = []
    for c in CASES:
        if route == "cli" and c.no_cli or route == "api" and c.no_api:
            continue
        marks = []
        if c.skip:
            marks.append(pytest.mark.skip(reason=c.skip))
        reason = c.xfail_cli if route == "cli" else c.xfail_api
        if reason:
            marks.append(pytest.mark.xfail(strict=True, reason=reason, raises=c.bug or (AssertionError, pytest.fail.Exception)))
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


@pytest.fixture
def tmp(tmp_path):
    yield tmp_path
    for p in tmp_path.rglob("*"):  # a read-only folder of a case must not stop pytest's clean-up
        if p.is_dir():
            p.chmod(0o700)


@pytest.mark.parametrize("case", _params("cli"))
def test_cli(case: Case, tmp: Path, capfd):
    path = case.make(tmp)
    argv = (case.cli or (lambda t, p: _default_cli(case.kind, t, p)))(tmp, path)
    capfd.readouterr()
    code = None
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    lines = [line for line in err.splitlines() if line.strip()]
    if case.error == USAGE:
        assert code == 2, (code, err)
        errors = [line for line in lines if ": error: " in line]
        assert len(errors) == 1 and errors[0] == lines[-1] and errors[0].startswith("ftpf"), err
        assert case.fragment in errors[0], err
        return
    assert code == 1, (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert case.fragment in lines[0], err
    where = _names(case, tmp, path)
    if where is not None:
        assert where in lines[0], err
    assert _files_in(tmp / "out") == [], "a refused command left files in its output folder"
    if case.no_api:  # the class too, from the sub-command's own function
        args = build_parser().parse_args(argv)
        args.command_line = "ftpf"
        with pytest.raises(case.error, match=re.escape(case.fragment)):
            args.func(args)


@pytest.mark.parametrize("case", _params("api"))
def test_api(case: Case, tmp: Path):
    path = case.make(tmp)
    error = case.api_error or case.error
    fragment = case.api_fragment or case.fragment
    assert error != USAGE and issubclass(error, E.FtpfError)
    with pytest.raises(error, match=re.escape(fragment)) as info:
        (case.api or (lambda t, p: _default_api(case.kind, t, p)))(tmp, path)
    where = _names(case, tmp, path)
    if where is not None and case.api_error is None:
        assert where in str(info.value)
    assert _files_in(tmp / "out") == [], "a refused call left files in the output folder"


# ---------------------------------------------------------------------------- the corpus itself
KINDS = ("urdf", "module", "assembly", "scenario", "campaign", "cli", "npz")


def test_the_corpus():
    """At least 120 distinct cases over every class, each with a route, each id once; every
    broken URDF differs from the valid one, which loads."""
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)) >= 120
    counts = {k: sum(c.kind == k for c in CASES) for k in KINDS}
    assert set(c.kind for c in CASES) == set(KINDS) and min(counts.values()) >= 10, counts
    for c in CASES:
        assert not (c.no_cli and c.no_api), c.id
        assert c.error == USAGE or issubclass(c.error, E.FtpfError), c.id
        assert c.fragment, c.id
        assert c.id.startswith(c.kind), c.id
    assert ftpf.Robot.from_urdf_string(ARM_URDF).nv == 2


def test_the_valid_inputs_the_cases_break_are_valid(tmp_path):
    """The inputs every case starts from are accepted as they are (so each case's error comes
    from what it broke)."""
    from ftpf.campaign import expand, load_campaign, validate

    (tmp_path / "arm.urdf").write_text(ARM_URDF)
    assert ftpf.Robot.from_urdf(tmp_path / "arm.urdf").nv == 2
    assert ftpf.load_assembly(_write("arm.toml", dumps({"name": "corpus", "modules": GOOD_CHAIN}))(tmp_path)).nv == 2
    kit = tmp_path / "kit"
    kit.mkdir()
    assert ftpf.load_assembly(_kit({"mytool": TOOL_ENTRY})(kit)).nv == 1
    result = ftpf.simulate(ftpf.load_scenario(_write("s.toml", dumps(SCENARIO))(tmp_path)))
    assert result.success and len(result) == 51
    line = merge(SCENARIO, merge(LINE, {"simulation": {"duration": 0.01}}))
    ftpf.run.build.build(ftpf.load_scenario(_write("line.toml", dumps(line))(tmp_path)))
    spec = load_campaign(_small_campaign(tmp_path))
    validate(spec, expand(spec))
    assert len(ftpf.Result.load(_saved(tmp_path))) == 21

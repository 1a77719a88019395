"""A corpus of malformed inputs, each rejected with its own ftpf error, on the command line and in
Python alike.

Every row of the corpus (``CASES``) is one broken input: an id, the class of input (URDF, kit
module, assembly file, scenario file, campaign file, command-line arguments, result .npz), how it
is made (under the test's tmp folder), the ftpf.errors class it must raise and a fragment of the
message. Each row is run by two routes:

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

The rows live in ``tests/corpus/<class>.toml``, one ``[[case]]`` table per row, read at collection
by ``_load``: a row is its file's ``[defaults]`` updated with the row's own keys. It holds the
fields of ``Case`` by name (``error`` and ``api_error`` name an ftpf.errors class or are
``"usage"``; ``names = false``: not checked; ``skip_as_root``: a skip reason when run as root) and
how its input is made:

* ``file``, the input's name under tmp (none: a command line's input is tmp itself), and what is
  there: ``content`` (text, written in ``encoding``, UTF-8 unless said); a ``recipe`` (a name in
  ``FILES``: bytes made by code); ``missing = true`` (nothing); ``folder = true`` (an empty
  folder); ``mode`` (its permissions); or, by class, ``replace`` (URDF: ARM_URDF with each
  ``[old, new]`` replaced), ``changes`` and ``remove`` (assembly, scenario, campaign, kit
  catalogue: the file's valid ``[base]`` with the changes merged in and the dotted keys taken out),
  ``arrays``, ``meta``, ``meta_text`` and ``remove`` (npz: the saved short run changed, ``ARRAYS``);
  the top of ``module.toml``, ``scenario.toml`` and ``npz.toml`` says more;
* ``argv`` (a command line's arguments) and ``api`` (a name in ``API``: the Python twin) with its
  keyword arguments ``api_args``; their strings may hold ``{tmp}``, ``{path}`` (the input),
  ``{saved}`` (the short run, saved under tmp) and ``{campaign}`` (a one-run campaign under tmp).

An unknown table, key, error class, recipe, api, array change or ``{field}``, and a file that is
not valid TOML, fail the collection with the file and the row named.
"""

from __future__ import annotations

import builtins
import copy
import dataclasses
import functools
import gzip
import inspect
import io
import json
import os
import re
import tomllib
import zipfile
from collections.abc import Callable
from pathlib import Path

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
CORPUS = Path(__file__).parent / "corpus"

#: The row class of an argparse usage error (exit 2), not an ftpf error.
USAGE = "usage"
KINDS = ("urdf", "module", "assembly", "scenario", "campaign", "cli", "npz")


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


# ---------------------------------------------------------------------------- the recipes
@functools.cache
def _result():
    """A short run of paper-a (0.02 s, 21 samples), made once."""
    return ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.02}))


def _saved(tmp: Path) -> Path:
    return _result().save(tmp / "good.npz")


def _small_campaign(tmp: Path) -> Path:
    path = tmp / "small.toml"
    path.write_text(dumps(BASE["campaign"]))
    return path


def _replaced(text: str, *pairs) -> str:
    """``text`` with each (old, new) replaced, each old found exactly once (a pair that matched
    nothing would leave the input valid)."""
    for old, new in pairs:
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
        text = text.replace(old, new)
    return text


def _zip_of_text(tmp: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("readme.txt", "not a result")
    return buf.getvalue()


def _npy(tmp: Path) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.zeros(3))
    return buf.getvalue()


def _run_bytes(tmp: Path) -> bytes:
    return _saved(tmp).read_bytes()


def _bad_crc(tmp: Path) -> bytes:
    raw = _run_bytes(tmp)
    b = bytearray(raw)
    b[raw.index(b"NUMPY", raw.index(b"q.npy")) + 200] ^= 0xFF  # inside q's data: its CRC fails
    return bytes(b)


def _first_90_percent(tmp: Path) -> bytes:
    raw = _run_bytes(tmp)
    return raw[:len(raw) * 9 // 10]


#: ``recipe``: a file's bytes, made by code: bytes no TOML string holds as they are (TOML text is
#: Unicode; a few stray bytes are ``content`` with ``encoding = "latin-1"`` instead, which maps
#: \u0000-\u00ff to the bytes 0-255 and keeps the row readable, where base64 would not), and the
#: saved short run's bytes broken.
FILES: dict[str, Callable[[Path], bytes]] = {
    "every_byte": lambda tmp: bytes(range(256)) * 8,
    "random_bytes": lambda tmp: bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8)),
    "npy_file": _npy,
    "zip_of_text": _zip_of_text,
    "run_gzipped": lambda tmp: gzip.compress(_run_bytes(tmp)),
    "run_first_100_bytes": lambda tmp: _run_bytes(tmp)[:100],
    "run_first_90_percent": _first_90_percent,
    "run_without_last_10_bytes": lambda tmp: _run_bytes(tmp)[:-10],
    "run_with_a_bad_crc": _bad_crc,
}

#: npz ``arrays``: an array of the saved run replaced by this function of the run's own array.
ARRAYS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "nan": lambda a: np.full_like(a, np.nan),
    "empty": lambda a: a[:0],
    "column": lambda a: a.reshape(-1, 1),
    "sample_numbers": lambda a: np.arange(len(a)),
    "inf_at_sample_3": lambda a: np.where(np.arange(len(a)) == 3, np.inf, a),
    "reversed": lambda a: a[::-1].copy(),
    "zeros": lambda a: np.zeros(len(a)),
    "zeros_3_columns": lambda a: np.zeros((len(a), 3)),
    "zeros_5_columns": lambda a: np.zeros((len(a), 5)),
    "without_last_2": lambda a: a[:-2],
    "first_column": lambda a: a[:, 0].copy(),
    "strings": lambda a: np.full((len(a), 2), "x"),
    "complex": lambda a: a.astype(complex),
    "objects": lambda a: np.array([object()] * len(a), dtype=object),
}


def _meta(**changes) -> np.ndarray:
    r = _result()
    meta = {"success": r.success, "message": r.message, "scenario": r.scenario, "wall_time": r.wall_time,
            "timing": r.timing, "identified": r.identified, "format": "ftpf-result-1"}
    meta.update(changes)
    return np.array(json.dumps(meta))


def _npz(tmp: Path, path: Path, row: dict, changes: dict) -> None:
    """The saved short run with the row's arrays removed, changed, and its metadata changed."""
    with np.load(_saved(tmp)) as npz:
        arrays = {k: npz[k] for k in npz.files}
    for k in row.get("remove", []):
        del arrays[k]
    for k, change in changes.items():
        arrays[k] = change(getattr(_result(), k))
    if "meta" in row:
        arrays["meta"] = _meta(**row["meta"])
    if "meta_text" in row:
        arrays["meta"] = np.array(row["meta_text"])
    np.savez(path, **arrays)


def _export_to(target, result=None, **kw):
    from ftpf.viz import export_html

    export_html(_result() if result is None else result, target, **kw)


def _export(tmp, path, *, file=None, fps=None, speed=None, window=None, at=None):
    """export_html of the result file (default: the row's input) into tmp/out/view.html, with the
    options the row gives (named here, so that a misspelt one fails the collection)."""
    options = {k: v for k, v in {"fps": fps, "speed": speed, "window": window, "at": at}.items() if v is not None}
    _export_to(tmp / "out" / "view.html", ftpf.Result.load(Path(file) if file else path), **options)


def _run_campaign(tmp, path, *, file, out, workers):
    from ftpf.campaign import run_campaign

    run_campaign(Path(file), Path(out), progress=False, workers=workers)


#: ``api``: a row's Python twin, called as api(tmp, path, **api_args).
API: dict[str, Callable] = {
    "export": _export,
    "export_short_run": lambda tmp, path, *, file: _export_to(Path(file)),
    "check_dynamics": lambda tmp, path, *, assembly, samples: check_dynamics(ftpf.load_assembly(assembly),
                                                                             samples=samples),
    "simulate": lambda tmp, path, **overrides: ftpf.simulate(
        ftpf.load_scenario("paper-a", {"simulation.duration": 0.05, **overrides})),
    "parse_override": lambda tmp, path, *, text: parse_override(text),
    "load_scenario": lambda tmp, path, *, file: ftpf.load_scenario(Path(file)),
    "output_folder": lambda tmp, path, *, folder: output_folder(Path(folder)),
    "to_urdf": lambda tmp, path, *, assembly, file: ftpf.load_assembly(assembly).to_urdf(Path(file)),
    "run_campaign": _run_campaign,
    "from_example": lambda tmp, path, *, name: ftpf.Robot.from_example(name),
    "load_robot": lambda tmp, path, *, spec: load_robot(spec),
}

#: What {name} in an ``argv`` or ``api_args`` string stands for (made only when a string names it).
FIELDS = {"tmp": lambda tmp, path: tmp, "path": lambda tmp, path: path,
          "saved": lambda tmp, path: _saved(tmp), "campaign": lambda tmp, path: _small_campaign(tmp)}


def _fill(value, tmp: Path, path: Path):
    if not isinstance(value, str):
        return value
    return value.format(**{k: f(tmp, path) for k, f in FIELDS.items() if "{" + k + "}" in value})


# ---------------------------------------------------------------------------- the loader
BASE: dict[str, dict] = {}       # each file's [base] (and scenario.toml's [line]): the valid input
DEFAULTS: dict[str, dict] = {}   # each file's [defaults]: what its rows hold unless they say
CASES: list[Case] = []

#: The keys a row may hold: the Case fields, the routes, and by class how its input is made.
FIELD_KEYS = {f.name for f in dataclasses.fields(Case)} - {"kind", "make", "cli", "api"}
ROW_KEYS = FIELD_KEYS | {"skip_as_root", "api", "api_args", "file"}
FILE_KEYS = {"content", "encoding", "recipe", "missing", "folder", "mode"}
KIND_KEYS = {"urdf": FILE_KEYS | {"replace"}, "assembly": FILE_KEYS | {"changes", "remove"},
             "scenario": FILE_KEYS | {"changes", "remove", "line", "robot_urdf"},
             "campaign": FILE_KEYS | {"changes", "remove"}, "npz": FILE_KEYS | {"arrays", "meta", "meta_text", "remove"},
             "module": {"content", "encoding", "changes", "remove", "catalogue", "kit", "files", "assembly"},
             "cli": FILE_KEYS | {"argv"}}
#: What ``error``, ``api_error`` and ``bug`` may name.
ERRORS = {k: v for k, v in {**vars(builtins), **vars(E)}.items() if isinstance(v, type) and issubclass(v, BaseException)}


def _known(name, table: dict, what: str, where: str):
    assert name in table, f"{where}: unknown {what} {name!r}, expected one of {sorted(table)}"
    return table[name]


def _error(name, where: str):
    if name == USAGE:
        return USAGE
    return _known(name, ERRORS, "error class", where)


def _changed(base: dict, row: dict) -> dict:
    """``base`` with the row's ``changes`` merged in and its ``remove`` (dotted keys) taken out."""
    changes = copy.deepcopy(row.get("changes", {}))  # a removal adds to it
    for dotted in row.get("remove", []):
        *tables, last = dotted.split(".")
        table = changes
        for name in tables:
            table = table.setdefault(name, {})
        table[last] = None  # merge() drops a key whose change is None
    return merge(base, changes)


def _kit(row: dict) -> Callable:
    """make(): tmp/mods, a kit (its modules.toml and its URDF files), and tmp/arm.toml, an assembly
    using it; returns arm.toml."""
    if "content" in row:
        catalogue = row["content"].encode(row.get("encoding", "utf-8"))
    elif row.get("catalogue", True):
        catalogue = dumps(_changed(BASE["module"]["catalogue"], row)).encode()
    else:
        catalogue = None
    files = {name: _replaced((KIT / spec["from"]).read_text(), *spec.get("replace", []))
             for name, spec in row["files"].items()}
    arm = dumps(merge(BASE["module"]["assembly"], row.get("assembly", {})))

    def make(tmp: Path) -> Path:
        if row.get("kit", True):
            (tmp / "mods").mkdir()
            if catalogue:
                (tmp / "mods" / "modules.toml").write_bytes(catalogue)
            for name, text in files.items():
                (tmp / "mods" / name).write_text(text)
        (tmp / row["file"]).write_text(arm)
        return tmp / row["file"]
    return make


def _writer(kind: str, row: dict, where: str) -> Callable:
    """write(tmp, path): the row's input file."""
    if "content" in row:
        data = row["content"].encode(row.get("encoding", "utf-8"))
    elif "recipe" in row:
        recipe = _known(row["recipe"], FILES, "recipe", where)
        return lambda tmp, path: path.write_bytes(recipe(tmp))
    elif kind == "npz":
        changes = {k: _known(name, ARRAYS, "array change", where) for k, name in row.get("arrays", {}).items()}
        if "*" in changes:
            changes = dict.fromkeys(ARRAY_NAMES, changes.pop("*")) | changes
        return lambda tmp, path: _npz(tmp, path, row, changes)
    elif kind == "urdf":
        data = _replaced(ARM_URDF, *row["replace"]).encode()
    elif "robot_urdf" in row:  # a scenario running tmp/robot.urdf, ARM_URDF broken
        urdf = _replaced(ARM_URDF, *row["robot_urdf"])

        def write(tmp: Path, path: Path) -> None:
            (tmp / "robot.urdf").write_text(urdf)
            path.write_text(dumps(merge(BASE[kind], {"robot": {"urdf": str(tmp / "robot.urdf")}})))
        return write
    else:
        base = merge(BASE[kind], BASE["line"]) if row.get("line") else BASE[kind]
        data = dumps(_changed(base, row)).encode()
    return lambda tmp, path: path.write_bytes(data)


def _maker(kind: str, row: dict, where: str) -> Callable:
    if kind == "module":
        return _kit(row)
    if "file" not in row:  # a command line with no input of its own
        return lambda tmp: tmp
    write = None if row.get("missing") or row.get("folder") else _writer(kind, row, where)

    def make(tmp: Path) -> Path:
        path = tmp / row["file"]
        if row.get("folder"):
            path.mkdir(parents=True)
        elif write:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(tmp, path)
        if "mode" in row:
            path.chmod(row["mode"])
        return path
    return make


def _call(name: str, args: dict, where: str) -> Callable:
    """api(tmp, path): API[name] with ``args`` filled in."""
    fn = _known(name, API, "api", where)
    try:
        inspect.signature(fn).bind(None, None, **args)
    except TypeError as exc:
        raise AssertionError(f"{where}: api_args {args} do not fit api {name!r}: {exc}") from None
    return lambda tmp, path: fn(tmp, path, **{k: _fill(v, tmp, path) for k, v in args.items()})


def _row(kind: str, row: dict, where: str) -> Case:
    unknown = set(row) - ROW_KEYS - KIND_KEYS[kind]
    assert not unknown, f"{where}: unknown key(s) {sorted(unknown)}, expected {sorted(ROW_KEYS | KIND_KEYS[kind])}"
    given = [k for k in ("content", "recipe", "replace", "changes", "arrays", "missing", "folder") if k in row]
    assert len(given) <= 1, f"{where}: {given} each make the input: give one"
    for text in [*row.get("argv", []), *row.get("api_args", {}).values(), row.get("names")]:
        named = set(re.findall(r"\{(\w*)\}", text)) if isinstance(text, str) else set()
        assert named <= set(FIELDS), f"{where}: {text!r} names {sorted(named - set(FIELDS))}, expected {sorted(FIELDS)}"
    fields = {k: row[k] for k in FIELD_KEYS & set(row)}
    fields["error"] = _error(row["error"], where)
    if "api_error" in row:
        fields["api_error"] = _error(row["api_error"], where)
    fields["bug"] = tuple(_error(name, where) for name in row.get("bug", []))
    if fields.get("names") is False:
        fields["names"] = None
    if "skip_as_root" in row and os.geteuid() == 0:
        fields["skip"] = row["skip_as_root"]
    if "argv" in row:
        argv = row["argv"]
        fields["cli"] = lambda tmp, path: [_fill(a, tmp, path) for a in argv]
    if "api" in row:
        fields["api"] = _call(row["api"], row.get("api_args", {}), where)
    return Case(kind=kind, make=_maker(kind, row, where), **fields)


def _load(kind: str) -> None:
    """Read tests/corpus/<kind>.toml into BASE and CASES."""
    path = CORPUS / f"{kind}.toml"
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise AssertionError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"defaults", "base", "line", "case"}
    assert not unknown, f"{path}: unknown table(s) {sorted(unknown)}, expected defaults, base, line, case"
    BASE[kind], DEFAULTS[kind] = data.get("base", {}), data.get("defaults", {})
    if "line" in data:
        BASE["line"] = data["line"]
    for i, row in enumerate(data["case"]):
        CASES.append(_row(kind, DEFAULTS[kind] | row, f"{path}: [[case]] {i + 1} {row.get('id')!r}"))


for _kind in ("urdf", "module", "assembly", "scenario", "campaign", "npz", "cli"):
    _load(_kind)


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
def test_the_corpus():
    """At least 120 distinct cases over every class, each with a route, each id once; every
    broken URDF differs from the valid one, which loads."""
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)) >= 120
    counts = {k: sum(c.kind == k for c in CASES) for k in KINDS}
    assert {c.kind for c in CASES} == set(KINDS) and min(counts.values()) >= 10, counts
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

    def written(name: str, text: str) -> Path:
        (tmp_path / name).write_text(text)
        return tmp_path / name

    assert ftpf.Robot.from_urdf(written("arm.urdf", ARM_URDF)).nv == 2
    assert ftpf.load_assembly(written("arm.toml", dumps(BASE["assembly"]))).nv == 2
    kit = tmp_path / "kit"
    kit.mkdir()
    assert ftpf.load_assembly(_kit(DEFAULTS["module"])(kit)).nv == 1
    result = ftpf.simulate(ftpf.load_scenario(written("s.toml", dumps(BASE["scenario"]))))
    assert result.success and len(result) == 51
    line = merge(BASE["scenario"], merge(BASE["line"], {"simulation": {"duration": 0.01}}))
    ftpf.run.build.build(ftpf.load_scenario(written("line.toml", dumps(line))))
    spec = load_campaign(_small_campaign(tmp_path))
    validate(spec, expand(spec))
    assert len(ftpf.Result.load(_saved(tmp_path))) == 21

"""The ftpf command line: assemble and check."""

from __future__ import annotations

import subprocess
import sys

from ftpf.cli import main

from .conftest import ASSEMBLIES


def test_assemble_then_check(tmp_path, capsys):
    out = tmp_path / "a.urdf"
    assert main(["assemble", str(ASSEMBLIES / "paper_a.toml"), "-o", str(out)]) == 0
    assert out.is_file()
    assert main(["check", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Mdot - 2C skew" in text and "all checks hold" in text and "FAIL" not in text


def test_check_assembly_file_and_example(capsys):
    assert main(["check", "planar_3"]) == 0
    assert main(["check", "example:ur5", "--samples", "2"]) == 0


def test_console_script_help():
    res = subprocess.run([sys.executable, "-m", "ftpf.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and "assemble" in res.stdout and "check" in res.stdout


def _python(code: str, **env) -> subprocess.CompletedProcess:
    import os

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **env})


def test_import_is_light_and_names_resolve_on_use():
    """``import ftpf`` (and so ``ftpf --help``) loads none of the heavy dependencies; each
    public name imports its module when first used (the time is in benchmarks/bench_import.py)."""
    res = _python("import sys, ftpf; heavy = ('pinocchio', 'numba', 'yourdfpy', 'trimesh', 'matplotlib', "
                  "'meshcat', 'dask'); print(sorted(m for m in heavy if m in sys.modules)); "
                  "import ftpf.cli; print(sorted(m for m in heavy if m in sys.modules)); "
                  "print(ftpf.Robot.__module__, ftpf.simulate.__module__, all(hasattr(ftpf, n) for n in ftpf.__all__))")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split("\n")[:3] == ["[]", "[]", "ftpf.model.robot ftpf.closed_loop True"]
    res = subprocess.run([sys.executable, "-m", "ftpf", "--version"], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("ftpf ")


def test_modules_resolve_as_attributes():
    """``ftpf.run.build.build`` works after a bare ``import ftpf`` (the packages and their modules
    load on use as the names do); an unknown attribute is still an AttributeError."""
    res = _python("import ftpf; print(ftpf.run.build.build.__module__, ftpf.plant.contact.contact_law.__name__); "
                  "hasattr(ftpf, 'nope') and print('nope exists')")
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["ftpf.run.build", "contact_law"]


def test_compile_notice_only_when_a_kernel_compiles(tmp_path):
    """With an empty cache folder the first kernel compile says so on stderr, once; with the
    kernel cached, nothing is said. Kernels called from Python (their twins) say it apart, as the
    few seconds they take, not the closed loop's compile."""
    code = ("import numpy as np; from ftpf._kernels import linalg; "
            "linalg.dot(np.ones(3), np.ones(3)); linalg.mv_to(np.eye(2), np.ones(2), np.zeros(2))")
    first = _python(code, NUMBA_CACHE_DIR=str(tmp_path))
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("ftpf: compiling") == 1
    assert "ftpf: compiling dot and the other kernels Python calls once" in first.stderr
    assert "compiling the kernels once" not in first.stderr  # the closed loop's notice is its own
    assert str(tmp_path) in first.stderr
    again = _python(code, NUMBA_CACHE_DIR=str(tmp_path))
    assert again.returncode == 0 and "compiling" not in again.stderr


def test_the_kernel_cache_is_keyed_by_the_kernels_sources_only():
    """Every module that defines a kernel is hashed, with what it imports; the command line,
    figures, viewer, reports and campaigns are not (a change there recompiles nothing)."""
    import re

    from ftpf._kernels.cache import kernel_sources

    from .conftest import REPO

    sources = {p.relative_to(REPO).as_posix() for p in kernel_sources()}
    defining = {p.relative_to(REPO).as_posix() for p in (REPO / "ftpf").rglob("*.py")
                if re.search(r"^@(inline_)?kernel", p.read_text(), re.M)}
    assert defining and defining <= sources
    assert {"ftpf/model/dynamics.py", "ftpf/errors.py", "ftpf/_kernels/jit.py", "ftpf/_kernels/cache.py"} <= sources
    for outside in ("ftpf/cli.py", "ftpf/analysis/plots.py", "ftpf/analysis/report.py",
                    "ftpf/campaign/runner.py", "ftpf/__init__.py",
                    *(p.relative_to(REPO).as_posix() for p in (REPO / "ftpf" / "viz").glob("*.py"))):
        assert outside not in sources


def test_bad_assembly_gives_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('modules = ["base", "joint_z", "link_1m"]\n')
    assert main(["assemble", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no tool" in err and "Traceback" not in err


def test_check_refuses_to_check_nothing(capsys):
    import pytest

    from ftpf.cli import load_robot
    from ftpf.errors import DimensionError
    from ftpf.model.properties import check_dynamics

    with pytest.raises(SystemExit) as info:
        main(["check", "planar_3", "--samples", "0"])
    assert info.value.code == 2 and "--samples: 0 is not a positive integer" in capsys.readouterr().err
    with pytest.raises(DimensionError, match="at least one state"):
        check_dynamics(load_robot("planar_3"), samples=0)


def test_kernel_folders_are_pruned_and_listed_and_cleared(tmp_path):
    """A new version of the kernel sources keeps the three most recently used folders besides
    its own and removes the older ones; `ftpf cache` lists them, `--clear` leaves its own only."""
    import os
    import subprocess
    import sys
    import time

    for i in range(5):  # kernels-old0 is the most recently used
        folder = tmp_path / f"kernels-old{i}"
        folder.mkdir()
        (folder / "index.nbi").write_bytes(b"x" * 1000)
        os.utime(folder, (time.time() - 3600 * (i + 1),) * 2)
    (tmp_path / "not-kernels").mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def cache(*args):
        out = subprocess.run([sys.executable, "-m", "ftpf.cli", "cache", *args], env=env, capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        return out.stdout

    listed = cache()
    names = sorted(p.name for p in tmp_path.iterdir())
    current = [n for n in names if n.startswith("kernels-") and not n.startswith("kernels-old")]
    assert len(current) == 1 and names == sorted(current + ["kernels-old0", "kernels-old1", "kernels-old2", "not-kernels"])
    lines = listed.splitlines()
    assert len(lines) == 4 and lines[0].split()[0].endswith(current[0]) and lines[0].endswith("(these sources)")
    assert [line.split()[0].rsplit("/", 1)[-1] for line in lines[1:]] == ["kernels-old0", "kernels-old1", "kernels-old2"]
    assert "removed 3 folder(s)" in cache("--clear")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(current + ["not-kernels"])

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


def test_bad_assembly_gives_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('modules = ["base", "joint_z", "link_1m"]\n')
    assert main(["assemble", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no tool" in err and "Traceback" not in err

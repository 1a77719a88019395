"""Outputs that cannot be written where they were asked are one clear OutputError naming the
path (CLI: one line, exit 1), never an OSError traceback; a campaign table killed before its
header was whole resumes."""

from __future__ import annotations

import os

import pytest

from ftpf._io import atomic_write_text, output_folder
from ftpf.cli import main
from ftpf.errors import OutputError


def test_a_folder_where_a_file_is_wanted(tmp_path):
    with pytest.raises(OutputError, match="is a folder; a file is wanted here") as info:
        atomic_write_text(tmp_path, "x")
    assert str(tmp_path) in str(info.value) and isinstance(info.value, OSError)


def test_a_file_where_a_folder_is_wanted(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        output_folder(blocker)
    with pytest.raises(OutputError, match="is a file, so no folder can be made inside it"):
        atomic_write_text(blocker / "sub" / "out.txt", "x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="permission denied"):
            output_folder(locked)
    finally:
        locked.chmod(0o700)


def test_cli_outputs_are_one_line_errors(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["assemble", "planar_3", "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "is a folder" in err and "Traceback" not in err
    assert main(["run", "paper-a", "--duration", "0.01", "--out", str(blocker), "-q"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "is a file, not a folder" in err and str(blocker) in err


@pytest.mark.parametrize("flag,value", [("--fps", "0"), ("--speed", "-1"), ("--fps", "nan")])
def test_view_refuses_a_non_positive_rate(tmp_path, capsys, flag, value):
    with pytest.raises(SystemExit) as info:
        main(["view", str(tmp_path / "r.npz"), flag, value])
    assert info.value.code == 2 and "is not a positive number" in capsys.readouterr().err


def test_a_table_killed_in_its_header_resumes(tmp_path):
    from ftpf.campaign.table import _Table, read_table

    path = tmp_path / "table.csv"
    path.write_text("run_id,sta")  # killed while writing the header
    columns = ["run_id", "status", "joint_max_post"]
    table = _Table(path, columns)
    table.append({"run_id": "a", "status": "ok", "joint_max_post": 1e-3})
    table.close()
    assert path.read_text().splitlines()[0] == "run_id,status,joint_max_post"
    assert [r["run_id"] for r in read_table(path)] == ["a"]
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_killed_writers_temporary_file_is_removed_by_the_next_write(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = tmp_path / f".report.md.{dead}.tmp"
    stale.write_text("half")
    mine = tmp_path / f".report.md.{os.getppid()}.tmp"  # a live writer's file stays
    mine.write_text("in progress")
    atomic_write_text(tmp_path / "report.md", "done")
    assert not stale.exists() and mine.exists() and (tmp_path / "report.md").read_text() == "done"

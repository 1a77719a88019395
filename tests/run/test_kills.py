"""SIGKILL at random (seeded) moments never leaves a broken output file.

Two writers are killed, each many times:

* ``ftpf run paper-a --compare`` (0.5 s runs, four controllers: four .npz, report.md,
  report.json and the figures) in a subprocess, killed at a seeded moment between shortly
  before its first file appears and its end (both measured on a complete run first, after each
  controller has run once in the test's own process, so that the numba kernels are cached), every
  other time into a fresh folder and otherwise again and again into the same one, as a user
  would re-run it;
* a subprocess saving a ``Result`` in a loop (``Result.save``, 1.4 MB per file, two files),
  killed a seeded few milliseconds to a few hundred after it starts saving.

After every kill each file in the output folder is complete: every ``*.npz`` loads with
``Result.load`` (the saving loop's, with the arrays of one save, not a mix of two), every PNG has
the PNG signature and reads whole with Pillow and matplotlib, every ``.json`` parses, every
``.md`` is UTF-8 text, no file is empty; and no file matching the output globs (``*.npz``,
``*.png``, ``*.json``, ``*.md``) is anything but one of the files a complete run writes (a
temporary file of the atomic writes is hidden and ends in ``.tmp``: ``ftpf/_io.py``). A last
complete run into the folder of the killed runs leaves no temporary file at all (each write
removes those a killed writer left beside its file).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from ftpf.results import Result

GLOBS = ("*.npz", "*.png", "*.json", "*.md")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RUN = ["run", "paper-a", "--compare", "--duration", "0.5", "-q"]
#: Kills of each writer (at least 20 in all).
RUN_KILLS, SAVE_KILLS = 7, 15


def _is_temporary(path: Path) -> bool:
    return path.name.startswith(".") and path.name.endswith(".tmp")


def _check_png(path: Path) -> None:
    from matplotlib import image
    from PIL import Image

    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    with Image.open(path) as im:
        im.verify()  # the chunks and their CRCs
    with Image.open(path) as im:
        im.load()  # every pixel: a truncated file fails here
        assert im.size[0] > 100 and im.size[1] > 100, (path, im.size)
    assert image.imread(path).ndim == 3


def check_folder(folder: Path, expected: set[str] | None, *, check_npz=Result.load) -> list[str]:
    """Assert every file under ``folder`` is complete (see the module docstring); return the
    hidden temporary files left there. ``expected``: the names (relative paths) a complete run
    writes; a file matching the output globs must be one of them."""
    temporary = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        name = path.relative_to(folder).as_posix()
        if _is_temporary(path):
            assert not any(path.match(g) for g in GLOBS), name
            temporary.append(name)
            continue
        assert path.stat().st_size > 0, f"{name} is empty"
        assert expected is None or name in expected, f"{name} is not a file a complete run writes"
        if path.suffix == ".npz":
            check_npz(path)
        elif path.suffix == ".png":
            _check_png(path)
        elif path.suffix == ".json":
            json.loads(path.read_text(encoding="utf-8"))
        elif path.suffix == ".md":
            assert path.read_text(encoding="utf-8").strip(), name
        else:
            pytest.fail(f"{name}: an unexpected file")
    for pattern in GLOBS:  # what a glob for the outputs picks up is a real output
        for path in folder.rglob(pattern):
            assert not _is_temporary(path) and (expected is None or path.relative_to(folder).as_posix() in expected)
    return temporary


def _kill(proc: subprocess.Popen) -> bool:
    """SIGKILL ``proc`` (the process this test started, by its id); True when it was still running."""
    if proc.poll() is not None:
        return False
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    return proc.returncode == -signal.SIGKILL


def _ftpf(args, out: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "ftpf", *args, "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, **kw)


def _warm_kernels() -> None:
    """Each controller of the run once in this process: the numba kernels the subprocesses load
    are compiled and cached first (a killed run would otherwise die compiling, each time)."""
    import ftpf

    for kind, mode in (("adp", "paper"), ("adp", "corrected"), ("adp", "ftc"), ("baseline", "corrected")):
        ftpf.simulate(ftpf.load_scenario("paper-a", {"simulation.duration": 0.01, "controller.kind": kind,
                                                     "controller.mode": mode}))


def _wait(proc: subprocess.Popen, seconds: float) -> None:
    """Sleep ``seconds``, or less if ``proc`` ends first."""
    deadline = time.monotonic() + seconds
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(min(0.005, max(0.0, deadline - time.monotonic())))


@pytest.mark.slow  # about 100 s: nine `ftpf run --compare` processes, each started, most killed
def test_killing_ftpf_run_leaves_only_complete_files(tmp_path):
    """``ftpf run --compare`` killed at RUN_KILLS seeded moments: what it leaves is whole."""
    _warm_kernels()
    reference = tmp_path / "complete"
    t0 = time.monotonic()
    proc = _ftpf(RUN, reference)
    first = None
    while proc.poll() is None:  # when the first output file appears, and when the run ends
        if first is None and any(p.is_file() for p in reference.rglob("*")):
            first = time.monotonic() - t0
        time.sleep(0.01)
    end = time.monotonic() - t0
    assert proc.returncode == 0 and first is not None
    expected = {p.relative_to(reference).as_posix() for p in reference.rglob("*") if p.is_file()}
    assert {n for n in expected if n.endswith(".npz")} == {"adp-paper.npz", "adp-corrected.npz", "adp-ftc.npz",
                                                          "baseline.npz"}
    assert {"report.md", "report.json"} <= expected and sum(n.endswith(".png") for n in expected) >= 5
    assert check_folder(reference, expected) == []

    out = tmp_path / "killed"
    rng = np.random.default_rng(20240601)
    kills, attempts, left = 0, 0, set()
    while kills < RUN_KILLS and attempts < 3 * RUN_KILLS:
        attempts += 1
        at = rng.uniform(max(0.0, first - 0.5), end)
        # every other run into a fresh folder (what a first run leaves), the others over the killed ones
        folder = out if attempts % 2 else tmp_path / f"fresh-{attempts}"
        proc = _ftpf(RUN, folder)
        _wait(proc, at)
        kills += _kill(proc)
        found = check_folder(folder, expected)
        if folder == out:
            left |= set(found)
    assert kills == RUN_KILLS, f"only {kills} of {attempts} runs were still running when killed"
    # a complete run over the killed ones: every file whole, no temporary file left
    proc = _ftpf(RUN, out)
    assert proc.wait(timeout=120) == 0
    assert check_folder(out, expected) == [], f"temporary files the killed runs left ({sorted(left)}) stayed"
    assert {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()} == expected


SAVER = textwrap.dedent("""
    import sys
    import numpy as np
    from ftpf.results import ARRAY_NAMES, Result

    T = 20000
    t = np.arange(T) / 1000.0
    widths = {"q": 2, "v": 2, "q_d": 2, "v_d": 2, "tau": 2, "f_c": 1, "f_d": 1, "fault": 2, "fault_hat": 2,
              "W_K": 3, "phi": 1}

    def result(k):
        arrays = {name: k + t[:, None] * (i + 1) + np.zeros((T, w)) for i, (name, w) in enumerate(widths.items())}
        return Result(t=t.copy(), **arrays, message=f"save {k}", scenario={"name": f"save-{k}"})

    out = sys.argv[1]
    print("ready", flush=True)
    k = 0
    while True:
        k += 1
        result(k).save(out + "/run.npz")
        result(k).save(out + "/other.npz")
""")


def _check_saved(path: Path) -> None:
    """A file of the saving loop: one save's arrays throughout (save k: every array k + t (i + 1))."""
    r = Result.load(path)
    k = int(r.message.split()[1])
    assert r.scenario == {"name": f"save-{k}"} and len(r) == 20000
    for i, name in enumerate(("q", "v", "q_d", "v_d", "tau", "f_c", "f_d", "fault", "fault_hat", "W_K", "phi")):
        np.testing.assert_array_equal(getattr(r, name), k + r.t[:, None] * (i + 1) + np.zeros_like(getattr(r, name)))


def test_killing_result_save_leaves_only_complete_files(tmp_path):
    """A loop of ``Result.save`` killed SAVE_KILLS times at seeded moments, into one folder."""
    out = tmp_path / "saved"
    out.mkdir()
    script = tmp_path / "saver.py"
    script.write_text(SAVER)
    rng = np.random.default_rng(7)
    kills, left = 0, set()
    for _ in range(SAVE_KILLS):
        proc = subprocess.Popen([sys.executable, str(script), str(out)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        _wait(proc, rng.uniform(0.005, 0.4))
        kills += _kill(proc)
        proc.stdout.close()
        proc.stderr.close()
        left |= set(check_folder(out, {"run.npz", "other.npz"}, check_npz=_check_saved))
    assert kills == SAVE_KILLS
    assert (out / "run.npz").is_file()  # some save got through
    # one more save of each removes what the killed savers left beside it
    for name in ("run.npz", "other.npz"):
        Result.load(out / name).save(out / name)
    assert check_folder(out, {"run.npz", "other.npz"}, check_npz=_check_saved) == [], sorted(left)

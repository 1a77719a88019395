"""Shared fixtures and robot factories of the ftpf tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import ftpf

REPO = Path(__file__).resolve().parents[1]

# The processes the tests start (the CLI, Dask workers and schedulers) import the same ftpf as
# this one: numba's on-disk cache is keyed by each source file's path, so a second copy (the
# installed package beside the checkout) would compile every kernel a second time.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(Path(ftpf.__file__).resolve().parents[1]), *filter(None, [os.environ.get("PYTHONPATH")])])
ASSEMBLIES = REPO / "robots" / "assemblies"

#: What the tests compile, split in two parts that compile at once on two cores before the
#: test processes start (each would otherwise compile all of it, the same kernels at the same
#: time): the closed loop's one signature; the Python backend's calls of the shared laws and
#: the task-space reference's IK.
_WARM = (
    "import ftpf; ftpf.simulate(ftpf.load_scenario('paper-a', {'simulation.duration': 0.01, "
    "'simulation.backend': 'compiled'}))",
    "import ftpf\n"
    "for kind in ('adp', 'baseline'):\n"
    "    ftpf.simulate(ftpf.load_scenario('planar-4-wall', {'simulation.duration': 0.01, "
    "'simulation.backend': 'python', 'controller.kind': kind, 'controller.mode': 'ftc'}))\n"
    "import numpy as np, ftpf.rt\n"  # the real-time controller's two entries
    "c = ftpf.rt.Controller.from_scenario(ftpf.load_scenario('paper-a', {'simulation.duration': 0.01}))\n"
    "c.activate(np.zeros(c.nq), np.zeros(c.nv)); c.update(0.0, np.zeros(c.nq), np.zeros(c.nv), np.zeros(c.k), np.zeros(c.nv))",
)


def pytest_sessionstart(session):
    """With pytest-xdist's workers (``-n``): compile the kernels once, in parallel, before any
    test, in the main process (the workers start after this hook and load them from numba's
    cache)."""
    if os.environ.get("PYTEST_XDIST_WORKER") or not session.config.getoption("numprocesses", None):
        return
    import subprocess
    import sys
    import time

    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for code in _WARM]
    errors = [err for proc in procs for err in [proc.communicate()[1]] if proc.returncode]
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(f"ftpf kernels compiled or loaded in {time.perf_counter() - t0:.0f} s"
                            + ("" if not errors else f" (a warm-up failed; the tests will say why: {errors[0][-300:]})"))

JOINTS = ("joint_x", "joint_y", "joint_z")
LINKS = ("link_0.25m", "link_0.5m", "link_1m")


def random_chain(rng, n_joints: int) -> list[str]:
    """A random kit chain of ``n_joints`` (joint, link) pairs and a tool. Every joint is
    followed by a link, so no two joints are ever coaxial with nothing massive between them."""
    chain = ["base"]
    for _ in range(n_joints):
        chain += [JOINTS[rng.integers(len(JOINTS))], LINKS[rng.integers(len(LINKS))]]
    chain.append(("tool", "tool_gripper")[rng.integers(2)])
    return chain


@pytest.fixture(scope="session")
def paper_a():
    return ftpf.load_assembly(ASSEMBLIES / "paper_a.toml")


@pytest.fixture(scope="session")
def spatial_6():
    return ftpf.load_assembly(ASSEMBLIES / "spatial_6.toml")

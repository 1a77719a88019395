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

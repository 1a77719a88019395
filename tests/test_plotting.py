"""The figures draw what they exist to show: the scenario's fault, references and f_d whatever
run came first, axes that no diverged run and no start-up transient set, a torque figure per
joint, the paper's numbers on the paper's configurations only, and the overview page."""

from __future__ import annotations

import numpy as np
import pytest

from ftpf import plotting
from ftpf.closed_loop import simulate
from ftpf.scenario import load_scenario

FAULT = [{"kind": "step", "joint": 0, "value": 5.0, "onset": 0.6}]


@pytest.fixture(scope="module")
def paper_b_runs():
    """paper mode (diverges at 0.028 s, first in the set), corrected, ftc and the baseline."""
    runs = {}
    for stem, kind, mode in (("adp-paper", "adp", "paper"), ("adp-corrected", "adp", "corrected"),
                             ("adp-ftc", "adp", "ftc"), ("baseline", "baseline", "corrected")):
        runs[stem] = simulate(load_scenario("paper-b", {"controller.kind": kind, "controller.mode": mode,
                                                        "simulation.duration": 1.2, "faults": FAULT}))
    assert not runs["adp-paper"].success and all(r.success for k, r in runs.items() if k != "adp-paper")
    return runs


def _drawn(monkeypatch, runs, tmp_path, **kw):
    """Write the figures; return {file name: [(ylabel, ylim, {label: (x, y)})]}."""
    seen = {}
    finish = plotting._finish

    def record(fig, ax_list, path, title):
        seen[path.name] = [(ax.get_ylabel(), ax.get_ylim(), {ln.get_label(): (ln.get_xdata(), ln.get_ydata())
                                                             for ln in ax.get_lines()}) for ax in ax_list]
        return finish(fig, ax_list, path, title)

    monkeypatch.setattr(plotting, "_finish", record)
    paths = plotting.paper_figures(runs, tmp_path, fault_onset=0.6, **kw)
    assert all(p.stat().st_size > 1000 for p in paths)
    return seen, [p.name for p in paths]


def test_actual_fault_and_references_come_from_the_scenario(monkeypatch, paper_b_runs, tmp_path):
    seen, _ = _drawn(monkeypatch, paper_b_runs, tmp_path, config="b", scenario_name="paper-b")
    (_, _, lines), _ = seen["fig13_fault.png"]
    t, f = lines["actual F_a1"]
    assert t[-1] == pytest.approx(1.2)  # the whole run, not the 0.028 s of the paper-mode run
    np.testing.assert_array_equal(f, np.where(t >= 0.6, 5.0, 0.0))
    (_, _, lines), = seen["fig14_tracking.png"][:1]
    np.testing.assert_array_equal(lines["q1d"][1], paper_b_runs["baseline"].q_d[:, 0])
    (_, _, lines), _ = seen["fig18_force_adp.png"]
    np.testing.assert_array_equal(lines["f_d"][1], 10.0)


def test_no_diverged_run_or_transient_sets_an_axis(monkeypatch, paper_b_runs, tmp_path):
    seen, _ = _drawn(monkeypatch, paper_b_runs, tmp_path, config="b")
    checked = 0
    for name, axes in seen.items():
        for ylabel, (lo, hi), lines in axes:
            diverged = [y for label, (x, y) in lines.items() if "diverged" in label and len(y)]
            done = [(x, y) for label, (x, y) in lines.items() if "diverged" not in label and "onset" not in label]
            if not diverged or not done:
                continue
            span = max(np.max(y[x >= plotting.SETTLE]) for x, y in done) - min(np.min(y[x >= plotting.SETTLE])
                                                                            for x, y in done)
            assert hi - lo <= 1.2 * span + 1e-9, (name, ylabel)  # scaled from the completed runs alone
            checked += 1
    assert checked >= 8


def test_every_joint_and_the_names_of_an_own_scenario(monkeypatch, tmp_path):
    runs = {stem: simulate(load_scenario("planar-3-wall", {"controller.kind": kind, "controller.mode": mode,
                                                             "simulation.duration": 0.8}))
            for stem, kind, mode in (("adp-ftc", "adp", "ftc"), ("baseline", "baseline", "corrected"))}
    _, names = _drawn(monkeypatch, runs, tmp_path, config="")
    assert {"torque_joint1.png", "torque_joint2.png", "torque_joint3.png", "overview.png", "fault.png"} <= set(names)
    assert not any(n.startswith("fig") for n in names)

"""The figures draw what they exist to show: the scenario's fault, references and f_d whatever
run came first, axes that no diverged run and no start-up transient set, a torque figure per
joint, the paper's numbers on the paper's configurations only, and the overview page."""

from __future__ import annotations

import numpy as np
import pytest

from ftpf import _fork
from ftpf.analysis import plots as plotting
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
    monkeypatch.setattr(_fork, "MAX_WORKERS", 1)  # drawn here, where they are recorded
    paths = plotting.paper_figures(runs, tmp_path, fault_onset=0.6, **kw)
    assert all(p.stat().st_size > 1000 for p in paths)
    return seen, [p.name for p in paths]


def test_actual_fault_and_references_come_from_the_scenario(monkeypatch, paper_b_runs, tmp_path):
    seen, _ = _drawn(monkeypatch, paper_b_runs, tmp_path, config="b", scenario_name="paper-b")
    (_, _, lines), _ = seen["fig13_fault.png"]
    t, f = lines["actual F_a0"]
    assert t[-1] == pytest.approx(1.2)  # the whole run, not the 0.028 s of the paper-mode run
    np.testing.assert_array_equal(f, np.where(t >= 0.6, 5.0, 0.0))
    (_, _, lines), = seen["fig14_tracking.png"][:1]
    np.testing.assert_array_equal(lines["q0d"][1], paper_b_runs["baseline"].q_d[:, 0])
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
    assert {"torque_joint0.png", "torque_joint1.png", "torque_joint2.png", "overview.png", "fault.png"} <= set(names)
    assert not any(n.startswith("fig") for n in names)


def test_figures_drawn_on_several_processes_are_the_ones_drawn_on_one(monkeypatch, paper_b_runs, tmp_path):
    """The set is drawn on forked processes where the system has more than one core: the same
    files in the same order, the same images as drawn one after the other."""
    if "fork" not in __import__("multiprocessing").get_all_start_methods():
        pytest.skip("this system does not fork")
    monkeypatch.setattr(_fork, "MAX_WORKERS", 1)
    one = plotting.paper_figures(paper_b_runs, tmp_path / "one", config="b", fault_onset=0.6)
    monkeypatch.setattr(_fork, "MAX_WORKERS", 2)
    monkeypatch.setattr(_fork, "workers", lambda jobs: 2)  # two processes even on one core
    two = plotting.paper_figures(paper_b_runs, tmp_path / "two", config="b", fault_onset=0.6)
    assert [p.name for p in one] == [p.name for p in two] and len(one) >= 10
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two))


def test_every_axis_has_a_unit(monkeypatch, paper_b_runs, tmp_path):
    seen, _ = _drawn(monkeypatch, paper_b_runs, tmp_path, config="b")
    labels = [ylabel for axes in seen.values() for ylabel, _, _ in axes]
    assert labels and all(label.endswith("]") and "[" in label for label in labels), labels


def test_overview_shows_every_run_on_log_error_axes(monkeypatch, paper_b_runs, tmp_path):
    """The overview's error panels are logarithmic (the controllers differ by decades) and
    scaled from the completed runs; its fault panel draws the scenario's fault."""
    from ftpf.analysis import metrics

    drawn = {}
    save = plotting._save

    def record(fig, path, dpi):
        drawn["axes"] = [(ax.get_ylabel(), ax.get_yscale(), ax.get_ylim(),
                          {ln.get_label(): ln.get_ydata() for ln in ax.get_lines()}) for ax in fig.axes]
        return save(fig, path, dpi)

    monkeypatch.setattr(plotting, "_save", record)
    path = plotting.overview_figure(paper_b_runs, tmp_path / "overview.png", fault_onset=0.6)
    assert path.stat().st_size > 1000 and not list(tmp_path.glob(".*.tmp"))
    (l_eq, s_eq, (lo, hi), eq), (_, s_f, _, _), (_, _, _, fault), (l_u, _, _, _) = drawn["axes"]
    assert s_eq == s_f == "log" and l_eq.endswith("[rad]") and l_u.endswith("[N·m]")
    assert set(eq) >= set(paper_b_runs) - {"adp-paper"} and any("diverged" in k for k in eq)
    settled = {k: r.t >= plotting.SETTLE for k, r in paper_b_runs.items() if r.success}
    top = max(np.max(np.abs(metrics.joint_error(paper_b_runs[k]))[m]) for k, m in settled.items())
    assert hi == pytest.approx(2.0 * top)  # the diverged paper-mode run does not set the axis
    ref = paper_b_runs["baseline"]
    np.testing.assert_array_equal(fault["actual F_a0"], ref.fault[:, 0])


def test_thin_keeps_the_envelope_of_a_long_line_in_few_points():
    """A 60 s run at 1 kHz is drawn with at most MAX_POINTS + a few points, its extremes,
    ends, time order and gaps kept; a short line is drawn as it is."""
    t = np.linspace(0.0, 60.0, 60_001)
    rng = np.random.default_rng(3)
    y = np.sin(t) + 0.01 * rng.standard_normal(t.size)
    y[12_345] = 7.0  # a one-sample spike
    y[40_000:40_010] = np.nan  # a gap
    tt, yy = plotting.thin(t, y)
    assert len(tt) <= plotting.MAX_POINTS + 4 and np.all(np.diff(tt) > 0)
    assert np.nanmax(yy) == 7.0 and np.nanmin(yy) == np.nanmin(y)
    assert tt[0] == t[0] and tt[-1] == t[-1] and np.isin(tt, t).all()
    np.testing.assert_array_equal(yy, y[np.searchsorted(t, tt)])
    short = t[:1000], y[:1000]
    assert all(a is b or np.shares_memory(a, b) for a, b in zip(plotting.thin(*short), short))

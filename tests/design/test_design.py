"""ftpf design: the task file's checks, enumeration and its duplicates, the cheap filters, a
small design run end to end (campaign, ranking, Pareto front, outputs, resume, the top chains
runnable with ftpf run), the optuna search finding the enumerated optimum, and bad input."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from ftpf.cli import main
from ftpf.design import enumerate_chains, loss, pareto_front, run_design, screen, task_from_dict
from ftpf.design.rank import fault_list
from ftpf.errors import DesignError

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def _task(**parts) -> dict:
    """A small wall task: 2-3 planar joints of the kit, two link lengths, a short run."""
    data = {"name": "small", "start": [1.0, 0.4, 0.0], "duration": 1.5, "settle": 0.3, "post_delay": 0.2, "top": 2,
            "environment": {"kind": "plane", "normal": [1.0, 0.0, 0.0], "offset": 1.0},
            "reference": {"kind": "line", "path_dir": [0.0, 1.0, 0.0], "path_size": 0.05, "f_d": 5.0,
                          "initial_offset": 0.0},
            "set": {"controller.adp.gain_scaling": "inertia"},
            "chain": {"joints": [2, 3], "joint_modules": ["joint_z"], "link_modules": ["link_0.5m", "link_1m"],
                      "tools": ["tool"], "max_length": 2.0},
            "faults": {"onset": 0.8}}
    for key, value in parts.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data


# ---------------------------------------------------------------------------- the task file
@pytest.mark.parametrize("parts, words", [
    ({"colour": "red"}, "unknown key"),
    ({"chain": {"joint": [2, 3]}}, "unknown key(s) ['joint'] in [chain]"),
    ({"kit": {"modules": []}}, "empty kit"),
    ({"reference": {"q0": [0.1, 0.2]}}, "reference.q0 is given"),
    ({"start": [1.2, 0.4, 0.0]}, "off the plane"),
    ({"environment": {"through_tool": True}}, "through_tool"),
    ({"reference": {"path_sise": 0.1}}, "path_sise"),
    ({"set": {"faults": []}}, "set by the design"),
    ({"faults": {"onset": 5.0}}, "not before the end"),
    ({"chain": {"joints": [3, 2]}}, "min <= max"),
])
def test_bad_task_is_a_design_error(parts, words):
    with pytest.raises(DesignError) as info:
        task_from_dict(_task(**parts), source="task.toml")
    assert words in str(info.value) and "task.toml" in str(info.value) and "Hint:" in str(info.value)


def test_a_kit_subset_without_a_tool_is_named():
    task = task_from_dict(_task(kit={"modules": ["base", "joint_z", "link_1m"]}, chain={"tools": []}))
    with pytest.raises(DesignError, match="no tool module"):
        enumerate_chains(task)


# ---------------------------------------------------------------------------- enumeration
@pytest.mark.parametrize("joints", [2, 3])
def test_enumeration_counts_and_duplicates(joints):
    """With one or two links after each joint, chains whose segments have the same total length
    are the same arm (uniform rods): the unique chains are the distinct tuples of segment lengths,
    counted here without the enumerator's transforms."""
    lengths = {"link_0.25m": 0.25, "link_0.5m": 0.5}
    task = task_from_dict(_task(chain={"joints": [joints, joints], "links_per_joint": [1, 2],
                                       "link_modules": list(lengths), "max_length": 100.0}))
    e = enumerate_chains(task)
    seqs = [s for k in (1, 2) for s in itertools.product(lengths, repeat=k)]
    assert e.enumerated == len(seqs) ** joints
    distinct = {tuple(sum(lengths[m] for m in seg) for seg in chain) for chain in itertools.product(seqs, repeat=joints)}
    assert len(e.candidates) == len(distinct)
    assert e.rejected["duplicate"] == e.enumerated - len(distinct)
    assert all(c.joints == joints for c in e.candidates)
    kept = {c.chain_id for c in e.candidates}
    assert set(e.duplicates.values()) <= kept


def test_max_length_rejects_long_chains():
    task = task_from_dict(_task(chain={"max_length": 1.6}))
    e = enumerate_chains(task)
    assert all(c.length <= 1.6 + 1e-12 for c in e.candidates)
    assert e.rejected["too_long"] == e.enumerated - len(e.candidates) - e.rejected["duplicate"]
    assert e.rejected["too_long"] > 0


# ---------------------------------------------------------------------------- filters
def test_filters_reject_for_the_reason_that_fails():
    task = task_from_dict(_task())
    by_links = {tuple(m for m in c.modules if m.startswith("link")): c for c in enumerate_chains(task).candidates}
    short = screen(task, by_links[("link_0.5m", "link_0.5m")])      # reach 1 m < |start| = 1.08 m
    assert short.status == "unreachable" and not short.ok
    good = screen(task, by_links[("link_1m", "link_0.5m")])
    assert good.ok and len(good.q0) == 2 and 0 < good.torque_ratio < 1 and good.min_singular > 0.02
    # a margin that leaves less than the kept posture's static torque rejects it for torque
    tight = task_from_dict(_task(filters={"torque_margin": 1.0 - 0.5 * good.torque_ratio}))
    assert screen(tight, good.candidate).status == "torque"
    strict = task_from_dict(_task(filters={"singular_tol": 10.0}))
    assert screen(strict, good.candidate).status == "singular"


def test_static_torque_is_gravity_plus_contact_force():
    """A 2-joint arm in a vertical plane: the filter's torque ratio is max |g(q) + J_x^T f| / 200
    over the path; at least its value at the path's centre, computed here by hand."""
    task = task_from_dict(_task(set={"simulation.gravity": [0.0, -9.81, 0.0]}))
    cand = next(c for c in enumerate_chains(task).candidates if c.modules[2] == "link_1m" and c.joints == 2
                and c.modules[4] == "link_0.5m")
    s = screen(task, cand)
    q1, q2 = s.q0
    l1, l2, m1, m2, g, f = 1.0, 0.5, 1.0, 0.5, 9.81, 5.0
    tau2 = m2 * g * l2 / 2 * math.cos(q1 + q2) - f * l2 * math.sin(q1 + q2)
    tau1 = (m1 * g * l1 / 2 * math.cos(q1) + m2 * g * (l1 * math.cos(q1) + l2 / 2 * math.cos(q1 + q2))
            - f * (l1 * math.sin(q1) + l2 * math.sin(q1 + q2)))
    assert s.torque_ratio >= max(abs(tau1), abs(tau2)) / 200.0 - 1e-9
    assert s.torque_ratio < 2 * max(abs(tau1), abs(tau2)) / 200.0 + 0.05


# ---------------------------------------------------------------------------- a design end to end
@pytest.fixture(scope="module")
def small_design(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "small"
    task = task_from_dict(_task())
    return task, run_design(task, out, workers=2, progress=False)


def test_small_design_ranks_every_survivor(small_design):
    task, o = small_design
    assert o.complete and o.enumerated == 12
    assert o.enumerated == len(o.screenings) + sum(o.rejected[r] for r in ("connector", "too_long", "duplicate"))
    assert len(o.survivors) == sum(s.ok for s in o.screenings.values()) >= 2
    assert {s.joints for s in o.scores} == {2, 3}  # generic in n: both chain lengths simulated
    assert o.runs == sum(1 + len(fault_list(task, o.screenings[c].candidate.joints)) for c in o.survivors)
    assert len(o.scores) == len(o.survivors)
    for s in o.scores:
        assert s.complete and s.faults == 3 * s.joints and 0 <= s.survived <= s.faults
        assert s.worst_joint >= s.median_joint and s.worst_force >= s.median_force
    losses = [loss(s, task) for s in o.scores]
    assert losses == sorted(losses)  # the ranking orders as the optuna objective does
    front = pareto_front(o.scores, task)
    assert {s.chain_id for s in front} == {s.chain_id for s in o.scores if s.pareto}
    for a in front:  # nothing dominates a front member
        objs = lambda s: (s.norm_worst(task), s.mass, s.joints)  # noqa: E731
        assert not any(all(x <= y for x, y in zip(objs(b), objs(a))) and objs(b) != objs(a) for b in o.scores)


def test_small_design_outputs(small_design, tmp_path):
    task, o = small_design
    out = o.out
    for name in ("table.csv", "table.npz", "rejected.csv", "report.md", "design.json", "runs/table.csv",
                 "figures/pareto.png", "figures/errors_per_fault.png", "best_worst_fault.html"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader(open(out / "table.csv")))
    assert [r["chain_id"] for r in rows] == [s.chain_id for s in o.scores]
    with np.load(out / "table.npz") as npz:
        assert list(npz["rank"]) == [float(s.rank) for s in o.scores]
    report = (out / "report.md").read_text()
    assert "Pareto front" in report and "fault-free error" in report and o.scores[0].chain_id in report
    tops = sorted((out / "top").glob("*.toml"))
    assert len([p for p in tops if p.name.endswith(".assembly.toml")]) == task.top
    scenario = next(p for p in tops if not p.name.endswith(".assembly.toml"))
    assert main(["run", str(scenario), "--duration", "0.3", "--no-plots", "-q", "--out", str(tmp_path / "run")]) == 0
    assert list((tmp_path / "run").glob("*.npz"))


def test_resume_runs_nothing_and_another_task_is_refused(small_design, tmp_path):
    task, o = small_design
    again = run_design(task, o.out, workers=1, resume=True, progress=False, plots=False, html=False)
    assert again.ran == 0 and again.complete
    assert [s.chain_id for s in again.scores] == [s.chain_id for s in o.scores]
    with pytest.raises(DesignError, match="already holds a design"):
        run_design(task, o.out, progress=False)
    other = task_from_dict(_task(duration=1.4))
    with pytest.raises(DesignError, match="another task"):
        run_design(other, o.out, resume=True, progress=False)


def test_an_interrupted_design_resumes_where_it_stopped(small_design, tmp_path):
    """A search stopped after some of its runs (``limit``: as a kill leaves it, every finished
    run in the table) resumes with the missing runs only, and ranks as the uninterrupted one."""
    task, o = small_design
    first = run_design(task, tmp_path / "cut", workers=1, progress=False, plots=False, html=False, limit=4)
    assert not first.complete and first.ran == 4
    rest = run_design(task, tmp_path / "cut", workers=2, resume=True, progress=False, plots=False, html=False)
    assert rest.complete and rest.ran == o.runs - 4
    assert [(s.chain_id, s.survived, s.worst_joint) for s in rest.scores] == \
        [(s.chain_id, s.survived, s.worst_joint) for s in o.scores]


def test_optuna_finds_the_enumerated_optimum(small_design, tmp_path):
    pytest.importorskip("optuna")
    task, o = small_design
    search = task_from_dict(_task(search={"method": "optuna", "trials": 12, "batch": 6, "seed": 0}))
    found = run_design(search, tmp_path / "optuna", workers=2, progress=False, plots=False, html=False)
    assert found.enumerated == 12 and len(found.trials) == 12
    best = min(found.trials, key=lambda t: t[2])
    assert best[1] == o.scores[0].chain_id
    assert math.isclose(best[2], loss(o.scores[0], task), rel_tol=1e-6)


# ---------------------------------------------------------------------------- bad input
def test_a_task_no_chain_can_reach_is_an_explained_empty_result(tmp_path):
    task = task_from_dict(_task(start=[5.0, 0.4, 0.0], environment={"offset": 5.0}))
    o = run_design(task, tmp_path / "far", progress=False)
    assert o.scores == [] and o.runs == 0 and o.rejected["unreachable"] == len(o.screenings) > 0
    report = (tmp_path / "far" / "report.md").read_text()
    assert "No chain to rank" in report and "rejected before simulation" in report


def test_fault_joints_no_chain_has_is_named(tmp_path):
    task = task_from_dict(_task(faults={"joints": [0, 5]}))
    with pytest.raises(DesignError, match=r"joint\(s\) \[5\].*at most 3 joints"):
        run_design(task, tmp_path / "j", progress=False)


def test_cli_design_reports_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nstart = [1.0, 0.4, 0.0]\n[environment]\nkind = "plane"\noffset = 1.0\n'
                   '[kit]\nmodules = []\n')
    assert main(["design", str(bad), "--out", str(tmp_path / "o")]) == 1
    assert "empty kit" in capsys.readouterr().err


def test_shipped_example_parses():
    from ftpf.design import load_task

    root = Path(__file__).resolve().parents[2]
    task = load_task(root / "examples" / "design" / "wall_polish.toml")
    e = enumerate_chains(task)
    assert e.enumerated >= 50 and 2 <= min(c.joints for c in e.candidates) <= max(c.joints for c in e.candidates) <= 4


def test_campaign_list_sampling_runs_exactly_its_points():
    from ftpf.campaign import campaign_from_dict, expand
    from ftpf.errors import CampaignError

    points = [{"controller.kind": "adp", "faults.joint": 0}, {"controller.kind": "baseline", "faults.joint": 1},
              {"controller.kind": "adp", "faults.joint": 1}]
    spec = campaign_from_dict({"name": "x", "base": "paper-a", "sampling": "list", "points": points})
    runs = expand(spec)
    assert [dict(r.overrides)["faults.joint"] for r in runs] == [0, 1, 1]
    assert [a.key for a in spec.axes] == ["controller.kind", "faults.joint"]
    assert spec.axes[0].values == ("adp", "baseline")
    with pytest.raises(CampaignError, match="same keys"):
        campaign_from_dict({"name": "x", "base": "paper-a", "sampling": "list",
                            "points": [{"faults.joint": 0}, {"controller.kind": "adp"}]})
    with pytest.raises(CampaignError, match="sampling = 'list'"):
        campaign_from_dict({"name": "x", "base": "paper-a", "points": points})

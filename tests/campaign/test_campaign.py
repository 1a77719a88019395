"""Campaigns on Dask (ftpf.campaign): expansion, validation, running, resuming, reporting."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")

from ftpf.campaign import (
    METRIC_COLUMNS,
    campaign_from_dict,
    expand,
    label,
    load_campaign,
    load_table,
    read_table,
    run_campaign,
    scenario_of,
)
from ftpf.analysis import metrics
from ftpf.campaign.report import summarize, write_report
from ftpf.cli import main
from ftpf.errors import CampaignError
from ftpf.results import Result

REPO = Path(__file__).resolve().parents[2]

SMALL = """
name = "small"
base = "paper-a"
seeds = 2
settle = 0.2
post_delay = 0.2

[set]
"simulation.duration" = 1.0
"noise.q" = 1e-4

[axes]
"controller.kind" = ["adp", "baseline"]
faults = [{kind = "step", value = 2.0, onset = 0.5, joint = 1}]
"""


def _write(tmp_path, text, name="c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------ expansion, no cluster
def test_factorial_expansion_and_stable_ids():
    c = campaign_from_dict({"base": "paper-a", "seeds": 3,
                            "axes": {"controller.kind": ["adp", "baseline"],
                                     "controller.adp.k_eq": {"range": [2.0, 8.0], "num": 4}}})
    runs = expand(c)
    assert len(runs) == 2 * 4 * 3 and len({r.run_id for r in runs}) == len(runs)
    k_eq = sorted({dict(r.overrides)["controller.adp.k_eq"] for r in runs})
    assert k_eq == pytest.approx([2.0, 4.0, 6.0, 8.0])
    # the id depends on the point, not on the order of the axes in the file
    swapped = campaign_from_dict({"base": "paper-a", "seeds": 3,
                                  "axes": {"controller.adp.k_eq": {"range": [2.0, 8.0], "num": 4},
                                           "controller.kind": ["adp", "baseline"]}})
    assert {r.run_id for r in expand(swapped)} == {r.run_id for r in runs}


def test_random_sampling_is_seeded_and_inside_the_ranges():
    data = {"base": "paper-a", "sampling": "random", "samples": 20, "sampling_seed": 4,
            "axes": {"controller.adp.k_tau": {"range": [0.5, 50.0], "log": True},
                     "faults.joint": [0, 1]}}
    a, b = expand(campaign_from_dict(data)), expand(campaign_from_dict(data))
    assert [r.overrides for r in a] == [r.overrides for r in b]
    other = expand(campaign_from_dict({**data, "sampling_seed": 5}))
    assert [r.overrides for r in other] != [r.overrides for r in a]
    k = [dict(r.overrides)["controller.adp.k_tau"] for r in a]
    assert all(0.5 <= v <= 50.0 for v in k) and len(set(k)) == len(k)


def test_fault_axes_set_every_fault_of_the_run():
    c = campaign_from_dict({"base": "paper-a", "axes": {
        "faults": [{"kind": "bias", "value": 1.0}, [{"kind": "ramp", "rate": 0.5}, {"kind": "bias", "value": 1.0}]],
        "faults.joint": [0, 1], "faults.onset": [2.0]}})
    runs = expand(c)
    assert len(runs) == 4
    scenarios = [scenario_of(r) for r in runs]
    assert [len(s.faults) for s in scenarios] == [1, 1, 2, 2]
    assert all(f["onset"] == 2.0 for s in scenarios for f in s.faults)
    assert [s.faults[0]["joint"] for s in scenarios] == [0, 1, 0, 1]


def test_an_empty_fault_list_is_one_fault_free_run_per_seed():
    """faults = [] in the axis: a fault-free run (the hours of a false-alarm rate), run once per
    seed and controller, not once per value of the faults.* axes it has no fault to set."""
    c = campaign_from_dict({"base": "paper-a", "seeds": 2, "axes": {
        "controller.kind": ["adp", "baseline"], "faults": [[], {"kind": "bias", "value": 1.0}],
        "faults.joint": [0, 1], "faults.onset": [2.0, 4.0]}})
    runs = expand(c)
    assert len(runs) == 2 * 2 * (1 + 2 * 2) and len({r.run_id for r in runs}) == len(runs)
    free = [r for r in runs if dict(r.overrides)["faults"] == []]
    assert len(free) == 2 * 2 and all(not k.startswith("faults.") for r in free for k, _ in r.overrides)
    assert all(scenario_of(r).faults == () or list(scenario_of(r).faults) == [] for r in free)
    faulty = [scenario_of(r) for r in runs if r not in free]
    assert all(len(s.faults) == 1 for s in faulty)
    assert label([]) == "none"


@pytest.mark.parametrize("text,msg", [
    ('base = "paper-a"\nworkers = 3', "unknown key"),
    ('base = "paper-a"\n[axes]\n"controller.adp.k_foo" = [1.0]', "unknown key 'k_foo'"),
    ('base = "paper-a"\n[axes]\n"controller.kind" = ["adp", "pid"]', "controller.kind = 'pid' is not one of"),
    ('base = "paper-a"\n[axes]\nfaults = [{kind = "melt", joint = 0}]', "unknown fault kind 'melt'"),
    ('base = "paper-a"\n[axes]\n"faults.joint" = [5]', "has no fault|joint"),
    ('base = "paper-a"\n[axes]\n"controller.adp.k_eq" = {range = [3.0, 1.0], num = 3}', "low < high"),
    ('base = "paper-a"\nseeds = 0', "seeds = 0"),
    ('base = "nowhere"', "scenario file not found"),
    ('[axes]\n"controller.kind" = ["adp"]', "no base scenario"),
    ('base = "paper-a"\n[axes]\n"noise.v" = [-1.0]', r"noise\.v = -1\.0 is out of range: it must be >= 0"),
])
def test_bad_campaign_fails_before_running_naming_the_field(tmp_path, text, msg):
    path = _write(tmp_path, text)
    with pytest.raises(CampaignError, match=msg):
        run_campaign(path, tmp_path / "out", workers=1)
    assert not (tmp_path / "out" / "table.csv").exists()


def test_bad_campaign_on_the_command_line(tmp_path, capsys):
    path = _write(tmp_path, 'base = "paper-a"\n[axes]\n"controller.mode" = ["literal"]')
    assert main(["campaign", str(path), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "controller.mode" in err and err.count("\n") == 1


# ------------------------------------------------------------------ on a LocalCluster
def test_four_runs_on_two_workers_table_report_figures(tmp_path, capsys, monkeypatch):
    import dask.distributed

    clusters, real = [], dask.distributed.LocalCluster

    def recording(**kw):
        clusters.append(real(**kw))
        return clusters[-1]

    monkeypatch.setattr(dask.distributed, "LocalCluster", recording)
    path = _write(tmp_path, SMALL.replace("seeds = 2", "seeds = 2\nsave_results = true"))
    out = tmp_path / "out"
    outcome = run_campaign(path, out, workers=2)  # progress on, stderr is not a terminal here
    assert outcome.complete and outcome.ran == 4 and outcome.workers == 2
    # the dashboard on this machine only, and where it is (or why there is none) said once at the start
    (cluster,) = clusters
    assert cluster.scheduler.http_server.address == "127.0.0.1"
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("small: 4 of 4 runs on 2 worker(s)")
    assert sum(line.startswith("Dask dashboard: ") for line in err) == 1 and err[1].startswith("Dask dashboard: ")
    assert (err[1] == f"Dask dashboard: {outcome.dashboard}" and outcome.dashboard.startswith("http://127.0.0.1:")
            or "bokeh is not installed" in err[1] and not outcome.dashboard)
    # plain progress lines, one per run (4 runs: 5 % is less than a run), the last one complete
    lines = [line for line in err if re.match(r"small: \d/4 runs \(\d+%\), (\d+ min )?[\d.]+ s elapsed", line)]
    assert [line.split("/")[0] for line in lines] == ["small: 1", "small: 2", "small: 3", "small: 4"]
    assert lines[-1].endswith("0 diverged, 0 error")
    # the table as numpy arrays, written when the campaign ends
    table = load_table(out)
    assert (out / "table.npz").is_file() and len(table["run_id"]) == 4
    assert table["joint_max_post"].dtype == float and table["controller"].dtype.kind == "U"
    rows = read_table(out / "table.csv")
    assert len(rows) == 4 and {r["status"] for r in rows} == {"ok"}
    assert len({r["worker"] for r in rows}) >= 1
    adp = [r for r in rows if r["controller"] == "adp-corrected"]
    base = [r for r in rows if r["controller"] == "baseline"]
    assert len(adp) == len(base) == 2
    for r in rows:
        assert float(r["sim_time"]) == pytest.approx(1.0)
        assert 0 < float(r["joint_max_post"]) < 0.1
    # only the ADP controller estimates the fault
    assert all(r["fault_rms_error"] for r in adp) and not any(r["fault_rms_error"] for r in base)
    # the seeds vary the noise: same point, other seed, other numbers
    assert adp[0]["joint_max_post"] != adp[1]["joint_max_post"]
    assert sorted((out / "results").glob("*.npz")) and len(list((out / "results").glob("*.npz"))) == 4
    for r in rows:  # the overshoot column is the run's own, after settle
        saved = Result.load(out / "results" / f"{r['run_id']}.npz")
        settle = float(json.loads((out / "campaign.json").read_text())["settle"])
        expected = float(np.max(metrics.force_overshoot(saved, settle)))
        assert float(r["force_overshoot"]) == pytest.approx(expected, rel=1e-5)  # the CSV keeps 6 digits
    report = write_report(out)
    text = report.read_text()
    assert "4 of 4 runs" in text and "## By controller.kind" in text
    assert (out / "figures" / "heatmap.png").stat().st_size > 1000
    assert (out / "figures" / "boxplot_fault_kind.png").stat().st_size > 1000
    summary = {(s["axis"], s["value"], s["controller"]): s for s in summarize(rows, ["controller.kind", "faults"])}
    assert summary[("controller.kind", "adp", "adp-corrected")]["success_rate"] == 1.0
    assert summary[("controller.kind", "baseline", "baseline")]["lock_time_median"] != summary[
        ("controller.kind", "adp", "adp-corrected")]["lock_time_median"]
    # per controller on the other axes too: the fault's line is two lines, with their own medians
    fault = rows[0]["faults"]
    medians = {c: summary[("faults", fault, c)]["joint_error_median"] for c in ("adp-corrected", "baseline")}
    for c, median in medians.items():
        assert median == pytest.approx(float(np.median([float(r["joint_max_post"]) for r in rows
                                                         if r["controller"] == c])))
    assert medians["adp-corrected"] != medians["baseline"]
    assert ("faults", fault, "adp-corrected") in summary and len([k for k in summary if k[0] == "faults"]) == 2


@pytest.mark.slow  # about 16 s: a campaign on a local Dask cluster, interrupted, then resumed
def test_interrupted_campaign_resumed_gives_every_row_once(tmp_path):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    first = run_campaign(path, out, workers=1, progress=False, limit=1)
    assert first.ran == 1 and not first.complete
    # a campaign killed while writing a row leaves half a line: it is dropped and run again
    with open(out / "table.csv", "a") as fh:
        fh.write("deadbeef0000,9,ok,half a li")
    with pytest.raises(CampaignError, match="already holds a campaign table"):
        run_campaign(path, out, workers=1, progress=False)
    second = run_campaign(path, out, workers=2, progress=False, resume=True)
    assert second.done_before == 1 and second.ran == 3 and second.complete
    rows = read_table(out / "table.csv")
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in expand(load_campaign(path)))
    third = run_campaign(path, out, workers=1, progress=False, resume=True)
    assert third.ran == 0 and third.complete


def test_diverging_and_raising_runs_are_rows_with_their_message(tmp_path):
    text = SMALL.replace('"controller.kind" = ["adp", "baseline"]',
                         '"controller.mode" = ["paper"]\n"simulation.raise_on_failure" = [false, true]')
    out = tmp_path / "out"
    outcome = run_campaign(_write(tmp_path, text), out, workers=2, progress=False)
    assert outcome.complete
    rows = read_table(out / "table.csv")
    by_status = {s: [r for r in rows if r["status"] == s] for s in ("diverged", "error")}
    assert len(by_status["diverged"]) == 2 and len(by_status["error"]) == 2
    assert all(r["message"].startswith("diverged at t = ") for r in by_status["diverged"])
    assert all(r["message"].startswith("SimulationError: ") and "diverged at t = " in r["message"]
               for r in by_status["error"]), [r["message"] for r in by_status["error"]]
    assert all(float(r["sim_time"]) < 0.1 for r in by_status["diverged"])
    assert outcome.diverged == 2 and outcome.errors == 2
    assert "Runs that did not complete" in write_report(out).read_text()
    # the messages (commas and all) come back whole from the numpy table
    assert list(load_table(out)["message"]) == [r["message"] for r in rows]
    assert list(load_table(out / "table.csv")["message"]) == [r["message"] for r in rows]


def test_cli_campaign_with_progress_off(tmp_path, capsys):
    path = _write(tmp_path, SMALL.replace("seeds = 2", "seeds = 1"))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "2", "--out", str(out), "-q", "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert "2 of 2 in" in captured.out and (out / "report.md").is_file() and (out / "table.npz").is_file()
    assert not (out / "figures").exists()
    assert "Dask dashboard" not in captured.err and "runs (" not in captured.err  # -q: no progress


def _dask_cli(*args, **kw):
    exe = Path(sys.executable).with_name("dask")
    cmd = [str(exe), *args] if exe.exists() else [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)


def test_real_cluster_through_scheduler_address(tmp_path, capsys):
    sched_file = tmp_path / "scheduler.json"
    scheduler = _dask_cli("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                          "--scheduler-file", str(sched_file))
    worker = None
    try:
        for _ in range(200):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        worker = _dask_cli("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
        path = _write(tmp_path, SMALL.replace("seeds = 2", "seeds = 1").replace('"baseline"]', '"baseline"]\n'))
        out = tmp_path / "out"
        code = main(["campaign", str(path), "--scheduler", address, "--out", str(out), "--no-plots"])
        assert code == 0
        err = capsys.readouterr().err
        assert re.search(rf"runs on \d+ worker\(s\) of the scheduler {re.escape(address)}", err)
        assert "Dask dashboard: none (the scheduler was started without one)" in err  # --no-dashboard
        assert "2/2 runs (100%)" in err
        rows = read_table(out / "table.csv")
        assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
        assert all(set(METRIC_COLUMNS) <= set(r) for r in rows)
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.send_signal(signal.SIGINT)
        for proc in (worker, scheduler):
            if proc is not None:
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()


@pytest.mark.slow  # about 10 s: it waits out Dask's connection timeout
def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    path = _write(tmp_path, SMALL.replace("seeds = 2", "seeds = 1"))
    assert main(["campaign", str(path), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o"),
                 "-q"]) == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "examples" / "campaigns").glob("*.toml")))
def test_shipped_campaigns_validate(name, caplog):
    from ftpf.campaign import validate

    c = load_campaign(REPO / "examples" / "campaigns" / name)
    runs = expand(c)
    assert runs
    with caplog.at_level("WARNING"):
        validate(c, runs)
    # the check builds a few ticks of each run: its faults' later onsets are no warning
    assert not [r.getMessage() for r in caplog.records if "never fire" in r.getMessage()]


@pytest.mark.slow  # about 18 s: a campaign process interrupted by SIGINT, then resumed
def test_campaign_killed_by_ctrl_c_keeps_its_rows_and_resumes(tmp_path):
    text = SMALL.replace("seeds = 2", "seeds = 4").replace('"simulation.duration" = 1.0', '"simulation.duration" = 1.5')
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ftpf.cli", "campaign", str(path), "--workers", "1", "--out", str(out), "-q",
           "--no-plots"]
    # SIGINT as a terminal's Ctrl-C delivers it: a test run started in the background of a
    # non-interactive shell (a CI script's `cmd &`) has it ignored, and the child would inherit that
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    table = out / "table.csv"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if table.exists() and len(read_table(table)) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the campaign finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = read_table(table)
    assert 2 <= len(kept) < 8
    assert main(["campaign", str(path), "--workers", "2", "--out", str(out), "-q", "--no-plots", "--resume"]) == 0
    rows = read_table(table)
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 8
    assert {r["run_id"] for r in kept} <= set(ids)

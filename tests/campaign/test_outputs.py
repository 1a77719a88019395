"""A campaign's outputs without running a campaign: the table as numpy arrays, the summary per
controller, the figures' labels, atomic figures, the progress lines and the dashboard's address."""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
import types

import numpy as np
import pytest

from ftpf.campaign import (
    METRIC_COLUMNS,
    METRIC_UNITS,
    campaign_from_dict,
    expand,
    label,
    load_table,
    read_table,
    runner,
    summarize,
    write_npz,
    write_report,
)
from ftpf.campaign import report as campaign_report
from ftpf.campaign.table import _columns, _Table

#: A message with commas, double quotes and a line break (the CSV must quote it; one line per run).
NASTY = 'diverged at t = 0.0070 s: |u| = 1.2e+04, "u" above the bound,\nstopped'

CAMPAIGN = {
    "name": "synthetic", "base": "paper-a", "seeds": 2,
    "axes": {"controller": [{"kind": "adp", "mode": "ftc"}, {"kind": "adp", "mode": "corrected"}, {"kind": "baseline"}],
             "faults": [{"kind": "intermittent", "value": 3.0, "on_time": 1.0, "off_time": 1.0},
                        {"kind": "loss_of_effectiveness", "kappa": 0.5}],
             "faults.onset": [2.0, 4.0]},
    "report": {"heatmap": ["faults", "faults.onset"], "metric": "joint_max_post"},
}
#: Each controller's error scale: their medians differ by decades, as in the shipped campaigns.
SCALE = {"adp-ftc": 1e-4, "adp-corrected": 3e-2, "baseline": 2e-3}


def _controller(value: dict) -> str:
    return value["kind"] + (f"-{value['mode']}" if value["kind"] == "adp" else "")


def _write_campaign(out, data=CAMPAIGN, *, seed=0) -> list[dict]:
    """A campaign folder (campaign.json, table.csv) with made-up metrics; returns the rows."""
    campaign = campaign_from_dict(data)
    runs = expand(campaign)
    columns = _columns(campaign)
    rng = np.random.default_rng(seed)
    table = _Table(out / "table.csv", columns)
    rows = []
    for run in runs:
        over = dict(run.overrides)
        ctrl = _controller(over["controller"]) if "controller" in over else "adp-corrected"
        faults = over.get("faults", {"kind": "none"})
        row = {"run_id": run.run_id, "index": run.index, "status": "ok", "message": "", "scenario": "paper-a",
               "controller": ctrl, "fault_kind": faults["kind"], "seed": run.seed, "wall_s": 0.5, "worker": "h:1"}
        row.update({k: label(v) for k, v in over.items() if k in columns and k != "controller"})
        row.update({m: float(SCALE[ctrl] * rng.uniform(0.5, 1.5)) for m in METRIC_COLUMNS})
        if ctrl == "baseline":
            row["fault_rms_error"] = row["fault_lock_time"] = math.nan  # the baseline has no estimate
        if run.index == 1:
            row.update(status="diverged", message=NASTY, joint_max_post=math.nan)
        table.append(row)
        rows.append(row)
    table.close()
    (out / "campaign.json").write_text(json.dumps({
        "name": campaign.name, "source": "synthetic.toml", "description": "", "sampling": "factorial",
        "axes": [a.key for a in campaign.axes], "heatmap": list(campaign.heatmap), "metric": campaign.metric,
        "settle": 0.2, "post_delay": 0.2, "runs": {r.run_id: {} for r in runs}}))
    return rows


# ------------------------------------------------------------------ the table as numpy arrays
def test_table_loads_with_numpy_and_load_table(tmp_path):
    rows = _write_campaign(tmp_path)
    csv_path = tmp_path / "table.csv"
    header = csv_path.read_text().split("\n", 1)[0].split(",")
    assert len(csv_path.read_text().splitlines()) == len(rows) + 1  # one line per run, the message's line break too
    # the documented numpy route for the CSV: loadtxt with quotechar (genfromtxt cannot read quoted commas)
    cells = np.loadtxt(csv_path, delimiter=",", quotechar='"', skiprows=1, dtype=str)
    assert cells.shape == (len(rows), len(header))
    message = cells[:, header.index("message")]
    assert message[1] == NASTY.replace("\n", " ") and "," in message[1] and '"' in message[1]
    assert list(cells[:, header.index("faults")]) == [r["faults"] for r in rows]
    assert "," in rows[0]["faults"]  # the fault labels hold commas too

    npz = write_npz(csv_path)
    assert npz == tmp_path / "table.npz" and not list(tmp_path.glob("*.tmp"))
    with np.load(npz) as data:  # the numpy-native table: one array per column
        assert list(data.files) == header
        assert data["message"][1] == NASTY.replace("\n", " ")
        assert data["joint_max_post"].dtype == float and np.isnan(data["joint_max_post"][1])
    for source in (tmp_path, npz, csv_path):
        table = load_table(source)
        assert list(table) == header and all(len(a) == len(rows) for a in table.values())
        assert table["message"][1] == NASTY.replace("\n", " ")
        assert table["message"].dtype.kind == "U" and table["controller"].dtype.kind == "U"
        assert table["faults.onset"].dtype == float and set(table["faults.onset"]) == {2.0, 4.0}
        assert table["seed"].dtype == float and table["index"].tolist() == [float(r["index"]) for r in rows]
        np.testing.assert_allclose(table["joint_rms_pre"], [r["joint_rms_pre"] for r in rows], rtol=1e-5)
        assert np.isnan(table["fault_rms_error"][table["controller"] == "baseline"]).all()
        np.testing.assert_array_equal(table["faults"], [r["faults"] for r in rows])


def test_load_table_reads_the_csv_when_it_is_newer_than_the_npz(tmp_path):
    rows = _write_campaign(tmp_path)
    write_npz(tmp_path / "table.csv")
    time.sleep(0.01)
    with open(tmp_path / "table.csv", "a") as fh:  # a resumed campaign appends rows after the npz
        fh.write(",".join(["abc"] + [""] * (len(read_table(tmp_path / "table.csv")[0]) - 1)) + "\n")
    os.utime(tmp_path / "table.csv")
    assert len(load_table(tmp_path)["run_id"]) == len(rows) + 1
    assert len(load_table(tmp_path / "table.npz")["run_id"]) == len(rows)
    write_report(tmp_path, plots=False)  # rewrites the npz (and --report-only does)
    assert len(load_table(tmp_path)["run_id"]) == len(rows) + 1


# ------------------------------------------------------------------ per controller
def test_summary_is_per_controller(tmp_path):
    rows = _write_campaign(tmp_path)
    lines = summarize(read_table(tmp_path / "table.csv"), ["faults", "faults.onset"])
    by = {(x["axis"], x["value"], x["controller"]): x for x in lines}
    for value in {r["faults"] for r in rows}:
        medians = {}
        for ctrl in SCALE:
            group = [r for r in rows if r["faults"] == value and r["controller"] == ctrl and r["status"] == "ok"]
            line = by[("faults", value, ctrl)]
            assert line["runs"] == sum(r["faults"] == value and r["controller"] == ctrl for r in rows)
            # the table holds 6 significant digits
            assert line["joint_error_median"] == pytest.approx(np.median([r["joint_max_post"] for r in group]),
                                                              rel=1e-5)
            medians[ctrl] = line["joint_error_median"]
        # separate medians that differ (the controllers' scales are decades apart)
        assert medians["adp-ftc"] < medians["baseline"] / 3 < medians["adp-corrected"] / 30
    assert {x["controller"] for x in lines if x["axis"] == "fault_kind"} == set(SCALE)
    # only the ADP rows have a fault estimate
    assert math.isnan(by[("controller", "baseline", "baseline")]["lock_time_median"])
    assert not math.isnan(by[("controller", "adp-ftc", "adp-ftc")]["lock_time_median"])

    write_report(tmp_path, plots=False)
    summary = read_table(tmp_path / "summary.csv")
    assert all(s["controller"] in SCALE for s in summary)
    assert {(s["axis"], s["value"], s["controller"]) for s in summary} == set(by)
    for s in summary:  # numbers, an empty cell for NaN
        line = by[(s["axis"], s["value"], s["controller"])]
        for column in ("joint_error_median", "lock_time_median", "success_rate"):
            np.testing.assert_allclose(float(s[column] or "nan"), line[column], rtol=1e-5)
    text = (tmp_path / "report.md").read_text()
    assert "| value | controller | runs |" in text and "e_q median [rad]" in text and "e_f median [N]" in text
    assert sum(f"| {rows[0]['faults']} | " in line for line in text.splitlines()) == 3


def test_summary_per_controller_without_a_controller_axis(tmp_path):
    data = {**CAMPAIGN, "axes": {k: v for k, v in CAMPAIGN["axes"].items() if k != "controller"}}
    rows = _write_campaign(tmp_path, data)
    for i, row in enumerate(rows):  # the controller changed by [set], say: two controllers, no axis
        row["controller"] = "baseline" if i % 2 else "adp-ftc"
    lines = summarize(rows, ["faults"])
    onset = [x for x in lines if x["axis"] == "faults"]
    assert {x["controller"] for x in onset} == {"baseline", "adp-ftc"}
    assert len(onset) == 2 * len({r["faults"] for r in rows})


# ------------------------------------------------------------------ figures
def _texts(fig):
    """Every visible text of a figure's axes (the colour bar's too): tick labels, axis labels, titles."""
    def shown(t, limits, i):  # a tick beyond the view limits is not drawn
        lo, hi = sorted(limits)
        return t.get_text() and lo - 1e-9 * (hi - lo) <= t.get_position()[i] <= hi + 1e-9 * (hi - lo)

    for ax in fig.axes:
        yield from (t for t in ax.get_xticklabels() if shown(t, ax.get_xlim(), 0))
        yield from (t for t in ax.get_yticklabels() if shown(t, ax.get_ylim(), 1))
        yield from (t for t in (ax.xaxis.label, ax.yaxis.label, ax.title) if t.get_text())


@pytest.fixture
def drawn(monkeypatch):
    """The figures write_report draws, by file name, with the texts that stick out of them
    (measured on the canvas, as saved)."""
    seen, outside = {}, {}
    save = campaign_report._savefig

    def record(fig, path):
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)
        box = fig.bbox
        outside[path.name] = [t.get_text() for t in _texts(fig)
                              if not ((e := t.get_window_extent(renderer)).x0 >= -1 and e.y0 >= -1
                                      and e.x1 <= box.x1 + 1 and e.y1 <= box.y1 + 1)]
        seen[path.name] = fig
        return save(fig, path)

    monkeypatch.setattr(campaign_report, "_savefig", record)
    seen["outside"] = outside
    return seen


def test_figure_labels_are_complete_with_units(tmp_path, drawn):
    rows = _write_campaign(tmp_path)
    write_report(tmp_path)
    outside = drawn.pop("outside")
    names = sorted(drawn)
    assert not any(outside.values()), outside  # no label sticks out of its figure
    assert names == sorted(["boxplot_fault_kind.png", *(f"heatmap_{c}.png" for c in SCALE)])
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == names  # nothing else, no temp files
    unit = METRIC_UNITS["joint_max_post"]
    for ctrl in SCALE:
        fig = drawn[f"heatmap_{ctrl}.png"]
        ax, cbar = fig.axes
        xs = [t.get_text().replace("\n", "") for t in ax.get_xticklabels()]
        ys = [t.get_text().replace("\n", "") for t in ax.get_yticklabels()]
        assert xs == list(dict.fromkeys(r["faults"] for r in rows))  # full labels, wrapped not cut
        assert any(len(x) > 30 for x in xs) and ys == ["2", "4"]
        assert ax.get_xlabel() == "faults" and ax.get_ylabel() == "faults.onset [s]"
        assert cbar.get_ylabel() == f"median joint_max_post [{unit}]"
        assert ctrl in ax.get_title() and "joint_max_post" in ax.get_title()
        assert cbar.yaxis.label in list(_texts(fig))
        # the cells are this controller's medians
        values = [float(t.get_text()) for t in ax.texts if t.get_text() != campaign_report.NO_RUN]
        assert values and all(0.3 * SCALE[ctrl] < v < 2 * SCALE[ctrl] for v in values)
    box = drawn["boxplot_fault_kind.png"]
    (ax,) = box.axes
    assert [t.get_text().replace("\n", "") for t in ax.get_xticklabels()] == ["intermittent", "loss_of_effectiveness"]
    assert ax.get_ylabel().startswith(f"joint_max_post [{unit}]") and ax.get_xlabel() == "fault kind"
    assert ax.get_yscale() == "log"  # the controllers are decades apart
    assert [t.get_text() for t in ax.get_legend().get_texts()] == list(SCALE)
    assert "joint_max_post" in ax.get_title()


def test_one_heat_map_when_its_axes_separate_the_controllers(tmp_path, drawn):
    data = {**CAMPAIGN, "report": {"heatmap": ["controller", "faults"], "metric": "force_rms_pre"}}
    _write_campaign(tmp_path, data)
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "heatmap_adp-old.png").write_bytes(b"stale")
    write_report(tmp_path)
    assert not any(drawn.pop("outside").values())
    assert sorted(drawn) == ["boxplot_fault_kind.png", "heatmap.png"]
    assert not (tmp_path / "figures" / "heatmap_adp-old.png").exists()
    ax, cbar = drawn["heatmap.png"].axes
    assert [t.get_text() for t in ax.get_xticklabels()] == list(SCALE)
    assert cbar.get_ylabel() == "median force_rms_pre [N]"
    assert all(c in ax.get_title() for c in SCALE)


def test_figures_are_written_atomically(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    _write_campaign(tmp_path)
    write_report(tmp_path)
    before = {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()}
    assert all(len(b) > 1000 for b in before.values())

    def killed(self, fh, **kw):  # the process dies half-way through writing a PNG
        fh.write(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", killed)
    with pytest.raises(KeyboardInterrupt):
        write_report(tmp_path)
    after = {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()}
    assert after == before  # the old figures whole, no temporary file left


# ------------------------------------------------------------------ progress, dashboard
def test_progress_lines_off_a_terminal(capsys):
    total = 45
    progress = runner._Progress("lines", "demo", total)
    progress.start()
    for i in range(total):
        progress.update("diverged" if i in (3, 30) else "error" if i == 7 else "ok")
    progress.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert 10 <= len(lines) <= 21  # every 5 %, not every run
    done = [int(re.match(r"demo: (\d+)/45 runs \(\d+%\), [\d.]+ s elapsed", line).group(1)) for line in lines]
    assert done == sorted(done) and done[-1] == total and done[0] <= total * 0.05 + 1
    assert lines[-1].endswith("2 diverged, 1 error") and "left" not in lines[-1]
    assert "about" in lines[0] and "left" in lines[0]


def test_progress_interrupted_says_where_it_stopped_and_quiet_says_nothing(capsys):
    progress = runner._Progress("lines", "demo", 100)
    for _ in range(7):
        progress.update("ok")
    progress.close()
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("demo: 7/100 runs (7%)")
    quiet = runner._Progress(None, "demo", 4)
    quiet.say("anything")
    for _ in range(4):
        quiet.update("ok")
    quiet.close()
    assert capsys.readouterr() == ("", "")
    assert runner._progress_mode(False) is None and runner._progress_mode("lines") == "lines"
    assert runner._progress_mode(True) == "bar" and runner._progress_mode(None) == "lines"  # stderr captured


def test_progress_bar_counts_diverged_runs(capsys):
    progress = runner._Progress("bar", "demo", 3)
    progress.say("the start line")
    progress.start()  # stderr here reports no terminal size: the bar gets one, not an empty line
    for status in ("ok", "diverged", "ok"):
        progress.update(status)
    assert progress.bar.n == 3 and "1 diverged" in progress.bar.postfix
    progress.close()
    err = capsys.readouterr().err
    assert err.startswith("the start line\n") and "demo: 100%" in err and "3/3" in err
    assert "1 diverged, 0 error" in err.rsplit("\r", 1)[-1]


class _FakeClient:
    def __init__(self, services, link):
        self.services, self.dashboard_link = services, link

    def scheduler_info(self):
        return {"services": self.services, "workers": {}}


def test_local_dashboard_bound_to_localhost(monkeypatch):
    pytest.importorskip("dask.distributed")
    import dask.distributed

    made = {}

    class FakeCluster:
        def __init__(self, **kw):
            made.update(kw)

    monkeypatch.setattr(dask.distributed, "LocalCluster", FakeCluster)
    monkeypatch.setattr(dask.distributed, "Client", lambda cluster: ("client", cluster))
    client, cluster = runner._client(3, None)
    assert isinstance(cluster, FakeCluster) and client == ("client", cluster)
    assert made["dashboard_address"].startswith("127.0.0.1:") and made["host"] == "127.0.0.1"
    assert made["n_workers"] == 3


def test_dashboard_line(monkeypatch):
    client = _FakeClient({"dashboard": 40123}, "http://127.0.0.1:40123/status")
    # a LocalCluster (its scheduler in this process): bokeh is looked for here
    monkeypatch.setitem(sys.modules, "distributed.dashboard.scheduler", types.ModuleType("stub"))
    assert runner._dashboard(client, object()) == ("http://127.0.0.1:40123/status",
                                                   "Dask dashboard: http://127.0.0.1:40123/status")
    monkeypatch.setitem(sys.modules, "distributed.dashboard.scheduler", None)  # bokeh missing
    link, line = runner._dashboard(client, object())
    assert link == "" and line.startswith("Dask dashboard: not available, bokeh is not installed (pip install")
    assert "\n" not in line
    # a running scheduler is asked what it serves at the link
    asked = []
    for state, expected in [("ok", "Dask dashboard: http://127.0.0.1:40123/status"),
                            ("no-bokeh", "bokeh is not installed where the scheduler runs"),
                            ("none", "Dask dashboard: none (the scheduler was started without one)"),
                            ("Connection refused", "(not reachable from here: Connection refused)")]:
        monkeypatch.setattr(runner, "_probe_dashboard", lambda link, s=state: asked.append(link) or s)
        link, line = runner._dashboard(client, None)
        assert expected in line and bool(link) == (state not in ("no-bokeh", "none"))
    assert asked == ["http://127.0.0.1:40123/status"] * 4
    assert runner._dashboard(_FakeClient({}, ""), None) == ("", "Dask dashboard: none (the scheduler serves no HTTP)")


def test_probe_of_a_port_nobody_listens_on():
    import socket

    with socket.socket() as sock:  # a free port, closed again: nothing listens there
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    state = runner._probe_dashboard(f"http://127.0.0.1:{port}/status")
    assert state not in ("ok", "no-bokeh", "none") and state

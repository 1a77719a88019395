"""`ftpf run` and the scenario files: every output file, array names and shapes, overrides,
errors naming the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ftpf
from ftpf.analysis.plots import FIGURE_NAMES
from ftpf.cli import main
from ftpf.errors import ScenarioError
from ftpf.results import ARRAY_NAMES, Result
from ftpf.scenario import paper_scenario, scenario_to_dict, shipped_scenarios


def test_run_writes_every_file(tmp_path, capsys):
    out = tmp_path / "a"
    assert main(["run", "paper-a", "--duration", "0.3", "--out", str(out), "-q", "--compare"]) == 0
    text = capsys.readouterr().out
    assert "adp-corrected" in text and "report.md" in text
    for stem in ("adp-paper", "adp-corrected", "adp-ftc", "baseline"):
        r = Result.load(out / f"{stem}.npz")
        T = len(r)
        shapes = {"t": (T,), "q": (T, 2), "v": (T, 2), "q_d": (T, 2), "v_d": (T, 2), "tau": (T, 2),
                  "f_c": (T, 1), "f_d": (T, 1), "fault": (T, 2), "fault_hat": (T, 2), "phi": (T, 1),
                  "W_K": (T, 0 if stem == "baseline" else 3)}
        assert set(shapes) == set(ARRAY_NAMES)
        for name, shape in shapes.items():
            assert getattr(r, name).shape == shape, (stem, name)
        assert r.scenario["controller"]["kind"] == ("baseline" if stem == "baseline" else "adp")
    report = json.loads((out / "report.json").read_text())
    assert set(report["runs"]) == {"adp-paper", "adp-corrected", "adp-ftc", "baseline"}
    assert len(report["claims"]) == 5
    md = (out / "report.md").read_text()
    assert "| claim | paper | adp-paper | adp-corrected | adp-ftc | baseline |" in md and "diverged at t = " in md
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == [f"fig{4 + i:02d}_{name}.png" for i, name in enumerate(FIGURE_NAMES)] + ["overview.png"]


def test_run_b_numbers_its_figures_13_to_21_and_respects_options(tmp_path):
    out = tmp_path / "b"
    assert main(["run", "paper-b", "--duration", "0.2", "--out", str(out), "-q", "--controller", "adp",
                 "--mode", "corrected", "--set", "controller.adp.k_eq=5.0"]) == 0
    assert sorted(p.name for p in out.glob("*.npz")) == ["adp-corrected.npz"]
    assert Result.load(out / "adp-corrected.npz").scenario["controller"]["adp"]["k_eq"] == 5.0
    names = sorted(p.name for p in (out / "figures").glob("fig*.png"))
    assert names[0].startswith("fig13_") and names[-1].startswith("fig21_")
    assert (out / "figures" / "overview.png").is_file()
    out2 = tmp_path / "nop"
    assert main(["run", "paper-b", "--duration", "0.1", "--out", str(out2), "-q", "--controller", "baseline",
                 "--no-plots"]) == 0
    assert not (out2 / "figures").exists() and (out2 / "baseline.npz").is_file()


def test_run_honours_the_file_and_reports_measured_numbers_off_the_paper(tmp_path, capsys):
    """Plain ``ftpf run FILE`` runs the file's controller only; a scenario that is not the
    paper's gets a report of measured metrics, not the paper's claims; the Regenerate line is
    the command as given."""
    scenario = ftpf.load_scenario("planar-3-wall")
    stem = "baseline" if scenario.controller.kind == "baseline" else f"adp-{scenario.controller.mode}"
    out = tmp_path / "p3"
    words = ["run", "planar-3-wall", "--duration", "0.3", "--out", str(out), "-q", "--no-plots"]
    assert main(words) == 0
    text = capsys.readouterr().out
    assert "note:" not in text
    assert sorted(p.name for p in out.glob("*.npz")) == [f"{stem}.npz"]
    md = (out / "report.md").read_text()
    assert md.startswith("# planar-3-wall: measured") and "paper's claims" not in md
    assert f"| metric | {stem} |" in md and "(holds)" not in md and "(fails)" not in md
    assert f"Regenerate: `ftpf {' '.join(words)}`" in md
    # every table row has as many cells as the header (no bar in a metric's name splits it)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert len({line.replace("\\|", "").count("|") for line in rows}) == 1
    report = json.loads((out / "report.json").read_text())
    assert "claims" not in report and {r["metric"] for r in report["measured"]} >= {"status"}

    out2 = tmp_path / "other"
    assert main(["run", "planar-3-wall", "--duration", "0.1", "--out", str(out2), "-q", "--no-plots",
                 "--mode", "ftc"]) == 0
    assert f"note: the file's controller is {stem}; running adp-ftc" in capsys.readouterr().out
    assert sorted(p.name for p in out2.glob("*.npz")) == ["adp-ftc.npz"]


def test_global_flags_work_anywhere():
    from ftpf.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["-v", "run", "paper-a"]).verbose is True
    assert parser.parse_args(["run", "paper-a", "-v"]).verbose is True
    assert parser.parse_args(["check", "planar_3", "--verbose"]).verbose is True
    assert parser.parse_args(["run", "paper-a"]).verbose is False


@pytest.mark.parametrize("name", ["paper-a", "spatial-6-circle"])
def test_console_table_is_a_table_for_any_size(name):
    """One line per run and the same columns whatever n; numbers in significant digits."""
    from ftpf.analysis import metrics
    from ftpf.analysis.report import console_table, format_number

    base = ftpf.load_scenario(name, overrides={"simulation.duration": 0.2})
    results = {stem: ftpf.simulate(ftpf.with_overrides(base, {"controller.kind": kind,
                                                              "controller.mode": mode}))
               for stem, kind, mode in [("adp-ftc", "adp", "ftc"), ("baseline", "baseline", "corrected")]}
    table = console_table(results, onset=0.0).splitlines()
    assert len(table) == 1 + len(results)
    assert all(len(line) < 120 for line in table)
    for line, (stem, r) in zip(table[1:], results.items()):
        assert line.startswith(stem)
        worst = metrics.max_joint_error(r, metrics.POST_FAULT_DELAY)
        assert format_number(float(worst.max())) in line.split()
    table = console_table(results, onset=-0.9).splitlines()  # the window t >= 0.1 s holds samples
    for line, r in zip(table[1:], results.values()):
        assert r.success  # the status is one word, "ok"; the joint column is 0-based, as everywhere
        assert line.split()[3] == str(int(np.nanargmax(metrics.max_joint_error(r, 0.1))))
    assert format_number(4.49e-4) == "0.000449" and format_number([1e-7, 2.0]) == "[1e-07, 2]"


def test_help(capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--controller", "--mode", "--duration", "--out", "--set", "--no-plots"):
        assert option in text


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_loads(name):
    scenario = ftpf.load_scenario(name)
    assert scenario.name == name


def test_shipped_files_equal_the_python_presets():
    assert ftpf.load_scenario("paper-a") == paper_scenario("a")
    assert ftpf.load_scenario("paper-b") == paper_scenario("b")


def test_an_override_changes_exactly_one_field():
    base = scenario_to_dict(ftpf.load_scenario("paper-a"))
    new = scenario_to_dict(ftpf.load_scenario("paper-a", overrides={"controller.adp.k_eq": 5.0}))
    diffs = [(k, sk) for k in base for sk in (base[k] if isinstance(base[k], dict) else [None])
             if (base[k] if sk is None else base[k][sk]) != (new[k] if sk is None else new[k][sk])]
    assert diffs == [("controller", "adp")]
    assert {k for k in base["controller"]["adp"]
            if base["controller"]["adp"][k] != new["controller"]["adp"][k]} == {"k_eq"}


@pytest.mark.parametrize("overrides,message", [
    ({"simulation.duration": -1.0}, "simulation.duration = -1.0 is out of range: it must be > 0"),
    ({"controller.kind": "pid"}, "controller.kind = 'pid' is not one of"),
    ({"controller.adp.k_eq": [1.0, 2.0, 3.0]}, "controller.adp.k_eq has 3 values, the robot has nv = 2"),
    ({"controller.adp.k_eq": "high"}, "controller.adp.k_eq = 'high' must be a number"),
    ({"environment.kind": "wal"}, "environment.kind = 'wal' is not one of"),
])
def test_bad_values_name_the_field(overrides, message):
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ftpf.simulate(ftpf.load_scenario("paper-a", overrides={**overrides}))


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["run", "paper-c", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "paper-a" in err and "Traceback" not in err
    assert main(["run", "paper-a", "--set", "simulation.durration=3", "--out", str(tmp_path)]) == 1
    assert "unknown key 'durration'" in capsys.readouterr().err


def test_per_joint_gains_are_accepted():
    s = ftpf.load_scenario("paper-a", overrides={"controller.adp.k_eq": [6.4, 6.4], "simulation.duration": 0.1})
    assert ftpf.simulate(s).success


def _failing_figure():
    raise RuntimeError("the figure could not be drawn")


def test_a_figure_that_fails_loses_neither_the_runs_nor_the_report(tmp_path, monkeypatch):
    """The figures and the diagnoses share the forked pool: a figure that raises still lets every
    run and report.md be written, then its error is the command's."""
    from ftpf.analysis import plots

    real = plots.figure_jobs
    monkeypatch.setattr(plots, "figure_jobs", lambda *a, **k: [_failing_figure] + real(*a, **k))
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="could not be drawn"):
        main(["run", "paper-a", "--duration", "0.3", "--out", str(out), "-q"])
    assert (out / "report.md").is_file() and (out / "report.json").is_file()
    assert Result.load(out / "adp-corrected.npz").success
    assert (out / "figures" / "overview.png").is_file()  # the other figures were drawn

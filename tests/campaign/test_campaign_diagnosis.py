"""A campaign with ``diagnose = true``: the diagnosis columns of its table and its report's section."""

from __future__ import annotations

from ftpf.campaign import read_table, run_campaign
from ftpf.campaign.report import _auc, write_report

CAMPAIGN = """
name = "diagnosed"
base = "paper-a"
seeds = 1
settle = 0.5
post_delay = 0.5
diagnose = true

[set]
"simulation.duration" = 5.0
"noise.q" = 1e-4
"noise.v" = 1e-3
"controller.kind" = "baseline"

[axes]
faults = [{kind = "step", value = 2.0, onset = 3.5, joint = 0},
          {kind = "sinusoid", amplitude = 2.0, omega = 3.0, onset = 3.5, joint = 0}]
"""


def test_diagnosed_campaign_table_and_report(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    out = tmp_path / "out"
    assert run_campaign(path, out, workers=1, progress=False).complete
    rows = read_table(out / "table.csv")
    assert {r["diag_kind"] for r in rows} == {"constant", "sinusoid"}
    assert all(r["diag_detected"] == "1" and r["diag_joint"] == "0" == r["fault_joint"] for r in rows)
    assert all(float(r["diag_size_error"]) < 0.1 and 0 <= float(r["diag_delay"]) < 0.2 for r in rows)
    assert all(float(r["diag_score_post"]) > 1 > float(r["diag_score_pre"]) for r in rows)
    text = write_report(out, plots=False).read_text()
    assert "## Diagnosis" in text and "False alarms: 0 in" in text and "AUC 1.000" in text
    assert "| step | 0 | 1 | 1 | 0 |" in text and "| sinusoid | 0 | 1 | 1 | 0 |" in text
    drawn = write_report(out, plots=True).read_text()
    figure = out / "figures" / "diagnosis_baseline.png"
    assert "![diagnosis baseline](figures/diagnosis_baseline.png)" in drawn
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000


def test_the_confusion_and_the_roc_scores_are_counted_from_the_rows():
    from ftpf.campaign.report import _confusion, _roc_scores

    def row(kind, found, pre, post, armed=1.0):
        return {"fault_kind": kind, "diag_kind": found, "diag_score_pre": str(pre), "diag_score_post": str(post),
                "diag_armed_pre": str(armed)}

    faulty = [row("bias", "constant", 0.2, 5.0), row("step", "constant", 0.3, 4.0), row("ramp", "missed", 0.1, 0.5),
              row("lock", "lock", "nan", 9.0, armed=0.0)]
    true, found, counts = _confusion(faulty)
    assert true == ["constant", "ramp", "lock"] and found[-1] == "missed"
    assert counts[0, found.index("constant")] == 2 and counts[1, found.index("missed")] == 1
    assert counts[2, found.index("lock")] == 1 and counts.sum() == 4
    pos, neg = _roc_scores(faulty, faulty)
    assert list(pos) == [5.0, 4.0, 0.5, 9.0] and list(neg) == [0.2, 0.3, 0.1]  # the unarmed run has no negative


def test_auc_counts_ties_half():
    assert _auc([2.0, 3.0], [1.0]) == 1.0 and _auc([1.0], [2.0]) == 0.0 and _auc([1.0], [1.0]) == 0.5


CALIBRATED = CAMPAIGN.replace('diagnose = true', 'diagnose = true\ncalibration = "cal.json"').replace(
    ''',
          {kind = "sinusoid", amplitude = 2.0, omega = 3.0, onset = 3.5, joint = 0}]''', "]")


def _calibration(tmp_path, scale=1.0):
    """A calibration on two fault-free runs of the campaign's scenario, its thresholds times ``scale``."""
    import dataclasses

    import ftpf
    from ftpf.analysis.diagnosis import calibrate
    from ftpf.scenario import load_scenario

    over = {"simulation.duration": 5.0, "noise.q": 1e-4, "noise.v": 1e-3, "controller.kind": "baseline", "faults": []}
    clean = [ftpf.simulate(load_scenario("paper-a", {**over, "simulation.seed": s})) for s in (11, 12)]
    cal = calibrate(clean)
    cal = dataclasses.replace(cal, thresholds=tuple(scale * x for x in cal.thresholds))
    return cal.save(tmp_path / "cal.json"), cal


def test_a_campaign_diagnoses_with_its_calibration(tmp_path):
    """calibration = FILE (beside the campaign file) sets every run's thresholds: the step is found
    with the calibration's, and missed with them a thousand times higher, in the same campaign."""
    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED)
    _calibration(tmp_path)
    assert run_campaign(path, tmp_path / "out", workers=1, progress=False).complete
    row, = read_table(tmp_path / "out" / "table.csv")
    assert row["diag_detected"] == "1" and row["diag_kind"] == "constant" and row["diag_joint"] == "0"
    text = write_report(tmp_path / "out", plots=False).read_text()
    assert "the thresholds of the calibration `cal.json`" in text
    _calibration(tmp_path, scale=1000.0)
    assert run_campaign(path, tmp_path / "high", workers=1, progress=False).complete
    row, = read_table(tmp_path / "high" / "table.csv")
    assert row["diag_detected"] == "0" and row["diag_kind"] == "missed"


def test_a_calibration_needs_diagnose_and_a_readable_file(tmp_path):
    import pytest

    from ftpf.campaign import load_campaign
    from ftpf.errors import CampaignError, DiagnosisError

    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED.replace("diagnose = true\n", ""))
    with pytest.raises(CampaignError, match="without diagnose = true"):
        load_campaign(path)
    path.write_text(CALIBRATED)
    with pytest.raises(DiagnosisError, match="no such calibration file"):
        load_campaign(path)
    (tmp_path / "cal.json").write_text('{"format": "something else"}')
    with pytest.raises(DiagnosisError, match="not a diagnosis calibration"):
        load_campaign(path)


def test_runs_of_another_robot_are_not_diagnosed_with_the_calibration(tmp_path):
    """A calibration made on paper A, a campaign on planar-4-wall: every run says "not diagnosed"
    and the report says why, never a diagnosis on thresholds of another robot."""
    path = tmp_path / "c.toml"
    path.write_text(CALIBRATED.replace('base = "paper-a"', 'base = "planar-4-wall"'))
    _calibration(tmp_path)
    assert run_campaign(path, tmp_path / "out", workers=1, progress=False).complete
    row, = read_table(tmp_path / "out" / "table.csv")
    assert row["diag_kind"] == "not diagnosed" and row["status"] == "ok"
    text = write_report(tmp_path / "out", plots=False).read_text()
    assert "1 runs not diagnosed (too short to arm, or of another robot than the calibration's)" in text

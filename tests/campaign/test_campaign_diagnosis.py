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

"""ftpf.diagnose: the momentum residual, detection, isolation, kind and size, calibration, bad input.

Runs are short (6 s, the fault at 3.5 s, the detector armed at 3 s) with the campaign's noise and
the fair protocol's model error, on two robot sizes (paper A, 2 joints; planar-4-wall, 4) and both
controllers: the diagnosis sees only the log and the scenario, never the controller.
"""

from __future__ import annotations

import dataclasses
import functools
import json

import numpy as np
import pytest

import ftpf
from ftpf.analysis.diagnosis import (
    SPEC_KIND,
    DiagnosisError,
    DiagnosisSettings,
    _observe,
    calibrate,
    diagnose,
    load_calibration,
    residual,
)
from ftpf.errors import FtpfError
from ftpf.scenario import load_scenario

#: the measurement noise, random offset and model error of examples/campaigns/paper_a_faults.toml
NOISE = {"noise.q": 1e-4, "noise.v": 1e-3, "noise.f_c": 0.02, "noise.initial_offset": 0.01, "noise.mass_error": 0.05}
ONSET = 3.5  # s, after the detector is armed (3 s)
DURATION = 6.0  # s
#: the diagnosis's targets (docs/diagnosis.md): size within 10 %, detection within 0.2 s of the onset
SIZE_TOL = 0.10
DELAY_MAX = 0.2
#: the estimated onset within this of the true one (s): the change point refined by the fit
ONSET_TOL = 0.05
#: a lock's held angle within this of the angle the joint stopped at (rad): noise 1e-4 rad, averaged
ANGLE_TOL = 1e-3

FAULTS = {
    "step": ({"kind": "step", "value": 2.0}, "value"),
    "ramp": ({"kind": "ramp", "rate": 2.0, "limit": 3.0}, "rate"),
    "sinusoid": ({"kind": "sinusoid", "amplitude": 2.0, "omega": 3.0}, "amplitude"),
    "intermittent": ({"kind": "intermittent", "value": 2.0, "on_time": 0.5, "off_time": 0.5}, "value"),
    "loss_of_effectiveness": ({"kind": "loss_of_effectiveness", "kappa": 0.4}, "kappa"),
    "lock": ({"kind": "lock"}, "angle"),
}
#: (scenario, the faulty joint): the 2-joint arm's free joint (its second is held by Phi_A, where a
#: lock adds nothing the plant could show) and a middle joint of the 4-joint arm
ROBOTS = [("paper-a", 0), ("planar-4-wall", 2)]


@functools.cache
def _run(name: str, faults: str, controller: str = "adp", *, duration: float = DURATION, seed: int = 1,
         noise: bool = True, model: str = "nominal"):
    """A run of a shipped scenario (faults as JSON, so that runs are cached by value)."""
    overrides = {**(NOISE if noise else {}), "simulation.duration": duration, "simulation.seed": seed,
                 "faults": json.loads(faults), "controller.kind": controller, "controller.model": model}
    if controller == "adp":
        overrides["controller.mode"] = "corrected"
    return ftpf.simulate(load_scenario(name, overrides))


def _faulty(name, joint, kind, controller="adp"):
    spec = dict(FAULTS[kind][0], joint=joint, onset=ONSET)
    return _run(name, json.dumps([spec]), controller)


@pytest.mark.parametrize("controller", ["adp", "baseline"])
@pytest.mark.parametrize("kind", list(FAULTS))
@pytest.mark.parametrize(("name", "joint"), ROBOTS)
def test_each_kind_found_on_its_joint_with_its_size(name, joint, kind, controller):
    r = _faulty(name, joint, kind, controller)
    d = diagnose(r)
    assert d.detected and not d.calibrated
    f = d.faults[0]
    assert f.joint == joint
    assert f.kind == SPEC_KIND[FAULTS[kind][0]["kind"]], f
    assert 0.0 <= f.detected_at - ONSET <= DELAY_MAX, f
    assert abs(f.onset - ONSET) <= ONSET_TOL, f
    key = FAULTS[kind][1]
    value, std = f.parameters[key]
    assert np.isfinite(std) and std >= 0
    if kind == "lock":
        k = int(np.searchsorted(r.t, ONSET + 0.01))
        assert abs(value - r.q[k, joint]) <= ANGLE_TOL
    else:
        assert abs(value / FAULTS[kind][0][key] - 1.0) <= SIZE_TOL, f
    assert 0.0 < f.confidence <= 1.0
    assert len(d.faults) == 1, d.table()  # no other joint is blamed
    json.dumps(d.to_dict(), allow_nan=False)  # strict JSON: no NaN, no inf


def test_finding_names_the_joint_of_the_model():
    r = _faulty("planar-4-wall", 2, "step")
    f = diagnose(r).faults[0]
    robot = ftpf.run.build.build_environment(ftpf.scenario.from_result(r))[0]
    assert f.joint_name == robot.model.names[3]  # velocity index 2 is the model's third joint


@pytest.mark.parametrize("controller", ["adp", "baseline"])
@pytest.mark.parametrize(("name", "joint"), ROBOTS)
def test_fault_free_runs_are_not_detected(name, joint, controller):
    d = diagnose(_run(name, "[]", controller))
    assert not d.detected and d.faults == ()
    assert "no fault detected" in d.table()
    assert all(np.isfinite(d.thresholds)) and all(h > 0 for h in d.thresholds)
    assert len(d.thresholds) == len(d.joint_names) == _run(name, "[]", controller).v.shape[1]


def test_two_faults_on_two_joints_give_two_findings():
    faults = [{"kind": "step", "joint": 0, "value": 2.0, "onset": 3.5},
              {"kind": "sinusoid", "joint": 3, "amplitude": 1.5, "omega": 3.0, "onset": 4.0}]
    d = diagnose(_run("planar-4-wall", json.dumps(faults), "baseline"))
    assert [(f.joint, f.kind) for f in d.faults] == [(0, "constant"), (3, "sinusoid")]
    assert abs(d.faults[1].parameters["amplitude"][0] / 1.5 - 1) <= SIZE_TOL


@pytest.mark.parametrize(("name", "joint"), ROBOTS)
def test_after_the_arm_is_lost_only_the_first_detector_is_reported(name, joint):
    """Once |q - q_d| passes lost_tracking the residual is the arm's thrashing: the first joint to
    fire is still named, with a note, and a later detector is a note, not a finding. A lost_tracking
    below the noise marks the arm lost from the moment the detector is armed."""
    normal = diagnose(_faulty(name, joint, "step"))
    d = diagnose(_faulty(name, joint, "step"), settings=DiagnosisSettings(lost_tracking=1e-9))
    assert [f.joint for f in d.faults] == [joint] and d.faults[0].detected_at == normal.faults[0].detected_at
    assert any("the controller lost the arm at t = " in n for n in d.faults[0].notes)
    assert not any("lost the arm" in n for f in normal.faults for n in f.notes)
    faults = [{"kind": "step", "joint": 0, "value": 2.0, "onset": 3.5},
              {"kind": "sinusoid", "joint": 3, "amplitude": 1.5, "omega": 3.0, "onset": 4.0}]
    two = diagnose(_run("planar-4-wall", json.dumps(faults), "baseline"), settings=DiagnosisSettings(lost_tracking=1e-9))
    assert [f.joint for f in two.faults] == [0]
    assert any(n.startswith(f"{two.joint_names[3]}: its detector fired") for n in two.notes), two.notes


def test_residual_is_the_fault_through_the_lag_without_noise_or_model_error():
    """With the exact model and no noise, r = K/(s + K) F_a (the observer's defining property),
    to the integration's and the zero-order hold's accuracy."""
    spec = [{"kind": "sinusoid", "joint": 0, "amplitude": 2.0, "omega": 3.0, "onset": 3.5}]
    r = _run("paper-a", json.dumps(spec), noise=False, model="exact")
    res = residual(r)
    expected = _observe(r.fault, res.lag)
    armed = res.t >= 0.5
    assert np.max(np.abs(res.raw - expected)[armed]) < 0.02  # N·m, of a 2 N·m fault
    assert np.allclose(res.model_scale, 1.0, atol=0.02)  # nothing to compensate


def test_model_error_is_fitted_not_ignored():
    """The fair protocol's model is off by +-20 %: the uncompensated residual of a fault-free
    run is large, the compensated one at the noise level, and the fitted scales move the right way."""
    res = residual(_run("paper-a", "[]", "baseline"))
    armed = res.t >= 3.0
    raw, comp = np.abs(res.raw[armed]).max(), np.abs(res.r_f[armed]).max()
    assert comp < 0.2 * raw
    # masses x1.2 (x0.8) on the nominal model: the plant's are 1/1.2 (1/0.8) of them
    assert res.model_scale[0] < 1.0 < res.model_scale[1]


def test_jacobian_interpolation_matches_every_sample():
    r = _faulty("planar-4-wall", 2, "step", "baseline")
    every = residual(r, DiagnosisSettings(jacobian_period=1e-3))
    coarse = residual(r)
    assert np.max(np.abs(every.r - coarse.r)) < 0.01  # N·m


def test_calibration_round_trip_and_use(tmp_path):
    clean = [_run("paper-a", "[]", c, seed=s) for c in ("adp", "baseline") for s in (2, 3)]
    cal = calibrate(clean, false_alarm_rate=0.5, sources=["a", "b", "c", "d"])
    assert cal.false_alarm_rate == 0.5 and len(cal.thresholds) == 2 and cal.hours > 0
    assert all(h >= cal.settings.margin * m for h, m in zip(cal.thresholds, cal.max_abs))
    path = cal.save(tmp_path / "cal.json")
    back = load_calibration(path)
    assert back.thresholds == cal.thresholds and back.robot == cal.robot and back.source == str(path)
    d = diagnose(_faulty("paper-a", 0, "step"), calibration=path)
    assert d.calibrated and d.calibration_source == str(path) and d.thresholds == cal.thresholds
    assert d.faults[0].joint == 0 and d.faults[0].kind == "constant"
    assert not diagnose(_run("paper-a", "[]", "adp"), calibration=back).detected
    json.dumps(d.to_dict(), allow_nan=False)  # strict JSON


def test_more_false_alarms_allowed_lower_the_thresholds():
    clean = [_run("paper-a", "[]", "baseline", seed=s) for s in (2, 3)]
    strict, loose = calibrate(clean, false_alarm_rate=0.01), calibrate(clean, false_alarm_rate=1e4)
    settings = dataclasses.replace(strict.settings, margin=1.0)
    strict, loose = (calibrate(clean, false_alarm_rate=x, settings=settings) for x in (0.01, 1e4))
    assert all(a > b for a, b in zip(strict.thresholds, loose.thresholds))


def test_calibration_of_another_robot_is_refused():
    cal = calibrate([_run("paper-a", "[]", "baseline", seed=2)])
    with pytest.raises(DiagnosisError, match="paper_a.*planar_4|made on robot 'paper_a'") as info:
        diagnose(_faulty("planar-4-wall", 2, "step"), calibration=cal)
    assert isinstance(info.value, FtpfError) and info.value.hint


def test_calibration_needs_fault_free_runs_of_one_robot():
    with pytest.raises(DiagnosisError, match="have faults"):
        calibrate([_faulty("paper-a", 0, "step")])
    with pytest.raises(DiagnosisError, match="one robot"):
        calibrate([_run("paper-a", "[]", "baseline"), _run("planar-4-wall", "[]", "baseline")])
    with pytest.raises(DiagnosisError, match="no runs"):
        calibrate([])


def test_settings_that_differ_from_the_calibration_are_refused():
    cal = calibrate([_run("paper-a", "[]", "baseline", seed=2)])
    with pytest.raises(DiagnosisError, match="observer_gain"):
        diagnose(_faulty("paper-a", 0, "step"), calibration=cal, settings=DiagnosisSettings(observer_gain=20.0))


def test_a_damaged_calibration_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "cal.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(DiagnosisError, match="not a diagnosis calibration"):
        load_calibration(bad)
    with pytest.raises(DiagnosisError, match="no such calibration"):
        load_calibration(tmp_path / "missing.json")


def test_a_run_too_short_to_arm_is_a_clear_error():
    short = _run("paper-a", "[]", "baseline", duration=2.0)
    with pytest.raises(DiagnosisError, match="armed at 3 s") as info:
        diagnose(short)
    assert "longer run" in info.value.hint


def test_an_npz_without_the_arrays_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, t=np.arange(3.0))
    with pytest.raises(FtpfError, match="not an ftpf result file"):
        diagnose(path)
    r = _faulty("paper-a", 0, "step")
    stripped = dataclasses.replace(r, scenario={})
    with pytest.raises(DiagnosisError, match="no scenario"):
        diagnose(stripped)


def test_bad_settings_are_refused():
    with pytest.raises(DiagnosisError, match="observer_gain"):
        DiagnosisSettings(observer_gain=-1.0)
    with pytest.raises(DiagnosisError, match="margin"):
        DiagnosisSettings(margin=0.5)


def test_a_saved_run_is_diagnosed_like_the_result(tmp_path):
    r = _faulty("paper-a", 0, "sinusoid")
    path = r.save(tmp_path / "run.npz")
    a, b = diagnose(r).to_dict(), diagnose(path).to_dict()
    assert a == b


def test_report_has_a_diagnosis_section(tmp_path):
    from ftpf.analysis.report import write_report

    runs = {"baseline": _faulty("paper-a", 0, "step", "baseline"),
            "adp-corrected": _run("paper-a", "[]", "adp", duration=2.0)}
    md, js = write_report(tmp_path, runs, scenario_name="paper-a", config="a", onset=ONSET, command="test")
    text = md.read_text()
    assert "## Diagnosis" in text and "| joint1 (0) |" in text and "constant" in text
    assert "Not diagnosed" in text and "armed at" in text  # the 2 s run says why
    data = json.loads(js.read_text())
    assert data["diagnosis"]["baseline"]["faults"][0]["kind"] == "constant"
    assert "error" in data["diagnosis"]["adp-corrected"]

"""Actuator-fault specs and profiles (ftpf.plant.faults): closed forms, composition, errors, I/O."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ftpf.errors import DimensionError, FaultError
from ftpf.plant.faults import (
    FAULT_KINDS,
    BiasFault,
    FaultSet,
    IntermittentFault,
    LockFault,
    LossOfEffectivenessFault,
    RampFault,
    SinusoidFault,
    StepFault,
    fault_set,
    make_fault,
    paper_fault_a,
    paper_fault_b,
)

#: Profiles are a few flops of float64; the paper's cos t = sin(t + π/2) rewrite costs ~1 ulp.
TOL = 1e-12
#: Time grid (s) that covers before onset, the window and after end; step 0.01 s.
TIMES = np.linspace(0.0, 12.0, 1201)
ONSET, END = 2.0, 9.0


def _window(t):
    return (t >= ONSET) & (t < END)


# (spec, closed form of F_a(t) inside the window, u-independent)
CLOSED_FORMS = {
    "bias": (BiasFault(0, value=1.5, onset=ONSET, end=END), lambda t: np.full_like(t, 1.5)),
    "step": (StepFault(0, value=-5.0, onset=ONSET, end=END), lambda t: np.full_like(t, -5.0)),
    "ramp": (RampFault(0, rate=-0.5, onset=ONSET, end=END), lambda t: -0.5 * (t - ONSET)),
    "ramp_limited": (RampFault(0, rate=-0.5, limit=1.0, onset=ONSET, end=END),
                     lambda t: np.maximum(-0.5 * (t - ONSET), -1.0)),
    "sinusoid": (SinusoidFault(0, amplitude=2.0, omega=1.3, phase=0.4, offset=0.1,
                               onset=ONSET, end=END),
                 lambda t: 2.0 * np.sin(1.3 * t + 0.4) + 0.1),
    "intermittent": (IntermittentFault(0, value=3.0, on_time=0.75, off_time=1.25,
                                       onset=ONSET, end=END),
                     lambda t: np.where(np.mod(t - ONSET, 2.0) < 0.75, 3.0, 0.0)),
    "lock": (LockFault(0, onset=ONSET, end=END), lambda t: np.zeros_like(t)),
}


@pytest.mark.parametrize("name", sorted(CLOSED_FORMS))
def test_each_kind_matches_its_closed_form(name):
    spec, closed = CLOSED_FORMS[name]
    got = FaultSet((spec,), nv=1).profile(TIMES)[:, 0]
    expected = np.where(_window(TIMES), closed(TIMES), 0.0)
    np.testing.assert_allclose(got, expected, rtol=0, atol=TOL)
    assert np.all(got[TIMES < ONSET] == 0.0) and np.all(got[TIMES >= END] == 0.0)


def test_bias_defaults_to_active_from_start():
    fs = FaultSet((BiasFault(0, value=2.0),), 1)
    assert fs.onset == 0.0
    assert fs.torque(0.0, np.zeros(1))[0] == 2.0 and fs.torque(1e6, np.zeros(1))[0] == 2.0


def test_paper_fault_a():
    fs = fault_set(paper_fault_a(), nv=2)
    expected = np.where(TIMES * 5 >= 30.0, 3 * np.sin(0.2 * TIMES * 5) + np.cos(TIMES * 5), 0.0)
    got = fs.profile(TIMES * 5)
    np.testing.assert_allclose(got[:, 1], expected, rtol=0, atol=TOL)
    assert np.all(got[:, 0] == 0.0) and fs.onset == 30.0 and fs.faulty_joints == (1,)


def test_paper_fault_b():
    fs = fault_set(paper_fault_b(), nv=2)
    got = fs.profile(TIMES * 5)
    np.testing.assert_allclose(got[:, 0], np.where(TIMES * 5 >= 30.0, 5.0, 0.0), rtol=0, atol=TOL)
    assert np.all(got[:, 1] == 0.0) and fs.onset == 30.0 and fs.faulty_joints == (0,)
    assert fs.torque(29.999, np.zeros(2))[0] == 0.0 and fs.torque(30.0, np.zeros(2))[0] == 5.0


def test_composition_on_one_joint_adds():
    a, b = CLOSED_FORMS["ramp"][0], CLOSED_FORMS["sinusoid"][0]
    both = FaultSet((a, b), 1).profile(TIMES)
    sep = FaultSet((a,), 1).profile(TIMES) + FaultSet((b,), 1).profile(TIMES)
    np.testing.assert_allclose(both, sep, rtol=0, atol=TOL)


def test_loss_of_effectiveness_scales_with_u():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(TIMES.size, 3))
    fs = FaultSet((LossOfEffectivenessFault(1, kappa=0.3, onset=ONSET, end=END),), 3)
    got = fs.profile(TIMES, u)
    np.testing.assert_allclose(got[:, 1], np.where(_window(TIMES), 0.3 * u[:, 1], 0.0), atol=TOL)
    assert np.all(got[:, [0, 2]] == 0.0)
    assert np.all(fs.profile(TIMES) == 0.0)  # u = None means zeros
    np.testing.assert_allclose(fs.torque(5.0, np.array([1.0, -2.0, 3.0])), [0.0, -0.6, 0.0])


def test_lock_gives_no_torque_and_a_mask_in_its_window():
    fs = FaultSet((LockFault(1, onset=ONSET, end=END), StepFault(0, value=1.0, onset=5.0)), 2)
    for t in (0.0, ONSET, 5.0, END - 1e-9, END, 11.0):
        in_window = ONSET <= t < END
        assert fs.locked(t).tolist() == [False, in_window]
        assert fs.active(t).tolist() == [t >= 5.0, in_window]
        assert fs.torque(t, np.ones(2))[1] == 0.0


@pytest.mark.parametrize("nv", [1, 2, 7])
def test_sizes_follow_nv(nv):
    specs = [StepFault(nv - 1, value=1.0, onset=1.0), LockFault(0, onset=3.0)]
    fs = fault_set(specs, nv)
    assert fs.torque(2.0, np.zeros(nv)).shape == (nv,)
    assert fs.locked(4.0).shape == fs.active(4.0).shape == (nv,)
    assert fs.locked(4.0).dtype == bool
    assert fs.profile(TIMES).shape == (TIMES.size, nv)
    assert fs.torque(2.0, np.zeros(nv))[nv - 1] == 1.0
    assert fault_set([], nv).onset is None and fault_set([], nv).faulty_joints == ()


def test_torque_equals_profile_row():
    fs = fault_set([CLOSED_FORMS[k][0] for k in CLOSED_FORMS]
                   + [LossOfEffectivenessFault(0, kappa=0.5, onset=ONSET)], 1)
    u = np.sin(TIMES)[:, None]
    prof = fs.profile(TIMES, u)
    loop = np.array([fs.torque(t, u[k]) for k, t in enumerate(TIMES)])
    np.testing.assert_array_equal(prof, loop)


# (what to build, substrings the message must contain)
BAD = [
    (lambda: make_fault("nope", joint=0), ["nope", "bias", "loss_of_effectiveness"]),
    (lambda: StepFault(0, value=1.0, onset=-1.0), ["step", "onset", "-1.0"]),
    (lambda: StepFault(0, value=1.0, onset=2.0, end=2.0), ["end", "2.0"]),
    (lambda: StepFault(0, value=1.0, onset=2.0, end=1.0), ["end", "1.0"]),
    (lambda: FaultSet((StepFault(3, value=1.0),), 2), ["fault 0", "step", "3", "nv = 2"]),
    (lambda: LossOfEffectivenessFault(0, kappa=1.5), ["kappa", "1.5"]),
    (lambda: LossOfEffectivenessFault(0, kappa=-0.1), ["kappa", "-0.1"]),
    (lambda: SinusoidFault(0, amplitude=float("nan"), omega=1.0), ["amplitude", "nan"]),
    (lambda: BiasFault(0, value=1.0, end=float("inf")), ["end", "inf"]),
    (lambda: BiasFault(-1, value=1.0), ["joint", "-1"]),
    (lambda: BiasFault(0.5, value=1.0), ["joint", "0.5"]),
    (lambda: RampFault(0, rate=1.0, limit=-1.0), ["limit", "-1.0"]),
    (lambda: IntermittentFault(0, value=1.0, on_time=0.0, off_time=1.0), ["on_time", "0.0"]),
    (lambda: make_fault("ramp", joint=0), ["missing", "rate"]),
    (lambda: FaultSet.from_dict([{"kind": "step", "joint": 0, "value": 1, "size": 2}], 1),
     ["faults[0]", "size", "allowed", "value"]),
    (lambda: FaultSet.from_dict([{"joint": 0}], 1), ["faults[0]", "kind"]),
    (lambda: FaultSet.from_dict([{"kind": "step", "joint": 0, "value": 1, "onset": -2}], 1),
     ["faults[0]", "onset", "-2"]),
    (lambda: fault_set([], 0), ["nv", "0"]),
    (lambda: fault_set([], 2).torque(float("nan"), np.zeros(2)), ["t", "nan"]),
]


@pytest.mark.parametrize("build, words", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_errors_are_fault_errors_naming_the_field(build, words):
    with pytest.raises(FaultError) as info:
        build()
    assert isinstance(info.value, ValueError) and info.value.hint
    for w in words:
        assert w in str(info.value), (w, str(info.value))


@pytest.mark.parametrize("call", [
    lambda fs: fs.torque(0.0, np.zeros(3)),
    lambda fs: fs.torque(0.0, np.zeros((2, 1))),
    lambda fs: fs.profile(TIMES, np.zeros((TIMES.size, 3))),
])
def test_wrong_u_shape_is_a_dimension_error(call):
    with pytest.raises(DimensionError, match=r"u: expected \(.*2,?\), got") as info:
        call(fault_set(paper_fault_b(), 2))
    assert isinstance(info.value, ValueError)


def test_round_trip_through_dicts_and_json():
    specs = [CLOSED_FORMS[k][0] for k in sorted(CLOSED_FORMS)]
    specs += paper_fault_a() + [LossOfEffectivenessFault(0, kappa=0.25), RampFault(0, rate=2.0)]
    fs = FaultSet(tuple(specs), 4)
    d = fs.to_dict()
    assert all("kind" in e and None not in e.values() for e in d)  # TOML has no null
    assert {e["kind"] for e in d} == set(FAULT_KINDS)
    back = FaultSet.from_dict(json.loads(json.dumps(d)), 4)
    assert back == fs
    assert fault_set(d[:2] + list(specs[2:]), 4) == fs  # dicts and specs may be mixed
    assert make_fault(**d[0]) == specs[0]


def test_specs_are_frozen_and_kinds_are_named():
    spec = StepFault(0, value=1.0)
    with pytest.raises(AttributeError):
        spec.value = 2.0  # type: ignore[misc]
    assert {cls.kind for cls in FAULT_KINDS.values()} == {
        "bias", "step", "ramp", "sinusoid", "intermittent", "loss_of_effectiveness", "lock"}
    assert isinstance(StepFault(np.int64(1), value=2).joint, int)
    assert StepFault(0, value=2).value == 2.0 and math.isfinite(StepFault(0, value=2).value)

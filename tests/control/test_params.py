"""The component params (observer, critic, identifier, regressor, filter, friction) are checked
when made, as the scenario sections are (ftpf.settings.fields.Checked): a value of the wrong
type, a NaN, a value out of range or a vector of the wrong length raises a ScenarioError (a
ValueError) naming ``Class.field``, with the message the same setting gets as a scenario key."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ftpf
from ftpf.control.config import CriticParams, IdentifierParams, ObserverParams, RegressorParams
from ftpf.errors import ScenarioError
from ftpf.plant.friction import friction_table
from ftpf.run.filtering import FilterParams


@pytest.fixture(scope="module")
def model():
    return ftpf.load_assembly("planar_3").model  # nv = 3


NAN = math.nan
#: (id, make(model), the message's fragment)
CASES = [
    ("observer-gain-not-a-string", lambda m: ObserverParams(gain=-1), "ObserverParams.gain = -1 must be a string"),
    ("observer-gain-unknown", lambda m: ObserverParams(gain="huge"),
     "ObserverParams.gain = 'huge' is not one of ['paper', 'inertia']"),
    ("observer-model-unknown", lambda m: ObserverParams(model="soft"), "ObserverParams.model = 'soft' is not one of"),
    ("observer-alpha1-negative", lambda m: ObserverParams(alpha1=-1.0),
     "ObserverParams.alpha1 = -1.0 is out of range: it must be > 0"),
    ("observer-gamma-nan", lambda m: ObserverParams(gamma_F=NAN), "ObserverParams.gamma_F = nan must be a finite number"),
    ("observer-alpha-F-text", lambda m: ObserverParams(alpha_F="fast"), "ObserverParams.alpha_F = 'fast' must be a number"),
    ("critic-no-joints", lambda m: CriticParams(n=0), "CriticParams.n = 0 is out of range: it must be >= 1"),
    ("critic-joints-float", lambda m: CriticParams(n=2.5), "CriticParams.n = 2.5 must be an integer"),
    ("critic-W0-wrong-length", lambda m: CriticParams(n=2, W0=(1.0, 2.0)),
     "CriticParams.W0 = [1.0, 2.0] has 2 value(s), expected 3"),
    ("critic-W0-nan", lambda m: CriticParams(n=2, W0=(1.0, NAN, 3.0)), "CriticParams.W0[1] = nan must be a finite number"),
    ("critic-R-zero", lambda m: CriticParams(n=2, R=0.0), "CriticParams.R = 0.0 is out of range: it must be > 0"),
    ("critic-projection-not-bool", lambda m: CriticParams(n=2, projection="yes"),
     "CriticParams.projection = 'yes' must be true or false"),
    ("identifier-no-centres", lambda m: IdentifierParams(nv=2, centres=()),
     "IdentifierParams.centres = [] must be a non-empty list"),
    ("identifier-centre-nan", lambda m: IdentifierParams(nv=2, centres=(0.0, NAN)),
     "IdentifierParams.centres[1] = nan must be a finite number"),
    ("identifier-width-zero", lambda m: IdentifierParams(nv=2, width=0.0),
     "IdentifierParams.width = 0.0 is out of range: it must be > 0"),
    ("identifier-g-mode-unknown", lambda m: IdentifierParams(nv=2, g_mode="learn"),
     "IdentifierParams.g_mode = 'learn' is not one of"),
    ("identifier-nv-negative", lambda m: IdentifierParams(nv=-1), "IdentifierParams.nv = -1 is out of range"),
    ("regressor-threshold-negative", lambda m: RegressorParams(threshold=-0.1),
     "RegressorParams.threshold = -0.1 is out of range: it must be >= 0"),
    ("regressor-p0-inf", lambda m: RegressorParams(p0=math.inf), "RegressorParams.p0 = inf must be a finite number"),
    ("regressor-warmup-before-start", lambda m: RegressorParams(t_start=2.0, t_warmup=1.0),
     "t_warmup = 1.0 s is before t_start = 2.0 s"),
    ("regressor-enabled-not-bool", lambda m: RegressorParams(enabled=1), "RegressorParams.enabled = 1 must be true or false"),
    ("filter-a-q-wrong-length", lambda m: FilterParams(m, np.ones(2), np.ones(3), np.ones(1)),
     "FilterParams.a_q = [1.0, 1.0] has 2 value(s), expected 3"),
    ("filter-a-v-nan", lambda m: FilterParams(m, np.ones(3), np.array([1.0, NAN, 1.0]), np.ones(1)),
     "FilterParams.a_v[1] = nan must be a finite number"),
    ("filter-a-f-zero", lambda m: FilterParams(m, np.ones(3), np.ones(3), np.zeros(1)),
     "FilterParams.a_f = (0.0,) is out of range: it must be > 0, <= 1"),
    ("filter-a-q-above-one", lambda m: FilterParams(m, np.full(3, 1.5), np.ones(3), np.ones(1)),
     "FilterParams.a_q = (1.5, 1.5, 1.5) is out of range"),
    ("friction-wrong-length", lambda m: friction_table([0.1, 0.2], 0.0, 0.01, m.nv),
     "SimulatorParams.viscous_friction = [0.1, 0.2] has 2 value(s), expected 1 or 3"),
    ("friction-negative", lambda m: friction_table(0.0, [0.1, -0.2, 0.0], 0.01, m.nv),
     "SimulatorParams.coulomb_friction = (0.1, -0.2, 0.0) is out of range: it must be >= 0"),
    ("friction-nan", lambda m: friction_table(NAN, 0.0, 0.01, m.nv),
     "SimulatorParams.viscous_friction = nan must be a finite number"),
    ("friction-velocity-zero", lambda m: friction_table(0.1, 0.1, 0.0, m.nv),
     "SimulatorParams.friction_velocity = 0.0 is out of range: it must be > 0"),
]


@pytest.mark.parametrize("make,fragment", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_component_setting_raises_a_scenario_error_naming_it(make, fragment, model):
    with pytest.raises(ScenarioError) as info:
        make(model)
    assert isinstance(info.value, ValueError)
    assert fragment in str(info.value)
    assert info.value.where and info.value.hint  # what, where and a hint, as a bad scenario key


@pytest.mark.parametrize("key,params", [
    ("controller.adp.alpha1", lambda: ObserverParams(alpha1=-1.0)),
    ("controller.adp.width", lambda: IdentifierParams(nv=2, width=-1.0)),
    ("controller.adp.R", lambda: CriticParams(n=2, R=-1.0)),
])
def test_the_message_is_the_scenario_keys(key, params):
    """The same value gets the same message as a component param and as a scenario key, but
    for the name."""
    with pytest.raises(ScenarioError) as as_key:
        ftpf.load_scenario("paper-a", {key: -1.0})
    with pytest.raises(ScenarioError) as as_param:
        params()
    assert str(as_key.value).split(" = ", 1)[1] == str(as_param.value).split(" = ", 1)[1]


def test_good_settings_are_normalised_and_kept(model):
    o = ObserverParams(alpha1=18, gain="paper")
    assert o.alpha1 == 18.0 and isinstance(o.alpha1, float)
    i = IdentifierParams(nv=np.int64(3), centres=[-1, 0, 1])
    assert i.nv == 3 and i.centres == (-1.0, 0.0, 1.0)
    assert CriticParams(n=2).W0 == (20.0, 25.0, 30.0)
    f = FilterParams(model, [0.5, 1.0, 1.0], np.ones(3), [0.2])
    assert f.a_q.tolist() == [0.5, 1.0, 1.0] and not f.a_q.flags.writeable
    table = friction_table(0.1, [0.0, 0.2, 0.3], 0.01, model.nv)
    np.testing.assert_array_equal(table, [[0.1] * 3, [0.0, 0.2, 0.3], [0.01] * 3])
    assert friction_table(0.0, 0.0, 0.01, model.nv).shape == (0, model.nv)

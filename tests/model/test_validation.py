"""Every impossible or ill-formed model is rejected with its own ModelError."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.cli import main
from ftpf.errors import ModelError

INERTIAL = ('<inertial><origin xyz="0.5 0 0"/><mass value="{m}"/>'
            '<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/></inertial>')


def urdf(link2_inertial=None, *, axis="0 0 1", limit='lower="-3" upper="3"', origin="1 0 0",
         extra="", parent="link1", child="link2"):
    """A valid 2-link URDF with hooks for breaking one thing at a time."""
    good = INERTIAL.format(m=1, ixx=0.01, iyy=0.08, izz=0.08, ixy=0)
    l2 = good if link2_inertial is None else link2_inertial
    return f"""<?xml version="1.0"?>
<robot name="two">
  <link name="world_link"/>
  <link name="link1">{good}</link>
  <link name="link2">{l2}</link>
  <joint name="j1" type="revolute"><parent link="world_link"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{origin}"/><axis xyz="{axis}"/><limit {limit} effort="10" velocity="1"/></joint>
  {extra}
</robot>"""


def test_valid_reference_urdf_loads():
    robot = ftpf.Robot.from_urdf_string(urdf())
    assert robot.nv == 2


BAD = {
    "empty": ("", "empty"),
    "unparsable": ("<robot name='x'><link name='a'>", "not parsable XML"),
    "not a robot": ("<model/>", "expected <robot>"),
    "missing inertial": (urdf(""), "moving link 'link2' has no <inertial>"),
    "negative mass": (urdf(INERTIAL.format(m=-1, ixx=0.01, iyy=0.08, izz=0.08, ixy=0)), "negative mass"),
    "nan mass": (urdf(INERTIAL.format(m="nan", ixx=0.01, iyy=0.08, izz=0.08, ixy=0)), "not finite"),
    "text mass": (urdf(INERTIAL.format(m="heavy", ixx=0.01, iyy=0.08, izz=0.08, ixy=0)), "not a number"),
    "nan inertia": (urdf(INERTIAL.format(m=1, ixx="NaN", iyy=0.08, izz=0.08, ixy=0)), "not finite"),
    "zero mass with inertia": (urdf(INERTIAL.format(m=0, ixx=0.01, iyy=0.08, izz=0.08, ixy=0)),
                               "zero mass carrying a non-zero rotational inertia"),
    "indefinite inertia": (urdf(INERTIAL.format(m=1, ixx=0.01, iyy=0.08, izz=0.08, ixy=0.5)),
                           "not positive semi-definite"),
    "triangle inequality": (urdf(INERTIAL.format(m=1, ixx=0.01, iyy=0.01, izz=0.08, ixy=0)),
                            "triangle inequality"),
    "no mass downstream": (urdf(INERTIAL.format(m=0, ixx=0, iyy=0, izz=0, ixy=0)), "carries no mass"),
    "nan origin": (urdf(origin="1 nan 0"), "not finite"),
    "nan axis": (urdf(axis="0 0 nan"), "not finite"),
    "zero axis": (urdf(axis="0 0 0"), "zero joint axis"),
    "undefined parent": (urdf(parent="nowhere"), "parent link 'nowhere' is not defined"),
    "undefined child": (urdf(child="nowhere"), "child link 'nowhere' is not defined"),
    "two parents": (urdf(extra='<joint name="j3" type="fixed"><parent link="world_link"/>'
                               '<child link="link2"/></joint>'), "has two parents"),
    "cycle": (urdf(extra='<link name="a"/><link name="b"/>'
                         '<joint name="ja" type="fixed"><parent link="a"/><child link="b"/></joint>'
                         '<joint name="jb" type="fixed"><parent link="b"/><child link="a"/></joint>'),
              "form a cycle"),
    "lower above upper": (urdf(limit='lower="2" upper="-2"'), "lower limit 2.0 is above upper limit -2.0"),
    "negative effort": (urdf().replace('effort="10" velocity="1"/></joint>\n  \n', 'effort="-5" velocity="1"/></joint>\n  \n'),
                        "negative effort limit effort='-5'"),
    "negative velocity": (urdf().replace('effort="10" velocity="1"/></joint>\n  \n', 'effort="10" velocity="-1"/></joint>\n  \n'),
                          "negative velocity limit velocity='-1'"),
    "revolute without limit": (urdf().replace('<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>\n  \n',
                                              '</joint>\n  \n'), "revolute joint without <limit>"),
    "point mass on the axis": (urdf(INERTIAL.format(m=1, ixx=0, iyy=0, izz=0, ixy=0).replace('xyz="0.5 0 0"', 'xyz="0 0 0"')),
                               "mass matrix is singular"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_raises_its_own_model_error(case):
    text, message = BAD[case]
    with pytest.raises(ModelError, match=message.replace("(", r"\(").replace(")", r"\)")) as info:
        ftpf.Robot.from_urdf_string(text)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("case", sorted(BAD))
def test_ftpf_check_fails_on_each_bad_urdf(case, tmp_path, capsys):
    text, message = BAD[case]
    path = tmp_path / f"{case.replace(' ', '_')}.urdf"
    path.write_text(text)
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message.split("(")[0] in err and str(path) in err
    assert "Traceback" not in err


def test_error_names_file_element_and_line(tmp_path):
    path = tmp_path / "neg.urdf"
    path.write_text(BAD["negative mass"][0])
    with pytest.raises(ModelError) as info:
        ftpf.Robot.from_urdf(path)
    msg = str(info.value)
    assert str(path) in msg and "<link name='link2'>" in msg and "line 5" in msg and "Hint:" in msg


def test_every_bad_case_breaks_the_reference_urdf():
    """The cases above differ from the valid URDF (a replace that matched nothing would test it)."""
    assert all(text != urdf() for text, _ in BAD.values())


@pytest.mark.parametrize("inertial", [
    INERTIAL.format(m=1, ixx=0, iyy=0, izz=0, ixy=0),        # a point mass off the axis
    INERTIAL.format(m=1, ixx=0, iyy=0.08, izz=0.08, ixy=0),  # a thin rod along x
    INERTIAL.format(m=1, ixx=0.04, iyy=0.04, izz=0.08, ixy=0),  # a flat disc: the equality case
])
def test_physical_inertias_are_accepted(inertial):
    robot = ftpf.Robot.from_urdf_string(urdf(inertial))
    assert robot.nv == 2


def test_a_bad_inertia_fixed_to_the_base_is_a_note(caplog):
    """A link that never moves never enters the dynamics (tiago's antenna, off by 1e-8)."""
    from ftpf.model.urdf_checks import validate_urdf

    bad = INERTIAL.format(m=1, ixx=0.01, iyy=0.08, izz=0.08, ixy=0.5)
    extra = (f'<link name="sensor">{bad}</link>'
             '<joint name="js" type="fixed"><parent link="world_link"/><child link="sensor"/></joint>')
    info = validate_urdf(urdf(extra=extra))
    assert len(info.notes) == 1 and "sensor" in info.notes[0] and "never enters the dynamics" in info.notes[0]
    assert "sensor" in caplog.text
    moving = extra.replace('<parent link="world_link"/>', '<parent link="link2"/>')
    with pytest.raises(ModelError, match="not positive semi-definite"):
        validate_urdf(urdf(extra=moving))


def test_massless_virtual_link_with_zero_inertia_is_valid():
    virtual = '<link name="virtual"><inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    extra = virtual + '<joint name="jv" type="fixed"><parent link="link2"/><child link="virtual"/></joint>'
    robot = ftpf.Robot.from_urdf_string(urdf(extra=extra))
    assert robot.model.existFrame("virtual")


def test_missing_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="file not found"):
        ftpf.Robot.from_urdf(tmp_path / "nope.urdf")


@pytest.mark.parametrize("mass", ["1e300", "1e-300", "1e8"])
def test_an_implausible_mass_is_refused(mass):
    with pytest.raises(ModelError, match=r"mass .* kg is outside \[1e-09, 1e\+07\] kg"):
        ftpf.Robot.from_urdf_string(urdf(INERTIAL.format(m=mass, ixx=0.01, iyy=0.08, izz=0.08, ixy=0)))


def test_round_off_on_a_zero_inertia_is_a_point_mass():
    """icub's head: all zero but ixz = 2.4e-35."""
    inertial = INERTIAL.format(m=1, ixx=0, iyy=0, izz=0, ixy=0).replace('ixz="0"', 'ixz="2.4e-35"')
    assert ftpf.Robot.from_urdf_string(urdf(inertial)).nv == 2


def test_zero_effort_is_read_as_no_limit_and_said(caplog):
    from ftpf.model.urdf_checks import validate_urdf

    info = validate_urdf(urdf().replace('effort="10" velocity="1"/></joint>\n  \n', 'effort="0" velocity="1"/></joint>\n  \n'))
    assert len(info.notes) == 1 and "joints ['j2'] declare effort='0'" in info.notes[0]
    assert "no effort limit" in caplog.text


def test_a_floating_base_has_no_link_fixed_to_it():
    from ftpf.model.urdf_checks import validate_urdf

    bad = INERTIAL.format(m=1, ixx=0.01, iyy=0.08, izz=0.08, ixy=0.5)
    extra = (f'<link name="sensor">{bad}</link>'
             '<joint name="js" type="fixed"><parent link="world_link"/><child link="sensor"/></joint>')
    assert validate_urdf(urdf(extra=extra)).notes
    with pytest.raises(ModelError, match="not positive semi-definite"):
        validate_urdf(urdf(extra=extra), floating_base=True)


def test_a_bad_link_welded_into_a_physical_body_is_a_note():
    """What the dynamics sees is the body Pinocchio merges across fixed joints (anymal's dummy
    base link beside its base_inertia link): judged whole, it is accepted with a note; the
    same bad link alone on its joint is an error."""
    from ftpf.model.urdf_checks import validate_urdf

    bad = INERTIAL.format(m=1e-3, ixx=1e-6, iyy=1e-6, izz=1e-6, ixy=1e-6).replace('ixz="0" iyz="0"', 'ixz="1e-6" iyz="1e-6"')
    heavy = INERTIAL.format(m=2, ixx=0.02, iyy=0.1, izz=0.1, ixy=0)
    extra = (f'<link name="welded">{heavy}</link>'
             '<joint name="jw" type="fixed"><parent link="link2"/><child link="welded"/></joint>')
    info = validate_urdf(urdf(bad, extra=extra))
    assert len(info.notes) == 1 and "welded to (moved by joint 'j2'" in info.notes[0]
    assert ftpf.Robot.from_urdf_string(urdf(bad, extra=extra)).nv == 2
    with pytest.raises(ModelError, match="breaks the triangle inequality"):
        validate_urdf(urdf(bad))


def test_an_axis_of_another_length_is_normalised_with_a_note(caplog):
    """URDF reads the axis as a direction: 0 0 2 is the z axis, the same robot as 0 0 1, but a
    file that says 2 may mean a gear ratio, so the reading is said."""
    from ftpf.model.urdf_checks import validate_urdf

    info = validate_urdf(urdf(axis="0 0 2"))
    assert len(info.notes) == 1 and "xyz='0 0 2' has length 2" in info.notes[0] and "j2" in info.notes[0]
    assert "has length 2" in caplog.text
    assert not validate_urdf(urdf(axis="0 0 1")).notes
    assert not validate_urdf(urdf(axis="0.7071 0.7071 0")).notes  # a rounded unit vector says nothing
    q, v = np.array([0.3, -0.4]), np.array([0.5, 0.2])
    M2 = ftpf.Robot.from_urdf_string(urdf(axis="0 0 2")).model
    M1 = ftpf.Robot.from_urdf_string(urdf(axis="0 0 1")).model
    np.testing.assert_allclose(pin.rnea(M2, M2.createData(), q, v, v), pin.rnea(M1, M1.createData(), q, v, v))

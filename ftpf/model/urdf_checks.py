"""Physical validation of URDF robot descriptions.

Pinocchio and yourdfpy load many impossible models in silence (a missing ``<inertial>`` on a
moving link becomes zero inertia and forward dynamics returns NaN; negative masses,
indefinite inertias, zero axes, links with two parents and unparsable numbers all load).
Every robot entering ftpf -- a kit module, an assembly, a user URDF -- goes through
:func:`validate_urdf` first, which reads the XML itself (with line numbers) and raises a
:class:`~ftpf.errors.ModelError` naming the file, the element and the value, with a hint.

Inertias are checked as physics has them: positive semi-definite with the triangle inequality
on the principal moments, so a point mass (zero inertia) and a thin rod (one zero moment) are
accepted. A problem on a link fixed to the base, which never enters the dynamics, is a note
(:attr:`UrdfInfo.notes`, also logged) rather than an error. The numerical check of the
assembled mass matrix, which still rejects a body that makes M singular, lives in :mod:`ftpf.model.robot`
(:meth:`Robot.check_mass_matrix`); the dynamics property checks in :mod:`ftpf.model.properties`.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass

import numpy as np
from lxml import etree

from ..errors import ModelError

__all__ = ["validate_urdf", "UrdfInfo", "MOVING_JOINT_TYPES", "inertia_problem"]

log = logging.getLogger(__name__)

#: URDF joint types that add degrees of freedom.
MOVING_JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "planar", "floating"})
_JOINT_TYPES = MOVING_JOINT_TYPES | {"fixed"}
_AXIS_JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "planar"})

#: Relative tolerance on the triangle inequality of principal moments: inertias written with
#: 6 to 10 significant digits (thin rods, I_yy + I_xx = I_zz exactly) must pass.
TRIANGLE_RTOL = 1e-6
#: Absolute tolerance on the same checks, kg·m²: round-off on a zero inertia (1e-35 products
#: of inertia in some published URDFs) is a point mass (1 g at 1 mm is 1e-9 kg·m²).
INERTIA_ATOL = 1e-12
#: Masses a link may have, kg (or exactly 0 for a virtual link): beyond them the mass matrix
#: of a robot with ordinary links loses all precision in double arithmetic.
MASS_RANGE = (1e-9, 1e7)
#: An axis shorter than this is a zero axis (URDF normalises the axis; 0 0 0 cannot be).
AXIS_MIN_NORM = 1e-9
#: An axis whose length differs from 1 by more than this is normalised with a note.
AXIS_UNIT_TOL = 1e-3


@dataclass(frozen=True)
class UrdfInfo:
    """What validation learnt about a URDF: its name, root link and moving joints in file order."""

    name: str
    root_link: str
    moving_joints: tuple[str, ...]
    links: tuple[str, ...]
    notes: tuple[str, ...] = ()   # legal but surprising content (also logged as warnings)


def _where(source: str, elem) -> str:
    line = getattr(elem, "sourceline", None)
    tag = elem.tag
    name = elem.get("name")
    ident = f"<{tag} name='{name}'>" if name is not None else f"<{tag}>"
    return f"{source}, {ident}" + (f" (line {line})" if line else "")


def _floats(source: str, elem, attr: str, count: int, *, default: str | None = None) -> np.ndarray:
    """Parse a whitespace-separated attribute into ``count`` finite floats."""
    raw = elem.get(attr, default)
    if raw is None:
        raise ModelError(f"missing attribute '{attr}'", where=_where(source, elem),
                         hint=f"give {count} number(s)")
    parts = raw.split()
    if len(parts) != count:
        raise ModelError(f"attribute {attr}='{raw}' has {len(parts)} value(s), expected {count}",
                         where=_where(source, elem), hint=f"write {count} numbers separated by spaces")
    try:
        vals = np.array([float(p) for p in parts])
    except ValueError:
        raise ModelError(f"attribute {attr}='{raw}' is not a number", where=_where(source, elem),
                         hint="write plain decimal numbers") from None
    if not np.all(np.isfinite(vals)):
        raise ModelError(f"attribute {attr}='{raw}' is not finite", where=_where(source, elem),
                         hint="NaN and Inf are not valid in a robot description")
    return vals


def _parse(source) -> tuple[etree._Element, str]:
    """Parse a path or an XML string into the <robot> element and a label for messages."""
    text: bytes
    if isinstance(source, os.PathLike) or (isinstance(source, str) and source.strip()
                                             and "<" not in source):
        label = os.fspath(source)
        if os.path.isdir(label):
            raise ModelError("is a folder, not a URDF file", where=label, hint="give the path of a .urdf file")
        if not os.path.isfile(label):
            raise ModelError("file not found", where=label, hint="check the path")
        with open(label, "rb") as fh:
            text = fh.read()
    else:
        label = "<urdf string>"
        text = source.encode() if isinstance(source, str) else bytes(source)
    if not text.strip():
        raise ModelError("the file is empty", where=label, hint="give a URDF with a <robot> element")
    try:
        root = etree.fromstring(text, parser=etree.XMLParser(remove_comments=True,
                                                             resolve_entities=False))
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"not parsable XML ({exc})", where=label,
                         hint="check that every tag is closed and attributes are quoted") from None
    if root.tag != "robot":
        raise ModelError(f"root element is <{root.tag}>, expected <robot>", where=label,
                         hint="a URDF file has a single <robot> element at its top")
    return root, label


def _check_origin(label: str, parent_elem) -> None:
    origin = parent_elem.find("origin")
    if origin is not None:
        _floats(label, origin, "xyz", 3, default="0 0 0")
        _floats(label, origin, "rpy", 3, default="0 0 0")


#: Number attributes of a joint's optional elements (URDF): each must be a finite number when
#: given; those in _MAGNITUDES must also be >= 0.
_JOINT_NUMBERS = {"dynamics": ("damping", "friction"), "calibration": ("rising", "falling"),
                  "mimic": ("multiplier", "offset"),
                  "safety_controller": ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")}
_MAGNITUDES = {("dynamics", "damping"), ("dynamics", "friction")}


def _check_joint_numbers(label: str, joint) -> None:
    """The numbers of <dynamics>, <calibration>, <mimic> and <safety_controller> (urdfdom refuses
    the whole robot, with lines of its own on stderr, for one that does not parse)."""
    for tag, attrs in _JOINT_NUMBERS.items():
        elem = joint.find(tag)
        if elem is None:
            continue
        for attr in attrs:
            if elem.get(attr) is None:
                continue
            value = float(_floats(label, elem, attr, 1)[0])
            if (tag, attr) in _MAGNITUDES and value < 0.0:
                raise ModelError(f"negative {attr} {attr}='{elem.get(attr)}'",
                                 where=_where(label, joint) + f" <{tag}>",
                                 hint=f"joint {attr} is a coefficient >= 0")


#: The size attributes of each URDF geometry: (attribute, count); each value finite and >= 0.
_GEOMETRY_SIZES = {"box": (("size", 3),), "cylinder": (("radius", 1), ("length", 1)), "sphere": (("radius", 1),)}


def _check_geometry(label: str, link) -> None:
    """A link's <visual> and <collision> elements as urdfdom reads them: an origin of numbers,
    one shape with its sizes (finite, >= 0), a mesh with a file name (urdfdom drops an element
    that does not parse, saying so on stderr, and the robot loses that shape)."""
    for elem in [*link.findall("visual"), *link.findall("collision")]:
        where = _where(label, link) + f" <{elem.tag}>"
        _check_origin(label, elem)
        geometry = elem.find("geometry")
        if geometry is None or len(geometry) == 0:
            raise ModelError("no shape: <geometry> is missing or empty", where=where,
                             hint="give one of <box size>, <cylinder radius length>, <sphere radius>, "
                                  "<mesh filename>, or remove the element")
        shape = geometry[0]
        for attr, count in _GEOMETRY_SIZES.get(shape.tag, ()):
            values = _floats(label, shape, attr, count)
            if np.any(values < 0.0):
                raise ModelError(f"negative size {attr}='{shape.get(attr)}'", where=_where(label, shape),
                                 hint="shape sizes are lengths >= 0, in m")
        if shape.tag == "mesh":
            if not shape.get("filename"):
                raise ModelError("<mesh> without a filename", where=_where(label, shape),
                                 hint="give filename='package://...' or a path to the mesh file")
            if shape.get("scale") is not None:
                _floats(label, shape, "scale", 3)


def _check_inertial(label: str, link) -> tuple[float | None, ModelError | None]:
    """Check one link's <inertial>: (its mass or None when there is none, the physical problem
    of its inertia or None). The problem is returned, not raised: on a link fixed to the base
    it never enters the dynamics and is only a note (:func:`validate_urdf` decides)."""
    inertial = link.find("inertial")
    if inertial is None:
        return None, None
    where = _where(label, link) + " <inertial>"
    _check_origin(label, inertial)
    mass_elem = inertial.find("mass")
    if mass_elem is None:
        raise ModelError("<inertial> has no <mass>", where=where, hint="add <mass value='...'/>")
    mass = float(_floats(label, mass_elem, "value", 1)[0])
    if mass < 0.0:
        raise ModelError(f"negative mass {mass} kg", where=where + " <mass>",
                         hint="masses are >= 0; use 0 with zero inertia for a virtual link")
    if mass != 0.0 and not MASS_RANGE[0] <= mass <= MASS_RANGE[1]:
        raise ModelError(f"mass {mass:g} kg is outside [{MASS_RANGE[0]:g}, {MASS_RANGE[1]:g}] kg", where=where + " <mass>",
                         hint="masses are in kg; a massless virtual link has mass 0 and zero inertia "
                              "(outside this range the mass matrix loses its precision)")
    inertia_elem = inertial.find("inertia")
    if inertia_elem is None:
        raise ModelError("<inertial> has no <inertia>", where=where,
                         hint="add <inertia ixx iyy izz ixy ixz iyz/>")
    vals = {k: float(_floats(label, inertia_elem, k, 1, default="0")[0])
            for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    inertia = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                        [vals["ixy"], vals["iyy"], vals["iyz"]],
                        [vals["ixz"], vals["iyz"], vals["izz"]]])
    if mass == 0.0:
        if np.any(inertia != 0.0):
            return mass, ModelError("zero mass carrying a non-zero rotational inertia "
                                    f"{_fmt_inertia(vals)}", where=where + " <inertia>",
                                    hint="a massless virtual link must have zero inertia; give it a mass")
        return mass, None
    what = inertia_problem(inertia)
    if what is None:
        return mass, None
    hint = ("principal moments are >= 0 (zero for a point mass or along a thin rod)"
            if "semi-definite" in what else "no mass distribution has these principal moments")
    return mass, ModelError(f"inertia {_fmt_inertia(vals)} {what}", where=where + " <inertia>", hint=hint)


def inertia_problem(inertia: np.ndarray) -> str | None:
    """What is unphysical about a 3x3 rotational inertia, or None. Physics: the inertia of a
    mass distribution is positive semi-definite and its principal moments obey the triangle
    inequality; a point mass (all zero) and a thin rod (one zero moment) are such
    distributions."""
    eig = np.linalg.eigvalsh(inertia)
    tol = max(TRIANGLE_RTOL * float(np.abs(eig).sum()), INERTIA_ATOL)
    if eig[0] < -tol:
        return f"is not positive semi-definite (principal moments {np.array2string(eig, precision=4)})"
    if eig[0] + eig[1] < eig[2] - tol:
        return f"breaks the triangle inequality: {eig[0]:.4g} + {eig[1]:.4g} < {eig[2]:.4g}"
    return None


def _fmt_inertia(vals: dict) -> str:
    return "(" + ", ".join(f"{k}={v:g}" for k, v in vals.items()) + ")"


def validate_urdf(source, *, require_mass: bool = True, floating_base: bool = False) -> UrdfInfo:
    """Check a URDF for physically impossible or ill-formed content.

    Parameters
    ----------
    source : str or os.PathLike
        A path to a URDF file, or the URDF XML text itself.
    require_mass : bool
        Also require every moving joint to carry mass (so that the mass matrix is regular).
        Kit modules are validated without it: a joint module alone carries nothing yet.
    floating_base : bool
        The model gets a free-flyer root joint (a legged robot): then no link is fixed to the
        base, and a bad inertia on the root link is an error rather than a note.

    Returns
    -------
    UrdfInfo

    Raises
    ------
    ModelError
        On the first problem found, naming the file, element, line and value.
    """
    root, label = _parse(source)
    name = root.get("name", "")
    if not name.strip():
        raise ModelError("<robot> without a name", where=_where(label, root),
                         hint='URDF asks for <robot name="...">; Pinocchio refuses a robot without one')

    links: dict[str, etree._Element] = {}
    masses: dict[str, float | None] = {}
    problems: dict[str, ModelError | None] = {}
    for link in root.findall("link"):
        lname = link.get("name")
        if not lname:
            raise ModelError("<link> without a name", where=_where(label, link), hint="name every link")
        if lname in links:
            raise ModelError(f"link '{lname}' defined twice", where=_where(label, link),
                             hint="link names must be unique")
        links[lname] = link
        masses[lname], problems[lname] = _check_inertial(label, link)
        _check_geometry(label, link)
    if not links:
        raise ModelError("no <link> element", where=label, hint="a robot needs at least one link")

    parent_of: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint name)
    children: dict[str, list[tuple[str, str]]] = {n: [] for n in links}
    joint_types: dict[str, str] = {}
    moving: list[str] = []
    zero_effort: list[str] = []
    long_axes: list[str] = []
    for joint in root.findall("joint"):
        jname = joint.get("name")
        where = _where(label, joint)
        if not jname:
            raise ModelError("<joint> without a name", where=where, hint="name every joint")
        if jname in joint_types:
            raise ModelError(f"joint '{jname}' defined twice", where=where,
                             hint="joint names must be unique")
        jtype = joint.get("type")
        if jtype not in _JOINT_TYPES:
            raise ModelError(f"unknown joint type '{jtype}'", where=where,
                             hint=f"use one of {sorted(_JOINT_TYPES)}")
        joint_types[jname] = jtype
        ends = {}
        for role in ("parent", "child"):
            elem = joint.find(role)
            lname = elem.get("link") if elem is not None else None
            if not lname:
                raise ModelError(f"missing <{role} link='...'>", where=where,
                                 hint=f"every joint names its {role} link")
            if lname not in links:
                raise ModelError(f"{role} link '{lname}' is not defined", where=where,
                                 hint=f"define <link name='{lname}'> or fix the name; "
                                      f"links are {sorted(links)[:12]}")
            ends[role] = lname
        parent, child = ends["parent"], ends["child"]
        if child in parent_of:
            raise ModelError(f"link '{child}' has two parents: joints '{parent_of[child][1]}' "
                             f"and '{jname}'", where=where,
                             hint="a URDF is a tree: each link is the child of one joint at most")
        parent_of[child] = (parent, jname)
        children[parent].append((child, jname))
        _check_origin(label, joint)
        _check_joint_numbers(label, joint)
        if jtype in _AXIS_JOINT_TYPES:
            axis_elem = joint.find("axis")
            if axis_elem is not None:
                axis = _floats(label, axis_elem, "xyz", 3, default="1 0 0")
                if np.linalg.norm(axis) < AXIS_MIN_NORM:
                    raise ModelError(f"zero joint axis xyz='{axis_elem.get('xyz')}'",
                                     where=where + " <axis>",
                                     hint="give the direction of the joint axis, e.g. '0 0 1'")
                if abs(np.linalg.norm(axis) - 1.0) > AXIS_UNIT_TOL:
                    long_axes.append(f"{where} <axis>: xyz='{axis_elem.get('xyz')}' has length "
                                     f"{np.linalg.norm(axis):.6g}; read as the unit vector along it (a joint "
                                     "angle is not scaled by the axis' length)")
        limit = joint.find("limit")
        if limit is None and jtype in ("revolute", "prismatic"):
            raise ModelError(f"{jtype} joint without <limit>", where=where,
                             hint="URDF asks a revolute or prismatic joint for <limit effort='N·m' "
                                  "velocity='rad/s' lower='..' upper='..'/>; a joint with no range "
                                  "is type='continuous'")
        if limit is not None:
            for attr, unit in (("effort", "N·m or N"), ("velocity", "rad/s or m/s")):
                if limit.get(attr) is None:
                    raise ModelError(f"<limit> without its {attr} attribute", where=where + " <limit>",
                                     hint=f"URDF asks every <limit> for effort and velocity ({attr} in {unit}; "
                                          "effort='0' is read as no effort limit)")
                value = float(_floats(label, limit, attr, 1, default="0")[0])
                if value < 0.0:
                    raise ModelError(f"negative {attr} limit {attr}='{limit.get(attr)}'",
                                     where=where + " <limit>",
                                     hint=f"a {attr} limit is a magnitude >= 0, in {unit}")
            if jtype in MOVING_JOINT_TYPES and limit.get("effort") is not None \
                    and float(_floats(label, limit, "effort", 1)[0]) == 0.0:
                zero_effort.append(jname)
            lower = float(_floats(label, limit, "lower", 1, default="0")[0])
            upper = float(_floats(label, limit, "upper", 1, default="0")[0])
            if lower > upper:
                raise ModelError(f"lower limit {lower} is above upper limit {upper}",
                                 where=where + " <limit>", hint="swap them")
        if jtype in MOVING_JOINT_TYPES:
            moving.append(jname)

    roots = [n for n in links if n not in parent_of]
    if not roots:
        raise ModelError("the joints form a cycle: every link has a parent", where=label,
                         hint="a URDF is a tree with one root link")
    reached = set()
    stack = [roots[0]]
    while stack:
        n = stack.pop()
        reached.add(n)
        stack.extend(c for c, _ in children[n])
    unreached = [n for n in links if n not in reached]
    if unreached:
        in_cycle = [n for n in unreached if n in parent_of]
        if len(roots) == 1 and in_cycle:
            raise ModelError(f"links {in_cycle[:6]} form a cycle", where=label,
                             hint="a URDF is a tree: remove a joint of the loop")
        raise ModelError(f"the links form {len(roots)} separate trees (roots {roots[:6]})",
                         where=label, hint="join every link to the root through a joint")

    notes = list(long_axes)
    for note in long_axes:
        log.warning(note)
    if zero_effort:
        notes.append(f"{label}: joints {zero_effort} declare effort='0': ftpf reads that as no effort "
                     "limit (the effort checks and the ftc mode's fault compensation ignore it)")
        log.warning(notes[-1])
    bodies = None
    for lname, problem in problems.items():
        if problem is None:
            continue
        if not floating_base and _fixed_to_base(lname, parent_of, joint_types):
            notes.append(f"{problem.where}: {problem.what}; accepted, since link '{lname}' is fixed "
                         "to the base and never enters the dynamics")
        else:
            if bodies is None:
                bodies = _BodyInertias(root, floating_base)
            joint = bodies.joint_of(lname)
            if joint is None or bodies.problem(joint) is not None:
                raise problem
            notes.append(f"{problem.where}: {problem.what}; accepted, since the body it is welded to "
                         f"(moved by joint '{joint}', its links joined by fixed joints) is physical")
        log.warning(notes[-1])
    if require_mass:
        if not moving and not floating_base:
            raise ModelError("no moving joint: every joint is fixed, so the robot has no degree of freedom",
                             where=label, hint="ftpf controls the joints of a robot: give it at least one "
                                               "revolute, prismatic or continuous joint")
        _check_mass_downstream(label, links, masses, children, parent_of, joint_types, moving)
    return UrdfInfo(name=name, root_link=roots[0], moving_joints=tuple(moving),
                    links=tuple(links), notes=tuple(notes))


class _BodyInertias:
    """The rigid bodies the dynamics sees: Pinocchio merges the links joined by fixed joints
    into one body per moving joint, and only that body's inertia enters M."""

    def __init__(self, root, floating_base: bool):
        import pinocchio as pin

        xml = etree.tostring(root, encoding="unicode")
        try:
            self.model = (pin.buildModelFromXML(xml, pin.JointModelFreeFlyer()) if floating_base
                          else pin.buildModelFromXML(xml))
        except (ValueError, RuntimeError):
            self.model = None

    def joint_of(self, link: str) -> str | None:
        import pinocchio as pin

        m = self.model
        if m is None or not m.existFrame(link, pin.BODY):
            return None
        joint = m.frames[m.getFrameId(link, pin.BODY)].parentJoint
        return m.names[joint] if joint > 0 else None

    def problem(self, joint: str) -> str | None:
        inertia = self.model.inertias[self.model.getJointId(joint)]
        rotational = np.asarray(inertia.inertia)
        if inertia.mass == 0.0 and np.any(np.abs(rotational) > INERTIA_ATOL):
            return "has no mass but a rotational inertia"
        return inertia_problem(rotational)


def _fixed_to_base(link: str, parent_of: dict, joint_types: dict) -> bool:
    """True when every joint between ``link`` and the root is fixed."""
    while link in parent_of:
        link, joint = parent_of[link]
        if joint_types[joint] != "fixed":
            return False
    return True


def _check_mass_downstream(label, links, masses, children, parent_of, joint_types, moving):
    """Every moving joint must move an inertial body, or the mass matrix is singular."""
    child_of_joint = {}
    for child, (_, jname) in parent_of.items():
        child_of_joint[jname] = child
    subtree_mass: dict[str, float] = {}

    def mass_below(lname: str) -> float:
        if lname not in subtree_mass:
            subtree_mass[lname] = (masses[lname] or 0.0) + math.fsum(
                mass_below(c) for c, _ in children[lname])
        return subtree_mass[lname]

    for jname in moving:
        child = child_of_joint[jname]
        if masses[child] is None:
            raise ModelError(f"moving link '{child}' has no <inertial>",
                             where=_where(label, links[child]),
                             hint=f"joint '{jname}' moves it: give it a mass and inertia, or an "
                                  "explicit zero-mass <inertial> if it is a virtual link")
        if mass_below(child) <= 0.0:
            raise ModelError(f"moving joint '{jname}' carries no mass: every link downstream of it "
                             "is massless, so the mass matrix is singular",
                             where=label + f", <joint name='{jname}'>",
                             hint="attach a link with mass after the joint (e.g. a link module)")

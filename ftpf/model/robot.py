"""Robot: a validated Pinocchio model with its geometry, from any URDF or example-robot-data.

A :class:`Robot` is constant (like ``pin.Model``): algorithms create their own ``pin.Data``
with :meth:`Robot.create_data`. Every robot is validated on the way in
(:func:`ftpf.model.urdf_checks.validate_urdf`, then a numerical check that the mass matrix is
positive definite), so the rest of ftpf can rely on a regular mass matrix.
"""

from __future__ import annotations

import difflib
import logging
import os
import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._io import atomic_write_text
from ..errors import ModelError
from .dynamics import symmetric_from_upper
from .urdf_checks import validate_urdf

__all__ = ["Robot", "MASS_MATRIX_RCOND", "FINGERPRINT_TOL"]

log = logging.getLogger(__name__)

#: Smallest accepted ratio lambda_min / lambda_max of M(q). Physical arms seen here sit at 1e-5
#: (thin-rod roll axes); coaxial redundant joints give ~1e-17.
MASS_MATRIX_RCOND = 1e-10

#: Tool frames of common example-robot-data arms (their URDFs have no single obvious one).
_EXAMPLE_TOOL_FRAMES = {
    "panda": "panda_hand_tcp",
    "panda_collision": "panda_hand_tcp",
    "ur3": "tool0", "ur3_limited": "tool0", "ur3_gripper": "tool0",
    "ur5": "tool0", "ur5_limited": "tool0", "ur5_gripper": "tool0",
    "ur10": "tool0", "ur10_limited": "tool0",
    "kinova": "j2s6s200_end_effector",
}
_TOOL_NAME_HINTS = ("tcp", "tool0", "tool", "end_effector", "ee_link")
#: Fixed-base arms that example-robot-data (5.0) loads on a free-flyer root joint (its SO100 and
#: SO101 loaders set ``free_flyer = True``; their URDFs, like every other arm's, have a fixed
#: base, and the SO-ARM100/101 are clamped to a table): ftpf builds them from the same URDF with
#: a fixed base, so that nq = nv = 6 are the arm's joints.
_EXAMPLE_FIXED_BASE = frozenset({"so100", "so101"})


def _mesh_owner(urdf: str, filename: str) -> str:
    """Which elements of ``urdf`` name the mesh file ``filename``: "link 'l1' visual", ..."""
    import xml.etree.ElementTree as ET  # deferred: read only to name a missing mesh

    try:
        root = ET.fromstring(urdf)
    except ET.ParseError:
        return "named in the URDF"
    owners = [f"link '{link.get('name')}' {part.tag}" for link in root.iter("link") for part in link
              if part.tag in ("visual", "collision")
              and any(m.get("filename") == filename for m in part.iter("mesh"))]
    return ", ".join(owners) or "named in the URDF"
#: Tolerance of :meth:`Robot.differences`, relative to each value and absolute: a model built again
#: from the same description is equal to the last bit; this leaves room for the round-off of a
#: URDF written and read back, far below any edit that would change a run.
FINGERPRINT_TOL = 1e-12
#: Position limit Pinocchio gives a joint without one (:data:`ftpf.model.dynamics.UNBOUNDED` reads it as none).
_NO_LIMIT = float(np.finfo(float).max)


class Robot:
    """A robot model: Pinocchio kinematics/dynamics plus visual and collision geometry.

    Build one with :meth:`from_urdf`, :meth:`from_urdf_string`, :meth:`from_example` or
    :func:`ftpf.assemble` / :func:`ftpf.load_assembly`.

    Attributes
    ----------
    name : str
    model : pin.Model
        Kinematic tree and inertias (treat as read-only).
    visual_model, collision_model : pin.GeometryModel
    tool_frame : str
        Name of the frame the task-space quantities refer to by default.
    source : str or None
        Where the description came from (file path, example name or assembly file; None for a
        URDF string).
    modules : tuple of ModuleUse
        The kit modules it was assembled from, with their twists (empty for a plain URDF).
    module_dirs : tuple of str
        The folders of modules its kit took on top of the shipped one (absolute paths).
    """

    def __init__(self, model: pin.Model, visual_model: pin.GeometryModel,
                 collision_model: pin.GeometryModel, *, urdf: str, name: str,
                 tool_frame: str | None = None, source: str | None = None,
                 modules: tuple = (), module_dirs: tuple[str, ...] = ()):
        self.model = model
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.name = name
        self.source = source
        self.modules = tuple(modules)
        self.module_dirs = tuple(module_dirs)
        #: joints fixed at their neutral position by :meth:`reduced` (None: fixed elsewhere)
        self.locked: tuple[str, ...] | None = ()
        self._urdf = urdf
        self.tool_frame = self._resolve_tool_frame(tool_frame)
        self._unbound_empty_ranges()
        self.check_mass_matrix()

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_urdf_string(cls, urdf: str, *, name: str | None = None, tool_frame: str | None = None,
                         package_dirs=None, source: str | None = None,
                         modules: tuple = (), module_dirs: tuple[str, ...] = (), validate: bool = True) -> "Robot":
        """Validate a URDF text and build the Pinocchio models from it (``validate=False``
        only for text already validated, e.g. by :meth:`from_urdf` with the file's name)."""
        if not isinstance(urdf, str):
            raise ModelError(f"expected the URDF as text, got {type(urdf).__name__} {urdf!r:.60}",
                             where="Robot.from_urdf_string", hint="pass the file's text; for a file use Robot.from_urdf(path)")
        info = validate_urdf(urdf) if validate else None
        try:
            model = pin.buildModelFromXML(urdf)
        except (ValueError, RuntimeError) as exc:  # what validation does not foresee
            raise ModelError(f"Pinocchio cannot build the model ({exc})", where=source or "<urdf>",
                             hint="check the URDF against the specification (joint limits, "
                                  "inertials, link names)") from None
        dirs = [os.fspath(d) for d in (package_dirs or [])]
        try:
            visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL,
                                                 package_dirs=dirs)
            collision = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION,
                                                    package_dirs=dirs)
        except (ValueError, RuntimeError) as exc:
            missing = re.fullmatch(r"Mesh (.+) could not be found\.?", str(exc).strip())
            if missing:
                raise ModelError(f"mesh file '{missing[1]}' ({_mesh_owner(urdf, missing[1])}) is not found in "
                                 f"{list(dict.fromkeys(dirs))}", where=source or "<urdf>",
                                 hint="put the mesh file there, correct the <mesh filename> (a path relative to "
                                      "the URDF's folder, or package://PACKAGE/... under one of those folders), "
                                      "or pass package_dirs= where the package:// roots live") from None
            raise ModelError(f"geometry could not be loaded ({exc})", where=source or "<urdf>",
                             hint="pass package_dirs= where the meshes' package:// roots live") from None
        return cls(model, visual, collision, urdf=urdf, name=name or (info.name if info else model.name) or "robot",
                   tool_frame=tool_frame, source=source, modules=modules, module_dirs=module_dirs)

    @classmethod
    def from_urdf(cls, path, *, tool_frame: str | None = None, package_dirs=None) -> "Robot":
        """Load any URDF file. Mesh ``package://`` URIs are looked up in ``package_dirs``
        (default: the file's folder and its parents)."""
        if not isinstance(path, (str, os.PathLike)):
            raise ModelError(f"expected the path of a URDF file, got {type(path).__name__} {path!r:.60}",
                             where="Robot.from_urdf",
                             hint="Robot.from_urdf('arm.urdf'); for URDF text use Robot.from_urdf_string")
        path = Path(path)
        info = validate_urdf(path)  # errors name the file
        urdf = path.read_text()
        if package_dirs is None:
            package_dirs = [path.parent, *list(path.resolve().parents)[:3]]
        return cls.from_urdf_string(urdf, name=info.name or path.stem, tool_frame=tool_frame,
                                    package_dirs=package_dirs, source=str(path), validate=False)

    @classmethod
    def from_example(cls, name: str, *, tool_frame: str | None = None) -> "Robot":
        """Load a robot from example-robot-data by name (``"panda"``, ``"ur5"``, ``"kinova"``...)."""
        try:
            import example_robot_data as erd
        except ImportError as exc:  # pragma: no cover - a dependency of ftpf
            raise ModelError("example-robot-data is not installed", where=name,
                             hint="pip install example-robot-data example-robot-data-loaders") from exc
        try:
            wrapper = erd.load(name)
        except ValueError as exc:
            raise ModelError(f"unknown example robot '{name}'", where="example-robot-data",
                             hint="known robots are " + str(exc).split("Possible values are")[-1].strip()[:600]) from None
        floating = wrapper.model.njoints > 1 and wrapper.model.joints[1].shortname() == "JointModelFreeFlyer"
        if floating and name in _EXAMPLE_FIXED_BASE:
            path = Path(wrapper.urdf).resolve()
            validate_urdf(path)
            # package://example-robot-data/... resolves from the folder that holds example-robot-data
            return cls.from_urdf_string(path.read_text(), name=name, source=f"example-robot-data:{name}",
                                        tool_frame=tool_frame or _EXAMPLE_TOOL_FRAMES.get(name),
                                        package_dirs=list(path.parents)[:6], validate=False)
        validate_urdf(wrapper.urdf, floating_base=floating)
        urdf = Path(wrapper.urdf).read_text()
        return cls(wrapper.model, wrapper.visual_model, wrapper.collision_model, urdf=urdf,
                   name=name, tool_frame=tool_frame or _EXAMPLE_TOOL_FRAMES.get(name),
                   source=f"example-robot-data:{name}")

    # ------------------------------------------------------------------ properties
    @property
    def nq(self) -> int:
        """Size of the configuration vector q."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of the velocity vector v (number of degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in Pinocchio order (universe excluded)."""
        return list(self.model.names)[1:]

    @property
    def tool_frame_id(self) -> int:
        return self.frame_id(self.tool_frame)

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio workspace for this robot's model."""
        return self.model.createData()

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A configuration drawn from ``rng``: uniform within finite limits, else in [-pi, pi],
        mapped onto the manifold with ``pin.integrate`` from the neutral configuration."""
        lo = np.where(np.isfinite(self.model.lowerPositionLimit), self.model.lowerPositionLimit, -np.pi)
        hi = np.where(np.isfinite(self.model.upperPositionLimit), self.model.upperPositionLimit, np.pi)
        if self.nq == self.nv:
            return rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        dv = rng.uniform(-np.pi, np.pi, self.nv)
        return pin.integrate(self.model, pin.neutral(self.model), dv)

    def frame_id(self, name: str) -> int:
        """Index of the frame ``name``; a :class:`ModelError` listing close names if unknown."""
        if not isinstance(name, str) or not self.model.existFrame(name):
            names = [f.name for f in self.model.frames]
            close = difflib.get_close_matches(str(name), names, n=5)
            raise ModelError(f"unknown frame '{name}'", where=f"robot '{self.name}'",
                             hint=(f"did you mean {close}? " if close else "")
                             + f"frames are {names[:10]}{' ...' if len(names) > 10 else ''}")
        return self.model.getFrameId(name)

    def with_gravity(self, gravity) -> "Robot":
        """A copy whose model has the gravity vector ``gravity`` (m/s^2, 3 values)."""
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ModelError(f"gravity {gravity!r} must be a finite 3-vector", where=f"robot '{self.name}'",
                             hint="m/s^2, e.g. (0, 0, -9.81)")
        model = pin.Model(self.model)
        model.gravity = pin.Motion(g, np.zeros(3))
        robot = Robot(model, self.visual_model, self.collision_model, urdf=self._urdf, name=self.name,
                      tool_frame=self.tool_frame, source=self.source, modules=self.modules,
                      module_dirs=self.module_dirs)
        robot.locked = self.locked
        return robot

    def reduced(self, lock: list[str], q_ref=None) -> "Robot":
        """A copy with the joints named in ``lock`` fixed at ``q_ref`` (default: neutral), e.g.
        the Panda's two finger joints to get its 7-joint arm. ``to_urdf`` still gives the
        full description."""
        unknown = [n for n in lock if not self.model.existJointName(n)]
        if unknown:
            raise ModelError(f"unknown joint(s) {unknown} to lock", where=f"robot '{self.name}'",
                             hint=f"joints are {self.joint_names}")
        moving = [n for n in self.joint_names if n not in lock and self.model.joints[self.model.getJointId(n)].nv]
        if not moving:
            raise ModelError(f"locking {list(lock)} leaves no moving joint", where=f"robot '{self.name}'",
                             hint=f"lock some of {self.joint_names}, not all")
        q_ref = self.neutral() if q_ref is None else np.asarray(q_ref, dtype=float)
        ids = [self.model.getJointId(n) for n in lock]
        model, (visual, collision) = pin.buildReducedModel(self.model, [self.visual_model, self.collision_model],
                                                           ids, q_ref)
        robot = Robot(model, visual, collision, urdf=self._urdf, name=f"{self.name}-reduced",
                      tool_frame=self.tool_frame, source=self.source, modules=self.modules,
                      module_dirs=self.module_dirs)
        at_neutral = self.locked is not None and (q_ref is None or np.array_equal(q_ref, self.neutral()))
        robot.locked = (*self.locked, *lock) if at_neutral else None
        return robot

    def to_urdf(self, path=None) -> str:
        """The URDF text of this robot; also written (atomically) to ``path`` if given."""
        if path is not None:
            atomic_write_text(path, self._urdf)
        return self._urdf

    def fingerprint(self) -> dict:
        """What a run reads of the model, by name: each joint's type and placement in its parent,
        its body's mass, centre of mass (m) and rotational inertia (kg·m², about the centre of
        mass), its position, velocity and effort limits, armature, friction and damping; each
        frame's parent joint and placement; the gravity (m/s²). Arrays are copies."""
        m = self.model
        out: dict = {}
        for j in range(1, m.njoints):
            joint, name = m.joints[j], f"joint '{m.names[j]}'"
            q, v = slice(joint.idx_q, joint.idx_q + joint.nq), slice(joint.idx_v, joint.idx_v + joint.nv)
            inertia = m.inertias[j]
            out.update({
                f"{name} type": joint.shortname(), f"{name} parent": m.names[m.parents[j]],
                f"{name} placement": m.jointPlacements[j].homogeneous.copy(),
                f"{name} body mass": np.array(inertia.mass), f"{name} body centre of mass": inertia.lever.copy(),
                f"{name} body inertia": inertia.inertia.copy(),
                f"{name} lower position limit": m.lowerPositionLimit[q].copy(),
                f"{name} upper position limit": m.upperPositionLimit[q].copy(),
                f"{name} velocity limit": m.velocityLimit[v].copy(), f"{name} effort limit": m.effortLimit[v].copy(),
                f"{name} armature": m.armature[v].copy(), f"{name} friction": m.friction[v].copy(),
                f"{name} damping": m.damping[v].copy()})
        for frame in m.frames:
            out[f"frame '{frame.name}' parent"] = m.names[frame.parentJoint]
            out[f"frame '{frame.name}' placement"] = frame.placement.homogeneous.copy()
        out["gravity"] = m.gravity.linear.copy()
        return out

    def differences(self, other: "Robot", *, gravity: bool = True) -> list[str]:
        """What differs between this robot's :meth:`fingerprint` and ``other``'s (beyond
        :data:`FINGERPRINT_TOL`), one line each, ``"<what>: <this> vs <other>"``; the gravity
        left out unless ``gravity``. Empty: the same robot for a run."""
        mine, theirs = self.fingerprint(), other.fingerprint()
        if not gravity:
            mine.pop("gravity"), theirs.pop("gravity")
        out = [f"{key}: only {'this' if key in mine else 'the other'} robot has it"
               for key in sorted(set(mine) ^ set(theirs))]
        for key in (k for k in mine if k in theirs):
            a, b = mine[key], theirs[key]
            if isinstance(a, str) or isinstance(b, str):
                same = a == b
            else:
                same = a.shape == b.shape and np.allclose(a, b, rtol=FINGERPRINT_TOL, atol=FINGERPRINT_TOL)
            if not same:
                show = [x if isinstance(x, str) else f"{x.item():.6g}" if x.size == 1 else
                        np.array2string(x, precision=6) for x in (a, b)]
                out.append(f"{key}: {show[0]} vs {show[1]}")
        return out

    # ------------------------------------------------------------------ checks
    def check_mass_matrix(self, *, samples: int = 3, seed: int = 0) -> None:
        """Raise :class:`ModelError` unless M(q) is positive definite at the neutral
        configuration and ``samples`` random ones (a redundant joint, e.g. two coaxial joints
        in a row, or a joint moving only point masses on its axis, makes M singular)."""
        data = self.create_data()
        rng = np.random.default_rng(seed)
        configs = [self.neutral()] + [self.random_configuration(rng) for _ in range(samples)]
        for q in configs:
            M = symmetric_from_upper(pin.crba(self.model, data, q))
            eig = np.linalg.eigvalsh(M)
            if not np.all(np.isfinite(eig)) or eig[0] <= MASS_MATRIX_RCOND * max(eig[-1], 0.0):
                null_dir = np.linalg.eigh(M)[1][:, 0]
                worst = ", ".join(self.dof_label(i) for i in sorted(int(i) for i in np.argsort(-np.abs(null_dir))[:2]))
                raise ModelError(
                    f"mass matrix is singular at q = {np.array2string(q, precision=3)} "
                    f"(eigenvalues {np.array2string(eig, precision=3)})",
                    where=(f"{self.source}, " if self.source else "") + f"robot '{self.name}'",
                    hint=f"{worst} move no inertia in some direction: coaxial joints with only "
                         "massless modules between them (put a link module between them), or a "
                         "joint that only turns mass lying on its axis")

    def joint_of_dof(self, i: int) -> str:
        """Name of the joint that owns velocity index ``i``."""
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            if jm.idx_v <= i < jm.idx_v + jm.nv:
                return self.model.names[j]
        raise IndexError(f"velocity index {i} out of range 0..{self.nv - 1}")

    def dof_label(self, i: int) -> str:
        """Velocity index ``i`` as readouts and messages show it: the 0-based index and the
        model's joint name, ``"joint 0 (joint1)"`` (a kit's joints are named from 1)."""
        return f"joint {i} ({self.joint_of_dof(i)})"

    @property
    def dof_names(self) -> list[str]:
        """The joint owning each velocity index, ``nv`` names (a joint of several velocities
        repeats)."""
        return [self.joint_of_dof(i) for i in range(self.nv)]

    def dof_index(self, joint, *, key: str = "joint", error=ModelError) -> int:
        """The 0-based velocity index of ``joint``: an index (returned checked) or the name of a
        joint of the model with one velocity (``"joint3"``, ``"panda_joint4"``); else ``error``
        (an :class:`~ftpf.errors.FtpfError` class; a ModelError by default) naming the setting
        ``key`` and listing the joints."""
        where = f"robot '{self.name}'"
        if isinstance(joint, str):
            if not self.model.existJointName(joint):
                near = difflib.get_close_matches(joint, self.joint_names, n=3)
                raise error(f"{key} = {joint!r} is not a joint of the robot", where=where,
                            hint=(f"did you mean {near}? " if near else "") + f"its joints are {self.joint_names}")
            jm = self.model.joints[self.model.getJointId(joint)]
            if jm.nv != 1:
                raise error(f"{key} = {joint!r} has {jm.nv} velocities: name one by its index", where=where,
                            hint=f"its velocity indices are {jm.idx_v} .. {jm.idx_v + jm.nv - 1}")
            return int(jm.idx_v)
        if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 0 <= joint < self.nv:
            raise error(f"{key} = {joint!r} is not a joint of a {self.nv}-joint robot (an index 0 .. {self.nv - 1} "
                        "or a joint name)", where=where, hint=f"0-based velocity indices, or one of {self.joint_names}")
        return int(joint)

    def frame_placement(self, q, frame: str | None = None) -> pin.SE3:
        """The placement in the world of ``frame`` (default: the tool frame) at configuration q."""
        data = self.create_data()
        fid = self.frame_id(frame or self.tool_frame)
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return pin.SE3(data.oMf[fid])

    def _unbound_empty_ranges(self) -> None:
        """Read a one-coordinate joint whose position limits are equal (URDF ``lower = upper``,
        often both 0 or left out: an exporter's way of leaving the range blank, e.g. in
        example-robot-data's double pendulums) as a joint without position limits, and say so:
        taken literally the joint could not move, ``ftpf check`` would sample it at that one
        value only and every run would be out of its limits from the first tick."""
        model = self.model
        lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        empty = []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            i = joint.idx_q
            if joint.nq == 1 and joint.nv == 1 and lower[i] == upper[i]:
                empty.append((model.names[j], float(lower[i])))
                lower[i], upper[i] = -_NO_LIMIT, _NO_LIMIT
        if not empty:
            return
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper
        values = sorted({v for _, v in empty})
        log.warning(f"{self.source or self.name}: joints {[n for n, _ in empty]} declare no position range "
                    f"(lower = upper = {', '.join(f'{v:g}' for v in values)}): ftpf reads that as no position "
                    "limit (ftpf check samples them over [-pi, pi]; the joint-limit checks of a run ignore them)")

    def _resolve_tool_frame(self, tool_frame: str | None) -> str:
        if tool_frame is not None:
            self.frame_id(tool_frame)
            return tool_frame
        names = [f.name for f in self.model.frames]
        for hint in _TOOL_NAME_HINTS:
            for n in reversed(names):
                if hint in n.lower():
                    return n
        return names[-1]

    def __repr__(self) -> str:
        return (f"Robot(name={self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"tool_frame={self.tool_frame!r}, source={self.source!r})")

"""The robot as a model: the module kit (:mod:`.kit`) and its assembly into a URDF
(:mod:`.assembly`), the URDF checks (:mod:`.urdf_checks`), :class:`~ftpf.model.robot.Robot` on
Pinocchio (:mod:`.robot`), the nominal model and effort limits (:mod:`.dynamics`), the dynamics
property checks (:mod:`.properties`: M SPD, Ṁ − 2C skew, Jacobians against finite differences)
and ftpf's own compiled rigid-body chain (:mod:`.chain`: RNEA, CRBA, kinematics).
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

"""The controllers. The paper's parts, one module each: the adaptive fault observer
(:mod:`.observer`, eqs. (11)-(12)), the RBF identifier of f(x) and g(x) (:mod:`.identifier`,
eqs. (16)-(23)), the critic that solves the HJB equation online (:mod:`.critic`: the HJB
residual (34) and the weight law (35)), the position-force deviation fusion m_a and its
derivative (:mod:`.fusion`, eqs. (3)-(5)), and the control law (40) that combines them
(:mod:`.adp`). Beside them: the model-error identifier of the ``ftc`` mode (:mod:`.regressor`),
the robust hybrid baseline (:mod:`.baseline`), the references q_d, f_d (:mod:`.references`) and
their inverse kinematics on the constraint (:mod:`.ik`).
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

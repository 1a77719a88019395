"""The plant: the true robot against its environment. Constraints Φ(q) = 0 and their
Jacobians J_Φ (:mod:`.constraints`), the contact laws, impacts and the velocity jump
(:mod:`.contact`), friction (:mod:`.friction`), actuator faults F_a (:mod:`.faults`), Baumgarte
stabilisation and RK4 on the manifold (:mod:`.integrators`), the constrained dynamics with
locks, stops and tensile release (:mod:`.simulator`), and MuJoCo as a second engine
(:mod:`.mujoco_engine`).
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

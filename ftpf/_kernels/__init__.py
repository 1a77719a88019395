"""The bottom of the fast path: the numba decorators (:mod:`.jit`), the kernel cache's folders
(:mod:`.cache`), and small dense linear algebra without LAPACK (:mod:`.linalg`: Cholesky, triangular solves, a
warm-started Jacobi eigensolver). Every kernel of the other layers is built with these.
"""

from .._lazy import submodules

__getattr__ = submodules(__name__)

"""A kernel compiled in a forked process (ftpf._kernels.dispatch.compile_aside) lands in the
kernel cache, where this process then finds it without compiling."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("numba")

SCRIPT = textwrap.dedent("""
    import os
    import numpy as np
    from ftpf._kernels import dispatch, jit
    from ftpf._kernels.linalg import dot

    x = np.zeros(3)
    assert not dispatch.is_ready(dot, (x, x)), "an empty cache has it"
    aside = dispatch.compile_aside(dot, (x, x))
    assert aside is not None, "nothing started on two cores"
    pid, status = os.waitpid(aside.pid, 0)
    assert status == 0, status
    aside.stop()  # after the process ended: nothing to do, no error
    assert dispatch.is_ready(dot, (x, x)), "the other process's compile is not in the cache"
    assert dispatch.compile_aside(dot, (x, x)) is None, "started although the kernel is ready"
    count = jit.COMPILE_NOTICE.count
    dot.compile(tuple(dispatch.nbtypes.float64[::1] for _ in range(2)))
    assert jit.COMPILE_NOTICE.count == count, "compiled here instead of loading it"
    os.sched_setaffinity(0, {0})
    y = np.zeros(3, dtype=np.int64)  # a signature not compiled yet
    assert not dispatch.is_ready(dot, (y, y))
    assert dispatch.compile_aside(dot, (y, y)) is None, "started on one core"
    print("ok")
""")


@pytest.mark.skipif(not hasattr(os, "fork") or not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs fork and two cores")
def test_a_kernel_compiled_aside_is_loaded_from_the_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]

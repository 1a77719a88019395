"""Calling compiled kernels from Python: whether a call's code is ready (:func:`is_ready`),
compiling one in a forked process meanwhile (:func:`compile_aside`), and the compiled code's
own entry, past numba's dispatcher (:func:`entry_point`).

Apart from :mod:`.jit` so that the modules that use these (the compiled backend, ``ftpf.rt``)
do not count as kernel sources (:func:`ftpf._kernels.cache.kernel_sources`): editing them
recompiles nothing.
"""

from __future__ import annotations

import numba
from numba.core import types as nbtypes

from .jit import CACHE_DIR

__all__ = ["is_ready", "Aside", "compile_aside", "ASIDE_LIMIT", "entry_point"]


def _signature(args) -> tuple:
    """The types numba compiles a call with ``args`` for (without literal values)."""
    return tuple(nbtypes.unliteral(numba.typeof(a)) for a in args)


def is_ready(dispatcher, args) -> bool:
    """Whether a call of ``dispatcher`` with ``args`` would find its code compiled in this
    process or in the kernel cache (False: the call compiles). True when the cache cannot be
    read, so that a doubt never starts a second compile (:func:`compile_aside`)."""
    try:
        sig = _signature(args)
        if sig in dispatcher.overloads:
            return True
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's internals moved: assume ready, compile as usual
        return True


class Aside:
    """A compile going on in a forked process (:func:`compile_aside`); :meth:`stop` ends it."""

    def __init__(self, pid: int):
        self.pid = pid

    def stop(self) -> None:
        """End the process (its finished kernels are in the cache) and reap it."""
        import os
        import signal

        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass


#: s after which a compile aside ends itself, whatever it was doing
ASIDE_LIMIT = 600


def compile_aside(dispatcher, args) -> Aside | None:
    """Compile ``dispatcher`` for ``args``' types in a forked process, into the kernel cache,
    while this process goes on: a kernel this process reaches later is then loaded from the
    cache instead of compiled here, so that a cold start uses two cores (numba compiles on one).
    The caller stops it (:meth:`Aside.stop`) when its own compile is done. None (nothing
    started) on one core, without ``fork`` or a writable cache, or when the code is ready
    (:func:`is_ready`). The process is silent and ends itself after :data:`ASIDE_LIMIT` s."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if cores < 2 or not hasattr(os, "fork") or CACHE_DIR is None or is_ready(dispatcher, args):
        return None
    sig = _signature(args)
    pid = os.fork()
    if pid:
        return Aside(pid)
    try:  # the child: compile, say nothing, leave without the parent's exit handlers
        import signal

        signal.alarm(ASIDE_LIMIT)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.nice(5)
        dispatcher.compile(sig)
    finally:
        os._exit(0)


def entry_point(dispatcher, args):
    """The compiled code's own entry for ``args``' types, which a call from Python then reaches
    without the dispatcher's matching of the arguments' types (for the loop's records of named
    tuples, about 100 µs of a call that does 20 µs of work); the dispatcher itself when it has
    no code for them. Only for arguments whose types cannot change between the calls: the
    entry does not check them."""
    try:
        return dispatcher.overloads[_signature(args)].entry_point
    except Exception:  # noqa: BLE001 - not compiled for these types, or numba moved: the dispatcher
        return dispatcher

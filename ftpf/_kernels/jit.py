"""The decorator of the compiled kernels and the compile notice (the cache's folder is
:mod:`.cache`'s).

A :func:`kernel` is compiled for what the kernels are: internal functions that other kernels
call, which allocate nothing.

* **No reference counting** (numba's private ``_nrt=False`` option): with it, every array a
  call receives, alone or inside a tuple, costs an atomic increment and decrement, and the
  loop's kernels take the model and work arrays as tuples of some twenty arrays (measured on
  paper A: the constraint call went from 685 ns to 31 ns). A kernel cannot allocate (numba
  refuses to compile one that does); the functions that allocate work arrays keep ``njit``.
  Should a numba release drop the private option, ``kernel`` keeps the reference counting:
  the same results, with its cost.
* **No CPython or C wrapper** (``no_cpython_wrapper``, ``no_cfunc_wrapper``): the wrapper
  unboxes every array of every record a kernel takes, and over the plant's and the ADP law's
  records it is most of a kernel's compile (2.5 s for a kernel that does nothing, against
  0.08 s without). A kernel is called from Python through its *twin*, a second dispatcher of
  the same function with the wrapper, made and compiled on the first call from Python (the
  Python backend's calls of the shared laws, the tests), and cached apart.
* **No machine code of its own** (:class:`_LinkedLibrary`): numba links a callee's module into
  each caller's and optimises the whole again before it makes machine code, so an internal
  kernel's own machine code serves nothing. Its library links its callees in and optimises that
  module as numba does (so that its callers' inliner sees it as small as it is: without that
  step the 7-joint corrected ADP step was 26 % slower, for a compile no shorter beyond this
  machine's noise), and the cache keeps its bitcode; the entry (or a twin) alone makes machine
  code. Measured from an empty cache on paper A (benchmarks/bench_compile.py, the same machine
  20 minutes apart): 129.7 s before, 113.7 s after, and a warm process loads one object instead
  of seventy. Should numba move the internals this relies on,
  a kernel is compiled as numba does by default.
* **No loop vectoriser** (:class:`_ScalarLoops`, every library of ftpf's kernels, entries and
  twins included): the kernels' loops run over n = 2 to 7 joints, where the vectorised copy of
  a loop with its run-time checks and remainder serves nothing and LLVM spends its time making
  it. Measured on this 2-core machine (benchmarks/bench_compile.py, bench_closed_loop.py): the
  cold compile 121.6 s with it, 110.5 s without; the controller step 7.3 -> 4.4 us on paper A,
  15.4 -> 10.9 us on Panda (the corrected ADP law).
* **IR-level inlining only where it was measured to pay** (``kernel(inline=True)``): numba's
  ``inline="always"`` re-types and re-lowers the callee at every call site (the loop had some
  110 of them, ten minutes of compile). LLVM inlines the small callees itself after numba
  links each callee's module into its caller; what it cannot take out is the passing of a
  large record to a call it does not inline (every array's fields, some 600 scalars for the
  plant's), so the plant evaluation, at its one call site in the loop, and the small kernels
  over the large records, at their few, are inlined.
* **Two cores for a cold start** (:func:`ftpf._kernels.dispatch.compile_aside`): numba compiles on one core. When
  the loop is not in the cache, the controller's kernels compile in a forked process while
  this one compiles the plant's, which the loop's typing reaches first; a kernel the other
  process has finished is loaded from the cache. Measured on paper A, alternating on one
  machine: 117 and 125 s without, 96 and 101 s with.
* **Uncoloured messages while compiling** (:class:`_plain_messages`).
* **One specialisation per argument type**: numba types a constant argument as its literal
  value first, so ``contact_event(c, 1, ...)`` and ``contact_event(c, 2, ...)`` would be two
  compiles; a kernel is compiled for its arguments' types alone.
"""

from __future__ import annotations

import sys
import threading
import time
import types

import numba
import numba.core.errors
import numba.core.event
from numba import njit
from numba.core import types as nbtypes
from numba.core.registry import CPUDispatcher

try:
    from numba.core.caching import CompileResultCacheImpl, FunctionCache
    from numba.core.codegen import JITCodeLibrary, ll
    from numba.core.compiler import Compiler

    LINK_ONLY = all(hasattr(JITCodeLibrary, a) for a in ("_get_module_for_linking", "_finalize_dynamic_globals",
                                                          "_raise_if_finalized", "_unserialize"))
except ImportError:  # numba moved its internals: kernels keep numba's default library
    LINK_ONLY = False

from .cache import cache_dir

#: what a cold start compiles, as measured (benchmarks/bench_compile.py, a 2-core machine):
#: the closed loop, once for every controller and plant
COMPILE_ESTIMATE = "about a minute and a half"
#: s between the progress lines of a long compile
PROGRESS_EVERY = 15.0


class _CompileNotice(numba.core.event.Listener):
    """Says on standard error that the kernels are being compiled, once per process (numba
    announces a compile only on a cache miss, so a run that loads them says nothing); while a
    compile goes on, a line every :data:`PROGRESS_EVERY` s with the kernels done and the time
    taken, and at its end the total when it took longer than that. A kernel's twin (the form a
    call from Python takes: the Python plant's shared laws, a test) is said apart, once: it
    compiles in seconds, not the closed loop's minutes."""

    def __init__(self):
        self.said = False
        self.said_twin = False
        self.depth = 0
        self.count = 0
        self.t0 = 0.0
        self._stop = None

    @staticmethod
    def _ours(event) -> bool:
        dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
        return (getattr(getattr(dispatcher, "py_func", None), "__module__", "") or "").startswith("ftpf.")

    def _progress(self, stop):
        while not stop.wait(PROGRESS_EVERY):
            print(f"ftpf: still compiling ({self.count} kernels done, {time.perf_counter() - self.t0:.0f} s)",
                  file=sys.stderr, flush=True)

    def on_start(self, event):
        if not self._ours(event):
            return
        name = event.data["dispatcher"].py_func.__qualname__
        if self.depth == 0 and name.endswith("__py"):
            if not self.said_twin:
                self.said_twin = True
                where = f" into {CACHE_DIR}" if CACHE_DIR else ""
                print(f"ftpf: compiling {name[:-4]} and the other kernels Python calls once{where} (the laws both "
                      "backends share; seconds each, later runs load them)", file=sys.stderr, flush=True)
        elif not self.said:
            self.said = True
            where = f" into {CACHE_DIR}" if CACHE_DIR else ""
            print(f"ftpf: compiling the kernels once{where} ({COMPILE_ESTIMATE} on a fresh install; later runs "
                  f"load them)", file=sys.stderr, flush=True)
        if self.depth == 0:
            self.t0 = time.perf_counter()
            self._stop = threading.Event()
            threading.Thread(target=self._progress, args=(self._stop,), daemon=True).start()
        self.depth += 1

    def on_end(self, event):
        if not self._ours(event):
            return
        self.depth -= 1
        self.count += 1
        if self.depth == 0:
            self._stop.set()
            took = time.perf_counter() - self.t0
            if took > PROGRESS_EVERY:
                print(f"ftpf: compiled {self.count} kernels in {took:.0f} s", file=sys.stderr, flush=True)


#: set before any ftpf kernel is decorated (every kernel module imports this one first);
#: numba reads it when a function's cache is created
CACHE_DIR = cache_dir()
if CACHE_DIR is not None:
    numba.config.CACHE_DIR = CACHE_DIR

#: the one listener of the process (kept so that a test can reset it)
COMPILE_NOTICE = _CompileNotice()
numba.core.event.register("numba:compile", COMPILE_NOTICE)

try:
    from numba.core.cpu import CPUTargetOptions

    NO_REFCOUNT = hasattr(CPUTargetOptions, "_nrt")
except ImportError:  # numba moved its internals
    NO_REFCOUNT = False

#: error_model="numpy": a division by zero gives inf or NaN, as in numpy, which the loop's
#: finiteness checks then report, instead of raising ZeroDivisionError from inside a kernel.
_OPTIONS = dict(error_model="numpy", **({"_nrt": False} if NO_REFCOUNT else {}))


#: the cache's name for a :class:`_LinkedLibrary`'s serialisation (its module's bitcode)
_LINKED = "ftpf-linked-bitcode"


class _ScalarLoops:
    """A code library whose LLVM passes leave out the loop vectoriser (see the module
    docstring): numba reads the switch from its config when it builds a pass manager, so it is
    off for the length of this library's optimisation only (numba compiles under one lock)."""

    def _optimize_functions(self, ll_module):
        with _no_loop_vectorizer(self._codegen):
            super()._optimize_functions(ll_module)

    def _optimize_final_module(self):
        with _no_loop_vectorizer(self._codegen):
            super()._optimize_final_module()


class _no_loop_vectorizer:
    def __init__(self, codegen):
        self.codegen = codegen

    def __enter__(self):
        self.saved = numba.config.LOOP_VECTORIZE, getattr(self.codegen, "_loopvect", None)
        numba.config.LOOP_VECTORIZE = 0
        if self.saved[1] is not None:
            self.codegen._loopvect = False

    def __exit__(self, *exc):
        numba.config.LOOP_VECTORIZE = self.saved[0]
        if self.saved[1] is not None:
            self.codegen._loopvect = self.saved[1]


class _EntryLibrary(_ScalarLoops, JITCodeLibrary if LINK_ONLY else object):
    """The code library of an entry or a twin: numba's, without the loop vectoriser."""


class _LinkedLibrary(_ScalarLoops, JITCodeLibrary if LINK_ONLY else object):
    """The code library of an internal kernel: finalised by linking its callees' modules in and
    optimising the result, without machine code (only kernels call it, and they link it in),
    and cached as that module's bitcode (see the module docstring)."""

    def finalize(self):
        self._raise_if_finalized()
        seen = set()
        for library in self._linking_libraries:
            if library not in seen:
                seen.add(library)
                self._reload_init.update(library._reload_init)
                self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        # optimised as numba does, so that the callers' inliner sees the callees as small as they are
        self._optimize_final_module()
        self._finalize_dynamic_globals()
        self._finalized = True

    def get_pointer_to_function(self, name):
        return 0  # no machine code: the kernel has no wrapper and runs inside its callers

    @property
    def codegen(self):
        return _NoMachineCode(self._codegen)

    def serialize_using_object_code(self):
        self._ensure_finalized()
        return (self.name, _LINKED, self._final_module.as_bitcode())

    @classmethod
    def _unserialize(cls, codegen, state):
        name, kind, data = state
        if kind != _LINKED:
            return JITCodeLibrary._unserialize(codegen, state)
        self = cls(codegen, name)
        self._final_module = ll.parse_bitcode(data)
        self._finalize_dynamic_globals()
        self._finalized = True
        return self


class _NoMachineCode:
    """A :class:`_LinkedLibrary`'s view of numba's codegen: the same, except that there is no
    environment pointer to set (numba sets one in a library's machine code after compiling or
    loading it; the kernel's callers carry their own)."""

    def __init__(self, codegen):
        self._codegen = codegen

    def __getattr__(self, name):
        return getattr(self._codegen, name)

    def set_env(self, env_name, env):
        pass


class _PlainMessages(getattr(numba.core.errors, "_DummyColorScheme", object)):
    """numba's error messages without terminal colours (see :class:`_plain_messages`)."""

    def code(self, msg):
        return msg

    errmsg = filename = indicate = highlight = reset = code


class _plain_messages:
    """numba's messages uncoloured for the length of a kernel's compile. Its overload
    resolution formats a message for every template it tries and rejects, and colouring one
    (colorama wraps the terminal's streams each time) was 3 s of a profiled cold start. The
    process-wide switch (``NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING``) is read at numba's import,
    and is the user's."""

    def __enter__(self):
        self.saved = getattr(numba.core.errors, "_termcolor_inst", None)
        numba.core.errors._termcolor_inst = _PLAIN

    def __exit__(self, *exc):
        numba.core.errors._termcolor_inst = self.saved


_PLAIN = _PlainMessages()


class _KernelCompiler(Compiler if LINK_ONLY else object):
    """numba's pipeline, with the kernel's code library a :class:`_LinkedLibrary`."""

    def compile_extra(self, func):
        self.state.library = _LinkedLibrary(self.state.targetctx.codegen(), func.__qualname__)
        with _plain_messages():
            return super().compile_extra(func)


class _EntryCompiler(Compiler if LINK_ONLY else object):
    """numba's pipeline, with the code library an :class:`_EntryLibrary`."""

    def compile_extra(self, func):
        self.state.library = _EntryLibrary(self.state.targetctx.codegen(), func.__qualname__)
        self.state.library.enable_object_caching()  # as numba's lowering does for a library it makes
        with _plain_messages():
            return super().compile_extra(func)


#: the pipeline of entries and twins
_ENTRY_PIPELINE = {"pipeline_class": _EntryCompiler} if LINK_ONLY else {}


class _KernelCacheImpl(CompileResultCacheImpl if LINK_ONLY else object):
    def rebuild(self, target_context, payload):
        # numba rebuilds a library through the codegen's library class: ours, for this call
        codegen = target_context.codegen()
        saved, codegen._library_class = codegen._library_class, _LinkedLibrary
        try:
            return super().rebuild(target_context, payload)
        finally:
            codegen._library_class = saved


class _KernelCache(FunctionCache if LINK_ONLY else object):
    _impl_class = _KernelCacheImpl


class Kernel(CPUDispatcher):
    """The dispatcher of a :func:`kernel`: compiled without wrappers for the kernels that call
    it; a call from Python goes to its twin (:meth:`from_python`)."""

    _twin = None

    def get_call_template(self, args, kws):
        """The call's types without literal values (see the module docstring)."""
        return super().get_call_template(tuple(nbtypes.unliteral(a) for a in args),
                                         {k: nbtypes.unliteral(a) for k, a in kws.items()})

    def from_python(self):
        """The twin: the same function compiled with the CPython wrapper (made once; its cache
        entry is apart from the kernel's, under the name ``<name>__py``)."""
        if self._twin is None:
            f = self.py_func
            twin = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
            twin.__qualname__ = f"{f.__qualname__}__py"
            twin.__module__, twin.__doc__ = f.__module__, f.__doc__
            self._twin = njit(cache=True, **_OPTIONS, **_ENTRY_PIPELINE)(twin)
        return self._twin

    def __call__(self, *args, **kwargs):
        return self.from_python()(*args, **kwargs)


def entry(func=None, *, refcount=False):
    """Decorate a kernel that Python calls (the loop's entry): compiled with the CPython
    wrapper, without reference counting, cached. ``refcount``: with numba's reference counting,
    for an entry that takes a ``numba.experimental.structref`` (the real-time controller's
    state travels as one, so that a call unboxes one pointer instead of every array)."""
    if func is None:
        return lambda f: entry(f, refcount=refcount)
    options = {"error_model": "numpy"} if refcount else _OPTIONS
    return njit(cache=True, **options, **_ENTRY_PIPELINE)(func)


def kernel(func=None, *, inline=False):
    """Decorate an internal kernel (see the module docstring): callable from kernels at full
    speed and from Python through its twin. ``inline``: numba inlines the kernel into its
    callers' IR; for a kernel over large records with one or a few call sites, whose call
    would pass every array of the records (see the module docstring)."""
    if func is None:
        return lambda f: kernel(f, inline=inline)
    extra = {"inline": "always"} if inline else {}
    options = dict(nopython=True, no_cpython_wrapper=True, no_cfunc_wrapper=True, **_OPTIONS, **extra)
    if not LINK_ONLY:
        disp = Kernel(py_func=func, locals={}, targetoptions=options)
        disp.enable_caching()
        return disp
    disp = Kernel(py_func=func, locals={}, targetoptions=options, pipeline_class=_KernelCompiler)
    disp._cache = _KernelCache(func)
    return disp


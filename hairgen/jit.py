"""numba on first use, and one way to compile every kernel of hairgen: `Kernel`.

- numba is imported only when a kernel is first called (`hairgen --help` never pays for it).
- A kernel and its helpers are compiled from copies of their modules' globals in which each
  helper, and `prange`, is replaced by its compiled form. No module is changed: the plain
  functions stay plain Python everywhere else (readable, testable without numba), and kernels
  that share a helper do not depend on which one compiled first.
- Kernels are cached on disk by numba's own rules: $NUMBA_CACHE_DIR, else the package's
  __pycache__ when writable, else the user's cache dir; numba uses only a folder it may write.
  `hairgen warm` fills the cache ahead of the first build (at install, or in a container image
  with NUMBA_CACHE_DIR set). Where nothing is writable they compile in memory, slower to start,
  with the same results.
- numba's default threading layer here (GNU OpenMP) kills a child forked after a parallel
  region, and the batch runs a process pool (SPEC §9): unless the user chose a layer, the
  fork-safe one is selected before the first kernel compiles.
"""

from __future__ import annotations

import threading
import types
from pathlib import Path

import numpy as np

from hairgen import marks
from hairgen.version import __version__

_lock = threading.Lock()
_kernels: list["Kernel"] = []  # every kernel made, for `cache_folders`
# `numba()` selects the fork-safe threading layer (the batch forks a process pool, SPEC §9):
# TBB if installed, else workqueue, which aborts the process if two Python threads launch
# parallel kernels at once (a Dask worker runs builds in threads, a bake its levels): a
# Kernel(parallel=True) holds this lock while it runs.
parallel_launch = threading.Lock()


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of `a` (no copy), for a kernel's input: numba compiles a kernel without
    a signature once per argument types, and a read-only array is another type than a writable
    one. Whether a caller's array is writable depends on its path (a Mesh freezes the arrays it
    is made of; a forked helper's, unpickled, are writable), so a kernel fed both would compile
    twice, the second time in the middle of some build rather than in `hairgen warm`."""
    view = a.view()
    view.flags.writeable = False
    return view


def prange(*args):
    """`range` in plain Python; `numba.prange` in a compiled kernel, whose loop over it then runs
    in parallel when the Kernel has parallel=True."""
    return range(*args)


def numba():
    """The numba module, the fork-safe threading layer chosen on first import (see above)."""
    import numba as nb

    with _lock:
        if nb.config.THREADING_LAYER == "default":
            nb.config.THREADING_LAYER = "forksafe"
    return nb


def threads() -> int:
    """The threads this thread's parallel kernels run on (numba's count: 1 in a batch's
    worker), for a library's own parallel calls to match."""
    return int(numba().get_num_threads())


class Kernel:
    """A plain function compiled by numba on its first call, once per process (thread-safe).

    fn         the kernel; a `prange` loop in it (this module's prange) becomes numba.prange
    signature  a numba signature (compiled at once, for exactly those types), a callable that
               returns one given `numba.types`, or None (compiled per argument types on use)
    helpers    every plain function the kernel calls, directly or through another helper. They
               are called by a global name of their module (`put_int(...)`, not
               `text.put_int(...)`), and are compiled with the same substitution, so a helper
               may call another.
    inline     those of the helpers to inline into their callers (numba's inline="always"):
               no call, and no reference counting of the arrays passed, which for a small
               helper called in a hot parallel loop costs more than its work
    options    numba.njit options (parallel, nogil, fastmath, ...); cache=True always. numba's
               cache does not key on them, so a function is compiled with one set of options.
    """

    def __init__(self, fn, signature=None, helpers=(), inline=(), **options):
        self._fn, self._signature, self._options = fn, signature, options
        self._helpers = tuple(helpers)
        self._inline = {id(f) for f in inline}
        self._compiled = None
        self._lock = threading.Lock()
        _kernels.append(self)

    def __call__(self, *args):
        if self._compiled is None and marks.enabled():
            self._load_marked(args)
        return self._run(args)

    def _run(self, args):
        dispatcher = self._dispatcher()
        if not self._options.get("parallel"):
            return dispatcher(*args)
        with parallel_launch:
            return dispatcher(*args)

    def compiled(self):
        """The numba dispatcher, compiled (or loaded from the on-disk cache) on first use."""
        if self._compiled is None and marks.enabled():
            self._load_marked(())
        return self._dispatcher()

    def _load_marked(self, args) -> None:
        """Compile the kernel, or load it from the cache, now, between two marks (`marks`), for
        the types of args where it has no signature, without running it: `hairgen bench` tells a
        cold process's kernel loads apart from the stages' work so. An error is left to the call
        that follows, which raises it as it would unmarked."""
        name = self._fn.__qualname__
        marks.mark(f"kernel {name} begin")
        try:
            dispatcher = self._dispatcher()
            if self._signature is None and args:
                dispatcher.compile(tuple(dispatcher.typeof_pyval(a) for a in args))
        except Exception:
            pass
        finally:
            marks.mark(f"kernel {name} end")

    def _dispatcher(self):
        if self._compiled is None:
            with self._lock:
                if self._compiled is None:
                    self._compiled = self._compile()
        return self._compiled

    def _compile(self):
        nb = numba()
        # By identity, not by name: a helper may be imported under another name, and two
        # modules may each have their own function of one name.
        compiled = {id(prange): nb.prange}
        namespaces = []
        for helper in self._helpers:
            namespace = dict(helper.__globals__)
            # No signature: numba compiles a helper when the kernel's typing first calls it,
            # after every namespace below has been filled in.
            inline = {"inline": "always"} if id(helper) in self._inline else {}
            compiled[id(helper)] = _njit(_bound_to(helper, namespace), **inline)
            namespaces.append(namespace)
        kernel_namespace = dict(self._fn.__globals__)
        for namespace in [*namespaces, kernel_namespace]:
            namespace.update({name: compiled[id(value)] for name, value in namespace.items()
                              if id(value) in compiled})
        signature = self._signature
        if callable(signature):
            signature = signature(nb.types)
        return _njit(_bound_to(self._fn, kernel_namespace), signature, **self._options)


def cache_folders() -> list[str]:
    """The folders numba caches the kernels compiled so far in (none: compiled in memory)."""
    folders = {kernel._compiled.stats.cache_path for kernel in _kernels
               if kernel._compiled is not None}
    return sorted(f for f in folders if f is not None)


def warm_stamp() -> Path | None:
    """The file that says hairgen's kernels are in numba's disk cache: in the folder numba caches
    this module's kernels in (its own rules: $NUMBA_CACHE_DIR, the package's __pycache__, the
    user's cache dir), named for this hairgen and numba, or None where nothing is cached.

    numba has no public way to ask whether a function is cached without compiling it; a stamp
    beside the cache, written once the kernels are there (`remember_warm`), goes with the cache
    when it is deleted and is missed when either version changes, as the cache is."""
    nb = numba()
    try:
        folder = nb.njit(cache=True)(_probe).stats.cache_path
    except RuntimeError as exc:
        if "locator" not in str(exc):
            raise
        return None
    return Path(folder) / f"hairgen-{__version__}-numba-{nb.__version__}.warm"


def kernels_cold() -> bool:
    """Whether the next build compiles hairgen's kernels and caches them (the stamp is missing)."""
    stamp = warm_stamp()
    return stamp is not None and not stamp.exists()


def remember_warm() -> None:
    """Write the warm stamp, after a warm-up or a build whose kernels numba has cached."""
    stamp = warm_stamp()
    if stamp is not None:
        try:
            stamp.touch()
        except OSError:  # the next build says it compiles once more, which is all this costs
            pass


def _probe(x):
    """The function whose cache folder `warm_stamp` asks numba for (it is never compiled)."""
    return x


def _bound_to(fn, namespace: dict):
    """fn with `namespace` as its globals: the same code, name and qualified name, so numba's
    cache (keyed by file, qualified name, line and bytecode) treats it as fn."""
    bound = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                               fn.__closure__)
    bound.__qualname__ = fn.__qualname__
    bound.__kwdefaults__ = fn.__kwdefaults__
    bound.__doc__ = fn.__doc__
    return bound


def _njit(fn, signature=None, **options):
    """`numba.njit(signature, cache=True, **options)(fn)`, compiled in memory where no cache
    location is writable (numba's "no locator available")."""
    nb = numba()
    args = () if signature is None else (signature,)
    try:
        return nb.njit(*args, cache=True, **options)(fn)
    except RuntimeError as exc:
        if "locator" not in str(exc):
            raise
        return nb.njit(*args, cache=False, **options)(fn)

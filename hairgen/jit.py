"""numba on first use, with one policy for every compiled kernel of hairgen.

- numba is imported only when a kernel is first needed (`hairgen --help` never pays for it).
- Kernels are cached on disk (numba's chain: $NUMBA_CACHE_DIR, else the package's __pycache__
  when writable, else the user's cache dir); where nothing is writable they compile in memory.
- numba's default threading layer here (GNU OpenMP) kills a child forked after a parallel
  region, and the batch runs a process pool (SPEC §9): unless the user chose a layer, the
  fork-safe one is selected before the first parallel kernel runs.
"""

from __future__ import annotations

import importlib
import sys
import threading

_lock = threading.Lock()


class Refused:
    """A meta path finder refusing one package and everything under it (for `sys.meta_path`):
    an import of it raises ModuleNotFoundError, as if it were not installed."""

    def __init__(self, package: str):
        self.package = package

    def find_spec(self, name, path=None, target=None):
        if name == self.package or name.startswith(self.package + "."):
            raise ModuleNotFoundError(f"No module named {name!r} (refused)", name=name)
        return None


def without_blas() -> None:
    """Import numba for a process that is hairgen's own (the command line), skipping numba's
    BLAS probe: its first compile or cache load imports scipy.linalg to find BLAS (~0.12 s,
    a twentieth of a default build, issue 5), and no hairgen kernel calls BLAS (np.dot,
    np.linalg). No kernel compiled later in the same process can, which is why only the
    command line does this: a library caller's numba keeps its BLAS. scipy.linalg itself stays
    importable as usual."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return  # probed already, or nothing to save
    refused = Refused("scipy.linalg")
    sys.meta_path.insert(0, refused)
    try:
        numba()
        importlib.import_module("numba.np.arraymath")  # the module that probes, once
    finally:
        sys.meta_path.remove(refused)


def numba():
    """The numba module, configured (threading layer) on first import."""
    import numba as nb

    with _lock:
        if nb.config.THREADING_LAYER == "default":
            nb.config.THREADING_LAYER = "forksafe"
    return nb


def jit(fn, signature=None, **options):
    """`numba.njit(signature, cache=True, **options)(fn)`, compiled in memory where no cache
    location is writable ("no locator available")."""
    nb = numba()
    args = () if signature is None else (signature,)
    try:
        return nb.njit(*args, cache=True, **options)(fn)
    except RuntimeError:
        return nb.njit(*args, cache=False, **options)(fn)


class Kernel:
    """A function compiled on its first call, once per process (thread-safe).

    helpers are plain functions the kernel calls: they are compiled first and rebound in the
    kernel's module, since numba resolves a kernel's globals when it compiles it (a helper
    imported from another module may already be rebound there; its plain function is used).
    """

    def __init__(self, fn, signature=None, helpers=(), **options):
        self._fn, self._signature, self._options = fn, signature, options
        self._helpers = helpers
        self._compiled = None
        self._lock = threading.Lock()

    def __call__(self, *args):
        if self._compiled is None:
            with self._lock:
                if self._compiled is None:
                    for helper in self._helpers:
                        # (a helper another module's kernel shares may be compiled already)
                        plain = getattr(helper, "py_func", helper)
                        self._fn.__globals__[plain.__name__] = jit(plain)
                    signature = self._signature() if callable(self._signature) else self._signature
                    self._compiled = jit(self._fn, signature, **self._options)
        return self._compiled(*args)

"""hairgen.jit: one way to compile every kernel. Kernels compile from copies of their modules'
globals (no module is changed), helpers may call helpers, compiled code is cached on disk and
loaded by the next process, and numba is imported only when a kernel is first called."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import types
from pathlib import Path

import numpy as np
import pytest

from hairgen import jit, mesh, noise
from hairgen.exporters import obj, text
from hairgen.exporters.text import put_int as write_digits  # a helper under another name
from hairgen.jit import Kernel, prange
from tests.helpers import ROOT


def _twice_digits(buf, pos, n):
    """Calls a helper (put_int) by the name this module gave it."""
    return write_digits(buf, write_digits(buf, pos, n), n)


def _digits_kernel(buf, values):
    pos = 0
    for i in range(values.shape[0]):
        pos = _twice_digits(buf, pos, values[i])
    return pos


def _squares_kernel(x, out):
    for i in prange(x.shape[0]):
        out[i] = x[i] * x[i]


@pytest.mark.slow
def test_a_helper_calling_a_helper_compiles_and_matches_plain_python():
    kernel = Kernel(_digits_kernel, helpers=(_twice_digits, text.put_int))
    values = np.array([0, 7, 42, 1234567890123], dtype=np.int64)
    compiled, plain = np.zeros(64, np.uint8), np.zeros(64, np.uint8)
    end = kernel(compiled, values)
    assert end == _digits_kernel(plain, values) == 2 * (1 + 1 + 2 + 13)
    want = b"00" b"77" b"4242" b"1234567890123" b"1234567890123"
    assert compiled[:end].tobytes() == plain[:end].tobytes() == want


def test_compiling_changes_no_module():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    mesh.vertex_normals(vertices, np.array([[0, 1, 2]]))
    obj._text("v", vertices)
    noise.noise(np.zeros((4, 3)))
    Kernel(_digits_kernel, helpers=(_twice_digits, text.put_int))(np.zeros(8, np.uint8),
                                                                 np.array([5]))
    for module, name in ((mesh, "_face_normal"), (text, "put_int"), (text, "put_fixed6"),
                         (obj, "put_int"), (sys.modules[__name__], "write_digits"),
                         (sys.modules[__name__], "_twice_digits")):
        assert type(getattr(module, name)) is types.FunctionType, (module.__name__, name)
    assert noise.prange is jit.prange and sys.modules[__name__].prange is jit.prange


def test_prange_is_range_in_python_and_a_parallel_loop_compiled():
    x = np.arange(1000, dtype=np.float64)
    plain, compiled = np.empty_like(x), np.empty_like(x)
    _squares_kernel(x, plain)
    # numba cannot call a plain Python function: it compiles only with numba.prange put in
    Kernel(_squares_kernel, parallel=True)(x, compiled)
    assert np.array_equal(plain, x * x) and np.array_equal(compiled, plain)


def _doubles_kernel(x, out):
    for i in range(x.shape[0]):
        out[i] = 2.0 * x[i]


def test_first_calls_from_many_threads_compile_once():
    kernel = Kernel(_doubles_kernel)
    x = np.arange(50, dtype=np.float64)
    outs = [np.zeros_like(x) for _ in range(4)]
    seen = []
    threads = [threading.Thread(target=lambda o=o: (kernel(x, o), seen.append(kernel.compiled())))
               for o in outs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(np.array_equal(o, 2 * x) for o in outs)
    assert len({id(d) for d in seen}) == 1


_CONCURRENT = """
import threading
import numpy as np
from hairgen import jit, noise
from tests.test_jit import _squares_kernel
squares = jit.Kernel(_squares_kernel, parallel=True)
x, out = np.random.rand(100_000), np.empty(100_000)
p, offsets = np.random.rand(5_000, 3), np.zeros((2, 3))
def kernels():
    for _ in range(200):
        squares(x, out)
def the_noise():
    for _ in range(200):
        noise.fractal(p, 1.0, 2.0, 2, False, False, offsets)
threads = [threading.Thread(target=f) for f in (kernels, kernels, the_noise)]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(jit.numba().threading_layer())
"""


@pytest.mark.subprocess
def test_parallel_kernels_launched_from_many_threads_take_turns():
    """numba's fork-safe layer here is workqueue, which aborts the process when two threads
    launch parallel kernels at once (a bake's two levels, a Dask worker's two builds): every
    parallel kernel's run, a Kernel's and the noise's, holds `jit.parallel_launch`."""
    run = subprocess.run([sys.executable, "-c", _CONCURRENT], cwd=ROOT, capture_output=True,
                         text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() in ("workqueue", "tbb", "omp")


def test_compiles_in_memory_where_no_cache_location_is_writable():
    # A function with no source file has nowhere to cache: numba refuses cache=True for it.
    namespace = {"prange": prange}
    exec(compile("def cube(x, out):\n    for i in prange(x.shape[0]):\n"
                 "        out[i] = x[i] ** 3\n", "<no file>", "exec"), namespace)
    with pytest.raises(RuntimeError, match="no locator available"):
        jit.numba().njit(cache=True)(namespace["cube"])
    x = np.arange(5, dtype=np.float64)
    out = np.zeros_like(x)
    Kernel(namespace["cube"])(x, out)
    assert np.array_equal(out, x**3)


_PROBE = """
import json, sys
import numpy as np
from hairgen.exporters import obj
assert obj._face_text(np.array([[1, 2, 3]]), 1, False) == b"f 1 2 3\\n"
stats = obj._faces.compiled().stats
print(json.dumps([sum(stats.cache_hits.values()), sum(stats.cache_misses.values())]))
"""


@pytest.mark.subprocess
def test_the_next_process_loads_kernels_from_the_disk_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT))

    def run() -> list[int]:
        out = subprocess.run([sys.executable, "-c", _PROBE], cwd=ROOT, env=env, check=True,
                             capture_output=True, text=True).stdout
        return json.loads(out)

    assert run() == [0, 1]  # compiled, and written to the cache
    assert list(tmp_path.rglob("obj._faces_kernel-*.nbi")) and \
        list(tmp_path.rglob("text.put_int-*.nbi"))
    assert run() == [1, 0]  # loaded


def test_importing_kernel_modules_does_not_import_numba():
    code = ("import sys, hairgen.jit, hairgen.mesh, hairgen.noise, hairgen.exporters.obj, "
            "hairgen.exporters.usd; print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


_WARM_PROBE = """
import json
from hairgen import jit
from hairgen.warm import warm
folders = warm()
stats = [k._compiled.stats for k in jit._kernels if k._compiled is not None]
compiled = [k._fn.__qualname__ for k in jit._kernels if k._compiled is not None]
print(json.dumps([sum(sum(s.cache_hits.values()) for s in stats),
                  sum(sum(s.cache_misses.values()) for s in stats), folders, compiled]))
"""


@pytest.fixture(scope="module")
def warmed(tmp_path_factory):
    """An install as a container image makes it: the package copied without caches (as pip
    installs it), then `hairgen warm` with NUMBA_CACHE_DIR naming an empty folder. The
    environment of a process of that image, the cache folder, and its files' mtimes."""
    import shutil

    image = tmp_path_factory.mktemp("image")
    install, cache = image / "site", image / "numba-cache"
    shutil.copytree(ROOT / "hairgen", install / "hairgen",
                    ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(install), PYTHONDONTWRITEBYTECODE="1",
               NUMBA_CACHE_DIR=str(cache), XDG_CACHE_HOME=str(image / "no-user-cache"))
    warm = subprocess.run([sys.executable, "-m", "hairgen", "warm"], env=env, cwd=image,
                          capture_output=True, text=True, timeout=1200)
    assert warm.returncode == 0, warm.stderr[-2000:]
    assert str(cache) in warm.stdout
    return env, cache, _mtimes(cache)


def _mtimes(folder: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*.nb*")}


@pytest.mark.subprocess
def test_a_cache_warm_filled_in_numba_cache_dir_is_loaded_by_the_next_process(warmed):
    """`hairgen warm` with NUMBA_CACHE_DIR set (a container image's build) fills that folder
    with every kernel; the next process with it set loads every kernel from there and compiles
    none: no cache file written or rewritten, none next to the package's sources."""
    env, cache, warm_files = warmed
    out = subprocess.run([sys.executable, "-c", _WARM_PROBE], env=env, cwd=cache.parent,
                         capture_output=True, text=True, timeout=900, check=True).stdout
    hits, misses, folders, compiled = json.loads(out)
    kernels = [m.group(1) for path in (ROOT / "hairgen").rglob("*.py")
               for m in re.finditer(r"^_\w+ = Kernel\((\w+)", path.read_text(), re.M)]
    assert len(kernels) >= 18
    # every kernel of a build, the bake's and a LOD chain's too (some in two signatures)
    assert misses == 0 and hits >= 19
    assert not [k for k in kernels if k not in compiled]  # every kernel hairgen has
    assert folders and all(f.startswith(str(cache)) for f in folders)
    assert _mtimes(cache) == warm_files
    install = Path(env["PYTHONPATH"])
    assert not list(install.rglob("*.nb*"))


@pytest.mark.subprocess
def test_after_warm_a_build_on_two_cores_compiles_nothing(warmed):
    """A build decimated on two cores (from two_cores.FROM_FACES faces) runs closest-point and
    a coarse level's nearest-vertex searches in its forked helper, on arrays of other kinds than
    this process's (unpickled, writable): `hairgen warm` compiles those signatures too, so the
    first such build after it waits for no compile. A chain of another size than warm's: no
    cache file added or rewritten."""
    env, cache, warm_files = warmed
    work = cache.parent / "two-cores"
    work.mkdir()
    config = work / "two-cores.yaml"
    config.write_text("name: two-cores\nsampling: {segments: 640, cap_rings: 160, "
                      "back_rings: 320}\ndecimate: {lods: [3000, 700]}\n"
                      "export: {formats: [glb]}\npreview: {enabled: false}\n")
    done = subprocess.run([sys.executable, "-m", "hairgen", "build", str(config), "--out",
                           str(work / "out"), "-q"], env=dict(env, HAIRGEN_SERVE="0"),
                          cwd=work, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    manifest = json.loads((work / "out" / "two-cores" / "manifest.json").read_text())
    assert manifest["stages"]["weld"]["mesh"]["faces"] >= 300_000  # decimated on two cores
    after = _mtimes(cache)
    assert {p.name for p in after if warm_files.get(p) != after[p]} == set()


def test_read_only_is_a_view_that_leaves_the_array_writable():
    from hairgen.jit import read_only

    a = np.arange(6.0).reshape(2, 3)
    v = read_only(a)
    assert not v.flags.writeable and a.flags.writeable and np.shares_memory(a, v)
    a[0, 0] = 7.0
    assert v[0, 0] == 7.0


def test_a_cold_cache_is_told_apart_from_a_warm_one(tmp_path):
    """The stamp's check, in processes of their own (numba reads NUMBA_CACHE_DIR when it is
    imported): a fresh cache folder is cold, one with the stamp written is warm for the next
    process, and another fresh folder is cold again. Nothing is compiled."""
    probe = ("from hairgen import jit; cold = jit.kernels_cold(); jit.remember_warm(); "
             "print(cold, jit.kernels_cold())")

    def run(cache):
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / cache), "PYTHONPATH": str(ROOT)}
        return subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                              env=env, timeout=120, check=True).stdout.split()

    assert run("a") == ["True", "False"]
    assert run("a") == ["False", "False"]
    assert run("b") == ["True", "False"]
    assert [p.name for p in (tmp_path / "a").rglob("*.warm")] == [jit.warm_stamp().name]

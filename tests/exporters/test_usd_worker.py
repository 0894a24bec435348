"""`CrateWorker` (hairgen/exporters/usd/worker.py): the USD asset's crate layers written in a
child of their own, the same bytes as in this process; a child that dies or cannot start costs
nothing but the import here; a layer USD cannot read fails as it does here."""

from __future__ import annotations

import os
import pickle
import signal

import numpy as np
import pytest

from hairgen.config import Material
from hairgen.errors import ExportError
from hairgen.exporters import usd
from hairgen.exporters.usd import transfer
from hairgen.exporters.usd.crate import usdc_files
from hairgen.exporters.usd.worker import CrateWorker
from hairgen.material import plastic
from tests.exporters.test_usd import hair_shell

pytestmark = pytest.mark.subprocess


def test_the_worker_writes_the_same_layers():
    mat = plastic(Material())
    here = usd.encode(hair_shell(), mat, "hair", "usdz")
    with CrateWorker() as worker:
        assert usd.encode(hair_shell(), mat, "hair", "usdz", crate=worker.usdc_files) == here
        assert worker.inline is None and worker.pid is not None


def test_a_dead_worker_falls_back_to_this_process():
    mat = plastic(Material())
    here = usd.encode(hair_shell(), mat, "hair")
    worker = CrateWorker().start()
    try:
        os.kill(worker.pid, signal.SIGKILL)  # the child killed under the build
        os.waitpid(worker.pid, 0)
        assert usd.encode(hair_shell(), mat, "hair", crate=worker.usdc_files) == here
        assert worker.inline is not None and "stopped" in worker.inline
    finally:
        worker.close()


def test_a_layer_usd_cannot_read_fails_as_here():
    with CrateWorker() as worker:
        with pytest.raises(ExportError, match="cannot read"):
            worker.usdc_files({"bad.usdc": [b"#usda 1.0\ndef Xform \"a\" {\n"]})
        # the worker still answers afterwards
        files = worker.usdc_files({"ok.usdc": [b"#usda 1.0\ndef Xform \"a\"\n{\n}\n"]})
        assert files["ok.usdc"].startswith(b"PXR-USDC")


def test_arrays_cross_to_the_worker_as_raw_bytes_of_their_type_and_shape():
    """The job's pickled message holds the text and each array's type and shape, not its
    values (those follow as raw messages); the worker's layer is the one written here, empty
    and 2-D arrays among them."""
    rng = np.random.default_rng(3)
    points = rng.normal(size=(100_000, 3)).astype(np.float32)
    layouts = {"m.usdc": [b'#usda 1.0\ndef Mesh "m"\n{\n    point3f[] points = [',
                          ("/m.points", points), b"]\n    int[] faceVertexIndices = [",
                          ("/m.faceVertexIndices", np.arange(300, dtype=np.int32)),
                          b"]\n    float[] primvars:empty = [",
                          ("/m.primvars:empty", np.zeros(0, np.float32)), b"]\n}\n"]}
    planned, arrays = transfer.plan(layouts)
    assert len(pickle.dumps(planned)) < 1000 < points.nbytes
    assert [a.shape for a in arrays] == [(100_000, 3), (300,), (0,)]
    here = usdc_files(layouts)
    with CrateWorker() as worker:
        assert worker.usdc_files(layouts) == here
        assert worker.inline is None


def test_a_failed_layer_leaves_its_arrays_read_and_the_worker_in_step():
    """A layer USD cannot read, before the arrays of a later layer were asked for: the error
    as here, and the next job's layers are still right (the arrays left were read off)."""
    good = [b'#usda 1.0\ndef Mesh "m"\n{\n    int[] faceVertexIndices = [',
            ("/m.faceVertexIndices", np.arange(50_000, dtype=np.int32)), b"]\n}\n"]
    with CrateWorker() as worker:
        with pytest.raises(ExportError, match="cannot read"):
            worker.usdc_files({"bad.usdc": [b"#usda 1.0\ndef Xform \"a\" {\n"], "m.usdc": good})
        assert worker.usdc_files({"m.usdc": good}) == usdc_files({"m.usdc": good})
        assert worker.inline is None

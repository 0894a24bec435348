"""The xatlas child process: `python -m hairgen.uv.atlas_worker FOLDER FAULT_ENV`.

It reads FOLDER/in.npz (positions (V, 3) float32, faces (F, 3) uint32, inner, padding: texels),
runs xatlas and sends its parent (`hairgen.processes`) the dict (vmapping (T,) the source vertex of each UV vertex,
indices (F, 3) the UV faces, raw (T, 2) UVs in texels, size the atlas's (width, height) in
texels, charts, repacked: attempts of the repack, 0 if none). It is a process of its own
because xatlas can crash or hang on some inputs; `atlas.xatlas_uv` starts it and turns either
into a BuildError. It imports numpy, scipy, xatlas and `hairgen.processes` only.

It packs at inner = resolution − 2·padding texels (the parent adds the border). If xatlas's
estimated scale overshoots that, if the charts took several atlases, or if a chart came out
mirrored (mirrored back here, so every chart winds CCW), it repacks the charts with
add_uv_mesh at an explicit scale, shrinking until they fit one atlas.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from hairgen.processes import parent

# Shrinking steps of the repack before it gives up.
_REPACK_ATTEMPTS = 40


def main(argv: list[str]) -> None:
    """argv: FOLDER, and the name of the fault-injection variable (`atlas.XATLAS_FAULT_ENV`)."""
    folder, fault_env = argv
    conn = parent()
    _inject_fault(os.environ.get(fault_env))
    import xatlas

    with np.load(os.path.join(folder, "in.npz")) as z:
        positions, faces = z["positions"], z["faces"]
        inner, padding = int(z["inner"]), int(z["padding"])
    atlas = xatlas.Atlas()
    atlas.add_mesh(positions, faces)
    atlas.generate(xatlas.ChartOptions(), _pack_options(xatlas, inner, padding))
    vmapping, indices, uvs = atlas[0]
    width, height = atlas.width, atlas.height
    raw = uvs.astype(np.float64) * [width, height]
    charts = atlas.chart_count
    if atlas.atlas_count != 1:
        width = height = 0  # force a repack: several atlases overlap in [0, 1]
    mirrored = _unmirror(raw, indices)
    repacked = 0
    if mirrored or max(width, height) > inner or width == 0:
        again, repacked = _repack(xatlas, raw, indices, inner, padding)
        vm2, indices, uvs = again[0]
        raw = uvs.astype(np.float64) * [again.width, again.height]
        width, height = again.width, again.height
        vmapping = vmapping[vm2]
    conn.send({"vmapping": vmapping, "indices": indices, "raw": raw,
               "size": np.array([width, height]), "charts": charts, "repacked": repacked})


def _inject_fault(fault: str | None) -> None:
    """The test hook of `atlas.XATLAS_FAULT_ENV`: die of SIGSEGV ("segv") or sleep past any
    timeout ("hang") before doing any work."""
    if fault == "segv":
        import signal

        os.kill(os.getpid(), signal.SIGSEGV)
    elif fault == "hang":
        import time

        time.sleep(1e6)


def _pack_options(xatlas, inner: int, padding: int, texels_per_unit: float | None = None):
    pack = xatlas.PackOptions()
    pack.padding = padding
    pack.resolution = inner
    if texels_per_unit is not None:
        pack.texels_per_unit = texels_per_unit
    pack.rotate_charts = False  # its 90-degree "rotation" is a transpose: it mirrors the chart
    return pack


def _unmirror(raw: np.ndarray, indices: np.ndarray) -> bool:
    """Mirror back, within its own extent, every chart of raw (T, 2) that winds clockwise (a
    chart: UV vertices joined by the faces indices (F, 3)); whether there was any."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(raw)
    graph = coo_matrix((np.ones(2 * len(indices)),
                        (indices[:, 0].repeat(2), indices[:, 1:].ravel())), shape=(n, n))
    label = connected_components(graph, directed=False)[1]
    p = raw[indices]
    area = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
            - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
    chart_area = np.bincount(label[indices[:, 0]], weights=area, minlength=n)
    mirror = chart_area[label] < 0
    if mirror.any():
        lo = np.full(n, np.inf)
        hi = np.full(n, -np.inf)
        np.minimum.at(lo, label, raw[:, 0])
        np.maximum.at(hi, label, raw[:, 0])
        raw[mirror, 0] = lo[label[mirror]] + hi[label[mirror]] - raw[mirror, 0]
    return bool(mirror.any())


def _repack(xatlas, raw: np.ndarray, indices: np.ndarray, inner: int, padding: int):
    """(the repacked xatlas.Atlas, attempts): the charts of raw (T, 2) texels packed again at
    an explicit scale, starting where they span 95 % of inner and shrinking by 10 % until they
    fit one atlas. Exits the process when they fit none."""
    scale = 0.95 * inner / max(np.ptp(raw[:, 0]), np.ptp(raw[:, 1]), 1e-30)
    for attempt in range(_REPACK_ATTEMPTS):
        again = xatlas.Atlas()
        again.add_uv_mesh(raw.astype(np.float32), indices)
        again.generate(xatlas.ChartOptions(), _pack_options(xatlas, inner, padding, float(scale)))
        if again.atlas_count == 1:
            return again, attempt + 1
        scale *= 0.9
    sys.exit("xatlas: the charts fit no single atlas")


if __name__ == "__main__":
    main(sys.argv[1:])

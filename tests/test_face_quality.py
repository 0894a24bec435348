"""SPEC §3 ("no degenerate or zero-area faces after the weld and every later stage"), with a
margin: no sliver, i.e. no face far smaller than the mesh's mean face, after the weld, the
decimation and the UV stage (its chart triangles too), on small versions of the shipped looks.

Measured on these meshes (smallest face / mean face): 0.05-0.24 after the weld, 0.027 and up
after decimation (tight-curls at 400 faces); chart triangles 0.0036 and up. A collapse that
leaves a needle or a UV chart pinched to a line is orders of magnitude below that."""

from __future__ import annotations


import numpy as np
import pytest

from hairgen import decimate, uv
from hairgen.config import Decimate, load_config
from hairgen.mesh import face_normals
from tests.helpers.meshes import WAVY, small_config, welded
from tests.helpers import ROOT

SMALL = ["sampling.segments=128", "sampling.cap_rings=32", "sampling.back_rings=64"]
MIN_AREA_RATIO = 0.01  # faces in space, smallest / mean
MIN_UV_AREA_RATIO = 0.001  # chart triangles, smallest / mean


def area_ratio(points: np.ndarray, faces: np.ndarray) -> float:
    """Smallest face area over the mean, of (F, 3) faces on (n, 2) or (n, 3) points."""
    if points.shape[1] == 2:
        points = np.concatenate([points, np.zeros((len(points), 1))], axis=1)
    area = np.linalg.norm(face_normals(points, faces), axis=1)
    return float(area.min() / area.mean())


def config(look: str):
    if look == "wavy":
        return small_config(displacement=WAVY,
                            sampling={"segments": 64, "cap_rings": 16, "back_rings": 32})
    return load_config(ROOT / "configs" / f"{look}.yaml", overrides=SMALL)


@pytest.mark.parametrize("look, method, target", [
    ("wavy", "fast-simplification", 2000), ("wavy", "pymeshlab", 400),
    ("default", "fast-simplification", 2000), ("tight-curls", "fast-simplification", 400),
    ("tight-curls", "pymeshlab", 2000), ("paper-figure3", "fast-simplification", 400),
    ("gentle-wave", "pymeshlab", 400)])
def test_no_slivers_after_any_stage(look, method, target):
    cfg = config(look)
    full = welded(cfg)[0]
    assert area_ratio(full.vertices, full.faces) > MIN_AREA_RATIO, "weld"
    out, _ = decimate.decimate(full, Decimate(method=method, target_faces=target), cfg.shape,
                               np.random.default_rng(0))
    assert area_ratio(out.vertices, out.faces) > MIN_AREA_RATIO, "decimate"
    unwrapped, _ = uv.unwrap(out, cfg.uv, cfg.shape)
    assert area_ratio(unwrapped.vertices, unwrapped.faces) > MIN_AREA_RATIO, "uv"
    assert area_ratio(unwrapped.uv, unwrapped.uv_faces) > MIN_UV_AREA_RATIO, "uv chart"

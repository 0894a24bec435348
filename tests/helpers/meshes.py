"""Small configs and the welded meshes they give (a few thousand faces), points on a mesh, and the
reference vectors of tests/vectors/."""

from __future__ import annotations

import json

import numpy as np

from hairgen.config import Config
from hairgen.mesh import face_normals
from tests.helpers import ROOT


def small_config(**sections) -> Config:
    """The default config at a small sampling, with sections replaced by plain dicts."""
    data = {"name": "test-hair", "seed": 3,
            "sampling": {"segments": 32, "cap_rings": 8, "back_rings": 12}}
    data.update(sections)
    return Config.model_validate(data, strict=False)


WAVY = {
    "alpha": 0.02,
    "flow": True,
    "waves": [{"freq": 3.5, "amp": 0.3}],
    "locks": [{"freq": 8, "amp": 0.1}, {"freq": 3, "amp": 0.05}],
    "sway": [{"freq": 2, "amp": 0.02}],
    "noise": {"amp": 0.2, "freq": 3.0, "octaves": 4, "signed": True, "turbulence": False},
}


def welded(cfg: Config):
    """(mesh, report, grid, field) of a config through sample -> displace -> weld."""
    from hairgen import displace, surfaces, weld
    from hairgen.pipeline import stage_rng

    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    mesh, report = weld.weld(grid, field, cfg.seam)
    return mesh, report, grid, field


def vector_points():
    """(case, point) pairs of tests/vectors/displacement.json: the paper's shapes, then
    the widened shapes' cases of tests/vectors/make_shape_vectors.py."""
    cases = json.loads((ROOT / "tests" / "vectors" / "displacement.json").read_text())
    return [(c, p) for c in cases["cases"] for p in c["points"]]


def vector_frame(case, point):
    """(Frame, config.Shape) of a reference point by hairgen.surfaces, on its case's shape (shape
    factors left out are 1: the paper's shapes)."""
    from hairgen import surfaces
    from hairgen.config import Shape

    shape = Shape.model_validate(case["shape"], strict=False)
    at = surfaces.cap_of if point["part"] == "cap" else surfaces.back_of
    return at(shape, point["u"], point["v"]), shape


def surface_samples(mesh, n: int, rng) -> np.ndarray:
    """(n, 3) points drawn uniformly over the surface of a Mesh (faces by area)."""
    area = np.linalg.norm(face_normals(mesh.vertices, mesh.faces), axis=1)
    f = rng.choice(len(mesh.faces), n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return np.einsum("ij,ijk->ik", w, mesh.vertices[mesh.faces[f]])

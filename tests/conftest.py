"""Shared fixtures: small configs and the welded meshes they give (a few thousand faces)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from hairgen.config import Config
from hairgen.mesh import face_normals

# Hypothesis draws the same examples on every run unless asked otherwise, so a CI failure
# reproduces anywhere. HYPOTHESIS_PROFILE=explore draws fresh examples each run and keeps
# failures in the local example database.
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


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


@pytest.fixture
def wavy_config() -> Config:
    return small_config(displacement=WAVY)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def vector_points():
    """(case, point) pairs of tests/vectors/displacement.json: a copy of shared/vectors/, then
    the widened shapes' cases of tests/vectors/make_shape_vectors.py."""
    cases = json.loads((Path(__file__).parent / "vectors" / "displacement.json").read_text())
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


# --- batches (SPEC §9), shared by the local, Dask and review-page tests ------------------------


@pytest.fixture(scope="session")
def grid_batch(tmp_path_factory):
    """The 2×2 grid of tests/batch_fixtures.py built locally on 2 workers: (config, folder)."""
    from hairgen.cli import main
    from tests.batch_fixtures import GRID, write_config

    root = tmp_path_factory.mktemp("grid")
    path = write_config(root, GRID)
    assert main(["batch", str(path), "--out", str(root / "out"), "--workers", "2",
                 "--quiet"]) == 0
    return path, root / "out" / "fam"


@pytest.fixture(scope="session")
def random_batch(tmp_path_factory):
    """The 20-variant random batch built locally on 2 workers: (config, folder)."""
    from hairgen.cli import main
    from tests.batch_fixtures import RANDOM, write_config

    root = tmp_path_factory.mktemp("random")
    path = write_config(root, RANDOM)
    assert main(["batch", str(path), "--out", str(root / "out"), "--workers", "2",
                 "--quiet"]) == 0
    return path, root / "out" / "crowd"


@pytest.fixture(scope="session")
def failing_batch(tmp_path_factory):
    """A 2×2 grid over uv.method whose xatlas variants fail (xatlas's child made to crash):
    (exit status, stderr lines, folder)."""
    import os
    import subprocess
    import sys

    from tests.batch_fixtures import GRID, env, write_config

    root = tmp_path_factory.mktemp("failing")
    text = GRID.replace("    displacement.waves[0].freq: [2.0, 4.5]\n",
                        "    uv.method: [flow, xatlas]\n")
    path = write_config(root, text)
    done = subprocess.run([sys.executable, "-m", "hairgen", "batch", str(path), "--out",
                           str(root / "out"), "--workers", "2", "--quiet"], capture_output=True,
                          text=True, env=env(HAIRGEN_UV_XATLAS_FAULT="segv"))
    return done.returncode, done.stderr.splitlines(), root / "out" / "fam"

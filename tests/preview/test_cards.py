"""The hair cards alpha-tested (SPEC §13): the 13 views, the measures (IoU, coverage, layers,
scalp exposed) and preview_cards.png, on cards made here (quads with a texture whose alpha is
a known pattern), not by the cards stage, so these tests stand on the renderer alone."""

from __future__ import annotations

import io
import itertools
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hairgen import preview
from hairgen.cardset import CardMesh
from hairgen.config import Material, Preview
from hairgen.material import plastic
from hairgen.mesh import Mesh, to_export_frame, vertex_normals
from hairgen.preview import cards, scene
from hairgen.preview.cardgl import CardsGL
from tests.helpers import ROOT

S = 0.1  # metres: a quad's half side


def quad(z: float = 0.0, half: float = S) -> tuple:
    """A square in the plane at height z (design frame), facing +z, uv (0, 0) at (-half, -half)."""
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return v, np.array([[0, 1, 2], [0, 2, 3]]), np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])


def card_mesh(*quads) -> CardMesh:
    """The quads as one level's cards, one card each."""
    offsets = np.cumsum([0] + [len(q[0]) for q in quads])
    v = np.concatenate([q[0] for q in quads])
    f = np.concatenate([q[1] + o for q, o in zip(quads, offsets)])
    m = Mesh(vertices=v, faces=f, normals=np.tile([0.0, 0.0, 1.0], (len(v), 1)),
             uv=np.concatenate([q[2] for q in quads]), uv_faces=f)
    card = np.repeat(np.arange(len(quads), dtype=np.int32), [len(q[0]) for q in quads])
    return CardMesh(mesh=m, root_st=np.zeros((len(v), 2)), card=card)


def plain(q) -> Mesh:
    return Mesh(vertices=q[0], faces=q[1])


def atlas(alpha) -> np.ndarray:
    """An 8 x 8 brown atlas of coverage `alpha` ((8, 8) uint8 or a number)."""
    rgba = np.empty((8, 8, 4), np.uint8)
    rgba[..., :3] = (150, 90, 40)
    rgba[..., 3] = alpha
    return rgba


OPAQUE = atlas(255)
HALF = atlas(np.where(np.arange(8) < 4, 255, 0)[None, :].repeat(8, 0))  # u < 1/2 opaque


@pytest.fixture(scope="module")
def gl():
    try:
        context = CardsGL()
    except preview.PreviewUnavailable as exc:
        pytest.skip(f"no GL here: {exc}")
    context.close()


def view(figures: dict, name: str = "+z") -> dict:
    return figures["views"][name]


# --- the views (plain numpy) -------------------------------------------------------------------


def test_the_thirteen_views_are_the_cubes_axes_each_once():
    d = cards.view_directions()
    assert d.shape == (13, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    axes = {tuple(np.sign(a)) for a in itertools.product((-1, 0, 1), repeat=3) if any(a)}
    lines = {a for a in axes if a > tuple(-x for x in a)}  # one of each antipodal pair
    assert len(lines) == 13
    seen = [tuple(np.sign(np.round(x * np.sqrt(3), 6))) for x in d]
    assert sorted({max(s, tuple(-c for c in s)) for s in seen}) == sorted(lines)
    kinds = sorted(int(np.count_nonzero(np.round(x, 9))) for x in d)
    assert kinds == [1] * 3 + [2] * 6 + [3] * 4  # 3 axes, 6 edges, 4 corners
    # the camera above, or level: never from below the hair
    assert (d[:, 2] >= 0).all()


def test_the_orthographic_view_maps_its_square_and_depth():
    centre, half, depth = np.array([0.1, 0.2, 0.3]), 0.5, 2.0
    for direction in cards.view_directions():
        m = cards.orthographic(direction, centre, half, depth)
        clip = m @ np.append(centre + depth * direction, 1.0)
        assert np.allclose(clip[:3], [0, 0, -1])  # the nearest depth, in the middle
        assert np.allclose(np.abs(np.linalg.det(m[:3, :3])), 1 / (half * half * depth))
        right = m @ np.append(centre + half * np.cross(m[1, :3], direction) / np.linalg.norm(
            m[1, :3]), 1.0)
        assert abs(abs(right[0]) - 1) < 1e-9 or abs(abs(right[1]) - 1) < 1e-9


# --- the alpha test and the measures ----------------------------------------------------------


def test_a_card_exactly_over_the_shell_matches_it(gl):
    (level,) = cards.measure_cards([card_mesh(quad())], OPAQUE, 0.5, plain(quad()))
    assert view(level) == {"iou": 1.0, "coverage": 1.0, "layers_mean": 1.0, "layers_p95": 1.0,
                           "scalp_exposed": 0.0}
    assert level["iou"] == level["iou_min"] == level["coverage"] == 1.0
    assert level["scalp_exposed"] == 0.0
    # edge-on, a flat quad covers nothing: no ratio to speak of
    assert view(level, "+x")["iou"] is None and view(level, "+x")["coverage"] is None


def test_texels_under_the_cutoff_are_not_drawn(gl):
    """Half the texels transparent: half the card drawn, a hole through the rest."""
    (level,) = cards.measure_cards([card_mesh(quad())], HALF, 0.5, plain(quad()))
    top = view(level)
    assert top["iou"] == pytest.approx(0.5, abs=0.01)
    assert top["coverage"] == pytest.approx(0.5, abs=0.01)
    assert top["scalp_exposed"] == pytest.approx(0.5, abs=0.01)
    assert top["layers_mean"] == 1.0
    # which half: the pixels over u < 1/2 (the -x side, the image's left from above)
    with CardsGL() as context:
        mvp = cards.orthographic((0, 0, 1), (0, 0, 0), S, S)
        layers, _ = context.count(mvp, context.geometry(*quad()), context.atlas(HALF), 0.5, 64)
        # the image's top rows are v = 1 (hairgen's UVs, V up, as the files flip them)
        top = atlas(np.where(np.arange(8) < 4, 255, 0)[:, None].repeat(8, 1))
        upper, _ = context.count(mvp, context.geometry(*quad()), context.atlas(top), 0.5, 64)
    drawn = layers > 0
    assert drawn[:, :31].all() and not drawn[:, 33:].any()
    assert (upper[:31] > 0).all() and not (upper[33:] > 0).any()  # +y up the image from above


def test_the_cutoff_decides_what_is_drawn(gl):
    faint = atlas(100)  # coverage 0.39
    shown, hidden = (cards.measure_cards([card_mesh(quad())], faint, cutoff, plain(quad()))[0]
                     for cutoff in (0.3, 0.5))
    assert view(shown)["coverage"] == 1.0 and view(shown)["scalp_exposed"] == 0.0
    assert view(hidden)["coverage"] == 0.0 and view(hidden)["scalp_exposed"] == 1.0
    assert view(hidden)["iou"] == 0.0 and view(hidden)["layers_mean"] is None


def test_two_stacked_cards_are_two_layers(gl):
    levels = cards.measure_cards([card_mesh(quad(0.0), quad(0.01)), card_mesh(quad(0.0))],
                                 OPAQUE, 0.5, plain(quad()))
    two, one = (view(level) for level in levels)
    assert (two["layers_mean"], two["layers_p95"]) == (2.0, 2.0)
    assert (one["layers_mean"], one["layers_p95"]) == (1.0, 1.0)
    assert two["iou"] == one["iou"] == 1.0
    # both faces of a card are drawn: seen from any side above, as many layers
    for name, figures in levels[0]["views"].items():
        if figures["layers_mean"] is not None:
            assert figures["layers_p95"] == 2.0, name


def test_the_scalp_is_exposed_where_no_card_lies_before_it(gl):
    card = card_mesh(quad(0.0))
    under, before = plain(quad(-0.05)), plain(quad(0.05))
    (half,) = cards.measure_cards([card], HALF, 0.5, plain(quad()), scalp=under)
    assert view(half)["scalp_exposed"] == pytest.approx(0.5, abs=0.01)
    (full,) = cards.measure_cards([card], OPAQUE, 0.5, plain(quad()), scalp=under)
    assert view(full)["scalp_exposed"] == 0.0
    # a card behind the scalp (inside the head) hides nothing, though it covers the shell
    (sunk,) = cards.measure_cards([card_mesh(quad(-0.08))], OPAQUE, 0.5, plain(quad()),
                                  scalp=under)
    assert view(sunk)["coverage"] == 1.0 and view(sunk)["scalp_exposed"] == 1.0
    # a card on the scalp covers it
    (on,) = cards.measure_cards([card_mesh(quad(-0.05))], OPAQUE, 0.5, plain(quad()),
                                scalp=under)
    assert view(on)["scalp_exposed"] == 0.0
    # a scalp in front of the shell's near side is a face: not exposed, whatever the cards
    (face,) = cards.measure_cards([card], atlas(0), 0.5, plain(quad()), scalp=before)
    assert view(face)["scalp_exposed"] == 0.0 and view(face)["coverage"] == 0.0


def grid(k: int = 101, half: float = S) -> Mesh:
    """quad()'s square as a k x k grid of vertices, 2 (k - 1)² faces."""
    x = np.linspace(-half, half, k)
    v = np.stack([np.repeat(x, k), np.tile(x, k), np.zeros(k * k)], axis=1)
    i = np.arange(k * k).reshape(k, k)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    return Mesh(vertices=v, faces=np.concatenate([np.stack([a, b, c], 1),
                                                  np.stack([a, c, d], 1)]))


def test_clustering_merges_vertices_within_a_cell_and_drops_collapsed_faces():
    shell = grid()
    cell = 0.005
    merged, faces = cards.clustered(shell.vertices, shell.faces, cell)
    assert len(merged) < len(shell.vertices) and 0 < len(faces) < len(shell.faces)
    assert np.all((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
                  & (faces[:, 0] != faces[:, 2]))
    # every merged vertex is the mean of one cell's: within a cell's diagonal of an original
    gap = np.linalg.norm(merged[:, None, :] - shell.vertices[None, :, :], axis=2).min(axis=1)
    assert gap.max() <= cell * np.sqrt(3.0)
    assert cards.clustered(shell.vertices, shell.faces, 1e-9)[1].shape == shell.faces.shape


def test_a_dense_shell_is_measured_as_its_shape(gl):
    """A shell of more faces than DENSE times a view's pixels is drawn clustered: the figures
    those of the same square in two triangles, but for its open border moved in by at most
    half a cell (a quarter of a pixel)."""
    dense, coarse = (cards.measure_cards([card_mesh(quad())], OPAQUE, 0.5, shell, size=64)[0]
                     for shell in (grid(), plain(quad())))
    assert len(grid().faces) > cards.DENSE * 64 * 64
    assert coarse["iou"] == 1.0
    assert dense["iou"] >= 0.99 and abs(dense["coverage"] - 1.0) <= 0.01


def test_the_measures_are_the_same_each_time(gl):
    meshes = [card_mesh(quad(0.0), quad(0.01, 0.07)), card_mesh(quad(0.0, 0.08))]
    first = cards.measure_cards(meshes, HALF, 0.5, plain(quad()))
    assert cards.measure_cards(meshes, HALF, 0.5, plain(quad())) == first
    assert set(first[0]["views"]) == set(cards.VIEWS)


# --- preview_cards.png --------------------------------------------------------------------------


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG" and image.mode == "RGB"
    return np.asarray(image).astype(float)


def hair(img: np.ndarray) -> np.ndarray:
    return np.abs(img - 255 * np.array(scene.BACKGROUND)).max(axis=2) > 3


def dome(rings: int = 24, segments: int = 64) -> Mesh:
    """A hemisphere of radius 0.1 m, crown up (design frame), as a grid with smooth normals."""
    u, v = np.meshgrid(np.linspace(0, 1, segments + 1), np.linspace(0, 1, rings + 1),
                       indexing="ij")
    points = 0.1 * np.stack([np.sin(np.pi * v / 2) * np.cos(2 * np.pi * u),
                             np.sin(np.pi * v / 2) * np.sin(2 * np.pi * u),
                             np.cos(np.pi * v / 2)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(rings), indexing="ij")
    a = (i * (rings + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + rings + 2], 1),
                            np.stack([a, a + rings + 2, a + rings + 1], 1)])
    keep = np.linalg.norm(np.cross(points[faces[:, 1]] - points[faces[:, 0]],
                                   points[faces[:, 2]] - points[faces[:, 0]]), axis=1) > 1e-14
    faces = faces[keep]
    return Mesh(vertices=points, faces=faces, normals=vertex_normals(points, faces),
                uv=np.stack([u.ravel(), v.ravel()], 1), uv_faces=faces)


def test_the_preview_is_framed_as_preview_png_is(gl):
    """An opaque card shaped as the shell covers the pixels the shell's preview.png does."""
    shell = dome()
    shaped = CardMesh(mesh=shell, root_st=np.zeros((len(shell.vertices), 2)),
                      card=np.zeros(len(shell.vertices), np.int32))
    for head in (False, True):
        cfg = Preview(width=160, height=128, view="three-quarter-back", head=head)
        png = cards.render_cards(shaped, OPAQUE, 0.5, shell, cfg)
        shown = pixels(png)
        assert shown.shape == (128, 160, 3)
        assert np.allclose(shown[0, 0], 255 * np.array(scene.BACKGROUND), atol=1)
        mine = hair(shown)
        theirs = hair(pixels(preview.render(to_export_frame(shell), plastic(Material()), cfg)))
        assert (mine & theirs).sum() / (mine | theirs).sum() > 0.97
        # the texture's brown, not the grey of the background or the head
        assert (shown[mine][:, 0] > shown[mine][:, 2] + 10).mean() > 0.9


def test_the_preview_differs_where_the_alpha_does(gl):
    shell = plain(quad())
    cfg = Preview(width=96, height=96, view="back", head=False)  # the halves side by side
    opaque, half = (pixels(cards.render_cards(card_mesh(quad()), rgba, 0.5, shell, cfg))
                    for rgba in (OPAQUE, HALF))
    assert hair(half).sum() == pytest.approx(hair(opaque).sum() / 2, rel=0.1)
    assert not (hair(half) & ~hair(opaque)).any()  # the transparent half drawn nowhere new
    assert np.array_equal(half[hair(half)], opaque[hair(half)])  # the same light where drawn


def test_the_preview_is_the_same_bytes_each_time(gl):
    cfg = Preview(width=64, height=64)
    args = (card_mesh(quad(), quad(0.02, 0.05)), HALF, 0.5, plain(quad()), cfg)
    assert cards.render_cards(*args) == cards.render_cards(*args)


@pytest.mark.subprocess
def test_the_preview_worker_draws_the_cards_as_this_process_does(gl):
    """preview_cards.png from the worker, between two renders of preview.png: the same bytes
    as here, and the worker's pyrender unharmed by the cards' own GL context."""
    shell = dome()
    shaped = CardMesh(mesh=shell, root_st=np.zeros((len(shell.vertices), 2)),
                      card=np.zeros(len(shell.vertices), np.int32))
    cfg = Preview(width=96, height=80, view="three-quarter-back")
    brown, exported = plastic(Material()), to_export_frame(shell)
    with preview.PreviewWorker(cfg) as worker:
        before = worker.render(exported, brown, cfg)
        worker.submit_cards(shaped, HALF, 0.5, shell, cfg)
        png = worker.result()
        after = worker.render(exported, brown, cfg)
    assert png == cards.render_cards(shaped, HALF, 0.5, shell, cfg)
    assert before == after == preview.render(exported, brown, cfg)


@pytest.mark.subprocess
def test_the_builds_preview_job_writes_the_cards_after_the_shells(gl):
    """`timing.PreviewJob.cards`, as the pipeline calls it after collecting preview.png."""
    from hairgen.timing import PreviewJob, Timer

    shell = dome()
    shaped = CardMesh(mesh=shell, root_st=np.zeros((len(shell.vertices), 2)),
                      card=np.zeros(len(shell.vertices), np.int32))
    cfg, brown = Preview(width=64, height=64), plastic(Material())
    with preview.PreviewWorker(cfg) as worker:
        job = PreviewJob(worker, brown, cfg, Timer(None))
        job.submit(shell)
        assert job.collect() is not None
        png = job.cards(shell, shaped, HALF, 0.5)
    assert png == cards.render_cards(shaped, HALF, 0.5, shell, cfg, ambient=brown.ka)
    assert job.report["cards"] == {"status": "written", "file": "preview_cards.png"}
    assert "preview cards" in job.timer.stages


# --- without OpenGL: in a fresh interpreter, where the libraries do not load ------------------

SCRIPT = textwrap.dedent("""
    import numpy as np
    from hairgen.config import Preview
    from hairgen.mesh import Mesh
    from hairgen.cardset import CardMesh
    from hairgen.preview import cards
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.0]])
    m = Mesh(vertices=v, faces=[[0, 1, 2]], uv=v[:, :2], uv_faces=[[0, 1, 2]])
    c = CardMesh(mesh=m, root_st=np.zeros((3, 2)), card=np.zeros(3, np.int32))
    rgba = np.full((4, 4, 4), 255, np.uint8)
    print(cards.measure_cards([c], rgba, 0.5, m), cards.render_cards(c, rgba, 0.5, m,
          Preview(width=32, height=32, head=False)))
    print(cards.unavailable())
""")


@pytest.mark.subprocess
def test_without_egl_there_are_no_measures_and_no_preview(tmp_path):
    libs = tmp_path / "libs"
    libs.mkdir()
    (libs / "libEGL.so.1").write_bytes(b"")
    environ = dict(os.environ, LD_LIBRARY_PATH=str(libs), PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=environ, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # the library never prints
    first, reason = done.stdout.splitlines()
    assert first == "None None"
    assert reason.startswith("no OpenGL for the cards: EGL: ") and "install libegl1" in reason
    assert len(reason) <= 200

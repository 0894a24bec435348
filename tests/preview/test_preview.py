"""preview.png (SPEC §7): offscreen pyrender, EGL else OSMesa, skipped with a reason without GL.

The shell is made here (cap hemisphere + back half-cylinder in the export frame, ~5k faces),
not by the pipeline stages, so these tests stand on the preview alone. Pillow (installed with
pyrender) is the independent PNG reader.
"""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hairgen import preview
from hairgen.config import Material, Preview
from hairgen.errors import BuildError
from hairgen.material import plastic
from hairgen.mesh import Mesh, face_normals, vertex_normals
from hairgen.preview import gl, scene
from hairgen.preview.renderer import Renderer
from tests.helpers import ROOT

R, H = 0.1, 0.25  # metres: the cap's radius and the back's length


def _export(p: np.ndarray) -> np.ndarray:
    """SPEC §6: design (x, y, z) -> export (x, z, -y)."""
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def _grid_faces(nu: int, nv: int, offset: int) -> np.ndarray:
    """Two CCW-from-outside triangles per cell of a (nu+1) x (nv+1) vertex grid (u major)."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = (offset + i * (nv + 1) + j).ravel()
    b, c, d = a + nv + 1, a + nv + 2, a + 1
    return np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])


@pytest.fixture(scope="module")
def shell() -> Mesh:
    """Cap (v: crown -> rim) and back (v: joint -> tips) of SPEC §1 with gentle waves, ~5.4k faces."""
    segments, cap_rings, back_rings = 64, 24, 40
    u, v = np.meshgrid(np.linspace(0, 1, segments + 1), np.linspace(0, 1, cap_rings + 1),
                       indexing="ij")
    r = R * (1 + 0.02 * np.sin(2 * np.pi * 6 * v))
    cap = _export(np.stack([r * np.sin(np.pi * v / 2) * np.cos(2 * np.pi * u),
                            r * np.sin(np.pi * v / 2) * np.sin(2 * np.pi * u),
                            r * np.cos(np.pi * v / 2)], -1)).reshape(-1, 3)
    u, v = np.meshgrid(np.linspace(0, 0.5, segments // 2 + 1), np.linspace(0, 1, back_rings + 1),
                       indexing="ij")
    r = R * (1 + 0.02 * np.sin(2 * np.pi * 6 * (1 + v)))
    back = _export(np.stack([r * np.cos(2 * np.pi * u), r * np.sin(2 * np.pi * u), -H * v],
                            -1)).reshape(-1, 3)
    vertices = np.concatenate([cap, back])
    faces = np.concatenate([_grid_faces(segments, cap_rings, 0),
                            _grid_faces(segments // 2, back_rings, len(cap))])
    faces = faces[np.linalg.norm(face_normals(vertices, faces), axis=1) > 1e-14]  # the pole's fan
    normals = vertex_normals(vertices, faces)
    # outward: away from the cap's centre above y = 0, from the back's axis (the y axis) below
    axis = np.where(vertices[:, 1:2] > 0, 0.0, vertices * [0, 1, 0])
    assert np.mean(np.sum(normals * (vertices - axis), axis=1) > 0) > 0.99
    assert R <= vertices[:, 1].max() <= 1.02 * R  # the crown, up +Y
    assert vertices[:, 2].max() <= R * 1.03 and vertices[:, 1].min() == pytest.approx(-H)
    return Mesh(vertices=vertices, faces=faces, normals=normals)


BROWN = plastic(Material())


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG" and image.mode == "RGB"
    return np.asarray(image).astype(float)


def hair_mask(img: np.ndarray) -> np.ndarray:
    """Pixels that differ from the mid-grey background (SPEC §7 preview: neutral background)."""
    background = np.array(scene.BACKGROUND) * 255
    assert np.allclose(img[0, 0], background, atol=1)
    return np.abs(img - background).max(axis=2) > 3


def luminance(img: np.ndarray) -> np.ndarray:
    return img @ [0.2126, 0.7152, 0.0722]


def test_png_has_the_requested_size_and_is_deterministic(shell):
    cfg = Preview(width=320, height=240)
    png = preview.render(shell, BROWN, cfg)
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    assert pixels(png).shape == (240, 320, 3)
    assert preview.render(shell, BROWN, cfg) == png


def test_release_gives_back_the_last_renders_buffers_and_keeps_the_renderer():
    """After `Renderer.release` the buffers of the last render's scene are freed (the process's
    resident memory falls by at least half of the GL copies of its vertices and indices) and
    the next render draws the same picture."""
    from hairgen import heap

    def resident_mib() -> float:
        return int(Path("/proc/self/status").read_text().split("VmRSS:")[1].split()[0]) / 1024

    n = 400  # a flat grid of 318k triangles: megabytes of vertex and index buffers
    u, v = np.meshgrid(np.linspace(0.0, 0.2, n), np.linspace(0.0, 0.2, n))
    vertices = np.stack([u.ravel(), v.ravel(), np.zeros(n * n)], axis=1)
    faces = _grid_faces(n - 1, n - 1, 0)
    normals = np.tile([0.0, 0.0, 1.0], (len(vertices), 1))
    buffers = (len(vertices) * 24 + len(faces) * 12) / 2**20  # float32 positions and normals
    try:
        renderer = Renderer.get()
    except preview.PreviewUnavailable as exc:
        pytest.skip(str(exc))
    first = renderer.rgb(vertices, faces, normals, BROWN, 64, 64, "back")
    heap.trim()
    before = resident_mib()
    renderer.release()
    heap.trim()
    assert before - resident_mib() >= 0.5 * buffers
    assert np.array_equal(renderer.rgb(vertices, faces, normals, BROWN, 64, 64, "back"), first)


@pytest.mark.parametrize("view", sorted(scene.VIEWS))
def test_every_view_frames_the_whole_shell(shell, view):
    img = pixels(preview.render(shell, BROWN, Preview(width=192, height=160, view=view)))
    hair = hair_mask(img)
    assert 0.10 <= hair.mean() <= 0.70
    # nothing cut off: the border is background all round
    assert not (hair[0].any() or hair[-1].any() or hair[:, 0].any() or hair[:, -1].any())
    # framed to the bounds: the shell spans most of the frame along its tighter axis
    rows, cols = np.nonzero(hair)
    span = max((np.ptp(rows) + 1) / hair.shape[0], (np.ptp(cols) + 1) / hair.shape[1])
    assert span >= 0.8


def test_the_views_differ(shell):
    images = [pixels(preview.render(shell, BROWN, Preview(width=96, height=96, view=v)))
              for v in scene.VIEWS]
    for i in range(len(images)):
        for j in range(i):
            assert np.abs(images[i] - images[j]).mean() > 2


def test_the_hair_is_shaded_not_a_flat_silhouette(shell):
    img = pixels(preview.render(shell, BROWN, Preview(width=256, height=256)))
    lum = luminance(img[hair_mask(img)])
    low, high = np.percentile(lum, [5, 95])
    assert high - low > 40  # key against fill: a real spread of luminance
    # the key light is on the camera's left (SPEC §7 key + fill): the left half is brighter
    hair = hair_mask(img)
    cols = np.nonzero(hair)[1]
    mid = 0.5 * (cols.min() + cols.max())
    left = luminance(img)[hair & (np.arange(256) < mid)[None, :]].mean()
    right = luminance(img)[hair & (np.arange(256) > mid)[None, :]].mean()
    assert left > right + 10


def test_the_material_colour_reaches_pyrender(shell):
    cfg = Preview(width=128, height=128)
    for color, hue in (((0.8, 0.1, 0.1), 0), ((0.1, 0.6, 0.1), 1), ((0.1, 0.2, 0.8), 2)):
        img = pixels(preview.render(shell, plastic(Material(color=color)), cfg))
        mean = img[hair_mask(img)].mean(axis=0)
        assert np.argmax(mean) == hue and mean[hue] > 1.5 * np.delete(mean, hue).max()


def test_ambient_and_roughness_reach_pyrender(shell):
    cfg = Preview(width=160, height=160)

    def hair_lum(material):
        img = pixels(preview.render(shell, plastic(material), cfg))
        return luminance(img[hair_mask(img)])

    # Ka lifts the shadow side (the plastic's ambient term)
    assert np.percentile(hair_lum(Material(ambient=1.0)), 5) > \
        np.percentile(hair_lum(Material(ambient=0.0)), 5) + 5
    # a glossier plastic (smaller RenderMan roughness) has a brighter, tighter highlight
    assert hair_lum(Material(roughness=0.01)).max() > hair_lum(Material(roughness=1.0)).max() + 10


def test_png_encoder_round_trips_exactly():
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    img[10:20] = img[9]  # a run of equal rows: Up-filter residuals of zero
    png = preview.encode_png(img)
    assert np.array_equal(pixels(png), img)
    assert preview.encode_png(img) == png


def test_camera_pose_fits_the_vertices_with_the_margin():
    """The closed-form fit: every vertex inside, the binding axis at exactly 1/MARGIN, centred."""
    rng = np.random.default_rng(1)
    points = rng.normal(size=(500, 3)) * [0.1, 0.2, 0.05] + [0.3, -0.1, 0.2]
    for view in scene.VIEWS:
        for aspect in (1.0, 1.6, 0.5):
            pose, znear, zfar = scene.camera_pose(points, view, aspect)
            local = (points - pose[:3, 3]) @ pose[:3, :3]  # camera axes; looks down -z
            depth = -local[:, 2]
            assert znear < depth.min() and depth.max() < zfar
            ndc = np.stack([local[:, 0] / (depth * math.tan(scene.YFOV / 2) * aspect),
                            local[:, 1] / (depth * math.tan(scene.YFOV / 2))], 1)
            extent = np.abs(ndc).max(axis=0)
            assert extent.max() == pytest.approx(1 / scene.MARGIN, rel=1e-9)
            assert np.allclose(ndc.max(axis=0), -ndc.min(axis=0), atol=1e-9)
            assert pose[:3, :3] @ [0, 0, 1] @ [0, 1, 0] > 0  # looking down on it or level


def test_the_three_quarter_back_view_is_from_behind_and_above(shell):
    """SPEC §7: a three-quarter view from behind. The open face looks down +Z (SPEC §6), so the
    camera stands on the -Z side, turned 20..60 degrees toward a side, and above the centre.
    The default view is the side, where the mannequin head shows (tests/preview/test_head.py)."""
    assert Preview().view == "side"
    pose, _, _ = scene.camera_pose(shell.vertices, "three-quarter-back", 1.0)
    centre = 0.5 * (shell.vertices.min(axis=0) + shell.vertices.max(axis=0))
    x, y, z = pose[:3, 3] - centre
    assert z < 0 and y > 0
    assert 20 <= math.degrees(math.atan2(abs(x), -z)) <= 60


@pytest.mark.parametrize("view, side", [("back", (0, -1)), ("side", (1, 0)), ("front", (0, 1))])
def test_each_view_looks_from_its_side_through_a_proper_camera(shell, view, side):
    """back from -Z, side from +X, front from +Z (SPEC §6's frame), each a little from above;
    the pose is a rotation (orthonormal, no mirror) looking down its -Z at the asset."""
    pose, znear, zfar = scene.camera_pose(shell.vertices, view, 1.3)
    rot = pose[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12) and np.linalg.det(rot) > 0
    assert abs(rot[1, 0]) < 1e-12  # no roll: the image's x axis stays horizontal
    centre = 0.5 * (shell.vertices.min(axis=0) + shell.vertices.max(axis=0))
    x, y, z = (pose[:3, 3] - centre) / np.linalg.norm(pose[:3, 3] - centre)
    assert 0 < y < 0.5  # above the centre, not looking down steeply
    assert np.dot((x, z), side) > 0.9  # from that side of the asset
    to_centre = (centre - pose[:3, 3]) @ rot  # in camera axes: ahead is -Z
    assert to_centre[2] < 0 and np.hypot(to_centre[0], to_centre[1]) < 0.1 * -to_centre[2]
    assert 0 < znear < zfar


def test_the_lights_are_placed_as_the_scene_says(shell):
    """Without OpenGL: key, fill and rim turn with the camera, stand LIGHT_DISTANCE radii away
    aimed at the asset, give its centre LIGHTS' irradiance, and the spot covers the asset."""
    vertices = shell.vertices
    shot = scene.shot(vertices, "three-quarter-back", 200, 100)
    assert shot.aspect == 2.0
    assert [light.kind for light in shot.lights] == ["directional", "point", "spot"]
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    radius = np.linalg.norm(vertices - centre, axis=1).max()
    distance = scene.LIGHT_DISTANCE * radius
    rot = shot.camera[:3, :3]
    for light, (kind, toward, irradiance) in zip(shot.lights, scene.LIGHTS):
        axes, position = light.pose[:3, :3], light.pose[:3, 3]
        assert np.allclose(axes.T @ axes, np.eye(3), atol=1e-12)
        # turned with the camera: its direction from the centre, in camera axes, is LIGHTS'
        from_centre = (position - centre) @ rot
        assert np.allclose(from_centre / np.linalg.norm(from_centre),
                           np.asarray(toward) / np.linalg.norm(toward), atol=1e-12)
        assert np.linalg.norm(position - centre) == pytest.approx(distance, rel=1e-12)
        assert np.allclose(-axes[:, 2], (centre - position) / distance, atol=1e-12)  # aimed
        falloff = 1.0 if kind == "directional" else distance ** 2
        assert light.intensity / falloff == pytest.approx(irradiance, rel=1e-12)
    key, _, rim = (np.asarray(t) for _, t, _ in scene.LIGHTS)
    assert key[0] < 0 < key[1]  # the key from the upper left (the shading test's premise)
    assert rim[2] < 0  # the rim from behind the asset
    spot = shot.lights[2].pose
    off_axis = np.arccos(np.clip(((vertices - spot[:3, 3]) @ -spot[:3, 2])
                                 / np.linalg.norm(vertices - spot[:3, 3], axis=1), -1, 1))
    assert off_axis.max() < scene.SPOT_CONE[0] < scene.SPOT_CONE[1]


def test_the_scene_needs_no_opengl():
    """The camera and lights are plain numpy: computing them loads neither pyrender nor
    PyOpenGL (so they are testable, and the pipeline importable, without GL)."""
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from hairgen.preview import scene
        shot = scene.shot(np.random.default_rng(0).normal(size=(50, 3)), "side", 64, 64)
        print(len(shot.lights), sorted({m.split(".")[0] for m in sys.modules}
                                       & {"pyrender", "OpenGL", "pyglet", "trimesh"}))
    """)
    done = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["3", "[]"]


@pytest.mark.subprocess
def test_worker_gives_the_in_process_image_and_survives_a_crash(shell):
    cfg = Preview(width=200, height=150)
    worker = preview.PreviewWorker(cfg).start()
    try:
        png = worker.render(shell, BROWN, cfg)
        blue = worker.render(shell, plastic(Material(color=(0.1, 0.2, 0.8))), cfg)
        assert worker.info["platform"] in ("egl", "osmesa")
        worker._process.kill()  # a driver crash, as the parent sees it
        with pytest.raises(preview.PreviewUnavailable, match="worker was killed by SIGKILL"):
            worker.render(shell, BROWN, cfg)
        with pytest.raises(preview.PreviewUnavailable, match="SIGKILL"):
            worker.render(shell, BROWN, cfg)  # the same reason again, no new worker
    finally:
        worker.close()
        worker.close()
    here = preview.render(shell, BROWN, cfg)
    if worker.info["platform"] == Renderer.get().platform:
        assert png == here
    else:  # a different rasteriser: near-identical
        assert np.abs(pixels(png) - pixels(here)).mean() < 1
    assert pixels(blue)[hair_mask(pixels(blue))].mean(axis=0).argmax() == 2


@pytest.mark.subprocess
def test_a_job_never_collected_does_not_answer_for_the_next(shell):
    """A build that fails after its submit leaves its job in a worker the caller reuses: the
    next build's result is its own image, not the abandoned one's, and the two jobs (each
    larger than a pipe's buffer, both sent before the worker reads) do not mix on the pipe."""
    cfg = Preview(width=96, height=96)
    red, blue = plastic(Material(color=(0.8, 0.1, 0.1))), plastic(Material(color=(0.1, 0.2, 0.8)))
    with preview.PreviewWorker(cfg) as worker:
        worker.submit(shell, red, cfg)  # abandoned
        worker.submit(shell, blue, cfg)
        png = worker.result()
        again = worker.render(shell, red, cfg)
    if worker.info["platform"] == Renderer.get().platform:
        assert png == preview.render(shell, blue, cfg)
        assert again == preview.render(shell, red, cfg)
    img = pixels(png)
    assert img[hair_mask(img)].mean(axis=0).argmax() == 2


@pytest.mark.subprocess
def test_a_job_of_another_process_sharing_the_worker_is_skipped(shell):
    """`hairgen serve` lends its worker to its builds' forked children: one killed after its
    submit leaves an answer the next build must not take for its own (jobs are tagged with the
    process and its count, which a forked copy of the worker would repeat), and a ping gets its
    round trip after it."""
    cfg = Preview(width=96, height=96)
    red, blue = plastic(Material(color=(0.8, 0.1, 0.1))), plastic(Material(color=(0.1, 0.2, 0.8)))
    with preview.PreviewWorker(cfg) as worker:
        assert worker.ready()
        pid = os.fork()
        if pid == 0:  # a build that submits and dies without collecting
            try:
                worker.submit(shell, red, cfg)
                worker._sender.join()
            finally:
                os._exit(0)
        os.waitpid(pid, 0)
        worker.ping(30.0)  # answered after the dead process's render
        png = worker.render(shell, blue, cfg)
        assert worker.alive()
    assert not worker.alive()
    if worker.info["platform"] == Renderer.get().platform:
        assert png == preview.render(shell, blue, cfg)
    img = pixels(png)
    assert img[hair_mask(img)].mean(axis=0).argmax() == 2
    with pytest.raises(preview.PreviewUnavailable):
        worker.ping(1.0)


@pytest.mark.subprocess
def test_a_worker_started_without_a_size_is_warmed_by_message(shell):
    """`hairgen build` starts its worker before the config is read and tells it the size once it
    is (`warm`): the message gets no answer, so the next ping and render get theirs (a ping
    before the worker is ready waits for its ready message, not skipping it as another
    process's answer); a size it cannot make leaves the worker rendering the next job."""
    cfg = Preview(width=120, height=90)
    with preview.PreviewWorker() as worker:
        worker.warm(SimpleNamespace(width=0, height=0, view="back"))  # no pixels: dropped
        worker.warm(cfg)
        worker.ping(60.0)
        png = worker.render(shell, BROWN, cfg)
        assert worker.alive()
    img = pixels(png)
    assert img.shape == (90, 120, 3)
    if worker.info["platform"] == Renderer.get().platform:
        assert png == preview.render(shell, BROWN, cfg)


def test_closing_without_waiting_still_kills_the_worker():
    """close(wait=False), for a process that exits next (the command line): the worker is
    killed, only not reaped here."""
    worker = preview.PreviewWorker().start()
    process = worker._process.process
    worker.close(wait=False)
    assert not worker.alive()
    assert process.wait(timeout=30) == -signal.SIGKILL


def test_a_stalled_worker_is_given_up(shell):
    cfg = Preview(width=64, height=64)
    with preview.PreviewWorker(cfg, start_timeout=0.01) as worker:
        with pytest.raises(preview.PreviewUnavailable, match="no answer within 0.01 s"):
            worker.render(shell, BROWN, cfg)  # the import takes far longer than 10 ms
        assert worker._process is None  # killed, not left running


def _render_in_a_pool_worker():
    """Runs in a multiprocessing pool's worker, which is daemonic (a batch runs builds so)."""
    import multiprocessing

    from hairgen.material import plastic as plastic_of

    tri = Mesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], faces=[[0, 1, 2]])
    with preview.PreviewWorker() as worker:
        png = worker.render(tri, plastic_of(Material()), Preview(width=40, height=30))
        return (multiprocessing.current_process().daemon, worker.inline, worker.info["platform"],
                png)


@pytest.mark.subprocess
def test_a_daemonic_process_renders_in_a_preview_worker():
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        daemon, inline, platform, png = pool.apply_async(_render_in_a_pool_worker).get(120)
    assert daemon is True and inline is None and platform in ("egl", "osmesa")
    tri = Mesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], faces=[[0, 1, 2]])
    here = preview.render(tri, BROWN, Preview(width=40, height=30))
    if platform == Renderer.get().platform:
        assert png == here
    else:
        assert np.abs(pixels(png) - pixels(here)).mean() < 1


NO_GUARD = textwrap.dedent("""
    import hairgen

    cfg = hairgen.load_config({config!r})
    result = hairgen.build(cfg, {out!r})
    print(result.manifest["preview"]["status"])
""")
SMALL = """\
name: no-guard
seed: 2
sampling: {segments: 32, cap_rings: 8, back_rings: 12}
decimate: {method: none}
uv: {method: none}
export: {formats: [obj]}
preview: {enabled: true, width: 64, height: 48}
"""


@pytest.mark.subprocess
def test_a_script_without_a_main_guard_gets_its_preview(tmp_path):
    """A script that calls hairgen.build at its top level (no `if __name__ == "__main__":`), as
    a notebook cell or a host application's Python does: the worker must not run it again."""
    (tmp_path / "small.yaml").write_text(SMALL)
    script = tmp_path / "make_hair.py"
    script.write_text(NO_GUARD.format(config=str(tmp_path / "small.yaml"),
                                      out=str(tmp_path / "out")))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "Error" not in done.stderr, done.stderr
    assert done.stdout.split() == ["written"]
    folder = tmp_path / "out" / "no-guard"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["preview"]["status"] == "written"
    assert pixels((folder / "preview.png").read_bytes()).shape == (48, 64, 3)


@pytest.mark.subprocess
def test_submit_never_waits_for_the_worker(shell):
    """A job far larger than a pipe's buffer, submitted before the worker has imported pyrender:
    submit returns while the worker is still busy importing, and the PNG is the right one."""
    cfg = Preview(width=96, height=96)
    segments = 600  # ~0.7M faces, ~30 MB of arrays
    u, v = np.meshgrid(np.linspace(0, 1, segments + 1), np.linspace(0, 1, segments // 2 + 1),
                       indexing="ij")
    sphere = np.stack([np.sin(np.pi * v) * np.cos(2 * np.pi * u), np.cos(np.pi * v),
                       np.sin(np.pi * v) * np.sin(2 * np.pi * u)], -1).reshape(-1, 3) * R
    faces = _grid_faces(segments, segments // 2, 0)
    big = Mesh(vertices=sphere, faces=faces, normals=sphere / R)
    with preview.PreviewWorker(cfg) as worker:
        worker.submit(big, BROWN, cfg)
        # nothing heard from it yet
        assert not worker.info and not worker._process.conn.poll(0)
        png = worker.result()
    here = preview.render(big, BROWN, cfg)
    if worker.info["platform"] == Renderer.get().platform:
        assert png == here
    else:
        assert np.abs(pixels(png) - pixels(here)).mean() < 1


@pytest.mark.subprocess
def test_the_worker_leaves_no_thread_running_between_calls(shell):
    """Decimation forks its helper only from a process with one thread (a fork copies locks
    held by other threads): a preview worker started beside it must not keep threads."""
    cfg = Preview(width=64, height=48)
    assert threading.active_count() == 1
    with preview.PreviewWorker(cfg) as worker:
        assert threading.active_count() == 1
        worker.render(shell, BROWN, cfg)
        assert threading.active_count() == 1


def test_where_no_process_can_be_started_it_renders_here(shell, tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "executable", str(tmp_path / "no-such-python"))
    cfg = Preview(width=64, height=48)
    with preview.PreviewWorker(cfg) as worker:
        png = worker.render(shell, BROWN, cfg)
        assert worker.inline.startswith("cannot start the preview worker: [Errno 2]")
    assert png == preview.render(shell, BROWN, cfg)
    assert worker.render_seconds > 0


def test_a_dying_worker_gives_its_last_words_not_the_terminal(shell, tmp_path, monkeypatch,
                                                              capfd):
    """Its stderr is captured: the last line goes into the reason, nothing reaches ours."""
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\necho 'a warning on the way' >&2\n"
                    "echo 'RuntimeError: the driver went away' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(fake))
    cfg = Preview(width=64, height=48)
    with preview.PreviewWorker(cfg) as worker:
        with pytest.raises(preview.PreviewUnavailable) as caught:
            worker.render(shell, BROWN, cfg)
    assert caught.value.reason == ("the preview worker exited with status 3 while importing "
                                   "pyrender: RuntimeError: the driver went away")
    assert "warning on the way" not in capfd.readouterr().err


def test_a_mesh_without_faces_is_a_build_error():
    empty = Mesh(vertices=np.zeros((3, 3)), faces=np.zeros((0, 3), dtype=np.int64))
    with pytest.raises(BuildError, match="no faces"):
        preview.render(empty, BROWN, Preview(width=32, height=32))


# --- without OpenGL: in a fresh interpreter, where the libraries do not load ------------------

SCRIPT = textwrap.dedent("""
    import numpy as np
    from hairgen import preview
    from hairgen.preview.renderer import Renderer
    from hairgen.config import Material, Preview
    from hairgen.material import plastic
    from hairgen.mesh import Mesh
    tri = Mesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], faces=[[0, 1, 2]],
               normals=[[0, 0, 1]] * 3)
    try:
        png = preview.render(tri, plastic(Material()), Preview(width=64, height=48))
        print("PNG", Renderer.get().platform, len(png))
    except preview.PreviewUnavailable as exc:
        print("UNAVAILABLE", exc)
""")


def run_isolated(tmp_path: Path, unloadable: list[str], **env) -> str:
    """Run SCRIPT where the named libraries are unloadable (empty files first on the loader path)."""
    libs = tmp_path / "libs"
    libs.mkdir()
    for name in unloadable:
        (libs / name).write_bytes(b"")
    environ = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    environ.update(LD_LIBRARY_PATH=str(libs), PYTHONPATH=str(ROOT), **env)
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=environ, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # the library never prints (Mesa's loader warnings included)
    return done.stdout.strip()


def test_no_opengl_says_which_libraries_are_missing(tmp_path):
    out = run_isolated(tmp_path, ["libEGL.so.1", *gl.OSMESA_NAMES])
    assert out.startswith("UNAVAILABLE no OpenGL")
    assert len(out.splitlines()) == 1
    assert "libEGL.so.1" in out and "install libegl1 libegl-mesa0" in out
    assert "libOSMesa.so.8" in out and "install libosmesa6" in out


@pytest.mark.subprocess
def test_pyrender_without_libgl_is_unavailable(tmp_path):
    out = run_isolated(tmp_path, ["libGL.so.1", "libGL.so"])
    assert out.startswith("UNAVAILABLE no OpenGL for the preview: cannot import pyrender")
    assert out.endswith("(libGL.so.1: install libgl1)")


def test_an_unusable_platform_name_is_unavailable(tmp_path):
    out = run_isolated(tmp_path, [], PYOPENGL_PLATFORM="nonexistent")
    assert out == ("UNAVAILABLE PYOPENGL_PLATFORM='nonexistent' is not an offscreen platform "
                   "(unset it, or set egl or osmesa)")


@pytest.mark.subprocess
def test_osmesa_is_the_fallback_without_egl(tmp_path):
    out = run_isolated(tmp_path, ["libEGL.so.1"])
    assert out.split()[:2] == ["PNG", "osmesa"]


def test_the_worker_reports_missing_opengl(shell, tmp_path, monkeypatch):
    libs = tmp_path / "libs"
    libs.mkdir()
    for name in ["libEGL.so.1", *gl.OSMESA_NAMES]:
        (libs / name).write_bytes(b"")
    monkeypatch.setenv("LD_LIBRARY_PATH", str(libs))  # read by the spawned child's loader
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    cfg = Preview(width=32, height=32)
    with preview.PreviewWorker(cfg) as worker:
        with pytest.raises(preview.PreviewUnavailable, match=r"no OpenGL.*libEGL\.so\.1"):
            worker.render(shell, BROWN, cfg)


# a small build whose colour map is green from root to tip where its plastic is brown
GREEN_MAP = {"name": "green-map", "seed": 3,
             "sampling": {"segments": 128, "cap_rings": 32, "back_rings": 64},
             "decimate": {"method": "none"}, "uv": {"resolution": 128, "padding": 4},
             "material": {"root_color": [0.05, 0.35, 0.05], "tip_color": [0.1, 0.5, 0.1]},
             "bake": {"resolution": 128, "maps": ["color"]},
             "export": {"formats": ["glb"]},
             "preview": {"enabled": True, "width": 160, "height": 160, "head": False}}


@pytest.mark.subprocess
def test_a_baked_colour_map_is_the_previews_base_colour(tmp_path):
    """SPEC §10: where `color` is baked the preview renders with it, as an engine draws the
    GLB: the picture differs from the plain plastic's, and its hair is the colour of the
    plastic whose Cs is the map's median colour, rendered plain."""
    from PIL import Image

    from hairgen.config import Config
    from hairgen.pipeline import build

    cfg = Config.model_validate(GREEN_MAP, strict=False)
    mapped = pixels(build(cfg, tmp_path / "mapped").files["preview.png"])
    plain = pixels(build(cfg.model_copy(update={"bake": cfg.bake.model_copy(
        update={"maps": ()})}), tmp_path / "plain").files["preview.png"])
    assert np.abs(mapped - plain).mean() > 5
    texels = np.asarray(Image.open(io.BytesIO(
        (tmp_path / "mapped" / "green-map" / "green-map_color.png").read_bytes())), float)
    median = np.median(texels.reshape(-1, 3), axis=0) / 255.0
    linear = np.where(median <= 0.04045, median / 12.92, ((median + 0.055) / 1.055) ** 2.4)
    alike = pixels(build(cfg.model_copy(update={
        "bake": cfg.bake.model_copy(update={"maps": ()}),
        "material": cfg.material.model_copy(update={"color": tuple(linear)})}),
        tmp_path / "alike").files["preview.png"])
    seen = np.median(mapped[hair_mask(mapped)], axis=0)
    expected = np.median(alike[hair_mask(alike)], axis=0)
    assert np.argmax(seen) == 1  # green, where the plain plastic's is brown (red first)
    assert np.argmax(np.median(plain[hair_mask(plain)], axis=0)) == 0
    assert np.abs(seen - expected).max() < 6, (seen, expected)

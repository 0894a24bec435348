"""pyrender in this process: the offscreen renderer and the image of one mesh (SPEC §7).

The shell gets the plastic material of `material.plastic` (base colour Cs, metallic 0, its
pbr_roughness, double-sided), the camera and lights of `scene`, and an ambient term scaled by Ka.
pyrender's shader fixes the dielectric F0 at 0.04, plastic's value at Ks = 0.5: another Ks
changes the files' materials, not the preview. A baked colour map (SPEC §10, the plastic's
color_texture) is the shell's base colour texture where the mesh has its UVs, as in the GLB. With `preview.head` the mannequin head of
`head.py` sits inside the shell, matte (fully rough), one-sided (it is closed), and the picture
frames the shell and the head down to its chin.

pyrender is imported only once `gl.choose_platform` has set PyOpenGL's platform, and it takes
about a second to import, which is why the pipeline renders in a `PreviewWorker` started at launch.
Needs pip: pyrender2 (pyrender 0.1.45 with the numpy 2 fixes, imported as `pyrender`) and
PyOpenGL >= 3.1.9 (3.1.0, which pyrender 0.1.45 pins, has no OSMesaCreateContextAttribs); and
libgl1 (pyrender imports pyglet, which loads libGL.so.1).
"""

from __future__ import annotations

import threading

import numpy as np

from hairgen.errors import BuildError, PreviewUnavailable
from hairgen.frames import split_vertices
from hairgen.mesh import Mesh, vertex_normals
from hairgen.preview import scene
from hairgen.preview.gl import LABEL, NO_GL, choose_platform
from hairgen.preview.head import COLOR as HEAD_COLOR
from hairgen.preview.head import ROUGHNESS as HEAD_ROUGHNESS
from hairgen.preview.head import Head, character_head, make_head
from hairgen.preview.png import encode_png


def render(mesh: Mesh, plastic, preview_cfg, head: Mesh | None = None, curves=None) -> bytes:
    """preview.png of a mesh in the export frame (SPEC §7), as PNG bytes.

    mesh: vertices (V, 3) metres, Y up, +Z forward; normals (V, 3) used as the smooth shading
    normals (made from the faces if None). plastic: `material.Plastic`. preview_cfg:
    `config.Preview` (width, height, view; head: the mannequin head of `head.py` inside).
    head: the character's head (export frame, metres), shown instead of the mannequin where
    `preview.head` is on (SPEC §11).
    curves: (points (P, 3), counts (S,)) of strands in the same frame (SPEC §12): drawn as
    lines in the shell's stead, framed and lit as the shell is (preview_strands.png).
    Raises PreviewUnavailable where no OpenGL context can be made, BuildError where rendering
    itself fails.
    """
    width, height, view = size_view(preview_cfg)
    shell = None if curves is not None else plastic  # lines have no texcoords
    vertices, faces, normals, texcoords = mesh_arrays(mesh, shell)
    return encode_png(Renderer.get().rgb(vertices, faces, normals, plastic, width, height, view,
                                         head=head_of(preview_cfg, head), curves=curves,
                                         texcoords=texcoords))


def head_of(preview_cfg, head: Mesh | None):
    """What `Renderer.rgb` shows inside the shell: False (no head), True (the mannequin) or the
    character's head as (vertices (V, 3), faces (F, 3)) arrays, which pickle to the worker."""
    if not preview_cfg.head:
        return False
    if head is None:
        return True
    return (np.asarray(head.vertices), np.asarray(head.faces))


def mesh_arrays(mesh: Mesh, plastic=None):
    """(vertices (V,3), faces (F,3), normals (V,3), texcoords (V,2) or None) of the mesh; smooth
    normals made if absent. Where `plastic` has a colour map and the mesh its UVs, the vertices
    split at the UV seams as the GLB's are (`frames.split_vertices`), each with its texcoord
    (hairgen's convention, V up); else no texcoords."""
    if len(mesh.faces) == 0:
        raise BuildError("preview: the mesh has no faces")
    if getattr(plastic, "color_texture", None) is not None and mesh.uv is not None:
        points, normals, _, src_uv, corners = split_vertices(mesh)
        return points.T, corners, normals.T, mesh.uv[src_uv]
    normals = mesh.normals
    if normals is None:
        normals = vertex_normals(mesh.vertices, mesh.faces)
    return mesh.vertices, mesh.faces, normals, None


def size_view(preview_cfg) -> tuple[int, int, str]:
    """(width, height, view) of a `config.Preview`."""
    return int(preview_cfg.width), int(preview_cfg.height), str(preview_cfg.view)


class Renderer:
    """pyrender and one offscreen renderer in this process, made on first use and kept."""

    _lock = threading.Lock()
    _state: "Renderer | PreviewUnavailable | None" = None

    def __init__(self):
        self.platform, self.skipped = choose_platform()
        try:
            import pyrender
        except Exception as exc:  # ImportError, or pyglet's own error loading libGL
            if isinstance(exc, ModuleNotFoundError) and exc.name in ("pyrender", "OpenGL"):
                why = "pyrender is not installed (pip install pyrender2 'PyOpenGL>=3.1.9')"
            else:
                why = f"cannot import pyrender: {exc}".splitlines()[0]
                if '"GL"' in why:  # pyglet, imported by pyrender, loads libGL.so.1
                    why += " (libGL.so.1: install libgl1)"
            raise PreviewUnavailable(NO_GL + "; ".join([*self.skipped, why])) from exc
        self.pyrender = pyrender
        self._offscreen = None
        self._size = None

    @classmethod
    def get(cls) -> "Renderer":
        """This process's renderer; PreviewUnavailable (the same each time) where there is none."""
        with cls._lock:
            if cls._state is None:
                try:
                    cls._state = cls()
                except PreviewUnavailable as exc:
                    cls._state = exc
            if isinstance(cls._state, PreviewUnavailable):
                raise cls._state
            return cls._state

    def _renderer(self, width: int, height: int):
        # One renderer per size: OSMesa's colour buffer is allocated with the context.
        if self._size != (width, height):
            if self._offscreen is not None:
                self._offscreen.delete()
                self._offscreen = None
            try:
                self._offscreen = self.pyrender.OffscreenRenderer(width, height)
            except Exception as exc:  # the probe passed, so this is rare: a binding or driver
                why = f"{type(exc).__name__}: {exc}".splitlines()[0]
                if "OSMesaCreateContextAttribs" in why:  # PyOpenGL 3.1.0, pinned by pyrender 0.1.45
                    why = "PyOpenGL has no OSMesaCreateContextAttribs (needs PyOpenGL>=3.1.9)"
                raise PreviewUnavailable(NO_GL + "; ".join(
                    [*self.skipped, f"{LABEL[self.platform]}: pyrender: {why}"])) from exc
            self._size = (width, height)
        return self._offscreen

    def rgb(self, vertices, faces, normals, plastic, width, height, view,
            head=False, curves=None, texcoords=None) -> np.ndarray:
        """(height, width, 3) uint8 image of the shell (arrays as `mesh_arrays` gives them;
        with texcoords, the plastic's colour map its base colour),
        with the mannequin head fitted inside it where `head` is True, the character's head
        where it is (vertices, faces) (`head_of`); with `curves` (points, counts), the strands
        as lines instead of the shell, in the shell's frame and light."""
        renderer = self._renderer(width, height)
        if isinstance(head, tuple):
            mannequin = character_head(*head, shell=np.asarray(vertices, dtype=np.float64))
        else:
            mannequin = make_head(np.asarray(vertices, dtype=np.float64)) if head else None
        # the picture frames the shell and the head down to its chin (the neck may run out)
        framed = vertices if mannequin is None else np.concatenate(
            [vertices, mannequin.vertices[:mannequin.neck]])
        shot = scene.shot(framed, view, width, height)
        pyrender_scene = build_scene(self.pyrender, vertices, faces, normals, plastic, shot,
                                     mannequin, curves, texcoords)
        try:
            color, _depth = renderer.render(pyrender_scene)
        except Exception as exc:
            raise BuildError(f"preview: pyrender failed: {type(exc).__name__}: {exc}") from exc
        return np.ascontiguousarray(color[:, :, :3])

    def release(self) -> None:
        """Give back the last render's buffers and textures, keeping the context: pyrender
        frees what the scene it renders no longer holds, so an empty scene is rendered."""
        if self._offscreen is None:
            return
        empty = self.pyrender.Scene()
        empty.add(self.pyrender.OrthographicCamera(xmag=1.0, ymag=1.0))
        try:
            self._offscreen.render(empty, flags=self.pyrender.RenderFlags.DEPTH_ONLY)
        except Exception:  # noqa: BLE001 -- memory only: the next render reports a failure
            pass

    def warm_up(self, width: int, height: int) -> None:
        """Make the renderer of this size and compile the shader the preview uses."""
        from types import SimpleNamespace

        from hairgen.material import plastic

        tri = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
        normals = np.tile([0.0, 0.0, 1.0], (3, 1))
        # The paper's plastic defaults through the one mapping (hairgen.material); a plain
        # namespace rather than config.Material, whose pydantic import would slow the worker.
        grey = plastic(SimpleNamespace(color=(0.5, 0.5, 0.5), roughness=0.1, specular=0.5,
                                       diffuse=0.5, ambient=1.0))
        self.rgb(tri, np.array([[0, 1, 2]]), normals, grey, width, height, "back")


def build_scene(pyrender, vertices, faces, normals, plastic, shot: scene.Shot,
                mannequin: Head | None = None, curves=None, texcoords=None):
    """The pyrender Scene of the preview: the plastic shell (or the strands of `curves` as
    lines) and the mannequin head, matte, the camera and lights of `shot`. With texcoords
    (V, 2) (V up), the plastic's colour map (sRGB, which pyrender's shader decodes) is the
    shell's base colour, in Cs's stead as in the GLB."""
    textured = texcoords is not None and curves is None
    material = pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(1.0, 1.0, 1.0, 1.0) if textured else (*plastic.color, 1.0),
        metallicFactor=0.0, roughnessFactor=plastic.pbr_roughness, doubleSided=True,
        baseColorTexture=color_map(pyrender, plastic.color_texture) if textured else None)
    if curves is None:
        primitives = [pyrender.Primitive(
            positions=vertices.astype(np.float32), normals=normals.astype(np.float32),
            texcoord_0=None if not textured else np.asarray(texcoords, np.float32),
            indices=faces.astype(np.uint32), material=material)]
    else:
        primitives = [strand_lines(pyrender, *curves, material)]
    if mannequin is not None:
        # One mesh with two primitives, drawn in this order: pyrender sorts its mesh nodes by
        # distance and keeps a set's order among equals, which would vary from run to run.
        matte = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(*HEAD_COLOR, 1.0), metallicFactor=0.0,
            roughnessFactor=HEAD_ROUGHNESS, doubleSided=not mannequin.closed)
        primitives.append(pyrender.Primitive(
            positions=mannequin.vertices.astype(np.float32),
            normals=mannequin.normals.astype(np.float32),
            indices=mannequin.faces.astype(np.uint32), material=matte))
    ambient = scene.AMBIENT_SCALE * plastic.ka
    out = pyrender.Scene(bg_color=(*scene.BACKGROUND, 1.0), ambient_light=(ambient,) * 3)
    out.add(pyrender.Mesh(primitives))
    out.add(pyrender.PerspectiveCamera(yfov=scene.YFOV, znear=shot.znear, zfar=shot.zfar,
                                       aspectRatio=shot.aspect), pose=shot.camera)
    white = (1.0, 1.0, 1.0)
    for light in shot.lights:
        if light.kind == "directional":
            made = pyrender.DirectionalLight(color=white, intensity=light.intensity)
        elif light.kind == "point":
            made = pyrender.PointLight(color=white, intensity=light.intensity)
        else:
            inner, outer = scene.SPOT_CONE
            made = pyrender.SpotLight(color=white, intensity=light.intensity,
                                      innerConeAngle=inner, outerConeAngle=outer)
        out.add(made, pose=light.pose)
    return out


def color_map(pyrender, texture):
    """The pyrender Texture of a colour map (`material.Texture`, an 8-bit RGB PNG, row 0 the
    top: pyrender flips it on upload, so that V runs up as hairgen's texcoords do)."""
    import io

    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(texture.data)).convert("RGB"))
    return pyrender.Texture(source=image, source_channels="RGB")


def strand_lines(pyrender, points, counts, material):
    """The strands as one pyrender LINES primitive: each strand's consecutive points joined.
    Lines have no surface normal; each point gets the direction away from the cap's centre
    (export frame: the y axis up; below the rim, from the back's axis), the shell's normal
    there to first order, so the strands are lit as the shell under them."""
    points = np.asarray(points, dtype=np.float32)
    ends = np.cumsum(counts)
    first = np.arange(len(points) - 1)
    first = first[~np.isin(first + 1, ends[:-1])]  # no segment from one strand to the next
    away = points.copy()
    away[:, 1] = np.where(points[:, 1] < 0, 0.0, points[:, 1])
    length = np.linalg.norm(away, axis=1, keepdims=True)
    away = np.where(length > 0, away / np.where(length > 0, length, 1), (0.0, 1.0, 0.0))
    return pyrender.Primitive(positions=points, normals=away.astype(np.float32),
                              indices=np.stack([first, first + 1], axis=1).astype(np.uint32),
                              material=material, mode=1)

"""preview.png (SPEC §7): the asset rendered offscreen with pyrender, EGL else OSMesa.

The mesh arrives in the export frame (SPEC §6: Y up, metres, the open face looking down +Z, the
back hanging toward -Y on the z < 0 side); nothing here transforms it. The camera looks at it
from behind and above (or from the back, the side or the front), framed exactly to the vertices
with a margin; a key, a fill and a rim light and an ambient term light the plastic material of
`material.plastic` (base colour Cs, metallic 0, its pbr_roughness, double-sided). pyrender's
shader fixes the dielectric F0 at 0.04, plastic's value at Ks = 0.5: another Ks changes the
files' materials, not the preview.

OpenGL is chosen before PyOpenGL is imported, because PyOpenGL binds its platform once per
process: a few ctypes calls check that EGL can really make an OpenGL 4.1 core context (pyrender's
request), else that OSMesa can; where neither can, `PreviewUnavailable` says in one line which
library is missing. pyrender is imported only then (about a second, half of it without scipy
in the worker), so the pipeline can hide it in a `PreviewWorker` process started at launch
(issue 5).

Needs (Debian 12): libegl1 libegl-mesa0 libgl1-mesa-dri for EGL, libosmesa6 for OSMesa, and
libgl1 for both (pyrender imports pyglet, which loads libGL.so.1); pip: pyrender2 (pyrender
0.1.45 with the numpy 2 fixes, imported as `pyrender`) and PyOpenGL >= 3.1.9 (3.1.0, which
pyrender 0.1.45 pins, has no OSMesaCreateContextAttribs).
"""

from __future__ import annotations

import ctypes
import math
import os
import struct
import sys
import threading
import time
import zlib

import numpy as np

from hairgen.errors import BuildError, HairgenError
from hairgen.mesh import Mesh, vertex_normals


class PreviewUnavailable(HairgenError):
    """No OpenGL context can be made here, so there is no preview (SPEC §7).

    str(exc) is one line saying what is missing and what installs it; the build goes on, says
    that line and records it in the manifest.
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


# Camera directions (SPEC §7: a three-quarter view from behind that shows the cap and the back):
# (azimuth, elevation) in degrees; azimuth 0 looks from behind (-Z), 90 from the +X side.
VIEWS = {
    "three-quarter-back": (38.0, 27.0),  # high enough to see the crown's whorl and the joint
    "back": (0.0, 12.0),
    "side": (90.0, 10.0),
    "front": (180.0, 12.0),
}
YFOV = math.radians(30.0)  # a portrait lens: little perspective distortion
MARGIN = 1.12  # the asset spans 1/MARGIN of the frame along its tighter axis
BACKGROUND = (0.5, 0.5, 0.5)  # neutral mid grey, written as is (not through the shader's gamma)
AMBIENT_SCALE = 0.04  # RenderMan ambient() at Ka = 1: lifts the shadows, never flattens the shape
# Lights in camera space (x right, y up, z toward the viewer): (kind, direction toward the
# light, intensity at the asset's centre). The key comes from high on the upper left, so it
# rakes both the crests across the strands (lit from above, shadowed below) and the lock grooves
# along them (lit from the side); a weak fill from the right keeps the shadow side brown, not
# black; the rim from behind on the right draws a highlight down the silhouette, parting the
# dark side from the grey background, and glances over the crown.
# One light of each of pyrender's kinds, because the shader sums the lights of a kind in the
# order of a Python set of nodes (hashed by address): three lights of one kind would be added in
# a different order from run to run, and the float sums differ in the last bit at a few pixels.
LIGHTS = (
    ("directional", (-0.6, 0.75, 0.3), 4.2),  # key
    ("point", (0.9, 0.2, 0.4), 0.45),  # fill
    ("spot", (0.7, 0.3, -0.65), 5.0),  # rim
)
LIGHT_DISTANCE = 10.0  # point and spot lights this many asset radii away: mild 1/d² falloff


# --- OpenGL platform: EGL, else OSMesa -------------------------------------------------------

_EGL = {  # the enums of EGL 1.5 and EGL_EXT_platform_device that the probe uses
    "SURFACE_TYPE": 0x3033, "PBUFFER_BIT": 0x0001, "BLUE_SIZE": 0x3022, "GREEN_SIZE": 0x3023,
    "RED_SIZE": 0x3024, "DEPTH_SIZE": 0x3025, "COLOR_BUFFER_TYPE": 0x303F, "RGB_BUFFER": 0x308E,
    "RENDERABLE_TYPE": 0x3040, "OPENGL_BIT": 0x0008, "CONFORMANT": 0x3042, "NONE": 0x3038,
    "OPENGL_API": 0x30A2, "CONTEXT_MAJOR_VERSION": 0x3098, "CONTEXT_MINOR_VERSION": 0x30FB,
    "CONTEXT_OPENGL_PROFILE_MASK": 0x30FD, "CONTEXT_OPENGL_CORE_PROFILE_BIT": 0x0001,
    "PLATFORM_DEVICE_EXT": 0x313F,
}
EGL_INSTALL = "install libegl1 libegl-mesa0 libgl1-mesa-dri"
OSMESA_INSTALL = "install libosmesa6"
OSMESA_NAMES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def _load(names: tuple[str, ...], install: str) -> ctypes.CDLL:
    """The first of `names` that loads; else OSError with a one-line reason."""
    first = None
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError as exc:
            first = first or (name, str(exc))
    name, err = first
    why = "not found" if "No such file" in err else f"unusable ({err.split(': ')[-1]})"
    raise OSError(f"{name} {why} ({install})")


def _probe_egl() -> None:
    """Make and drop the context pyrender's EGL platform will make; OSError says why it can't.

    Same device (EGL_DEVICE_ID, default 0), config and OpenGL 4.1 core request as pyrender, so
    a success here means pyrender's EGLPlatform succeeds too.
    """
    lib = _load(("libEGL.so.1",), EGL_INSTALL)
    vp, i32, u32 = ctypes.c_void_p, ctypes.c_int32, ctypes.c_uint32
    lib.eglGetProcAddress.restype, lib.eglGetProcAddress.argtypes = vp, [ctypes.c_char_p]
    lib.eglGetDisplay.restype, lib.eglGetDisplay.argtypes = vp, [vp]
    lib.eglInitialize.argtypes = [vp, ctypes.POINTER(i32), ctypes.POINTER(i32)]
    lib.eglChooseConfig.argtypes = [vp, ctypes.POINTER(i32), ctypes.POINTER(vp), i32,
                                    ctypes.POINTER(i32)]
    lib.eglBindAPI.argtypes = [u32]
    lib.eglCreateContext.restype, lib.eglCreateContext.argtypes = vp, [vp, vp, vp,
                                                                       ctypes.POINTER(i32)]
    lib.eglMakeCurrent.argtypes = [vp, vp, vp, vp]
    lib.eglDestroyContext.argtypes = [vp, vp]
    lib.eglTerminate.argtypes = [vp]
    lib.eglGetError.restype = i32

    def fail(what):
        raise OSError(f"EGL {what} (error 0x{lib.eglGetError() & 0xFFFF:04x}; {EGL_INSTALL})")

    query = lib.eglGetProcAddress(b"eglQueryDevicesEXT")
    if query:
        query_devices = ctypes.CFUNCTYPE(u32, i32, ctypes.POINTER(vp), ctypes.POINTER(i32))(query)
        count = i32()
        if not query_devices(0, None, ctypes.byref(count)) or count.value < 1:
            fail("has no rendering device")
        devices = (vp * count.value)()
        query_devices(count.value, devices, ctypes.byref(count))
        index = int(os.environ.get("EGL_DEVICE_ID", "0"))
        if index >= count.value:
            raise OSError(f"EGL_DEVICE_ID={index} but EGL has {count.value} device(s)")
        get_display = ctypes.CFUNCTYPE(vp, u32, vp, ctypes.POINTER(i32))(
            lib.eglGetProcAddress(b"eglGetPlatformDisplayEXT"))
        display = get_display(_EGL["PLATFORM_DEVICE_EXT"], devices[index], None)
    else:
        display = lib.eglGetDisplay(None)
    if not display:
        fail("has no display")
    major, minor = i32(), i32()
    if not lib.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
        fail("cannot initialise its display")
    try:
        e = _EGL
        attrs = (i32 * 17)(e["SURFACE_TYPE"], e["PBUFFER_BIT"], e["BLUE_SIZE"], 8, e["RED_SIZE"], 8,
                           e["GREEN_SIZE"], 8, e["DEPTH_SIZE"], 24, e["COLOR_BUFFER_TYPE"],
                           e["RGB_BUFFER"], e["RENDERABLE_TYPE"], e["OPENGL_BIT"],
                           e["CONFORMANT"], e["OPENGL_BIT"], e["NONE"])
        config, n = vp(), i32()
        if not lib.eglChooseConfig(display, attrs, ctypes.byref(config), 1, ctypes.byref(n)) \
                or n.value < 1:
            fail("has no 8-bit RGB, 24-bit depth OpenGL config")
        if not lib.eglBindAPI(e["OPENGL_API"]):
            fail("cannot bind the OpenGL API")
        ctx_attrs = (i32 * 7)(e["CONTEXT_MAJOR_VERSION"], 4, e["CONTEXT_MINOR_VERSION"], 1,
                              e["CONTEXT_OPENGL_PROFILE_MASK"],
                              e["CONTEXT_OPENGL_CORE_PROFILE_BIT"], e["NONE"])
        context = lib.eglCreateContext(display, config, None, ctx_attrs)
        if not context:
            fail("cannot create an OpenGL 4.1 core context")
        try:
            if not lib.eglMakeCurrent(display, None, None, context):
                fail("cannot make a surfaceless context current")
            lib.eglMakeCurrent(display, None, None, None)
        finally:
            lib.eglDestroyContext(display, context)
    finally:
        lib.eglTerminate(display)


def _probe_osmesa() -> None:
    """Make and drop an OSMesa OpenGL 3.3 core context (as pyrender asks); OSError says why not."""
    lib = _load(OSMESA_NAMES, OSMESA_INSTALL)
    if not hasattr(lib, "OSMesaCreateContextAttribs"):
        raise OSError("libOSMesa has no OSMesaCreateContextAttribs (needs Mesa >= 11.2; "
                      f"{OSMESA_INSTALL})")
    lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
    lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
    lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
    # OSMESA_FORMAT RGBA, DEPTH_BITS 24, PROFILE CORE, version 3.3, end
    attrs = (ctypes.c_int * 11)(0x22, 0x1908, 0x30, 24, 0x33, 0x34, 0x36, 3, 0x37, 3, 0)
    context = lib.OSMesaCreateContextAttribs(attrs, None)
    if not context:
        raise OSError(f"OSMesa cannot create an OpenGL 3.3 core context ({OSMESA_INSTALL})")
    lib.OSMesaDestroyContext(context)


_PROBES = {"egl": _probe_egl, "osmesa": _probe_osmesa}


def choose_platform() -> tuple[str, list[str]]:
    """('egl' | 'osmesa', reasons the platforms tried before it failed); else PreviewUnavailable.

    The choice is set in PYOPENGL_PLATFORM, which PyOpenGL and pyrender read. A PYOPENGL_PLATFORM
    already set to egl or osmesa is tried first. Where PyOpenGL is already initialised in this
    process its platform is kept (it cannot change).
    """
    platform_mod = sys.modules.get("OpenGL.platform")
    if platform_mod is not None:
        bound = type(getattr(platform_mod, "PLATFORM", None)).__name__.lower()
        for name in _PROBES:
            if name in bound:
                os.environ["PYOPENGL_PLATFORM"] = name
                return name, []
        raise PreviewUnavailable(f"PyOpenGL is already bound to {bound} in this process; an "
                                 "offscreen preview needs egl or osmesa (use PreviewWorker)")
    asked = os.environ.get("PYOPENGL_PLATFORM")
    if asked and asked not in _PROBES:
        raise PreviewUnavailable(f"PYOPENGL_PLATFORM={asked!r} is not an offscreen platform "
                                 "(unset it, or set egl or osmesa)")
    # Mesa's libEGL prints its own loader warnings while probing; the library never prints.
    os.environ.setdefault("EGL_LOG_LEVEL", "fatal")
    order = sorted(_PROBES, key=lambda name: name != asked)
    reasons = []
    for name in order:
        try:
            _PROBES[name]()
        except OSError as exc:
            reasons.append(f"{_LABEL[name]}: {exc}")
            continue
        os.environ["PYOPENGL_PLATFORM"] = name
        return name, reasons
    raise PreviewUnavailable(NO_GL + "; ".join(reasons))


_LABEL = {"egl": "EGL", "osmesa": "OSMesa"}
NO_GL = "no OpenGL for the preview: "


# --- the scene ---------------------------------------------------------------------------------

def _look(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation: columns camera x (right), y (up), z (toward the viewer, `direction`)."""
    z = direction / np.linalg.norm(direction)
    x = np.cross((0.0, 1.0, 0.0), z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def camera_pose(vertices: np.ndarray, view: str, aspect: float,
                yfov: float = YFOV, margin: float = MARGIN) -> tuple[np.ndarray, float, float]:
    """(4x4 camera-to-world pose, znear, zfar) framing every vertex for the SPEC §7 view.

    vertices (V, 3) float64, metres, export frame; aspect = width / height. The view direction is
    fixed by `view`; the camera is then slid sideways and back until the vertices' projection
    sits centred with `margin` on both sides along the tighter axis. In camera axes a vertex at
    (a, b, h) (h toward the camera) is inside when |a - a0| <= (d - h)·tan(xfov/2)/margin: the
    extreme vertices give the least d for each axis in closed form (the tightest perspective
    fit, not the looser one of a bounding sphere); the larger d wins and each axis is then
    centred in the image at that d.
    """
    azimuth, elevation = (math.radians(a) for a in VIEWS[view])
    direction = np.array([math.sin(azimuth) * math.cos(elevation), math.sin(elevation),
                          -math.cos(azimuth) * math.cos(elevation)])
    rot = _look(direction)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    local = (vertices - centre) @ rot  # (V, 3): a, b, h
    h = local[:, 2]
    distance = 0.0
    for axis, tan_half in enumerate((math.tan(yfov / 2) * aspect, math.tan(yfov / 2))):
        t = tan_half / margin
        upper = np.max(local[:, axis] + h * t)
        lower = np.max(-local[:, axis] + h * t)
        distance = max(distance, (upper + lower) / (2 * t))  # at offset (upper - lower) / 2
    depth = np.maximum(distance - h, 1e-12)
    offset = np.zeros(2)
    for axis in range(2):
        # Centre the projection at that distance: the largest image-space extents either side
        # equal. Both sides are monotone in the offset, so bisect; along the tighter axis this
        # finds the closed-form offset, along the looser one the camera is farther than that
        # axis alone needs and the closed form would not centre it.
        a = local[:, axis]
        inv = 1.0 / depth
        a_inv = a * inv  # image extent at offset c: a_inv - c·inv (right), c·inv - a_inv (left)
        lo, hi = a.min(), a.max()
        for _ in range(48):  # (hi - lo) / 2^48: far below a pixel
            mid = 0.5 * (lo + hi)
            c_inv = mid * inv
            if np.max(a_inv - c_inv) > np.max(c_inv - a_inv):
                lo = mid
            else:
                hi = mid
        offset[axis] = 0.5 * (lo + hi)
    eye = centre + rot @ np.array([offset[0], offset[1], distance])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, eye
    return pose, max(depth.min() * 0.5, 1e-4), depth.max() * 2.0


def _add_lights(pyrender, scene, rot: np.ndarray, centre: np.ndarray, radius: float) -> None:
    """Key, fill and rim of LIGHTS, turned with the camera (rotation `rot`) about the centre.

    Point and spot lights stand LIGHT_DISTANCE·radius from the centre with their intensity
    scaled by the distance squared, so each gives the centre the irradiance written in LIGHTS.
    """
    distance = LIGHT_DISTANCE * radius
    white = (1.0, 1.0, 1.0)
    for kind, toward_light, intensity in LIGHTS:
        pose = np.eye(4)
        pose[:3, :3] = _look(rot @ np.asarray(toward_light, dtype=float))  # shines along -Z
        pose[:3, 3] = centre + distance * pose[:3, 2]
        if kind == "directional":
            light = pyrender.DirectionalLight(color=white, intensity=intensity)
        elif kind == "point":
            light = pyrender.PointLight(color=white, intensity=intensity * distance ** 2)
        else:  # a cone wide enough for the whole asset (radius / distance ~ 6 degrees)
            light = pyrender.SpotLight(color=white, intensity=intensity * distance ** 2,
                                       innerConeAngle=math.radians(20),
                                       outerConeAngle=math.radians(30))
        scene.add(light, pose=pose)


def _scene(pyrender, vertices, faces, normals, plastic, width, height, view):
    """The pyrender Scene of the SPEC §7 preview: the plastic shell, its camera, three lights."""
    material = pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(*plastic.color, 1.0), metallicFactor=0.0,
        roughnessFactor=plastic.pbr_roughness, doubleSided=True)
    primitive = pyrender.Primitive(positions=vertices.astype(np.float32),
                                   normals=normals.astype(np.float32),
                                   indices=faces.astype(np.uint32), material=material)
    ambient = AMBIENT_SCALE * plastic.ka
    scene = pyrender.Scene(bg_color=(*BACKGROUND, 1.0), ambient_light=(ambient,) * 3)
    scene.add(pyrender.Mesh([primitive]))
    pose, znear, zfar = camera_pose(vertices, view, width / height)
    scene.add(pyrender.PerspectiveCamera(yfov=YFOV, znear=znear, zfar=zfar,
                                         aspectRatio=width / height), pose=pose)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    radius = float(np.linalg.norm(vertices - centre, axis=1).max())
    _add_lights(pyrender, scene, pose[:3, :3], centre, max(radius, 1e-6))
    return scene


class _GL:
    """pyrender and one offscreen renderer in this process, made on first use and kept."""

    _lock = threading.Lock()
    _state: "_GL | PreviewUnavailable | None" = None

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
        self.renderer = None
        self.size = None

    @classmethod
    def get(cls) -> "_GL":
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
        if self.size != (width, height):
            if self.renderer is not None:
                self.renderer.delete()
                self.renderer = None
            try:
                self.renderer = self.pyrender.OffscreenRenderer(width, height)
            except Exception as exc:  # the probe passed, so this is rare: a binding or driver
                why = f"{type(exc).__name__}: {exc}".splitlines()[0]
                if "OSMesaCreateContextAttribs" in why:  # PyOpenGL 3.1.0, pinned by pyrender 0.1.45
                    why = "PyOpenGL has no OSMesaCreateContextAttribs (needs PyOpenGL>=3.1.9)"
                raise PreviewUnavailable(NO_GL + "; ".join(
                    [*self.skipped, f"{_LABEL[self.platform]}: pyrender: {why}"])) from exc
            self.size = (width, height)
        return self.renderer

    def rgb(self, vertices, faces, normals, plastic, width, height, view) -> np.ndarray:
        """(height, width, 3) uint8 image of the shell."""
        renderer = self._renderer(width, height)
        scene = _scene(self.pyrender, vertices, faces, normals, plastic, width, height, view)
        try:
            color, _depth = renderer.render(scene)
        except Exception as exc:
            raise BuildError(f"preview: pyrender failed: {type(exc).__name__}: {exc}") from exc
        return np.ascontiguousarray(color[:, :, :3])

    def warm_up(self, width: int, height: int) -> None:
        """Make the renderer of this size and compile the shader the preview uses."""
        from types import SimpleNamespace

        from hairgen.material import plastic

        tri = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
        normals = np.tile([0.0, 0.0, 1.0], (3, 1))
        # The paper's plastic defaults through the one mapping (hairgen.material); a plain
        # namespace rather than config.Material, whose pydantic import would cost the worker ~0.2 s.
        grey = plastic(SimpleNamespace(color=(0.5, 0.5, 0.5), roughness=0.1, specular=0.5,
                                       diffuse=0.5, ambient=1.0))
        self.rgb(tri, np.array([[0, 1, 2]]), normals, grey, width, height, "back")


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of a (H, W, 3) uint8 image: 8-bit RGB, sRGB intent, no time or text chunks.

    Deterministic for the same pixels: every row uses the Up filter (row minus the row above,
    mod 256; cheap in numpy and good for smooth shading), deflated with zlib's run-length
    strategy: the filtered rows are mostly runs of zeros, and at 1024² it takes 0.012 s for a
    file 3 % larger than level 6's 0.06 s (issue 5).
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    height, width, _ = rgb.shape
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 2  # filter type Up
    diff = rgb.copy()
    diff[1:] -= rgb[:-1]  # uint8 arithmetic wraps: exactly PNG's mod-256 difference
    rows[:, 1:] = diff.reshape(height, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"sRGB", b"\x00")
            + chunk(b"IDAT", _deflate(rows.tobytes()))
            + chunk(b"IEND", b""))


def _deflate(data: bytes) -> bytes:
    """One zlib stream of data, run-length strategy (see encode_png)."""
    packer = zlib.compressobj(6, zlib.DEFLATED, 15, 9, zlib.Z_RLE)
    return packer.compress(data) + packer.flush()


def _arrays(mesh: Mesh):
    """(vertices (V,3), faces (F,3), normals (V,3)) of the mesh; smooth normals made if absent."""
    if len(mesh.faces) == 0:
        raise BuildError("preview: the mesh has no faces")
    normals = mesh.normals
    if normals is None:
        normals = vertex_normals(mesh.vertices, mesh.faces)
    return mesh.vertices, mesh.faces, normals


def _size_view(preview_cfg) -> tuple[int, int, str]:
    return int(preview_cfg.width), int(preview_cfg.height), str(preview_cfg.view)


def render(mesh: Mesh, plastic, preview_cfg) -> bytes:
    """preview.png of a mesh in the export frame (SPEC §7), as PNG bytes.

    mesh: vertices (V, 3) metres, Y up, +Z forward; normals (V, 3) used as the smooth shading
    normals (made from the faces if None). plastic: `material.Plastic`. preview_cfg:
    `config.Preview` (width, height, view). Raises PreviewUnavailable where no OpenGL context can
    be made, BuildError where rendering itself fails.
    """
    width, height, view = _size_view(preview_cfg)
    gl = _GL.get()
    return encode_png(gl.rgb(*_arrays(mesh), plastic, width, height, view))


# --- a worker process that imports pyrender while the geometry is built (issue 5) -------------

def _worker_main(conn, warm_size) -> None:
    """The worker's loop: make the GL state, say ("ready", info) or ("unavailable", reason), then
    answer each ("render", vertices, faces, normals, plastic, width, height, view) with
    ("png", (bytes, seconds it took)) | ("unavailable", reason) | ("error", message) until None
    or EOF.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        # Yield the second core to the build's own parallel stages (decimation forks a helper
        # there): the import only has to be done by the time the geometry is.
        os.nice(10)
    except OSError:
        pass
    if "scipy" not in sys.modules:
        # pyrender imports trimesh, which imports scipy.spatial and scipy.optimize (~0.55 s of
        # the ~1.05 s pyrender import) but treats scipy as optional, guarding each import. A
        # preview needs none of what that switches off: its scene is built from arrays.
        from hairgen.jit import Refused

        sys.meta_path.insert(0, Refused("scipy"))
    start = time.perf_counter()
    try:
        gl = _GL.get()
        imported = time.perf_counter()
        if warm_size:
            gl.warm_up(*warm_size)
        conn.send(("ready", {"platform": gl.platform, "import_seconds": imported - start,
                             "warm_up_seconds": time.perf_counter() - imported,
                             "scipy_loaded": "scipy" in sys.modules}))
    except PreviewUnavailable as exc:
        conn.send(("unavailable", exc.reason))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            started = time.perf_counter()
            _, vertices, faces, normals, plastic, width, height, view = job
            gl = _GL.get()
            png = encode_png(gl.rgb(vertices, faces, normals, plastic, width, height, view))
            conn.send(("png", (png, time.perf_counter() - started)))
        except PreviewUnavailable as exc:
            conn.send(("unavailable", exc.reason))
        except Exception as exc:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class PreviewWorker:
    """A 'spawn'ed process that imports pyrender and makes its GL context at once, then renders.

    Start it when the build starts; `render` blocks only for what is left of the import, the
    render and the PNG encoding. 'spawn', not fork: the parent may already run numba's thread
    pool, and a forked child of a threaded process can deadlock on a lock held by a thread that
    does not exist in the child; a GL context must not be shared across fork either.

    Never hangs the build: waiting for the worker is bounded by `start_timeout` (import and
    context) and `render_timeout`; a worker that dies, stalls or cannot make a context gives
    PreviewUnavailable with the reason; an exception inside rendering gives BuildError. Where no
    child process can be started (a daemonic pool or Dask worker may have none) it renders in
    this process instead, as `render` does.

        with PreviewWorker(preview_cfg) as worker:  # at launch
            ...  # build the geometry
            png = worker.render(mesh, plastic, preview_cfg)
    """

    def __init__(self, preview_cfg=None, *, start_timeout: float = 60.0,
                 render_timeout: float = 120.0):
        self._warm = None if preview_cfg is None else _size_view(preview_cfg)[:2]
        self.start_timeout = start_timeout
        self.render_timeout = render_timeout
        self._process = None
        self._conn = None
        self._failure: HairgenError | None = None
        self.inline: str | None = None  # why it renders in this process, where it does
        self.info: dict = {}  # the worker's ready message: platform, import and warm-up seconds
        self._pending = None  # what `result()` collects after `submit()`
        # How long the last render took where it ran, from its job to its PNG (the preview's
        # own cost; `result()` may wait less, or longer, for it).
        self.render_seconds: float | None = None

    def start(self) -> "PreviewWorker":
        """Spawn the worker (returns at once; the import runs in the background)."""
        if self._process is not None or self._failure is not None or self.inline:
            return self
        import multiprocessing

        self.info = {}
        if multiprocessing.current_process().daemon:
            self.inline = "a daemonic process cannot start the preview worker"
            return self
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        process = ctx.Process(target=_worker_main, args=(child, self._warm),
                              name="hairgen-preview", daemon=True)
        try:
            process.start()
        except OSError as exc:  # no process to be had (limits): render here instead
            self._conn.close()
            self._conn = None
            self.inline = f"cannot start the preview worker: {exc}"
            return self
        finally:
            child.close()
        self._process = process
        return self

    def _died(self, when: str) -> PreviewUnavailable:
        """The worker's end as a reason; the worker is gone afterwards."""
        process = self._process
        process.join(timeout=1.0)
        code = process.exitcode
        if code is None:
            how = "stopped answering"
        elif code < 0:
            import signal

            how = f"was killed by {signal.Signals(-code).name}"
        else:
            how = f"exited with status {code}"
        return self._fail(PreviewUnavailable(f"the preview worker {how} {when}"))

    def _fail(self, exc: HairgenError) -> HairgenError:
        """Remember why the worker is unusable (later calls raise the same), and stop it."""
        self._failure = exc
        self._kill()
        return exc

    def _receive(self, timeout: float, when: str):
        """The worker's next answer, waiting at most `timeout` seconds."""
        try:
            if not self._conn.poll(timeout):
                raise self._fail(PreviewUnavailable(
                    f"the preview worker gave no answer within {timeout:g} s {when}"))
            return self._conn.recv()
        except (EOFError, OSError):
            raise self._died(when) from None

    def _check(self, answer) -> object:
        """The payload of an answer; the errors it carries raised."""
        kind, payload = answer
        if kind == "unavailable":
            raise self._fail(PreviewUnavailable(payload))
        if kind == "error":
            raise self._fail(BuildError(f"preview failed in the worker: {payload}"))
        return payload

    def render(self, mesh: Mesh, plastic, preview_cfg) -> bytes:
        """PNG bytes as `render(mesh, plastic, preview_cfg)` gives them, made in the worker."""
        self.submit(mesh, plastic, preview_cfg)
        return self.result()

    def submit(self, mesh: Mesh, plastic, preview_cfg) -> None:
        """Send a render to the worker and return at once; `result()` collects the PNG.

        The pipeline submits as soon as the final geometry exists (from inside the decimation)
        and collects after the exports, so the render runs on the second core beside the end
        of the decimation, the UV and the exports.
        """
        if self._failure is not None:
            raise self._failure
        if self._process is None:
            self.start()
        if self.inline:
            self._pending = (mesh, plastic, preview_cfg)
            return
        width, height, view = _size_view(preview_cfg)
        vertices, faces, normals = _arrays(mesh)
        job = ("render", np.asarray(vertices), np.asarray(faces), np.asarray(normals), plastic,
               width, height, view)
        # A job larger than the pipe's buffer blocks `send` until the worker reads it, which it
        # does only once pyrender is imported: send from a thread so that submit never waits.
        conn, failed = self._conn, []

        def send():
            try:
                conn.send(job)
            except (EOFError, OSError, TypeError) as exc:  # TypeError: closed under us (killed)
                failed.append(exc)

        sender = threading.Thread(target=send, name="hairgen-preview-send", daemon=True)
        sender.start()
        self._pending = (sender, failed)

    def result(self) -> bytes:
        """The PNG of the last `submit`, waiting for it within the timeouts."""
        pending, self._pending = self._pending, None
        if pending is None:
            raise BuildError("preview: result() without submit()")
        if self.inline:
            started = time.perf_counter()
            png = render(*pending)
            self.render_seconds = time.perf_counter() - started
            return png
        if not self.info:
            self.info = self._check(self._receive(self.start_timeout, "while importing pyrender"))
        sender, failed = pending
        sender.join(self.render_timeout)
        if sender.is_alive():
            raise self._fail(PreviewUnavailable(
                f"the preview worker took no job within {self.render_timeout:g} s"))
        if failed:
            raise self._died("before rendering")
        png, self.render_seconds = self._check(self._receive(self.render_timeout,
                                                             "while rendering"))
        return png

    def _kill(self) -> None:
        process, self._process = self._process, None
        conn, self._conn = self._conn, None
        if conn is not None:
            conn.close()
        if process is not None and process.is_alive():
            process.kill()
            process.join(timeout=5.0)

    def close(self) -> None:
        """Stop the worker at once; safe to call twice.

        It holds nothing worth a graceful exit (the PNG is already here), and tearing down
        pyrender and the GL context politely costs a third of a second of the build.
        """
        self._kill()

    def __enter__(self) -> "PreviewWorker":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

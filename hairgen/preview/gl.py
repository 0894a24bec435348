"""Which offscreen OpenGL this process can have: EGL, else OSMesa (SPEC §7).

OpenGL is chosen before PyOpenGL is imported, because PyOpenGL binds its platform once per
process: a few ctypes calls check that EGL can really make an OpenGL 4.1 core context (pyrender's
request), else that OSMesa can; where neither can, `PreviewUnavailable` says in one line which
library is missing.

Needs (Debian 12): libegl1 libegl-mesa0 libgl1-mesa-dri for EGL, libosmesa6 for OSMesa.
"""

from __future__ import annotations

import ctypes
import os
import sys

from hairgen.errors import PreviewUnavailable

NO_GL = "no OpenGL for the preview: "  # how every such reason starts
LABEL = {"egl": "EGL", "osmesa": "OSMesa"}  # the platforms' names in reasons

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
            reasons.append(f"{LABEL[name]}: {exc}")
            continue
        os.environ["PYOPENGL_PLATFORM"] = name
        return name, reasons
    raise PreviewUnavailable(NO_GL + "; ".join(reasons))

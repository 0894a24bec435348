"""The hair cards drawn alpha-tested (SPEC §13), with moderngl on a headless EGL context.

pyrender turns every textured material into blending and cannot show glTF's MASK, so the cards'
measures and preview_cards.png are drawn here: a fragment whose texture alpha (the atlas's
coverage) is below the cutoff is discarded, every other one is opaque, and both sides of a card
are drawn (double-sided, as the files say). The atlas is sampled bilinearly at full resolution
(no mip chain), with row 0 of its image at v = 1 (hairgen's UVs run V up, as `renderer.color_map`
reads a colour map).

A context is made per `CardsGL` and released when it closes: no GL thread of Mesa's outlives
the call into a process that may fork afterwards. Needs pip: moderngl (its glcontext loads
libEGL.so.1 and libGL.so.1: Debian's libegl1 libegl-mesa0 libgl1-mesa-dri libgl1).
"""

from __future__ import annotations

import os

import numpy as np

from hairgen.errors import PreviewUnavailable

NO_GL = "no OpenGL for the cards: "  # how every such reason starts
INSTALL = "install libegl1 libegl-mesa0 libgl1-mesa-dri libgl1"
# Two depths this close (of the [0, 1] depth range) are one surface: a card on the scalp covers it
DEPTH_TOLERANCE = 1e-5

_VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
invariant gl_Position;  // every pass puts a vertex on the same pixel at the same depth
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    gl_Position = mvp * vec4(in_pos, 1.0);
}
"""

# Every fragment that passes the alpha test writes 1 to red (with additive blending, the
# layers) and, where it lies at or before the scalp's depth at its pixel, 1 to green.
_COUNT = """
#version 330
uniform sampler2D atlas;
uniform sampler2D scalp;
uniform bool textured;
uniform bool against_scalp;
uniform float cutoff;
uniform float tolerance;
in vec2 v_uv;
out vec4 f_color;
void main() {
    if (textured && texture(atlas, v_uv).a < cutoff) discard;
    float before = 1.0;
    if (against_scalp)
        before = float(gl_FragCoord.z <= texelFetch(scalp, ivec2(gl_FragCoord.xy), 0).r
                                         + tolerance);
    f_color = vec4(1.0, before, 0.0, 0.0);
}
"""

# pyrender's terms for the preview's lights, diffuse only: base colour / pi times the
# irradiance of each light, plus the ambient times the base colour, then its gamma of 2.2.
_SHADE = """
#version 330
uniform sampler2D atlas;
uniform bool textured;
uniform float cutoff;
uniform vec3 base;
uniform float ambient;
uniform vec3 light_vec[3];
uniform int light_point[3];
uniform float light_intensity[3];
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_color;
void main() {
    vec3 albedo = base;
    if (textured) {
        vec4 texel = texture(atlas, v_uv);
        if (texel.a < cutoff) discard;
        albedo = pow(texel.rgb, vec3(2.2));
    }
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 radiance = ambient * albedo;
    for (int k = 0; k < 3; k++) {
        vec3 l = light_vec[k];
        float irradiance = light_intensity[k];
        if (light_point[k] == 1) {
            l = light_vec[k] - v_pos;
            irradiance /= dot(l, l);
        }
        radiance += albedo / 3.14159265 * irradiance * max(dot(n, normalize(l)), 0.0);
    }
    f_color = vec4(pow(clamp(radiance, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
"""


def _gl_matrix(m: np.ndarray) -> bytes:
    """A (4, 4) matrix as GLSL reads a mat4 (column-major float32)."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float64).T, dtype=np.float32).tobytes()


class CardsGL:
    """One headless OpenGL 3.3 context and the cards' programs; PreviewUnavailable (one line)
    where none can be made. Use as a context manager: it is released on leaving.

        with CardsGL() as gl:
            layers, _ = gl.count(mvp, gl.geometry(vertices, faces, uv), atlas, 0.5, size)
    """

    def __init__(self):
        os.environ.setdefault("EGL_LOG_LEVEL", "fatal")  # Mesa's loader warnings: never printed
        try:
            import moderngl
        except ImportError as exc:
            raise PreviewUnavailable(NO_GL + "moderngl is not installed (pip install moderngl)"
                                     ) from exc
        try:
            self.ctx = moderngl.create_standalone_context(
                require=330, backend="egl", libgl="libGL.so.1", libegl="libEGL.so.1")
        except Exception as exc:  # glcontext's errors are plain Exceptions
            why = (str(exc).splitlines() or [type(exc).__name__])[0][:120]
            raise PreviewUnavailable(f"{NO_GL}EGL: {why} ({INSTALL})") from exc
        self.count_program = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_COUNT)
        self.shade_program = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_SHADE)
        # the untextured parts without the alpha test's discard, which keeps a depth test early
        self.opaque_program = self.ctx.program(
            vertex_shader=_VERTEX, fragment_shader=_SHADE.replace(
                "if (texel.a < cutoff) discard;", ""))
        self._released = []  # what `close` releases besides the context
        self._targets = {}  # (width, height, components, dtype) -> (framebuffer, colour, depth)

    def close(self) -> None:
        for thing in self._released:
            thing.release()
        self._released = []
        self.ctx.release()

    def __enter__(self) -> "CardsGL":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _keep(self, thing):
        self._released.append(thing)
        return thing

    def atlas(self, rgba: np.ndarray, coverage_only: bool = False):
        """The texture of an (N, N, 4) uint8 image (row 0 the top, at v = 1), bilinear, clamped;
        with `coverage_only`, its alpha alone (a quarter of the texels' bytes to fetch, for the
        passes that only test it)."""
        import moderngl

        image = np.asarray(rgba, dtype=np.uint8)[::-1]
        if coverage_only:
            image = np.ascontiguousarray(image[..., 3])
            texture = self._keep(self.ctx.texture((image.shape[1], image.shape[0]), 1,
                                                  image.tobytes()))
            texture.swizzle = "000R"  # read as the alpha the shaders test
        else:
            image = np.ascontiguousarray(image)
            texture = self._keep(self.ctx.texture((image.shape[1], image.shape[0]), 4,
                                                  image.tobytes()))
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = texture.repeat_y = False
        return texture

    def geometry(self, vertices, faces, uv=None, normals=None):
        """Vertex arrays of a triangle mesh for both programs: vertices (V, 3), faces (F, 3),
        uv (V, 2) (zeros if None), normals (V, 3) (+z if None)."""
        vertices = np.asarray(vertices, dtype=np.float32)
        n = len(vertices)
        uv = np.zeros((n, 2), np.float32) if uv is None else np.asarray(uv, np.float32)
        normals = (np.tile(np.float32([0, 0, 1]), (n, 1)) if normals is None
                   else np.asarray(normals, np.float32))
        data = np.ascontiguousarray(np.concatenate([vertices, normals, uv], axis=1))
        vbo = self._keep(self.ctx.buffer(data.tobytes()))
        ibo = self._keep(self.ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes()))
        return {name: self._keep(self.ctx.vertex_array(
            program, [(vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")], ibo,
            skip_errors=True)) for name, program in (("count", self.count_program),
                                                    ("shade", self.shade_program),
                                                    ("opaque", self.opaque_program))}

    def _target(self, width: int, height: int, components: int, dtype: str = "f4"):
        """A framebuffer of `components` colour channels of `dtype` (none: depth only) and
        depth, made once per size and kept."""
        key = (width, height, components, dtype)
        if key not in self._targets:
            color = (self._keep(self.ctx.texture((width, height), components, dtype=dtype))
                     if components else None)
            depth = self._keep(self.ctx.depth_texture((width, height)))
            self._targets[key] = (self._keep(self.ctx.framebuffer(
                color_attachments=[color] if color else [], depth_attachment=depth)), color,
                depth)
        return self._targets[key]

    def _setup(self, program, mvp, atlas, cutoff):
        """The uniforms of a draw; those the program's compiler dropped as unused are skipped."""
        program["mvp"].write(_gl_matrix(mvp))
        for name, value in (("textured", atlas is not None), ("cutoff", float(cutoff)),
                            ("atlas", 0)):
            if name in program:
                program[name].value = value
        if atlas is not None:
            atlas.use(0)

    def count(self, mvp, geometry, atlas, cutoff: float, size: int,
              scalp: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(layers, before), each (size, size) float32, row 0 the top: at each pixel the
        fragments of `geometry` that pass the alpha test (every fragment where `atlas` is
        None), and those of them at or before `scalp` ((size, size) window depths, row 0 the
        top, inf where there is none; None: all of them), within DEPTH_TOLERANCE."""
        import moderngl

        fbo, color, _ = self._target(size, size, 2)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        program = self.count_program
        self._setup(program, mvp, atlas, cutoff)
        program["against_scalp"].value = scalp is not None
        depths = None
        if scalp is not None:
            image = np.where(np.isfinite(scalp), scalp, 2.0).astype(np.float32)[::-1]
            depths = self.ctx.texture((size, size), 1, np.ascontiguousarray(image).tobytes(),
                                      dtype="f4")
            depths.use(1)
            program["scalp"].value = 1
            program["tolerance"].value = DEPTH_TOLERANCE
        geometry["count"].render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.BLEND)
        if depths is not None:
            depths.release()
        out = np.frombuffer(color.read(), np.float32).reshape(size, size, 2)[::-1]
        return np.ascontiguousarray(out[..., 0]), np.ascontiguousarray(out[..., 1])

    def depth(self, mvp, geometry, atlas, cutoff: float, size: int) -> np.ndarray:
        """(size, size) float32 window depth in [0, 1] of the nearest fragment of `geometry`
        that passes the alpha test, row 0 the top; 1 where none."""
        import moderngl

        fbo, _, depth = self._target(size, size, 0)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<"
        self._setup(self.count_program, mvp, atlas, cutoff)
        self.count_program["against_scalp"].value = False
        geometry["count"].render(moderngl.TRIANGLES)
        out = np.frombuffer(depth.read(), np.float32).reshape(size, size)[::-1]
        return np.ascontiguousarray(out)

    def shade(self, mvp, parts, lights, ambient: float, width: int, height: int,
              background) -> np.ndarray:
        """(height, width, 3) uint8, row 0 the top: `parts`, each (geometry, atlas
        or None, cutoff, base colour (3,) linear), Lambert-lit by `lights` ((kind, vector,
        intensity): a directional light's vector toward it, a point light's its position)
        and `ambient`, depth-tested, double-sided, on `background` (written as is)."""
        import moderngl

        fbo, color, _ = self._target(width, height, 4, "f1")
        fbo.use()
        fbo.clear(*background, 1.0, depth=1.0)
        self.ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<"
        for program in (self.shade_program, self.opaque_program):
            program["ambient"].value = float(ambient)
            program["light_vec"].write(np.float32([v for _, v, _ in lights]).tobytes())
            program["light_point"].write(np.int32([k != "directional" for k, _, _ in lights])
                                         .tobytes())
            program["light_intensity"].write(np.float32([i for _, _, i in lights]).tobytes())
        # the opaque parts first, so that the depth test spares the cards' hidden fragments
        for geometry, atlas, cutoff, base in sorted(parts, key=lambda p: p[1] is not None):
            name = "opaque" if atlas is None else "shade"
            program = self.opaque_program if atlas is None else self.shade_program
            self._setup(program, mvp, atlas, cutoff)
            program["base"].value = tuple(float(c) for c in base)
            geometry[name].render(moderngl.TRIANGLES)
        out = np.frombuffer(color.read(), np.uint8).reshape(height, width, 4)[::-1, :, :3]
        return np.ascontiguousarray(out)

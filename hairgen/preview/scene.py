"""The preview's camera and lights (SPEC §7) as plain values: numpy only, no OpenGL.

The mesh arrives in the export frame (SPEC §6: Y up, metres, the open face looking down +Z, the
back hanging toward -Y on the z < 0 side); nothing here transforms it. The camera looks at it
from behind and above (or from the back, the side or the front), framed exactly to the vertices
with a margin; a key, a fill and a rim light, turned with the camera, and an ambient term light
it. `renderer` makes the pyrender objects from these values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
# the spot light's inner and outer cone angles: wide enough for the whole asset, which spans
# radius / distance ~ 6 degrees from the light
SPOT_CONE = (math.radians(20), math.radians(30))


@dataclass(frozen=True, eq=False)
class Light:
    """One light of the preview, in pyrender's terms.

    kind: "directional" | "point" | "spot"; pose: (4, 4) light-to-world, the light shining along
    its -Z axis; intensity: pyrender's (lux for directional, candela for point and spot).
    """

    kind: str
    pose: np.ndarray
    intensity: float


@dataclass(frozen=True, eq=False)
class Shot:
    """Where the camera stands and what lights the asset, for one image.

    camera: (4, 4) camera-to-world pose (pyrender's: looking down its -Z, Y up); znear, zfar:
    metres; aspect: width / height; lights: key, fill and rim, in the order of LIGHTS.
    """

    camera: np.ndarray
    znear: float
    zfar: float
    aspect: float
    lights: tuple[Light, ...]


def shot(vertices: np.ndarray, view: str, width: int, height: int) -> Shot:
    """The camera and lights of the SPEC §7 preview of vertices (V, 3) float64, metres, export
    frame, seen from `view` (a key of VIEWS) in a width x height image."""
    aspect = width / height
    pose, znear, zfar = camera_pose(vertices, view, aspect)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    radius = float(np.linalg.norm(vertices - centre, axis=1).max())
    return Shot(camera=pose, znear=znear, zfar=zfar, aspect=aspect,
                lights=lights(pose[:3, :3], centre, max(radius, 1e-6)))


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


def lights(rot: np.ndarray, centre: np.ndarray, radius: float) -> tuple[Light, ...]:
    """Key, fill and rim of LIGHTS, turned with the camera (rotation `rot`, (3, 3)) about the
    centre (3,) of an asset of bounding radius `radius` (metres).

    Point and spot lights stand LIGHT_DISTANCE·radius from the centre with their intensity
    scaled by the distance squared, so each gives the centre the irradiance written in LIGHTS.
    """
    distance = LIGHT_DISTANCE * radius
    out = []
    for kind, toward_light, intensity in LIGHTS:
        pose = np.eye(4)
        pose[:3, :3] = _look(rot @ np.asarray(toward_light, dtype=float))  # shines along -Z
        pose[:3, 3] = centre + distance * pose[:3, 2]
        if kind != "directional":
            intensity = intensity * distance ** 2
        out.append(Light(kind=kind, pose=pose, intensity=intensity))
    return tuple(out)

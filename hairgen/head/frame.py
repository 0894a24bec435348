"""The head file's frame against the design frame (SPEC §1, §11), and the file's units.

Design frame: metres, z up, the face looking down −y (the back hangs on the y ≥ 0 side), x to
the character's left, so that (x, y, z) -> (x, z, −y) is glTF's frame (Y up, +Z forward), as
`mesh.to_export_frame` maps it. A file's `up` and `forward` axes name where the design frame's
z and −y lie in the file; x is up × forward, a proper rotation whichever axes they are.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.errors import ConfigError

AXES = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
        "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
# SPEC §11: a human head is 0.12-0.22 m wide; outside 0.05-1 m in every unit it is refused
HUMAN_WIDTH = (0.12, 0.22)
SANE_WIDTH = (0.05, 1.0)
CROWN = 0.05  # of a head's height: the top of it the skull's width is not measured in


def design_rotation(up: str, forward: str) -> np.ndarray:
    """(3, 3) float64 rotation taking the file's axes to the design frame's: p_design = M @
    p_file. Its rows are the design axes x, y, z in file coordinates: up × forward, −forward,
    up. ConfigError where forward lies along up (the file's own up axis may meet the
    section's forward here, after the config check)."""
    if up[1] == forward[1]:
        raise ConfigError(f"head.forward: expected an axis across the file's up ({up}), "
                          f"found {forward}")
    u, f = np.array(AXES[up]), np.array(AXES[forward])
    return np.stack([np.cross(u, f), -f, u]) + 0.0  # + 0.0: no negative zeros


def to_file_matrix(rotation: np.ndarray, metres_per_unit: float,
                   centre: np.ndarray) -> np.ndarray:
    """(4, 4) float64 affine map from the fitted design frame (the cap's centre at the origin,
    metres) to the file's frame (its axes and units), for column vectors: p_file = T @ [p, 1].
    `centre`: the cap's centre in the design axes, metres, about the file's origin."""
    out = np.eye(4)
    out[:3, :3] = rotation.T / metres_per_unit
    out[:3, 3] = rotation.T @ centre / metres_per_unit
    return out


def skull_width(points: np.ndarray) -> float:
    """The width (x extent) of the top of a head in the design axes, in its own units: the
    extent of the points above the depth d below the crown where the width first falls to 2d
    (a sphere's d is its radius, so this is the skull's widest section, whatever the unit; a
    bust's shoulders lie below it). `points` (n, 3) float64, n ≥ 1."""
    order = np.argsort(-points[:, 2], kind="stable")
    depth = points[order, 2].max() - points[order, 2]
    x = points[order, 0]
    width = np.maximum.accumulate(x) - np.minimum.accumulate(x)
    # past the crown's first few points, whose width is that of the mesh's sampling
    below = np.flatnonzero((width <= 2.0 * depth) & (depth > CROWN * depth[-1]))
    return float(width[below[0]] if len(below) else width[-1])


def infer_units(width: float) -> str | None:
    """The unit (a key of UNITS) in which a head `width` units wide is closest to a human head,
    among those where it is 0.05-1 m wide; None where it is in none."""
    lo, hi = HUMAN_WIDTH

    def miss(unit: str) -> float:
        metres = width * UNITS[unit]
        return 0.0 if lo <= metres <= hi else abs(math.log(metres / (lo if metres < lo else hi)))

    sane = [u for u in UNITS if SANE_WIDTH[0] <= width * UNITS[u] <= SANE_WIDTH[1]]
    return min(sane, key=miss) if sane else None

"""Append the reference cases of SPEC §1's widened shapes to displacement.json.

    python tests/vectors/make_shape_vectors.py

Written from the SPEC's formulas alone, in plain float64 numpy, without hairgen: the half-
ellipsoid cap(u, v) = (A·sin(πv/2)cos(2πu), B·sin(πv/2)sin(2πu), C·cos(πv/2)) and the back
(A·r(v)cos(2πu), B·r(v)sin(2πu), −H·v), r(v) = 1 + (tip_scale − 1)(3v² − 2v³), their
partials by hand, N the normalized cross product dPdv × dPdu, and P_v of SPEC §2 with the noise
off. The file's first cases (the paper's shapes)
are kept as they are; the cases named here are replaced.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FILE = Path(__file__).with_name("displacement.json")
POINTS_PER_PART = 12

CASES = [
    {"name": "elliptic-flared",
     "shape": {"radius": 0.1, "height": 0.25,
               "cap": {"width": 0.9, "depth": 1.15, "height": 1.1}, "back": {"tip_scale": 1.4}},
     "displacement": {"alpha": 0.02, "flow": True, "waves": [{"freq": 3, "amp": 0.3}],
                      "locks": [{"freq": 8, "amp": 0.1}, {"freq": 16, "amp": 0.05}],
                      "sway": [{"freq": 2, "amp": 0.01}]}},
    {"name": "elliptic-narrowed",
     "shape": {"radius": 0.12, "height": 0.3,
               "cap": {"width": 1.2, "depth": 0.85, "height": 0.8}, "back": {"tip_scale": 0.7}},
     "displacement": {"alpha": 0.03, "flow": False, "waves": [{"freq": 1.5, "amp": 0.2}],
                      "locks": [{"freq": 12, "amp": 0.06}],
                      "sway": [{"freq": 3, "amp": 0.05}]}},
]


def frame(part: str, u: float, v: float, shape: dict):
    """P, dPdu, dPdv, N at one point, straight from the SPEC's formulas."""
    r = shape["radius"]
    a, b = shape["cap"]["width"] * r, shape["cap"]["depth"] * r
    cu, su = np.cos(2 * np.pi * u), np.sin(2 * np.pi * u)
    if part == "cap":
        c = shape["cap"]["height"] * r
        s, k = np.sin(np.pi * v / 2), np.cos(np.pi * v / 2)
        P = np.array([a * s * cu, b * s * su, c * k])
        dPdu = np.array([-2 * np.pi * a * s * su, 2 * np.pi * b * s * cu, 0.0])
        dPdv = np.pi / 2 * np.array([a * k * cu, b * k * su, -c * s])
    else:
        h, t = shape["height"], shape["back"]["tip_scale"]
        rv = 1 + (t - 1) * (3 * v**2 - 2 * v**3)
        drv = (t - 1) * (6 * v - 6 * v**2)
        P = np.array([a * rv * cu, b * rv * su, -h * v])
        dPdu = 2 * np.pi * rv * np.array([-a * su, b * cu, 0.0])
        dPdv = np.array([a * drv * cu, b * drv * su, -h])
    n = np.cross(dPdv, dPdu)
    return P, dPdu, dPdv, n / np.linalg.norm(n)


def displaced(u: float, v: float, P, dPdu, dPdv, N, d: dict):
    """P_v = P + α·(dPdv [if flow] + V_w) (SPEC §2, noise off)."""
    along_n = sum(t["amp"] * np.sin(2 * np.pi * v * t["freq"]) for t in d["waves"])
    along_n += sum(t["amp"] * np.sin(2 * np.pi * u * t["freq"]) for t in d["locks"])
    along_du = sum(t["amp"] * np.sin(2 * np.pi * v * t["freq"]) for t in d["sway"])
    step = N * along_n + dPdu * along_du + (dPdv if d["flow"] else 0.0)
    return P + d["alpha"] * step


def case_points(case: dict, rng: np.random.Generator) -> list[dict]:
    points = []
    for _ in range(POINTS_PER_PART):
        for part in ("cap", "back"):
            u = float(rng.random() * (1.0 if part == "cap" else 0.5))
            v = float(0.02 + 0.96 * rng.random())  # off the pole, whose cross product is 0
            P, dPdu, dPdv, N = frame(part, u, v, case["shape"])
            P_v = displaced(u, v, P, dPdu, dPdv, N, case["displacement"])
            points.append({"part": part, "u": u, "v": v, **{
                k: [float(x) for x in a]
                for k, a in (("P", P), ("dPdu", dPdu), ("dPdv", dPdv), ("N", N), ("P_v", P_v))}})
    return points


def main() -> None:
    data = json.loads(FILE.read_text())
    names = {c["name"] for c in CASES}
    data["cases"] = [c for c in data["cases"] if c["name"] not in names]
    rng = np.random.default_rng(20240914)
    data["cases"] += [{**case, "points": case_points(case, rng)} for case in CASES]
    FILE.write_text(json.dumps(data, indent=1))


if __name__ == "__main__":
    main()

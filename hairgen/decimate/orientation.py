"""Which way faces face (SPEC §3: normals face outward), and folds.

Neither library's own flip test is enough (fast-simplification tests flips against the normals
triangles had before any collapse), so every pass is checked here: a face of the shell is turned
inward when it leans away from SPEC §1's outward direction, a face of any other mesh when it
faces away from the full-resolution normals it stands for; a directed edge used twice is a fold.
"""

from __future__ import annotations

import numpy as np

from hairgen.mesh import face_normals, scatter_sum

# A face of the shell is turned inward when it leans past this from SPEC §1's outward normal
# (-0.1: 96°; strong displacement stands full-resolution faces up to about 86°).
INWARD_COS = -0.1


def cosines(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) cosine of the angle between rows of a and b."""
    return np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)


def outward(c: np.ndarray) -> np.ndarray:
    """(n, 3) SPEC §1's outward direction (not unit) at points c (n, 3) near the shell."""
    return np.where((c[:, 2] > 0)[:, None], c, c * np.array([1.0, 1.0, 0.0]))


def inverted(points: np.ndarray, faces: np.ndarray, owner: np.ndarray,
             normals: np.ndarray | None) -> np.ndarray:
    """(m,) faces turned inward (SPEC §3: normals face outward).

    For the shell (normals None) outward is SPEC §1's N, away from the cap's centre above the
    joint plane z = 0 and from the back's axis below it -- the full mesh is a height field over
    it, though strong displacement stands some of its faces nearly on edge; a face is inward
    past INWARD_COS. (The full surface's own normals are no reference where the lock grooves
    pleat it finer than the decimated mesh resolves, as near the crown.) For any other mesh:
    against the summed full-resolution normals of the vertices merged into the face's corners.
    """
    fn = face_normals(points, faces)
    if normals is None:
        return cosines(fn, outward(points[faces].mean(axis=1))) < INWARD_COS
    ref = scatter_sum(owner, normals, len(points))
    return np.einsum("ij,ij->i", fn, ref[faces].sum(axis=1)) <= 0


def turns_fine(before_points: np.ndarray, after_points: np.ndarray, faces: np.ndarray) -> bool:
    """No face turns by more than 60° or (SPEC §1's outward) inward between the two positions."""
    return normals_fine(face_normals(before_points, faces), face_normals(after_points, faces),
                        after_points[faces].mean(axis=1))


def normals_fine(before: np.ndarray, after: np.ndarray, centres: np.ndarray) -> bool:
    """Faces with normals before -> after (k, 3) and centres (k, 3) m: none turned by more than
    60°, none leaning inward past INWARD_COS."""
    return bool(np.all(cosines(before, after) > 0.5)
                and not np.any(cosines(after, outward(centres)) < INWARD_COS))


def fold_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """Vertices of directed edges used twice: a fold, a non-manifold edge or a winding flip."""
    d = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(d[:, 0] * n + d[:, 1])
    dup = key[1:][key[1:] == key[:-1]]
    return np.unique(np.concatenate([dup // n, dup % n]))

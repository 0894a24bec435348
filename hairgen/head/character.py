"""The character a build dresses (SPEC §11): its head fitted, the head file's identity, and the
frame of every file the asset writes.

A `Character` is made once where the config is read (a batch's client for every variant, so a
worker with no shared file system gets the head as arrays, never a path) and handed to the
build; it is plain data and pickles.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hairgen.config import Head
from hairgen.head import HeadFit, fit_head
from hairgen.mesh import EXPORT_FRAME


@dataclass(frozen=True, eq=False)
class Character:
    """A head fitted for a build.

    fit      the HeadFit (the head in the fitted design frame, metres, and the cap)
    file     the head file's name (no folder: asset files hold no machine paths)
    sha256   the head file's SHA-256, hex
    lift     the base surface's conform off the head (`head.conform.Lift`), None where the
             fitted shell is far enough from the head everywhere
    """

    fit: HeadFit
    file: str
    sha256: str
    lift: object = None

    def frames(self) -> dict[str, np.ndarray]:
        """{format: (4, 4) float64} the fitted design frame -> each format's file frame (SPEC
        §11): OBJ and USD in the head file's axes and units, glTF in glTF's frame (Y up, +Z
        forward, metres) about the head file's origin, as a glTF export of the head lies."""
        to_gltf = EXPORT_FRAME.copy()
        to_gltf[:3, 3] = EXPORT_FRAME[:3, :3] @ self.fit.cap.centre
        to_file = np.array(self.fit.to_file)
        return {"obj": to_file, "glb": to_gltf, "usd": to_file}

    def usd_stage(self) -> tuple[str, float]:
        """(upAxis, metersPerUnit) of the USD files: the head file's (USD's upAxis is Y or Z; a
        head whose up is along x keeps USD's default Y, its points in the file's axes)."""
        head = self.fit.head
        return ("Z" if head.up[1] == "z" else "Y"), head.metres_per_unit


def fit_character(section: Head, folder: Path) -> Character:
    """The head of `section` (its mesh relative to `folder`) read, fitted and identified.
    ConfigError as `fit_head` raises it."""
    fit = fit_head(section, folder)
    path = Path(folder) / section.mesh
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return Character(fit=fit, file=path.name, sha256=digest.hexdigest())

"""hairgen: procedural wave-hair assets after Kimoto's displaced hemisphere + half-cylinder.

Public API: build, build_batch, load_config, Mesh. Heavy modules load on first use, so
`import hairgen` and `hairgen --help` stay fast.
"""

from __future__ import annotations

from hairgen.version import __version__

__all__ = ["Mesh", "build", "build_batch", "load_config", "__version__"]


def __getattr__(name):
    if name == "build":
        from hairgen.pipeline import build

        return build
    if name == "build_batch":
        from hairgen.batch import build_batch

        return build_batch
    if name == "load_config":
        from hairgen.config import load_config

        return load_config
    if name == "Mesh":
        from hairgen.mesh import Mesh

        return Mesh
    raise AttributeError(f"module 'hairgen' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)

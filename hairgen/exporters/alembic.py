"""Alembic strands for Unreal (SPEC §12): `<name>_strands.abc`, Unreal's groom schema for Alembic.

One `ICurves` object `strands` at the archive's top, written through the `alembic3d` bindings
(the `alembic` extra):

    curves      linear, non-periodic, no basis: polylines, the first point of each the root
                (Unreal reads the points and ignores the curve type)
    P, width    the points and, per point, the strand's width (the schema's own widths, which
                Blender, Houdini and Maya read)
    arbGeomParams, the groom attributes (names, scopes and types of Unreal's "Alembic for
    Grooms" specification, version 1.5):
      groom_version_major, groom_version_minor   int16, constant: 1, 5
      groom_tool          string, constant: "hairgen <version>"
      groom_width         float32, vertex: the width at each point
      groom_root_uv       float2, uniform: the root's (u, v) on the shell's UV chart, v up
      groom_id            int32, uniform: the strand's id
      groom_guide         int16, uniform, where guides are given: 1 for a guide, 0 for a strand

Units: centimetres, Y up. Unreal works in centimetres and its groom importer's Conversion scale
turns file units into centimetres, so a file in centimetres imports at its size with scale 1;
the points arrive in the export frame (metres, SPEC §6) and are multiplied by `scale`.

The archive holds no time stamp: its only archive-wide metadata is the Alembic library's version
string, so the same strands give the same bytes with the same bindings.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from hairgen.config.extras import needs
from hairgen.errors import ConfigError, ExportError
from hairgen.version import __version__

# The schema version this writer follows (Unreal's "Alembic for Grooms" specification).
GROOM_VERSION = (1, 5)
CENTIMETRES_PER_METRE = 100.0


def filename(name: str) -> str:
    """The strands' Alembic file of asset `name`."""
    return f"{name}_strands.abc"


def encode(name: str, counts, points, widths, root_uv, ids, guides=None,
           scale: float = CENTIMETRES_PER_METRE) -> dict[str, bytes]:
    """{`<name>_strands.abc`: the archive} of `encode_strands`' arrays."""
    return {filename(name): encode_strands(counts, points, widths, root_uv, ids, guides, scale)}


def encode_strands(counts, points, widths, root_uv, ids, guides=None,
                   scale: float = CENTIMETRES_PER_METRE) -> bytes:
    """The Alembic archive (bytes) of S strands of P points in all.

    counts (S,) int: points per strand, each >= 2; points (P, 3) float: the strands' points one
    strand after another, root first, in the export frame (Y up, metres); widths (P,) float:
    each point's width (a diameter, metres); root_uv (S, 2) float: each root's (u, v) on the
    shell's chart; ids (S,) int: each strand's id; guides (S,) bool or None: which strands are
    simulation guides (None: no `groom_guide`, Unreal makes its own). scale: file units per unit
    of `points` and `widths` (100: metres in, centimetres out). Raises ConfigError (the extra's
    one line) without the bindings, ExportError on arrays that do not fit together."""
    counts, points, widths, root_uv, ids, guides = _checked(counts, points, widths, root_uv, ids,
                                                           guides)
    try:
        import alembic3d  # noqa: F401  (the extra: imported where the format is asked for)
    except ImportError as exc:
        raise ConfigError(f"export.formats: {needs('abc')}") from exc
    with tempfile.TemporaryDirectory(prefix="hairgen-abc-") as tmp:
        path = Path(tmp) / "strands.abc"
        _write(str(path), counts, points * scale, widths * scale, root_uv, ids, guides)
        return path.read_bytes()


def _checked(counts, points, widths, root_uv, ids, guides):
    """The arrays as the bindings take them (int32, float32, C order), or ExportError naming
    the first that does not fit."""
    counts = np.ascontiguousarray(counts, dtype=np.int32).reshape(-1)
    strands, total = len(counts), int(counts.sum(dtype=np.int64))
    points = np.ascontiguousarray(points, dtype=np.float32)
    arrays = {
        "points": (points, (total, 3)),
        "widths": (np.ascontiguousarray(widths, dtype=np.float32), (total,)),
        "root_uv": (np.ascontiguousarray(root_uv, dtype=np.float32), (strands, 2)),
        "ids": (np.ascontiguousarray(ids, dtype=np.int32), (strands,)),
    }
    if guides is not None:
        arrays["guides"] = (np.ascontiguousarray(guides, dtype=np.int32), (strands,))
    if strands and counts.min() < 2:
        raise ExportError(f"abc: every strand needs at least 2 points, found {counts.min()}")
    for key, (array, shape) in arrays.items():
        if array.shape != shape:
            raise ExportError(f"abc: {key} has shape {array.shape}, expected {shape} "
                              f"for {strands} strands of {total} points")
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise ExportError(f"abc: {key} holds a value that is not finite")
    return (counts, *(arrays[k][0] for k in ("points", "widths", "root_uv", "ids")),
            arrays["guides"][0] if guides is not None else None)


def _write(path: str, counts, points, widths, root_uv, ids, guides) -> None:
    """Write the archive at `path`; it is complete when this returns (the bindings close an
    archive when the last of its objects is released, and they are all local here)."""
    import imath
    from alembic3d import Abc
    from alembic3d import AbcGeom as G

    constant, uniform, vertex = (G.GeometryScope.kConstantScope, G.GeometryScope.kUniformScope,
                                 G.GeometryScope.kVertexScope)
    archive = Abc.OArchive(path)
    schema = G.OCurves(archive.getTop(), "strands").getSchema()
    width = G.OFloatGeomParamSample(imath.FloatArrayFromBuffer(widths), vertex)
    sample = G.OCurvesSchemaSample(imath.V3fArrayFromBuffer(points),
                                   imath.IntArrayFromBuffer(counts), G.CurveType.kLinear,
                                   G.CurvePeriodicity.kNonPeriodic, width)
    sample.setBasis(G.BasisType.kNoBasis)
    schema.set(sample)

    arb = schema.getArbGeomParams()
    major, minor = GROOM_VERSION
    _param(G.OInt16GeomParam, G.OInt16GeomParamSample, arb, "groom_version_major",
           _shorts(np.array([major], np.int32)), constant)
    _param(G.OInt16GeomParam, G.OInt16GeomParamSample, arb, "groom_version_minor",
           _shorts(np.array([minor], np.int32)), constant)
    tool = imath.StringArray(1)
    tool[0] = f"hairgen {__version__}"
    _param(G.OStringGeomParam, G.OStringGeomParamSample, arb, "groom_tool", tool, constant)
    _param(G.OFloatGeomParam, G.OFloatGeomParamSample, arb, "groom_width",
           imath.FloatArrayFromBuffer(widths), vertex)
    _param(G.OV2fGeomParam, G.OV2fGeomParamSample, arb, "groom_root_uv",
           imath.V2fArrayFromBuffer(root_uv), uniform)
    _param(G.OInt32GeomParam, G.OInt32GeomParamSample, arb, "groom_id",
           imath.IntArrayFromBuffer(ids), uniform)
    if guides is not None:
        _param(G.OInt16GeomParam, G.OInt16GeomParamSample, arb, "groom_guide", _shorts(guides),
               uniform)


def _param(kind, sample, parent, name: str, values, scope) -> None:
    kind(parent, name, False, scope, 1).set(sample(values, scope))


def _shorts(values: np.ndarray):
    """An imath ShortArray of int32 `values` (the bindings make int16 arrays from no buffer)."""
    import imath

    shorts = imath.ShortArray(len(values))
    for value in np.unique(values[values != 0]).tolist():
        shorts[imath.IntArrayFromBuffer((values == value).astype(np.int32))] = value
    return shorts

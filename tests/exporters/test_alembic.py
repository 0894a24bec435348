"""hairgen/exporters/alembic.py against SPEC §12 and Unreal's groom schema for Alembic (version
1.5), read back with the Alembic library's own bindings (alembic3d): the curves, their points and
widths in centimetres, Y up, and every groom attribute with its scope and type."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hairgen import __version__
from hairgen.errors import ExportError
from hairgen.exporters import alembic

from tests.helpers import ROOT

Abc = pytest.importorskip("alembic3d.Abc")
G = pytest.importorskip("alembic3d.AbcGeom")

COUNTS = np.array([4, 6, 5])


def strands(counts=COUNTS, seed: int = 7):
    """Strands rising along +Y (the export frame's up) from roots on y = 0, metres: counts,
    points (P, 3), widths (P,) tapering root to tip, root_uv (S, 2), ids (S,)."""
    rng = np.random.default_rng(seed)
    counts = np.asarray(counts)
    roots = np.column_stack([rng.uniform(-0.1, 0.1, len(counts)), np.zeros(len(counts)),
                             rng.uniform(-0.1, 0.1, len(counts))])
    along = np.concatenate([np.linspace(0.0, 1.0, n) for n in counts])
    start = np.repeat(roots, counts, axis=0)
    points = start + np.column_stack([0.01 * along, 0.2 * along, np.zeros_like(along)])
    widths = 1e-4 * (1.0 - 0.8 * along)
    return counts, points, widths, rng.uniform(0, 1, (len(counts), 2)), 100 + np.arange(
        len(counts))


def read(data: bytes, tmp_path):
    """(object names under the top, the ICurves schema of `strands`, its arbGeomParams, the
    archive info) of an archive's bytes."""
    path = tmp_path / "read.abc"
    path.write_bytes(data)
    archive = Abc.IArchive(str(path))
    top = archive.getTop()
    names = [top.getChild(i).getName() for i in range(top.getNumChildren())]
    schema = G.ICurves(top.getChild("strands"), Abc.WrapExistingFlag.kWrapExisting).getSchema()
    return names, schema, schema.getArbGeomParams(), Abc.GetArchiveInfo(archive), archive


def params(arb) -> dict[str, tuple[str, str]]:
    """name -> (data type, geometry scope) of every arbitrary geometry parameter."""
    out = {}
    for i in range(arb.getNumProperties()):
        header = arb.getPropertyHeader(i)
        meta = dict(item.split("=", 1) for item in header.getMetaData().serialize().split(";"))
        out[header.getName()] = (str(header.getDataType()), meta["geoScope"])
    return out


def values(kind, arb, name: str) -> np.ndarray:
    return np.array(list(kind(arb, name).getExpandedValue().getVals()))


def test_the_curves_are_polylines_in_centimetres_y_up(tmp_path):
    counts, points, widths, root_uv, ids = strands()
    names, schema, _, _, _ = read(alembic.encode_strands(counts, points, widths, root_uv, ids),
                                  tmp_path)
    assert names == ["strands"]
    sample = schema.getValue()
    assert (str(sample.getType()), str(sample.getWrap()), str(sample.getBasis())) == (
        "kLinear", "kNonPeriodic", "kNoBasis")
    assert np.asarray(sample.getCurvesNumVertices()).tolist() == counts.tolist()
    read_points = np.asarray(sample.getPositions())
    np.testing.assert_allclose(read_points, points * 100, rtol=1e-6, atol=1e-6)
    # Y up: each strand rises along +Y from its root (the export frame's axes, unswapped)
    roots = np.cumsum(counts) - counts
    tips = np.cumsum(counts) - 1
    assert (read_points[tips, 1] - read_points[roots, 1] > 19.0).all()
    width = schema.getWidthsParam()
    assert str(width.getScope()) == "kVertexScope"
    np.testing.assert_allclose(np.array(list(width.getExpandedValue().getVals())), widths * 100,
                               rtol=1e-6)


def test_the_groom_attributes_have_the_schemas_names_scopes_and_types(tmp_path):
    counts, points, widths, root_uv, ids = strands()
    guides = np.array([True, False, True])
    _, _, arb, _, _ = read(alembic.encode_strands(counts, points, widths, root_uv, ids, guides),
                           tmp_path)
    assert params(arb) == {
        "groom_version_major": ("int16_t", "con"), "groom_version_minor": ("int16_t", "con"),
        "groom_tool": ("string", "con"), "groom_width": ("float32_t", "vtx"),
        "groom_root_uv": ("float32_t[2]", "uni"), "groom_id": ("int32_t", "uni"),
        "groom_guide": ("int16_t", "uni")}
    assert values(G.IInt16GeomParam, arb, "groom_version_major").tolist() == [1]
    assert values(G.IInt16GeomParam, arb, "groom_version_minor").tolist() == [5]
    assert values(G.IStringGeomParam, arb, "groom_tool").tolist() == [f"hairgen {__version__}"]
    np.testing.assert_allclose(values(G.IFloatGeomParam, arb, "groom_width"), widths * 100,
                               rtol=1e-6)
    uv = np.array([(v[0], v[1]) for v in G.IV2fGeomParam(arb, "groom_root_uv")
                   .getExpandedValue().getVals()])
    np.testing.assert_allclose(uv, root_uv, rtol=1e-6)
    assert values(G.IInt32GeomParam, arb, "groom_id").tolist() == ids.tolist()
    assert values(G.IInt16GeomParam, arb, "groom_guide").tolist() == [1, 0, 1]


def test_without_guides_there_is_no_groom_guide(tmp_path):
    _, _, arb, _, _ = read(alembic.encode_strands(*strands()), tmp_path)
    assert "groom_guide" not in params(arb)


def test_the_widths_taper_from_root_to_tip_along_every_strand(tmp_path):
    counts, *rest = strands(counts=[8, 12])
    _, _, arb, _, _ = read(alembic.encode_strands(counts, *rest), tmp_path)
    width = values(G.IFloatGeomParam, arb, "groom_width")
    for strand in np.split(width, np.cumsum(counts)[:-1]):
        assert (np.diff(strand) < 0).all()


def test_the_same_strands_give_the_same_bytes_and_no_time_stamp(tmp_path):
    data = alembic.encode_strands(*strands())
    assert alembic.encode_strands(*strands()) == data
    *_, info, _ = read(data, tmp_path)
    assert (info["whenWritten"], info["appName"], info["userDescription"]) == ("", "", "")


def test_encode_names_the_file_after_the_asset():
    files = alembic.encode("wavy-hair", *strands())
    assert list(files) == ["wavy-hair_strands.abc"]
    assert files["wavy-hair_strands.abc"] == alembic.encode_strands(*strands())


def test_no_strands_make_an_archive_with_no_curves(tmp_path):
    empty = (np.zeros(0, int), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2)), np.zeros(0, int))
    _, schema, _, _, _ = read(alembic.encode_strands(*empty), tmp_path)
    assert schema.getValue().getNumCurves() == 0


@pytest.mark.parametrize("change, words", [
    (lambda a: (a[0] + [0, 0, 1], *a[1:]), "points has shape (15, 3), expected (16, 3)"),
    (lambda a: (np.array([1, 9, 5]), *a[1:]), "at least 2 points, found 1"),
    (lambda a: (a[0], a[1], a[2][:-1], *a[3:]), "widths has shape (14,), expected (15,)"),
    (lambda a: (a[0], a[1], a[2], a[3][:2], a[4]), "root_uv has shape (2, 2), expected (3, 2)"),
    (lambda a: (a[0], a[1] * np.nan, *a[2:]), "points holds a value that is not finite"),
])
def test_arrays_that_do_not_fit_together_are_refused(change, words):
    with pytest.raises(ExportError, match=r"^abc: ") as info:
        alembic.encode_strands(*change(strands()))
    assert words in str(info.value)


def test_guides_must_name_every_strand():
    with pytest.raises(ExportError, match=r"guides has shape \(2,\), expected \(3,\)"):
        alembic.encode_strands(*strands(), guides=np.array([True, False]))


@pytest.mark.subprocess
def test_without_the_bindings_encoding_names_the_extra():
    """The library called directly (no config check before it) says the same one line."""
    probe = ("import sys\nsys.modules['alembic3d'] = None\n"
             "from hairgen.errors import ConfigError\nfrom hairgen.exporters import alembic\n"
             "try:\n    alembic.encode_strands([2], [[0, 0, 0], [0, 1, 0]], [1, 1], [[0, 0]], [0])\n"
             "except ConfigError as exc:\n    print(exc)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          cwd=ROOT, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ("export.formats: abc needs the alembic extra: pip install "
                           "'hairgen[alembic]' (in a clone: pip install '.[alembic]')\n")


def test_a_build_with_strands_and_abc_writes_them_as_its_usd_has_them(tmp_path):
    """export.formats abc (SPEC §12): `<name>_strands.abc` holds the build's strands, those of
    its USD's BasisCurves: the same counts, and the points in centimetres, Y up (the USD's frame
    with no head: Y up, metres)."""
    import hairgen
    from pxr import Usd, UsdGeom

    cfg = ROOT / "configs" / "default.yaml"
    result = hairgen.build(hairgen.config.load_config(cfg, overrides=[
        "name=abc", "sampling.segments=64", "sampling.cap_rings=16", "sampling.back_rings=32",
        "decimate.method=none", "preview.enabled=false", "strands.count=40", "strands.points=6",
        "export.formats=[usd, abc]"]), tmp_path / "out")
    _, schema, arb, _, _ = read(result.files["abc_strands.abc"], tmp_path)
    sample = schema.getValue()
    stage = Usd.Stage.Open(str(result.folder / "abc.usda"))
    curves = next(UsdGeom.BasisCurves(p) for p in stage.Traverse() if p.IsA(UsdGeom.BasisCurves))
    assert list(sample.getCurvesNumVertices()) == list(curves.GetCurveVertexCountsAttr().Get())
    usd_points = np.asarray(curves.GetPointsAttr().Get(), np.float64)
    abc_points = np.array([[p.x, p.y, p.z] for p in sample.getPositions()])
    assert np.allclose(abc_points, 100.0 * usd_points, atol=1e-3)
    assert len(values(G.IInt32GeomParam, arb, "groom_id")) == 40

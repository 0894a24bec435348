"""A layout in USD's binary crate format (`<name>.usdc`), through pxr's Sdf."""

from __future__ import annotations

import os
import tempfile

from hairgen.errors import ExportError


def usdc_bytes(layout: list, name: str) -> bytes:
    """A `layout` in USD's binary crate format. Sdf reads the text with its arrays left empty
    (parsing the numbers would cost several times the rest), then takes the arrays from numpy
    as the Vt type each attribute's declared type holds; the values are the very float32 and
    int32 the usda text writes exactly. Sdf writes crate files only to a path, so through a
    temporary directory that is removed again; the crate stores no path of its own."""
    from pxr import Sdf, Tf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    try:
        ok = layer.ImportFromString(b"".join(p for p in layout if isinstance(p, bytes))
                                    .decode("ascii"))
    except Tf.ErrorException as e:
        raise ExportError(f"USD export: USD cannot read hairgen's usda text: {e}") from e
    if not ok:
        raise ExportError("USD export: USD cannot read hairgen's usda text")
    for path, values in (p for p in layout if not isinstance(p, bytes)):
        attr = layer.GetAttributeAtPath(path)
        attr.default = attr.typeName.type.pythonClass.FromNumpy(values)
    with tempfile.TemporaryDirectory(prefix="hairgen-usd-") as tmp:
        path = os.path.join(tmp, f"{name}.usdc")
        if not layer.Export(path):
            raise ExportError(f"USD export: writing {name}.usdc failed")
        with open(path, "rb") as f:
            return f.read()

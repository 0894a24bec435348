"""Layouts in USD's binary crate format (`.usdc`), through pxr's Sdf."""

from __future__ import annotations

import os
import tempfile

from hairgen.errors import ExportError


def usdc_files(layouts: dict[str, list]) -> dict[str, bytes]:
    """{file name: layout} as {file name: crate bytes}. A layout is USDA text in pieces: bytes,
    and (attribute path, numpy values) pairs for the arrays between the text's brackets (the
    values may be a function giving them, called once, in the layouts' order).

    Sdf reads the text with its arrays left empty (parsing the numbers would cost several times
    the rest), then takes the arrays from numpy as the Vt type each attribute's declared type
    holds. Sdf writes crate files only to a path, so through a temporary directory that is
    removed again; the crate stores no path of its own, and the same layer gives the same bytes
    in any process, whatever it wrote before. Raises ExportError."""
    from pxr import Sdf, Tf

    out = {}
    with tempfile.TemporaryDirectory(prefix="hairgen-usd-") as tmp:
        for name, layout in layouts.items():
            layer = Sdf.Layer.CreateAnonymous(".usda")
            try:
                ok = layer.ImportFromString(b"".join(p for p in layout if isinstance(p, bytes))
                                            .decode("ascii"))
            except Tf.ErrorException as e:
                raise ExportError(f"USD export: USD cannot read hairgen's usda text of {name}: "
                                  f"{e}") from e
            if not ok:
                raise ExportError(f"USD export: USD cannot read hairgen's usda text of {name}")
            for path, values in (p for p in layout if not isinstance(p, bytes)):
                attr = layer.GetAttributeAtPath(path)
                attr.default = attr.typeName.type.pythonClass.FromNumpy(
                    values() if callable(values) else values)
            path = os.path.join(tmp, name)
            if not layer.Export(path):
                raise ExportError(f"USD export: writing {name} failed")
            with open(path, "rb") as f:
                out[name] = f.read()
    return out

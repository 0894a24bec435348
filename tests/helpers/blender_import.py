"""Run by Blender's Python (.venv-blender, bpy), not by pytest: import one file into an empty
scene and print what Blender made, as one JSON line after MARK.

    python blender_import.py usd|abc FILE

Each object: its name and type; a hair curves object (CURVES) also its curve sizes, its points
(Blender's frame: Z up, the scene's units) and each point's radius.
"""

import json
import sys

import bpy
import numpy as np

MARK = "hairgen-blender: "


def curves_of(data) -> dict:
    sizes = np.array([curve.points_length for curve in data.curves], dtype=np.int64)
    points = np.empty(len(data.points) * 3, dtype=np.float32)
    data.attributes["position"].data.foreach_get("vector", points)
    radius = None
    if "radius" in data.attributes:
        radius = np.empty(len(data.points), dtype=np.float32)
        data.attributes["radius"].data.foreach_get("value", radius)
    return {"sizes": sizes.tolist(), "points": points.reshape(-1, 3).tolist(),
            "radius": None if radius is None else radius.tolist()}


def main(kind: str, path: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if kind == "usd":
        done = bpy.ops.wm.usd_import(filepath=path)
    else:
        done = bpy.ops.wm.alembic_import(filepath=path, as_background_job=False)
    objects = []
    for obj in bpy.data.objects:
        entry = {"name": obj.name, "type": obj.type}
        if obj.type == "CURVES":
            entry.update(curves_of(obj.data))
        objects.append(entry)
    print(MARK + json.dumps({"result": sorted(done), "blender": bpy.app.version_string,
                             "objects": objects}))


if __name__ == "__main__":
    main(*sys.argv[1:3])

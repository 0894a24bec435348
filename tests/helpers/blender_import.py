"""Run by Blender's Python (.venv-blender, bpy), not by pytest: import one file into an empty
scene and print what Blender made, as one JSON line after MARK.

    python blender_import.py usd|abc|obj|glb FILE [usd|abc|obj|glb FILE ...]

Several files are imported into the one scene, each by its format's importer with its default
settings, as an artist would. Each object: its name and type; a hair curves object (CURVES) also
its curve sizes, its points (Blender's frame: Z up, the scene's units) and each point's radius;
a mesh (MESH) its vertices in world space, its triangles and its materials' node links
(from node type, socket, to node type, socket) with each image texture's colour space.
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


def mesh_of(obj) -> dict:
    """The world-space vertices, the triangles and the UV maps' names of a mesh object,
    modifiers applied."""
    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    mesh.calc_loop_triangles()
    local = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", local)
    local = local.reshape(-1, 3)
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    world = local @ matrix[:3, :3].T + matrix[:3, 3]
    triangles = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    return {"vertices": world.tolist(), "triangles": triangles.reshape(-1, 3).tolist(),
            "uv_layers": [layer.name for layer in mesh.uv_layers]}


def materials_of(obj) -> list[dict]:
    """Each material of the object: its name, its node tree's links as [from node type, from
    socket, to node type, to socket] and its image textures' {image name: colour space}."""
    out = []
    for slot in obj.material_slots:
        material = slot.material
        if material is None or material.node_tree is None:
            continue
        tree = material.node_tree
        links = [[link.from_node.type, link.from_socket.name, link.to_node.type,
                  link.to_socket.name] for link in tree.links]
        images = {node.image.name: node.image.colorspace_settings.name for node in tree.nodes
                  if node.type == "TEX_IMAGE" and node.image is not None}
        out.append({"name": material.name, "links": links, "images": images})
    return out


IMPORTERS = {
    "usd": lambda path: bpy.ops.wm.usd_import(filepath=path),
    "abc": lambda path: bpy.ops.wm.alembic_import(filepath=path, as_background_job=False),
    "obj": lambda path: bpy.ops.wm.obj_import(filepath=path),
    "glb": lambda path: bpy.ops.import_scene.gltf(filepath=path),
}


def main(*pairs: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    done = set()
    for kind, path in zip(pairs[::2], pairs[1::2]):
        before = set(bpy.data.objects)
        done |= IMPORTERS[kind](path)
        for obj in set(bpy.data.objects) - before:
            obj["hairgen_file"] = path
    objects = []
    for obj in bpy.data.objects:
        entry = {"name": obj.name, "type": obj.type, "file": obj.get("hairgen_file")}
        if obj.type == "CURVES":
            entry.update(curves_of(obj.data))
        elif obj.type == "MESH":
            entry.update(mesh_of(obj), materials=materials_of(obj))
        objects.append(entry)
    print(MARK + json.dumps({"result": sorted(done), "blender": bpy.app.version_string,
                             "objects": objects}))


if __name__ == "__main__":
    main(*sys.argv[1:])

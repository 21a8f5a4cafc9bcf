"""Export the meshes of a ``.blend`` for :func:`generator.scenes.user.load_user_scene` (bpy; run it alone):

    python -m generator.render.blend_import IN.blend OUT.npz

Every mesh object of the file's active scene is evaluated (modifiers applied), triangulated and written
in world coordinates times ``scene.unit_settings.scale_length`` (metres; Blender is +Z up already).

``OUT.npz`` keys (M objects): ``names (M,)`` object names, ``paths (M,)`` parent chain ``root/.../name``,
``colors (M, 3)`` base colour of the first material (Principled BSDF "Base Color", else the material's
viewport colour, else grey), ``hide_render (M,)`` bool, ``vertices (V, 3)`` float64 and ``faces (F, 3)``
int64 of all objects concatenated (face indices local to their object), ``vert_offsets (M+1,)``,
``face_offsets (M+1,)``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

DEFAULT_COLOR = (0.6, 0.6, 0.6)


def _base_color(obj) -> tuple[float, float, float]:
    mats = [s.material for s in obj.material_slots if s.material is not None]
    if not mats:
        return DEFAULT_COLOR
    mat = mats[0]
    if mat.use_nodes and mat.node_tree is not None:
        for node in mat.node_tree.nodes:
            if node.type == "BSDF_PRINCIPLED":
                return tuple(float(c) for c in node.inputs["Base Color"].default_value[:3])  # type: ignore
    return tuple(float(c) for c in mat.diffuse_color[:3])  # type: ignore[return-value]


def export(blend: Path, out: Path) -> int:
    """Write ``out`` from ``blend``; returns the number of mesh objects."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scale = float(scene.unit_settings.scale_length)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    names, paths, colors, hide, verts, faces = [], [], [], [], [], []
    for obj in scene.objects:
        if obj.type != "MESH":
            continue
        ev = obj.evaluated_get(depsgraph)
        me = ev.to_mesh()
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3, dtype=np.float32)
        me.vertices.foreach_get("co", co)
        tri = np.empty(len(me.loop_triangles) * 3, dtype=np.int32)
        me.loop_triangles.foreach_get("vertices", tri)
        M = np.array(ev.matrix_world, dtype=np.float64)  # column-vector convention
        world = (co.reshape(-1, 3).astype(np.float64) @ M[:3, :3].T + M[:3, 3]) * scale
        ev.to_mesh_clear()
        chain, p = [obj.name], obj.parent
        while p is not None:
            chain.append(p.name)
            p = p.parent
        names.append(obj.name)
        paths.append("/".join(reversed(chain)))
        colors.append(_base_color(obj))
        hide.append(bool(obj.hide_render))
        verts.append(world)
        faces.append(tri.reshape(-1, 3).astype(np.int64))
    vo = np.concatenate([[0], np.cumsum([len(v) for v in verts])]).astype(np.int64)
    fo = np.concatenate([[0], np.cumsum([len(f) for f in faces])]).astype(np.int64)
    np.savez(out, names=np.array(names, dtype=str), paths=np.array(paths, dtype=str),
             colors=np.array(colors, dtype=np.float64).reshape(-1, 3), hide_render=np.array(hide, dtype=bool),
             vertices=np.concatenate(verts) if verts else np.zeros((0, 3)),
             faces=np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64),
             vert_offsets=vo, face_offsets=fo)
    return len(names)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m generator.render.blend_import IN.blend OUT.npz", file=sys.stderr)
        return 2
    blend, out = Path(argv[0]), Path(argv[1])
    if not blend.is_file():
        print(f"{blend}: expected an existing .blend file", file=sys.stderr)
        return 2
    export(blend, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

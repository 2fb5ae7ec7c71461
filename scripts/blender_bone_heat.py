"""Blender's bone heat weights for a mesh and skeleton given as arrays (run inside Blender).

    blender -b --factory-startup --python scripts/blender_bone_heat.py -- IN.npz OUT.npz

IN.npz : vertices (n, 3) float, faces (m, 3) int, joints (19, 3), tails (19, 3), names (19,),
         parents (19,) int (-1 for the root).  The mesh is built with the same vertex order,
         the armature from the joints and tails (one bone per joint, head at the joint, tail
         at the bone's tail, unconnected), and the mesh parented with automatic weights
         (``parent_set(type='ARMATURE_AUTO')``, Blender's bone heat).  Everything is scaled
         by SCALE first: at a metre scale Blender's heat solver fails on most scans ("failed
         to find solution for one or more bones"), and the weights do not depend on scale.
OUT.npz : weights (n, 19) float32, each vertex's normalised bone heat weights (columns in
          ``names`` order; a vertex heat left unweighted has a zero row).
Used by scripts/weight_continuity.py.
"""
import sys

import bpy
import numpy as np


SCALE = 10.0


def main() -> None:
    src, dst = sys.argv[sys.argv.index("--") + 1:][:2]
    z = np.load(src)
    V, F = z["vertices"].astype(float) * SCALE, z["faces"].astype(int)
    joints, tails = z["joints"] * SCALE, z["tails"] * SCALE
    names = [str(s) for s in z["names"]]
    parents = z["parents"].astype(int)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mesh = bpy.data.meshes.new("body")
    mesh.from_pydata(V.tolist(), [], F.tolist())
    mesh.update()
    body = bpy.data.objects.new("body", mesh)
    bpy.context.scene.collection.objects.link(body)
    arm_data = bpy.data.armatures.new("rig")
    arm = bpy.data.objects.new("rig", arm_data)
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bones = []
    for i, n in enumerate(names):
        b = arm_data.edit_bones.new(n)
        b.head = joints[i].tolist()
        tail = tails[i]
        if np.linalg.norm(tail - joints[i]) < 1e-3:
            tail = joints[i] + [0.0, 0.1, 0.0]
        b.tail = tail.tolist()
        bones.append(b)
    for i, p in enumerate(parents):
        if p >= 0:
            bones[i].parent = bones[p]
            bones[i].use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.object.select_all(action="DESELECT")
    body.select_set(True)
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    col = {g.index: names.index(g.name) for g in body.vertex_groups if g.name in names}
    W = np.zeros((len(V), len(names)), dtype=np.float32)
    for v in mesh.vertices:
        for g in v.groups:
            if g.group in col:
                W[v.index, col[g.group]] = g.weight
    s = W.sum(1, keepdims=True)
    W = np.where(s > 0, W / np.where(s > 0, s, 1.0), 0.0).astype(np.float32)
    np.savez_compressed(dst, weights=W)
    print(f"bone heat: {int((s[:, 0] > 0).sum())} of {len(V)} vertices weighted")


main()

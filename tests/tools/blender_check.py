"""Import a .glb into Blender and write what Blender sees as JSON.

Run headless:
    blender -b --factory-startup --python tests/tools/blender_check.py -- FILE.glb OUT.json

OUT.json holds: armature count, bone names, mesh count and vertex counts, vertices with no
vertex-group weight, and for an animated file the action's frame range, how far the hips
and feet joints move (metres, world space), how far the skinned mesh moves, and at the
middle frame (and the first) the skinned positions of about 200 vertices per mesh (in
glTF's axes).
Any failure is written as {"error": "..."} and Blender exits 1.
"""
import json
import sys
import traceback

import bpy


def _numpy_workaround():
    """Blender 3.4's glTF importer still uses numpy.bool, gone from numpy >= 1.24."""
    import numpy  # raises here, inside the report, if Blender's Python has no numpy
    if not hasattr(numpy, "bool"):
        numpy.bool = bool


def _bone_world_heads(arm, names):
    return {n: arm.matrix_world @ arm.pose.bones[n].head for n in names if n in arm.pose.bones}


def _evaluated_vertices(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    co = [ev.matrix_world @ v.co for v in mesh.vertices]
    ev.to_mesh_clear()
    return co


def check(glb_path):
    _numpy_workaround()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb_path)
    scene = bpy.context.scene
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    meshes = [o for o in scene.objects if o.type == "MESH"]
    out = {
        "armature_count": len(armatures),
        "bone_names": [b.name for b in armatures[0].data.bones] if armatures else [],
        "mesh_count": len(meshes),
        "meshes": [],
    }
    for obj in meshes:
        names = {g.index: g.name for g in obj.vertex_groups}
        unweighted = 0
        for v in obj.data.vertices:
            if sum(g.weight for g in v.groups if g.group in names) <= 0:
                unweighted += 1
        out["meshes"].append({
            "name": obj.name, "vertex_count": len(obj.data.vertices),
            "unweighted_vertices": unweighted,
            "vertex_groups": sorted(names.values()),
            "armature_modifier": any(m.type == "ARMATURE" for m in obj.modifiers),
        })
    actions = list(bpy.data.actions)
    out["action_count"] = len(actions)
    if armatures and actions:
        arm = armatures[0]
        action = arm.animation_data.action if arm.animation_data else actions[0]
        start, end = (int(round(x)) for x in action.frame_range)
        out["action"] = {"name": action.name, "frame_start": start, "frame_end": end,
                         "fps": scene.render.fps}
        watched = ["hips", "left_foot", "right_foot"]
        scene.frame_set(start)
        first = _bone_world_heads(arm, watched)
        first_mesh = {o.name: _evaluated_vertices(o) for o in meshes}
        moved = {n: 0.0 for n in first}
        mesh_moved = {o.name: 0.0 for o in meshes}
        for frame in range(start, end + 1):
            scene.frame_set(frame)
            for n, p in _bone_world_heads(arm, watched).items():
                moved[n] = max(moved[n], (p - first[n]).length)
        mid = (start + end) // 2
        scene.frame_set(mid)
        sample = {}
        for o in meshes:
            now = _evaluated_vertices(o)
            mesh_moved[o.name] = max(((a - b).length for a, b in zip(now, first_mesh[o.name])),
                                     default=0.0)
            step = max(1, len(now) // 200)
            # Blender is Z up: glTF (x, y, z) = Blender (x, z, -y)
            sample[o.name] = {"indices": list(range(0, len(now), step)),
                              "positions": [[now[i].x, now[i].z, -now[i].y]
                                            for i in range(0, len(now), step)]}
        out["joint_max_displacement_m"] = moved
        out["mesh_max_displacement_mid_m"] = mesh_moved
        out["mid_frame"] = {"frame": mid, "time_s": mid / scene.render.fps, "meshes": sample}
        first_sample = {}                      # the same vertices at the first frame
        for name, co in first_mesh.items():
            step = max(1, len(co) // 200)
            first_sample[name] = {"indices": list(range(0, len(co), step)),
                                  "positions": [[co[i].x, co[i].z, -co[i].y]
                                                for i in range(0, len(co), step)]}
        out["first_frame"] = {"frame": start, "meshes": first_sample}
    return out


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 2:
        print("usage: blender -b --factory-startup --python blender_check.py -- FILE.glb OUT.json",
              file=sys.stderr)
        sys.exit(2)
    glb_path, out_path = argv
    try:
        result, code = check(glb_path), 0
    except Exception as exc:  # report, never hang Blender
        result, code = {"error": f"{type(exc).__name__}: {exc}",
                        "traceback": traceback.format_exc()}, 1
    with open(out_path, "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=1)
    sys.stdout.flush()
    sys.exit(code)


main()

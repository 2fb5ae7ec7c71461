"""Files in and out.

Scan meshes (``mesh``), the rig file (``rigfile``), 3D Slicer markups (``markups``), glTF
(``gltf``, with ``lod``), BVH (``bvh``), the set of files ``scanrig rig`` writes
(``outputs``), and the atomic writes under all of them (``atomic``).
"""

__all__ = ["atomic", "mesh", "rigfile", "markups", "gltf", "lod", "bvh", "outputs"]

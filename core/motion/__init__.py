"""Motion on a rig: BVH retargeting (``retarget``), skinning (``skinning``) and the
``scanrig animate`` logic (``animation``)."""

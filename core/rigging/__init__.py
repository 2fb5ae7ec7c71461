"""The paper's stages, in order.

Normalise (``normalize``), slice (``slicing``, ``sections``), segment (``segmentation``),
find landmarks (``landmarks``), medial axes (``medial_axis``), place the skeleton
(``skeleton``), split the body into parts (``parts``), map the surface onto the skeleton
(``mapping``), blend (``weights``), check plausibility (``qa``), and ``pipeline``, which runs
them: once per scan, then once per set of landmarks.
"""

"""mechatlas: force atlases of embryos and cell aggregates.

Label images (numpy arrays, axes (z, y, x)) in; multimaterial surface meshes, surface tensions,
pressures, stress tensors and pictures out — the same computations, numbers and messages as the
``mechatlas`` command line.

    import mechatlas
    labels, spacing = mechatlas.read_labels("labels.tif")
    result = mechatlas.infer(labels, spacing=spacing, tension="yd", stress=True)
    print(result.tensions)            # {(0, 1): 0.71, (0, 2): 1.06, (1, 2): 1.24}
    result.plot("atlas.png")          # the Rust renderer, no GUI needed

Conventions: mesh vertices are physical (x, y, z) — voxel (i, j, k) sits at (k·sx, j·sy, i·sz);
each triangle carries its material pair [a, b], a < b, normal from a into b; label 0 is the
exterior medium; tensions are relative (mean 1), pressures in tension per length unit.
"""

from ._native import Mesh, Result, infer, mesh, read_labels, read_mesh

__all__ = ["Mesh", "Result", "infer", "mesh", "read_labels", "read_mesh"]

"""mechatlas: force atlases of embryos and cell aggregates.

Label images in (numpy arrays, or .tif/.tiff/.npy files); multimaterial surface meshes, surface
tensions, pressures, stress tensors and pictures out — the same computations, JSON document and
error messages as the ``mechatlas`` command line, with the GIL released while the work runs.

    import mechatlas
    labels, spacing = mechatlas.read_labels("labels.tif")   # labels (z, y, x), spacing (z, y, x)
    result = mechatlas.infer(labels, spacing=spacing, tension="yd", stress=True)
    print(result.tensions)            # {(0, 1): 0.71, (0, 2): 1.06, (1, 2): 1.24}
    result.plot("atlas.png")          # the Rust renderer, no GUI needed

Axes: label arrays and spacings are (z, y, x), numpy's C order with x fastest, as the files store
them. Mesh vertices are physical (x, y, z): voxel (i, j, k) = (z, y, x) index sits at
(k·sx, j·sy, i·sz). Each triangle carries its material pair [a, b], a < b, normal from a into b;
label 0 is the exterior medium, ``OUTSIDE_IMAGE`` the far side of a crop face (a cell cut by the
image border). Tensions are relative (mean 1), pressures in tension per length unit.
"""

from ._native import OUTSIDE_IMAGE, SCHEMA, Mesh, Result, __version__, infer, mesh, read_labels, read_mesh

__all__ = ["OUTSIDE_IMAGE", "SCHEMA", "Mesh", "Result", "__version__", "infer", "mesh", "read_labels", "read_mesh"]

"""napari entry points (npe2 manifest ``napari.yaml``): a widget that meshes the selected Labels
layer and adds a Surface coloured by surface tension, and a reader for atlas files.

A Surface carries one value per vertex: each vertex gets the mean tension of the distinct
interfaces it lies on (a junction vertex the mean of its two or more interfaces). napari works
in (z, y, x); mechatlas vertices are physical (x, y, z), so they are reversed here.
"""

import numpy as np

import mechatlas


def vertex_tensions(mesh):
    """Per-vertex mean of the tensions of the distinct interfaces at each vertex (NaN where no
    interface at the vertex has a determined tension)."""
    triangles = np.asarray(mesh.triangles, dtype=np.int64)
    fields = mesh.fields
    tension = np.asarray(fields["tension"], dtype=np.float64)
    known = np.asarray(fields.get("tension_determined", np.ones_like(tension))) != 0
    materials = np.asarray(mesh.materials, dtype=np.int64)
    # One (vertex, interface) row per corner of a determined triangle, then each pair once.
    interface = materials[:, 0] * (materials.max() + 1) + materials[:, 1]
    rows = np.stack([triangles[known].ravel(), np.repeat(interface[known], 3), np.repeat(tension[known], 3)], axis=1)
    _, first = np.unique(rows[:, :2].astype(np.int64), axis=0, return_index=True)
    unique = rows[np.sort(first)]
    n = mesh.vertices.shape[0]
    sums = np.bincount(unique[:, 0].astype(np.int64), weights=unique[:, 2], minlength=n)
    counts = np.bincount(unique[:, 0].astype(np.int64), minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def surface_layer_data(mesh, name="tension"):
    """A napari ``LayerDataTuple`` of a Surface coloured by tension: vertices in (z, y, x)."""
    values = vertex_tensions(mesh)
    finite = values[np.isfinite(values)]
    limits = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if limits[0] == limits[1]:
        limits = (limits[0] - 0.5, limits[1] + 0.5)
    data = (np.ascontiguousarray(mesh.vertices[:, ::-1]), np.asarray(mesh.triangles, dtype=np.int64), np.nan_to_num(values, nan=limits[0]))
    meta = {"name": name, "colormap": "viridis", "contrast_limits": limits, "metadata": {"mechatlas": "tension per vertex (mean over its interfaces)"}}
    return (data, meta, "surface")


def tension_surface(labels: "napari.layers.Labels", min_distance: int = 3, tension: str = "yd") -> "napari.types.LayerDataTuple":
    """Meshes the Labels layer (its scale as the voxel spacing), infers the surface tensions and
    returns a Surface coloured by them, placed at the layer's translation."""
    spacing = tuple(float(s) for s in labels.scale[-3:])
    result = mechatlas.infer(np.asarray(labels.data), spacing=spacing, tension=tension, min_distance=min_distance)
    data, meta, kind = surface_layer_data(result.atlas, name=f"{labels.name} tension")
    meta["translate"] = tuple(float(t) for t in labels.translate[-3:])
    meta["metadata"]["tensions"] = {f"{a}-{b}": v for (a, b), v in result.tensions.items()}
    meta["metadata"]["warnings"] = list(result.warnings)
    return (data, meta, kind)


def get_reader(path):
    """npe2 reader: a mechatlas atlas (.vtp, .vtk, .ply, .rec with a `tension` field)."""
    if isinstance(path, list) or not str(path).lower().endswith((".vtp", ".vtk", ".ply", ".rec")):
        return None

    def read(path):
        mesh = mechatlas.read_mesh(path)
        if "tension" not in mesh.fields:
            raise ValueError(f"{path}: no `tension` triangle field; write an atlas with `mechatlas infer … -o ATLAS.vtp`")
        return [surface_layer_data(mesh, name=str(path).rsplit("/", 1)[-1])]

    return read

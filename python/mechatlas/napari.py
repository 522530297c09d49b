"""napari entry points (npe2 manifest ``napari.yaml``): a widget that meshes the selected Labels
layer (its scale as the voxel spacing) and adds a Surface coloured by surface tension, and a
reader for mechatlas atlas files.

The work is done by functions of plain data — ``tension_surface_data(labels, scale, …)`` and
``atlas_layer_data(path)``, each returning napari layer-data tuples — so that they can be tested
and used without napari; the widget and the reader only unwrap napari's objects around them.

A Surface carries one value per vertex: each vertex gets the mean tension of the distinct
interfaces it lies on, so a vertex inside one interface has that interface's tension and a
junction vertex the mean of its two or more interfaces. napari works in (z, y, x); mechatlas
vertices are physical (x, y, z), so their columns are reversed here.
"""

import os

import numpy as np

import mechatlas

ATLAS_EXTENSIONS = (".vtp", ".vtk", ".ply")


def vertex_tensions(mesh):
    """Per-vertex mean of the tensions of the distinct interfaces at each vertex, NaN where no
    interface at the vertex has a determined tension. `mesh` is an atlas (``Result.atlas`` or
    ``read_mesh`` of an atlas file)."""
    triangles = np.asarray(mesh.triangles, dtype=np.int64)
    fields = mesh.fields
    tension = np.asarray(fields["tension"], dtype=np.float64)
    known = np.asarray(fields.get("tension_determined", np.ones_like(tension))) != 0
    materials = np.asarray(mesh.materials, dtype=np.int64)
    # One (vertex, interface) row per corner of a determined triangle, then each pair once.
    interface = materials[:, 0] * (int(materials.max()) + 1) + materials[:, 1]
    corners = triangles[known].ravel()
    keys = np.stack([corners, np.repeat(interface[known], 3)], axis=1)
    _, first = np.unique(keys, axis=0, return_index=True)
    vertex, value = corners[first], np.repeat(tension[known], 3)[first]
    n = mesh.vertices.shape[0]
    sums = np.bincount(vertex, weights=value, minlength=n)
    counts = np.bincount(vertex, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def surface_layer_data(mesh, name="tension", translate=(0.0, 0.0, 0.0)):
    """A napari layer-data tuple ``((vertices, faces, values), meta, "surface")`` of an atlas:
    vertices (n, 3) in napari's (z, y, x), faces (m, 3), values the per-vertex tensions
    (``vertex_tensions``; vertices without a determined tension get the lowest value)."""
    values = vertex_tensions(mesh)
    finite = values[np.isfinite(values)]
    limits = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if limits[0] == limits[1]:
        limits = (limits[0] - 0.5, limits[1] + 0.5)
    vertices = np.ascontiguousarray(np.asarray(mesh.vertices)[:, ::-1])
    data = (vertices, np.asarray(mesh.triangles, dtype=np.int64), np.nan_to_num(values, nan=limits[0]))
    meta = {
        "name": name,
        "colormap": "viridis",
        "contrast_limits": limits,
        "translate": tuple(float(t) for t in translate),
        "metadata": {"mechatlas": "tension per vertex: the mean over the interfaces at the vertex"},
    }
    return (data, meta, "surface")


def tension_surface_data(labels, scale=(1.0, 1.0, 1.0), translate=(0.0, 0.0, 0.0), name="labels", **options):
    """Meshes a 3D label array (z, y, x) with voxel spacing `scale` (z, y, x), infers the
    tensions (``mechatlas.infer`` with `options`) and returns the Surface layer-data tuple at
    `translate`, with the tensions (``"a-b"`` keys) and the warnings in its metadata."""
    labels = np.asarray(labels)
    if labels.ndim != 3:
        raise ValueError(f"{name}: a Labels layer of {labels.ndim} dimensions; the tension surface needs a 3D (z, y, x) layer")
    spacing = tuple(float(s) for s in scale[-3:])
    result = mechatlas.infer(labels, spacing=spacing, **options)
    data, meta, kind = surface_layer_data(result.atlas, name=f"{name} tension", translate=translate[-3:])
    meta["metadata"]["tensions"] = {f"{a}-{b}": v for (a, b), v in result.tensions.items()}
    meta["metadata"]["pressures"] = {str(c): p for c, p in (result.pressures or {}).items()}
    meta["metadata"]["warnings"] = list(result.warnings)
    return (data, meta, kind)


def tension_surface(labels: "napari.layers.Labels", min_distance: int = 3, tension: str = "yd") -> "napari.types.LayerDataTuple":
    """The widget: meshes the selected Labels layer (its scale as the voxel spacing), infers the
    surface tensions and returns a Surface coloured by them at the layer's translation."""
    return tension_surface_data(labels.data, labels.scale, labels.translate, labels.name, min_distance=min_distance, tension=tension)


def atlas_layer_data(path):
    """The layer-data tuples of an atlas file (.vtp, .vtk, .ply written by ``mechatlas infer -o``
    or ``Result.atlas.save``): one Surface coloured by tension."""
    mesh = mechatlas.read_mesh(path)
    if "tension" not in mesh.fields:
        raise ValueError(f"{path}: no `tension` triangle field; write an atlas with `mechatlas infer … -o ATLAS.vtp`")
    return [surface_layer_data(mesh, name=os.path.basename(str(path)))]


def get_reader(path):
    """npe2 reader: the reading function for one atlas file, None for anything else."""
    if isinstance(path, (list, tuple)) or not str(path).lower().endswith(ATLAS_EXTENSIONS):
        return None
    return atlas_layer_data

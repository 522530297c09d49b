"""The napari entry points: vertex values from the interfaces' tensions, the widget function
called directly on a Labels-like layer, the reader; with napari installed, the manifest and a
headless viewer (QT_QPA_PLATFORM=offscreen)."""

import os
import types

import numpy as np
import pytest

import mechatlas
from mechatlas.napari import get_reader, surface_layer_data, tension_surface, vertex_tensions


def doublet_labels():
    """Two overlapping balls cut by their bisector plane x = 20: cells 1 (x < 20) and 2."""
    z, y, x = np.mgrid[0:32, 0:32, 0:40]
    r1 = (x - 14) ** 2 + (y - 16) ** 2 + (z - 16) ** 2 < 10**2
    r2 = (x - 26) ** 2 + (y - 16) ** 2 + (z - 16) ** 2 < 10**2
    labels = np.zeros((32, 32, 40), dtype=np.uint16)
    labels[r1 & (x < 20)] = 1
    labels[r2 & (x >= 20)] = 2
    return labels


@pytest.fixture(scope="module")
def result():
    return mechatlas.infer(doublet_labels(), spacing=(2.0, 1.0, 1.0))


def test_vertex_values_are_interface_tensions_and_junction_means(result):
    atlas = result.atlas
    values = vertex_tensions(atlas)
    tri, mat = atlas.triangles, atlas.materials
    interfaces_of = [set() for _ in range(atlas.vertices.shape[0])]
    for t, (a, b) in zip(tri, mat):
        for v in t:
            interfaces_of[v].add((int(a), int(b)))
    seen_junction = False
    for v, pairs in enumerate(interfaces_of):
        want = np.mean([result.tensions[p] for p in sorted(pairs)])
        assert values[v] == pytest.approx(want, rel=1e-12)
        seen_junction |= len(pairs) == 3
    assert seen_junction, "the doublet has junction vertices on all three interfaces"


def test_widget_function_meshes_a_labels_layer_with_its_scale():
    labels = doublet_labels()
    layer = types.SimpleNamespace(data=labels, scale=(2.0, 1.0, 1.0), translate=(0.0, 5.0, 0.0), name="cells")
    (vertices, faces, values), meta, kind = tension_surface(layer)
    assert kind == "surface"
    # napari order (z, y, x), physical units: z spans ≈ 20 voxels × 2, y ≈ 20 × 1, x ≈ 32 × 1.
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert 36 <= extent[0] <= 42 and 18 <= extent[1] <= 21 and 30 <= extent[2] <= 33, extent
    assert faces.shape[1] == 3 and values.shape == (vertices.shape[0],)
    assert meta["translate"] == (0.0, 5.0, 0.0) and meta["colormap"] == "viridis"
    direct = mechatlas.infer(labels, spacing=(2.0, 1.0, 1.0))
    assert meta["metadata"]["tensions"] == {f"{a}-{b}": v for (a, b), v in direct.tensions.items()}


def test_reader_reads_an_atlas(result, tmp_path):
    result.atlas.save(tmp_path / "atlas.vtp")
    assert get_reader(str(tmp_path / "labels.tif")) is None
    layers = get_reader(str(tmp_path / "atlas.vtp"))(str(tmp_path / "atlas.vtp"))
    (vertices, faces, values), meta, kind = layers[0]
    assert np.array_equal(vertices, result.atlas.vertices[:, ::-1])
    assert np.allclose(values, vertex_tensions(result.atlas))
    mechatlas.mesh(doublet_labels()).save(tmp_path / "bare.vtp")
    with pytest.raises(ValueError, match="no `tension` triangle field"):
        get_reader(str(tmp_path / "bare.vtp"))(str(tmp_path / "bare.vtp"))


def test_in_a_headless_napari_viewer():
    napari = pytest.importorskip("napari")
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from npe2 import PluginManager

    manifest = PluginManager.instance().get_manifest("mechatlas")
    assert {c.id for c in manifest.contributions.commands} == {"mechatlas.tension_surface", "mechatlas.get_reader"}
    viewer = napari.Viewer(show=False)
    try:
        labels = viewer.add_labels(doublet_labels(), scale=(2.0, 1.0, 1.0))
        data, meta, kind = tension_surface(labels)
        surface = viewer.add_surface(data, **{k: v for k, v in meta.items() if k != "metadata"})
        assert surface.data[0].shape == data[0].shape
    finally:
        viewer.close()

"""The napari entry points: vertex values from the interfaces' tensions, the widget's work on a
label array and a scale, the reader — all without napari; and, when napari is installed (`make
test-napari`), the manifest and the widget and reader on a headless viewer model."""

import types

import numpy as np
import pytest

import mechatlas
from mechatlas.napari import atlas_layer_data, get_reader, tension_surface, tension_surface_data, vertex_tensions


def doublet_labels():
    """Two balls of radius 12 (physical, with voxels of (z, y, x) sides SCALE = (2, 1, 1)) whose
    centres are 16 apart along x, cut by their bisector plane: cells 1 (x < 24) and 2, well
    inside a (z, y, x) = (20, 40, 48) image."""
    z, y, x = np.mgrid[0:20, 0:40, 0:48]
    zc = 2.0 * z + 1.0
    r1 = (x - 16) ** 2 + (y - 20) ** 2 + (zc - 20) ** 2 < 12**2
    r2 = (x - 32) ** 2 + (y - 20) ** 2 + (zc - 20) ** 2 < 12**2
    labels = np.zeros((20, 40, 48), dtype=np.uint16)
    labels[r1 & (x < 24)] = 1
    labels[r2 & (x >= 24)] = 2
    return labels


SCALE = (2.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def result():
    return mechatlas.infer(doublet_labels(), spacing=SCALE, unit="µm")


def test_vertex_values_are_interface_tensions_and_junction_means(result):
    atlas = result.atlas
    values = vertex_tensions(atlas)
    interfaces_of = [set() for _ in range(atlas.vertices.shape[0])]
    for t, (a, b) in zip(atlas.triangles, atlas.materials):
        for v in t:
            interfaces_of[v].add((int(a), int(b)))
    junctions = 0
    for v, pairs in enumerate(interfaces_of):
        want = np.mean([result.tensions[p] for p in sorted(pairs)])
        assert values[v] == pytest.approx(want, rel=1e-12)
        junctions += len(pairs) == 3
    assert junctions > 0, "the doublet has junction vertices on all three interfaces"


def test_tension_surface_of_labels_and_a_scale():
    (vertices, faces, values), meta, kind = tension_surface_data(doublet_labels(), SCALE, (0.0, 5.0, 0.0), "cells", unit="µm")
    assert kind == "surface"
    # napari order (z, y, x), physical: the balls span 24 in z and y (12 voxels of 2 in z; with
    # the scale ignored z would span 12) and 16 + 24 = 40 in x, each within 2.5.
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert np.allclose(extent, (24.0, 24.0, 40.0), atol=2.5), extent
    assert faces.shape[1] == 3 and faces.max() < vertices.shape[0] and values.shape == (vertices.shape[0],)
    assert meta["translate"] == (0.0, 5.0, 0.0) and meta["colormap"] == "viridis" and meta["name"] == "cells tension"
    direct = mechatlas.infer(doublet_labels(), spacing=SCALE, unit="µm")
    assert meta["metadata"]["tensions"] == {f"{a}-{b}": v for (a, b), v in direct.tensions.items()}
    assert np.array_equal(values, vertex_tensions(direct.atlas))
    # The widget unwraps a Labels layer into the same call.
    layer = types.SimpleNamespace(data=doublet_labels(), scale=SCALE, translate=(0.0, 5.0, 0.0), name="cells")
    (v2, f2, values2), meta2, _ = tension_surface(layer)
    assert np.array_equal(v2, vertices) and np.array_equal(values2, values) and meta2["name"] == meta["name"]
    with pytest.raises(ValueError, match="needs a 3D"):
        tension_surface_data(doublet_labels()[0], SCALE[1:])


def test_reader_reads_an_atlas(result, tmp_path):
    result.atlas.save(tmp_path / "atlas.vtp")
    assert get_reader(str(tmp_path / "labels.tif")) is None
    assert get_reader([str(tmp_path / "atlas.vtp")]) is None
    reader = get_reader(str(tmp_path / "atlas.vtp"))
    (vertices, faces, values), meta, kind = reader(str(tmp_path / "atlas.vtp"))[0]
    assert kind == "surface" and meta["name"] == "atlas.vtp"
    assert np.array_equal(vertices, result.atlas.vertices[:, ::-1])
    assert np.array_equal(values, vertex_tensions(result.atlas))
    mechatlas.mesh(doublet_labels()).save(tmp_path / "bare.vtp")
    with pytest.raises(ValueError, match="no `tension` triangle field"):
        atlas_layer_data(str(tmp_path / "bare.vtp"))


def test_in_a_headless_napari_viewer_model(tmp_path, result):
    pytest.importorskip("napari")
    from napari.components import ViewerModel
    from npe2 import PluginManager

    plugins = PluginManager.instance()
    plugins.discover()
    manifest = plugins.get_manifest("mechatlas")
    assert {c.id for c in manifest.contributions.commands} == {"mechatlas.tension_surface", "mechatlas.get_reader"}
    viewer = ViewerModel()
    labels = viewer.add_labels(doublet_labels(), scale=SCALE, name="cells")
    data, meta, kind = tension_surface(labels)
    surface = viewer.add_surface(data, **{k: v for k, v in meta.items() if k != "metadata"})
    assert np.array_equal(surface.data[0], data[0]) and tuple(surface.scale) == (1.0, 1.0, 1.0)
    result.atlas.save(tmp_path / "atlas.vtp")
    layers = viewer.open(str(tmp_path / "atlas.vtp"), plugin="mechatlas")
    assert len(layers) == 1 and layers[0]._type_string == "surface"

"""The Python API against the command line on the same input, and its arrays' shapes, dtypes,
axis conventions and error types.

The CLI binary is $MECHATLAS_BIN, else `mechatlas` on the PATH, else the release build under
$CARGO_TARGET_DIR (what `make test` builds before running these tests)."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import mechatlas


def cli_binary():
    candidates = [os.environ.get("MECHATLAS_BIN"), shutil.which("mechatlas")]
    target = os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/mechatlas-target"))
    candidates.append(os.path.join(target, "release", "mechatlas"))
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    raise RuntimeError("the mechatlas binary was not found: set MECHATLAS_BIN or build it (cargo build --release)")


def cli(*args):
    run = subprocess.run([cli_binary(), "--quiet", *map(str, args)], capture_output=True, text=True)
    return run


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The bundled scene: `mechatlas demo` writes labels.tif (96³, two cells)."""
    out = tmp_path_factory.mktemp("demo")
    run = cli("demo", "--out", out)
    assert run.returncode == 0, run.stderr
    return out


@pytest.fixture(scope="module")
def cli_result(demo):
    out = demo / "cli.json"
    run = cli("infer", demo / "labels.tif", "--tension", "all", "--stress", "--json", out, "-o", demo / "cli_atlas.vtp")
    assert run.returncode == 0, run.stderr
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def py_result(demo):
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    return mechatlas.infer(labels, spacing=spacing, tension="all", stress=True)


def test_read_labels_round_trips_an_npy_with_its_axes(tmp_path):
    labels = np.zeros((3, 4, 5), dtype=np.uint16)
    labels[1, 2, 3] = 7
    labels[2, 0, 4] = 1
    np.save(tmp_path / "l.npy", labels)
    read, spacing = mechatlas.read_labels(tmp_path / "l.npy")
    assert read.shape == (3, 4, 5) and read.dtype == np.uint16
    assert np.array_equal(read, labels)
    assert spacing == (1.0, 1.0, 1.0)


def test_read_labels_of_the_demo(demo):
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    assert labels.shape == (96, 96, 96)
    assert spacing == (1.0, 1.0, 1.0)
    assert set(np.unique(labels)) == {0, 1, 2}


def box_labels():
    """Cell 1 is a box of 16 (x) × 8 (y) × 4 (z) voxels in a (z, y, x) = (10, 14, 24) image."""
    labels = np.zeros((10, 14, 24), dtype=np.uint8)
    labels[3:7, 3:11, 4:20] = 1
    return labels


def test_mesh_arrays_axes_and_dtypes():
    spacing = (3.0, 1.0, 0.5)  # (sz, sy, sx)
    m = mechatlas.mesh(box_labels(), spacing=spacing)
    v, t, mat = m.vertices, m.triangles, m.materials
    assert v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert t.dtype == np.uint32 and t.shape[1] == 3 and mat.dtype == np.uint32 and mat.shape == (t.shape[0], 2)
    assert t.max() < v.shape[0]
    assert np.all(mat[:, 0] < mat[:, 1]) and set(np.unique(mat)) == {0, 1}
    # Vertices are (x, y, z): the extents in voxels of each axis are those of the box (16, 8, 4,
    # within a voxel: the surface lies between the last inside and first outside voxel centres).
    extent_vox = (v.max(axis=0) - v.min(axis=0)) / np.array([spacing[2], spacing[1], spacing[0]])
    for got, want in zip(extent_vox, (16, 8, 4)):
        assert want - 1.5 <= got <= want + 0.5, extent_vox
    assert m.cells == [1]
    with pytest.raises(ValueError):
        v[0, 0] = 1.0  # a read-only view of the mesh's memory
    assert not v.flags.owndata


def test_mesh_equals_the_cli_byte_for_byte(demo, tmp_path):
    run = cli("mesh", demo / "labels.tif", "-o", tmp_path / "cli.vtp", "--min-distance", "4")
    assert run.returncode == 0, run.stderr
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    mechatlas.mesh(labels, spacing=spacing, min_distance=4).save(tmp_path / "py.vtp")
    assert (tmp_path / "py.vtp").read_bytes() == (tmp_path / "cli.vtp").read_bytes()


def pair(name):
    a, b = name.split("-")
    return (int(a), int(b))


def test_infer_equals_the_cli(py_result, cli_result):
    by_method = py_result.tensions_by_method
    assert list(by_method) == list(cli_result["tensions"])
    for method, result in cli_result["tensions"].items():
        assert by_method[method] == {pair(k): v for k, v in result["values"].items()}, method
    first = next(iter(cli_result["tensions"].values()))
    assert py_result.tensions == {pair(k): v for k, v in first["values"].items()}
    assert py_result.std_errors == {pair(k): v for k, v in first["std_errors"].items()}
    assert py_result.pressures == {int(k): v for k, v in cli_result["pressures"]["values"].items()}
    for cell, s in cli_result["stress"].items():
        mine = py_result.stress[int(cell)]
        assert np.array_equal(mine["tensor"], np.array(s["tensor"]))
        assert np.array_equal(mine["principal"], np.array(s["eigenvalues"]))
        assert np.array_equal(mine["axes"], np.array(s["eigenvectors"]))
    assert py_result.warnings == cli_result["warnings"]
    mine = json.loads(py_result.to_json())
    for key in ("mesher", "spacing", "mesh", "angles", "tensions", "pressures", "stress", "warnings"):
        assert mine[key] == cli_result[key], key


def test_infer_on_a_mesh_equals_infer_on_its_labels(demo, py_result):
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    m = mechatlas.mesh(labels, spacing=spacing)
    r = mechatlas.infer(m, tension="all", stress=True)
    assert r.tensions_by_method == py_result.tensions_by_method
    assert r.pressures == py_result.pressures


def test_atlas_fields_and_picture_equal_the_clis(demo, py_result, tmp_path):
    atlas = py_result.atlas
    tension = atlas.fields["tension"]
    assert tension.shape == (atlas.triangles.shape[0],)
    for (a, b), value in py_result.tensions.items():
        on = (atlas.materials[:, 0] == a) & (atlas.materials[:, 1] == b)
        assert np.all(tension[on] == value)
    # The picture is the renderer's, byte for byte the CLI's on the same atlas.
    run = cli("render", demo / "cli_atlas.vtp", "-o", tmp_path / "cli.png")
    assert run.returncode == 0, run.stderr
    png = py_result.plot(tmp_path / "py.png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(png[16:20], "big") == 1200 and int.from_bytes(png[20:24], "big") == 800
    assert png == (tmp_path / "cli.png").read_bytes() == (tmp_path / "py.png").read_bytes()
    stress_png = py_result.plot(field="stress", view="x", size=(400, 300))
    assert int.from_bytes(stress_png[16:20], "big") == 400
    atlas.save(tmp_path / "a.vtp")
    assert (tmp_path / "a_stress.vtp").is_file()


def test_errors_are_python_exceptions_with_the_clis_messages(tmp_path):
    good = box_labels()
    with pytest.raises(TypeError, match="floating point"):
        mechatlas.mesh(good.astype(np.float32))
    np.save(tmp_path / "f.npy", good.astype(np.float32))
    run = cli("mesh", tmp_path / "f.npy", "-o", tmp_path / "f.vtp")
    assert run.returncode != 0 and "label images must hold integers" in run.stderr
    with pytest.raises(TypeError, match="label images must hold integers"):
        mechatlas.infer(good.astype(np.float64))
    with pytest.raises(ValueError, match="only 2D .* and 3D .* label images are accepted"):
        mechatlas.mesh(good[None, ...])
    with pytest.raises(ValueError, match="three numbers"):
        mechatlas.mesh(good, spacing=(1.0, 1.0))
    with pytest.raises(ValueError, match="every spacing must be a finite number > 0"):
        mechatlas.mesh(good, spacing=(1.0, -1.0, 1.0))
    negative = good.astype(np.int32)
    negative[0, 0, 0] = -4
    with pytest.raises(ValueError, match="negative label -4"):
        mechatlas.mesh(negative)
    with pytest.raises(ValueError, match="at least two labels"):
        mechatlas.mesh(np.ones((4, 4, 4), dtype=np.uint8))
    with pytest.raises(TypeError, match="numpy label array .* or a mechatlas.Mesh"):
        mechatlas.infer("labels.tif")
    with pytest.raises(TypeError, match="unknown option `facet_size` for mesher dw"):
        mechatlas.mesh(good, facet_size=2.0)
    with pytest.raises(ValueError, match="unknown tension method `young`"):
        mechatlas.infer(good, tension="young")
    with pytest.raises(ValueError, match="stress needs pressures"):
        mechatlas.infer(good, pressure=None, stress=True)
    with pytest.raises(OSError):
        mechatlas.read_labels(tmp_path / "missing.tif")


def test_to_pandas(py_result):
    pd = pytest.importorskip("pandas")
    df = py_result.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == ["method", "a", "b", "tension", "std_error"]
    assert len(df) == 6 * 3


def test_to_pyvista(py_result):
    pytest.importorskip("pyvista")
    poly = py_result.atlas.to_pyvista()
    assert poly.n_points == py_result.atlas.vertices.shape[0]
    assert poly.n_cells == py_result.atlas.triangles.shape[0]
    assert np.array_equal(poly.cell_data["label_b"], py_result.atlas.materials[:, 1])
    assert np.array_equal(poly.cell_data["tension"], py_result.atlas.fields["tension"])

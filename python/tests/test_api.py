"""The Python API against the command line on the same input — the same mesh bytes, the same JSON
document, tables and picture — and its arrays' shapes, dtypes, axis conventions, error types and
GIL release.

The CLI binary is $MECHATLAS_BIN (what `make test` sets), else `mechatlas` on the PATH, else the
release build under $CARGO_TARGET_DIR."""

import io
import json
import os
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

import mechatlas


def cli_binary():
    target = os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/mechatlas-target"))
    for c in (os.environ.get("MECHATLAS_BIN"), shutil.which("mechatlas"), os.path.join(target, "release", "mechatlas")):
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    raise RuntimeError("the mechatlas binary was not found: set MECHATLAS_BIN or build it (cargo build --release)")


def cli(*args):
    return subprocess.run([cli_binary(), "--quiet", *map(str, args)], capture_output=True, text=True)


def without_run_details(document):
    """The document less what differs between two runs of the same input: the timings and the
    provenance's command line."""
    document = json.loads(json.dumps(document))
    document.pop("timings_s")
    document["provenance"].pop("command_line")
    return document


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The bundled scene: `mechatlas demo` writes labels.tif (an asymmetric doublet) and its atlas."""
    out = tmp_path_factory.mktemp("demo")
    run = cli("demo", "--out", out)
    assert run.returncode == 0, run.stderr
    return out


@pytest.fixture(scope="module")
def cli_result(demo):
    out = demo / "cli.json"
    run = cli("infer", demo / "labels.tif", "--tension", "all", "--stress", "--json", out, "-o", demo / "cli_atlas.vtp", "--csv", demo / "csv")
    assert run.returncode == 0, run.stderr
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def py_result(demo):
    return mechatlas.infer(demo / "labels.tif", tension="all", stress=True)


def box_labels():
    """Cell 1 is a box of 48 (x) × 24 (y) × 12 (z) voxels in a (z, y, x) = (20, 32, 56) image,
    from voxel (x, y, z) = (4, 4, 4): with spacing (z, y, x) = (2, 1, 0.5) a cube of side 24."""
    labels = np.zeros((20, 32, 56), dtype=np.uint8)
    labels[4:16, 4:28, 4:52] = 1
    return labels


BOX_SPACING = (2.0, 1.0, 0.5)


def test_read_labels_keeps_numpys_axes_and_a_narrow_dtype(tmp_path):
    labels = np.zeros((3, 4, 5), dtype=np.uint16)
    labels[1, 2, 3] = 7
    labels[2, 0, 4] = 1
    np.save(tmp_path / "l.npy", labels)
    read, spacing = mechatlas.read_labels(tmp_path / "l.npy")
    assert read.shape == (3, 4, 5) and read.dtype == np.uint16
    assert np.array_equal(read, labels)
    assert spacing == (1.0, 1.0, 1.0)
    wide = labels.astype(np.uint32)
    wide[0, 0, 0] = 70000
    np.save(tmp_path / "w.npy", wide)
    read, _ = mechatlas.read_labels(tmp_path / "w.npy")
    assert read.dtype == np.uint32 and np.array_equal(read, wide)
    np.save(tmp_path / "flat.npy", labels[1])
    read, _ = mechatlas.read_labels(tmp_path / "flat.npy")
    assert read.shape == (4, 5) and np.array_equal(read, labels[1])


def test_read_labels_of_the_demo_reads_the_tiffs_spacing(demo):
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    assert labels.ndim == 3 and labels.dtype == np.uint16
    assert spacing == (1.0, 1.0, 1.0)
    assert set(np.unique(labels).tolist()) == {0, 1, 2}


def test_mesh_arrays_axes_and_dtypes_on_a_z_anisotropic_box():
    m = mechatlas.mesh(box_labels(), spacing=BOX_SPACING, unit="µm")
    v, t, mat = m.vertices, m.triangles, m.materials
    assert v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert t.dtype == np.uint32 and t.shape[1] == 3 and mat.dtype == np.uint32 and mat.shape == (t.shape[0], 2)
    assert t.max() < v.shape[0]
    assert np.all(mat[:, 0] < mat[:, 1]) and set(np.unique(mat).tolist()) == {0, 1}
    # Vertices are physical (x, y, z): the box of 48 × 24 × 12 voxels of (x, y, z) sides
    # (0.5, 1, 2) is a cube of side 24 (a permutation of the axes would give sides 6 to 96),
    # centred on voxel (27.5, 15.5, 9.5) · (0.5, 1, 2) = (13.75, 15.5, 19). The surface lies
    # within a voxel of the voxels' faces.
    extent = v.max(axis=0) - v.min(axis=0)
    assert np.all((extent > 22.0) & (extent < 27.0)), extent
    centre = (v.max(axis=0) + v.min(axis=0)) / 2
    assert np.allclose(centre, (13.75, 15.5, 19.0), atol=0.5), centre
    # The enclosed volume (divergence theorem over the triangles) is the voxels' 24³ within 5 %.
    a, b, c = (v[t[:, k].astype(np.int64)] for k in range(3))
    volume = abs(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0)
    assert abs(volume / 24.0**3 - 1.0) < 0.05, volume
    assert m.cells == [1] and m.spacing == BOX_SPACING
    with pytest.raises(ValueError):
        v[0, 0] = 1.0  # a read-only view of the mesh's memory
    assert not v.flags.owndata and not t.flags.owndata


def test_mesh_equals_the_cli_byte_for_byte(demo, tmp_path):
    run = cli("mesh", demo / "labels.tif", "-o", tmp_path / "cli.vtp", "--min-distance", "4")
    assert run.returncode == 0, run.stderr
    mechatlas.mesh(demo / "labels.tif", min_distance=4).save(tmp_path / "path.vtp")
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    mechatlas.mesh(labels, spacing=spacing, min_distance=4).save(tmp_path / "array.vtp")
    cli_bytes = (tmp_path / "cli.vtp").read_bytes()
    assert (tmp_path / "path.vtp").read_bytes() == cli_bytes
    assert (tmp_path / "array.vtp").read_bytes() == cli_bytes


def test_mesh_of_an_npy_equals_the_cli_on_the_same_axes(tmp_path):
    """The CLI reads the .npy numpy wrote; the same array meshed in Python gives the same bytes,
    so both read (z, y, x) alike."""
    np.save(tmp_path / "box.npy", box_labels())
    run = cli("mesh", tmp_path / "box.npy", "-o", tmp_path / "cli.vtp", "--spacing", "2,1,0.5")
    assert run.returncode == 0, run.stderr
    mechatlas.mesh(box_labels(), spacing=BOX_SPACING).save(tmp_path / "py.vtp")
    assert (tmp_path / "py.vtp").read_bytes() == (tmp_path / "cli.vtp").read_bytes()


def test_infer_document_equals_the_clis(py_result, cli_result):
    mine = json.loads(py_result.to_json())
    assert mine["schema"] == mechatlas.SCHEMA == "mechatlas/infer/1"
    assert set(mine["timings_s"]) == set(cli_result["timings_s"])
    assert without_run_details(mine) == without_run_details(cli_result)


def pair(name):
    a, b = name.split("-")
    return (int(a), int(b))


def test_result_attributes_are_the_documents_values(py_result, cli_result):
    by_method = py_result.tensions_by_method
    assert list(by_method) == ["yd", "pyd", "lami", "ilami", "loglami", "variational"]  # request order
    assert set(by_method) == set(cli_result["tensions"])
    for method, result in cli_result["tensions"].items():
        assert by_method[method] == {pair(k): v for k, v in result["values"].items()}, method
    first = cli_result["tensions"]["yd"]  # the first requested (the document's keys are sorted)
    assert py_result.tensions == {pair(k): v for k, v in first["values"].items()}
    assert py_result.std_errors == {pair(k): v for k, v in first["std_errors"].items()}
    assert py_result.pressures == {int(k): v for k, v in cli_result["pressures"]["values"].items()}
    assert py_result.pressure_std_errors == {int(k): v for k, v in cli_result["pressures"]["std_errors"].items()}
    assert set(py_result.stress) == {int(k) for k in cli_result["stress"]["cells"]}
    for cell, s in cli_result["stress"]["cells"].items():
        mine = py_result.stress[int(cell)]
        assert np.array_equal(mine["tensor"], np.array(s["tensor"]))
        assert np.array_equal(mine["eigenvalues"], np.array(s["eigenvalues"]))
        assert np.array_equal(mine["axes"], np.array(s["eigenvectors"]))
    assert len(py_result.warnings) == cli_result["warnings"]["total"]


def test_infer_on_an_array_equals_infer_on_its_file(demo, py_result, cli_result):
    labels, spacing = mechatlas.read_labels(demo / "labels.tif")
    r = mechatlas.infer(labels, spacing=spacing, unit=cli_result["unit"], tension="all", stress=True)
    mine = json.loads(r.to_json())
    for key in ("mesher", "border", "spacing", "unit", "mesh", "mesh_report", "angles", "tensions", "pressures", "stress"):
        assert mine[key] == cli_result[key], key
    assert mine["input"] == "labels array" and mine["provenance"]["inputs"] == []


def test_infer_on_a_mesh_from_mesh_is_infer_on_its_labels(demo, py_result):
    m = mechatlas.mesh(demo / "labels.tif")
    r = mechatlas.infer(m, tension="all", stress=True)
    assert without_run_details(json.loads(r.to_json())) == without_run_details(json.loads(py_result.to_json()))


def test_infer_on_a_mesh_file_equals_the_cli(demo, tmp_path):
    mesh_file = demo / "atlas.vtp"
    run = cli("infer", mesh_file, "--tension", "yd,variational", "--json", tmp_path / "cli.json")
    assert run.returncode == 0, run.stderr
    cli_doc = json.loads((tmp_path / "cli.json").read_text())
    by_path = mechatlas.infer(mesh_file, tension="yd,variational")
    assert without_run_details(json.loads(by_path.to_json())) == without_run_details(cli_doc)
    read = mechatlas.read_mesh(mesh_file)
    assert read.spacing is None and "tension" in read.fields
    by_object = json.loads(mechatlas.infer(read, tension=["yd", "variational"]).to_json())
    for key in ("angles", "tensions", "pressures", "mesh", "mesh_report"):
        assert by_object[key] == cli_doc[key], key


def test_tables_equal_the_clis_csv(demo, py_result, cli_result):
    pd = pytest.importorskip("pandas")
    for table in ("tensions", "pressures", "stress"):
        mine = py_result.to_pandas(table)
        assert isinstance(mine, pd.DataFrame)
        theirs = pd.read_csv(demo / "csv" / f"{table}.csv")
        pd.testing.assert_frame_equal(mine, theirs)
    assert len(py_result.to_pandas()) >= 6 * 3  # six methods × three interfaces
    with pytest.raises(ValueError, match="accepted: tensions, pressures, stress"):
        py_result.to_pandas("areas")


def test_atlas_fields_and_picture_equal_the_clis(demo, py_result, cli_result, tmp_path):
    atlas = py_result.atlas
    tension = atlas.fields["tension"]
    assert tension.shape == (atlas.triangles.shape[0],) and tension.dtype == np.float64
    for (a, b), value in py_result.tensions.items():
        on = (atlas.materials[:, 0] == a) & (atlas.materials[:, 1] == b)
        assert on.any() and np.all(tension[on] == value)
    run = cli("render", demo / "cli_atlas.vtp", "-o", tmp_path / "cli.png", "--length-unit", cli_result["unit"])
    assert run.returncode == 0, run.stderr
    png = py_result.plot(tmp_path / "py.png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(png[16:20], "big") == 1200 and int.from_bytes(png[20:24], "big") == 800
    assert png == (tmp_path / "cli.png").read_bytes() == (tmp_path / "py.png").read_bytes()
    stress_png = py_result.plot(field="stress", view="x", size=(400, 300))
    assert int.from_bytes(stress_png[16:20], "big") == 400 and int.from_bytes(stress_png[20:24], "big") == 300
    atlas.save(tmp_path / "a.vtp")
    assert (tmp_path / "a_stress.vtp").is_file()
    with pytest.raises(ValueError, match="accepted: iso, x, y, z"):
        py_result.plot(view="top")


def test_to_pyvista_is_what_pyvista_reads_of_the_saved_atlas(py_result, tmp_path):
    pv = pytest.importorskip("pyvista")
    poly = py_result.atlas.to_pyvista()
    py_result.atlas.save(tmp_path / "atlas.vtp")
    read = pv.read(tmp_path / "atlas.vtp")
    assert np.array_equal(poly.points, read.points)
    assert np.array_equal(poly.faces, read.faces)
    for name in read.cell_data.keys():
        assert np.array_equal(np.asarray(poly.cell_data[name]), np.asarray(read.cell_data[name])), name


def test_pyvista_picture(py_result, tmp_path):
    pytest.importorskip("pyvista")
    png = py_result.plot(tmp_path / "pv.png", backend="pyvista", size=(320, 240))
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / "pv.png").is_file()
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert image.shape == (240, 320, 3)
    # Something was drawn on the white background.
    assert (image != 255).any(axis=2).mean() > 0.01


def test_errors_are_python_exceptions_with_the_clis_messages(tmp_path):
    good = box_labels()
    np.save(tmp_path / "f.npy", good.astype(np.float32))
    run = cli("mesh", tmp_path / "f.npy", "-o", tmp_path / "f.vtp")
    assert run.returncode != 0 and "label images must hold integers" in run.stderr
    with pytest.raises(TypeError, match="pixels are floating point .*label images must hold integers"):
        mechatlas.mesh(good.astype(np.float32))
    with pytest.raises(TypeError, match="label images must hold integers"):
        mechatlas.infer(good.astype(np.float64))
    with pytest.raises(ValueError, match=r"4 dimensions .*only 2D \(y, x\) and 3D \(z, y, x\) label images are accepted"):
        mechatlas.mesh(good[None, ...])
    with pytest.raises(ValueError, match=r"spacing must be three numbers \(z, y, x\); got 2"):
        mechatlas.mesh(good, spacing=(1.0, 1.0))
    with pytest.raises(ValueError, match="every spacing must be a finite number > 0"):
        mechatlas.mesh(good, spacing=(1.0, -1.0, 1.0))
    negative = good.astype(np.int32)
    negative[0, 0, 0] = -4
    with pytest.raises(ValueError, match="negative label -4 at voxel 0"):
        mechatlas.mesh(negative)
    with pytest.raises(ValueError, match="at least two"):
        mechatlas.mesh(np.ones((4, 4, 4), dtype=np.uint8))
    with pytest.raises(TypeError, match=r"numpy label array \(z, y, x\), a mechatlas.Mesh, or the path"):
        mechatlas.infer([[1, 2], [3, 4]])
    with pytest.raises(TypeError, match="unknown option `facet_sise` for mesh; accepted: border"):
        mechatlas.mesh(good, facet_sise=2.0)
    run = cli("infer", tmp_path / "f.npy", "--tension", "young")
    message = "unknown tension method `young`; accepted: yd, pyd, lami, ilami, loglami, variational, all"
    assert run.returncode != 0 and message in run.stderr
    with pytest.raises(ValueError, match=message):
        mechatlas.infer(good, tension="young")
    with pytest.raises(ValueError, match="needs pressures"):
        mechatlas.infer(good, pressure=None, stress=True)
    with pytest.raises(OSError, match="missing.tif"):
        mechatlas.read_labels(tmp_path / "missing.tif")
    with pytest.raises(ValueError, match="unknown mesher `gmsh`"):
        mechatlas.mesh(good, mesher="gmsh")


def test_the_gil_is_released_while_meshing():
    """A Python thread keeps running in the middle of a `mesh` call: with the GIL held through the
    call it could run only before the call enters the library and after it returns."""
    # Large enough that the call lasts well over 0.05 s on an idle machine.
    z, y, x = np.mgrid[0:96, 0:96, 0:128]
    labels = np.zeros((96, 96, 128), dtype=np.uint16)
    labels[(x - 44) ** 2 + (y - 48) ** 2 + (z - 48) ** 2 < 30**2] = 1
    labels[((x - 84) ** 2 + (y - 48) ** 2 + (z - 48) ** 2 < 30**2) & (x >= 64)] = 2
    stamps, running, done = [], threading.Event(), threading.Event()

    def tick():
        running.set()
        last = 0.0
        while not done.is_set():
            now = time.perf_counter()
            if now - last > 1e-3:
                stamps.append(now)
                last = now

    thread = threading.Thread(target=tick)
    thread.start()
    running.wait()
    start = time.perf_counter()
    mechatlas.mesh(labels)
    end = time.perf_counter()
    done.set()
    thread.join()
    elapsed = end - start
    assert elapsed > 0.05, "the call is long enough to tell"
    middle = [t for t in stamps if start + 0.25 * elapsed < t < end - 0.25 * elapsed]
    assert len(middle) > 5, (len(middle), elapsed)

#!/usr/bin/env python3
"""Mesh a label image with the Python peer dw3d (PyPI `delaunay-watershed-3d` 0.7.0), timed per stage.

Run it with the peers' venv (created by `comparisons/peers/setup.sh`):

    comparisons/.venv-peers/bin/python comparisons/peers/run_dw3d.py LABELS.npy \
        --min-distance 3 --out MESH.rec --json TIMINGS.json

It uses dw3d's default algorithm (`dw3d.get_default_mesh_reconstruction_algorithm`, the dithered
point placement with seed 42 and junction relocation on), meshes the mask on its own voxel grid
(`construct_mesh_from_segmentation_mask`: points in voxel units, columns in the array's axis order,
(z, y, x) for a (z, y, x) stack) and writes the mesh with dw3d's own writer
(`MeshReconstructionAlgorithm.save_to_rec_mesh`), binary by default. The `.rec` layouts are described
in `comparisons/peers/README.md`.

With `--spacing Z,Y,X` (or `--spacing tiff`: the TIFF's ImageJ metadata) and voxels longer along
one axis, the mask is meshed by dw3d's own route for anisotropic stacks,
`construct_mesh_in_physical_units`: shape-based resampling to cubic voxels of the shortest side
(`dw3d.mask_preprocessing.resample_to_isotropic`), meshing of that grid with the same settings, and
points scaled to physical units (`coordinate_frame = physical` in the file's appendix and in the
JSON). dw3d's documentation measures this route as more accurate than meshing the native grid and
scaling it, so it is the fair way to give dw3d a z-anisotropic image. Cubic voxels are meshed on
their own grid in voxel units, as without `--spacing` (the JSON records the spacing either way).

Stage timings are taken by wrapping, from the outside, the functions that
`construct_mesh_from_segmentation_mask` calls one after the other (the algorithm's function
attributes and the module-level names it looks up at call time); dw3d's code is not modified.
Peak RSS is `resource.getrusage(RUSAGE_SELF).ru_maxrss` (KiB on Linux) at the end, i.e. the peak of
the whole process including Python, numpy and the loaded image.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from functools import wraps
from importlib.metadata import version
from pathlib import Path

import numpy as np


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, in MiB (ru_maxrss is KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def cpu_seconds() -> float:
    """User + system CPU time of this process so far (robust to other load on the machine, unlike wall time)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def tiff_spacing(path: Path) -> list[float] | None:
    """`(dz, dy, dx)` from a TIFF's resolution tags and ImageJ `spacing`, `None` when absent."""
    import tifffile

    with tifffile.TiffFile(path) as tif:
        page = tif.pages[0]
        try:
            xres = page.tags["XResolution"].value
            yres = page.tags["YResolution"].value
            sx = xres[1] / xres[0]
            sy = yres[1] / yres[0]
        except (KeyError, ZeroDivisionError):
            return None
        sz = (tif.imagej_metadata or {}).get("spacing", sx)
    return [float(sz), float(sy), float(sx)]


def parse_spacing(value: str | None, labels_path: Path) -> list[float] | None:
    """The `--spacing` argument: `Z,Y,X`, `tiff` (read from the label TIFF) or absent."""
    if value is None:
        return None
    if value == "tiff":
        spacing = tiff_spacing(labels_path)
        if spacing is None:
            sys.exit(f"run_dw3d: {labels_path}: --spacing tiff, but the file has no resolution metadata")
    else:
        try:
            spacing = [float(v) for v in value.split(",")]
        except ValueError:
            spacing = []
    if len(spacing) != 3 or not all(np.isfinite(v) and v > 0 for v in spacing):
        sys.exit(f"run_dw3d: --spacing {value!r}: expected three positive numbers Z,Y,X or `tiff`")
    return spacing


def is_cubic(spacing: list[float]) -> bool:
    return max(spacing) <= min(spacing) * (1 + 1e-6)


def load_labels(path: Path) -> np.ndarray:
    """Read a 3-D integer label image from `.npy` or `.tif`/`.tiff`, refusing anything else."""
    suffix = path.suffix.lower()
    if suffix == ".npy":
        labels = np.load(path, allow_pickle=False)
    elif suffix in (".tif", ".tiff"):
        import tifffile

        labels = tifffile.imread(path)
    else:
        sys.exit(f"run_dw3d: {path}: expected a .npy or .tif/.tiff label image")
    if labels.ndim != 3:
        sys.exit(f"run_dw3d: {path}: expected a 3-D label image, got shape {labels.shape}")
    if not np.issubdtype(labels.dtype, np.integer):
        sys.exit(f"run_dw3d: {path}: expected integer labels, got dtype {labels.dtype}")
    if labels.size and labels.min() < 0:
        sys.exit(f"run_dw3d: {path}: negative labels are not accepted")
    return labels


class StageClock:
    """Accumulates wall time per named stage; wrapped callables report into it."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def wrap(self, name: str, function):
        @wraps(function)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start

        return timed


def instrument(algorithm, clock: StageClock) -> None:
    """Wrap the stages `construct_mesh_from_segmentation_mask` runs in sequence (dw3d 0.7.0 order)."""
    import dw3d.reconstruction_algorithm as ra

    # Function attributes of the algorithm object.
    algorithm.edt_creation_function = clock.wrap("edt", algorithm.edt_creation_function)
    algorithm.point_placing_function = clock.wrap("point_placement", algorithm.point_placing_function)
    algorithm.tesselation_creation_function = clock.wrap("delaunay", algorithm.tesselation_creation_function)
    # Module-level names the method looks up when it runs.
    ra.TesselationGraph = clock.wrap("graph_and_scores", ra.TesselationGraph)
    ra.extract_seed_coords_and_indices = clock.wrap("seeds", ra.extract_seed_coords_and_indices)
    ra.labeled_mesh_from_labeled_graph = clock.wrap("extraction", ra.labeled_mesh_from_labeled_graph)
    # Bound methods, shadowed on the instance.
    for name, stage in (
        ("_watershed_seeded", "watershed"),
        ("_mesh_surgery", "surgery"),
        ("_classify_crop_faces", "crop_faces"),
        ("_relocate_junctions", "junction_relocation"),
        ("_compare_cell_volumes_with_mask", "volume_check"),
    ):
        setattr(algorithm, name, clock.wrap(stage, getattr(algorithm, name)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("labels", type=Path, help="3-D label image, .npy or .tif (0 = medium)")
    parser.add_argument("--min-distance", type=int, default=3, help="dw3d's min_distance in voxels (default 3)")
    parser.add_argument("--out", type=Path, help="write the mesh here (.rec)")
    parser.add_argument("--text", action="store_true", help="write the text .rec layout instead of binary")
    parser.add_argument("--json", type=Path, help="write timings, sizes and peak RSS here")
    parser.add_argument(
        "--spacing",
        help="voxel size Z,Y,X, or `tiff` to read it from the label TIFF: anisotropic voxels are meshed by "
        "dw3d's construct_mesh_in_physical_units (points in physical units)",
    )
    parser.add_argument("--no-stages", action="store_true", help="do not wrap the stages (plain call, total only)")
    parser.add_argument(
        "--no-junction-relocation", action="store_true",
        help="set relocate_junctions = False (dw3d 0.4 behaviour; the 0.7.0 default is on)",
    )
    args = parser.parse_args()
    if args.out is not None and args.out.suffix != ".rec":
        sys.exit("run_dw3d: --out must end in .rec (dw3d's reader checks the suffix)")

    rss_start = peak_rss_mib()
    t0 = time.perf_counter()
    import dw3d

    t_import = time.perf_counter() - t0

    t0 = time.perf_counter()
    labels = load_labels(args.labels)
    spacing = parse_spacing(args.spacing, args.labels)
    physical = spacing is not None and not is_cubic(spacing)
    t_load = time.perf_counter() - t0
    rss_after_load = peak_rss_mib()

    algorithm = dw3d.get_default_mesh_reconstruction_algorithm(min_distance=args.min_distance)
    if args.no_junction_relocation:
        algorithm.relocate_junctions = False
    clock = StageClock()
    if not args.no_stages:
        instrument(algorithm, clock)

    load_1min = os.getloadavg()[0]
    cpu0 = cpu_seconds()
    t0 = time.perf_counter()
    if physical:
        points, triangles, tri_labels = algorithm.construct_mesh_in_physical_units(labels, tuple(spacing))
    else:
        points, triangles, tri_labels = algorithm.construct_mesh_from_segmentation_mask(labels)
    t_mesh = time.perf_counter() - t0
    cpu_mesh = cpu_seconds() - cpu0
    rss_after_mesh = peak_rss_mib()

    t_save = None
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        algorithm.save_to_rec_mesh(args.out, binary_mode=not args.text)
        t_save = time.perf_counter() - t0

    crop = algorithm.crop_faces
    report = {
        "peer": "delaunay-watershed-3d",
        "version": version("delaunay-watershed-3d"),
        "algorithm": "get_default_mesh_reconstruction_algorithm (dithered, seed 42)",
        "junction_relocation": bool(algorithm.relocate_junctions),
        "input": str(args.labels),
        "shape": list(labels.shape),
        "voxels": int(labels.size),
        "dtype": str(labels.dtype),
        "labels_in_image": [int(v) for v in np.unique(labels)],
        "min_distance": args.min_distance,
        "spacing": spacing,
        "coordinates": "physical (resampled to cubic voxels of the shortest side)" if physical else "voxel",
        "output": None if args.out is None else str(args.out),
        "rec_layout": None if args.out is None else ("text" if args.text else "binary"),
        "points": int(len(points)),
        "triangles": int(len(triangles)),
        "interfaces": [f"{a}-{b}" for a, b in sorted({(int(a), int(b)) for a, b in np.unique(tri_labels, axis=0)})],
        "crop_faces": 0 if crop is None else int(np.count_nonzero(crop)),
        "timings_s": {
            "import": t_import,
            "load_labels": t_load,
            "stages": clock.seconds,
            "mesh_total": t_mesh,
            "mesh_total_cpu": cpu_mesh,
            "save_rec": t_save,
        },
        "peak_rss_mib": rss_after_mesh if t_save is None else peak_rss_mib(),
        "rss_mib": {"at_start": rss_start, "after_load": rss_after_load, "after_mesh": rss_after_mesh},
        "loadavg_1min_before_mesh": load_1min,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    text = json.dumps(report, indent=2)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(
        f"dw3d {report['version']}: {args.labels} {labels.shape} -> {len(points)} points, {len(triangles)} triangles "
        f"in {t_mesh:.2f} s wall ({cpu_mesh:.2f} s CPU, load {load_1min:.1f}), peak RSS {report['peak_rss_mib']:.0f} MiB",
        file=sys.stderr,
    )
    if args.json is None:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

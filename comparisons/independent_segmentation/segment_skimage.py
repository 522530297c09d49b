#!/usr/bin/env python3
"""A segmentation of membrane images written independently of `mechatlas::synth::segment`
(issue 19): scikit-image's marker-controlled watershed, as a user of scikit-image would write it.

Usage (any venv with scikit-image and tifffile, e.g. the peers' one):
    comparisons/.venv-peers/bin/python comparisons/independent_segmentation/segment_skimage.py \
        IMAGE.tif OUT_LABELS.tif [--sigma 1.0] [--spacing Z,Y,X]

Steps: Gaussian smoothing (sigma in voxels) -> Otsu threshold = membrane mask -> the aggregate
is the membrane mask with its holes filled -> cell markers are the connected components of the
aggregate's non-membrane voxels after a binary erosion (components under 0.1 % of the aggregate
are dropped), plus one marker for the exterior -> watershed from those markers on the *distance
to the non-membrane voxels* (so each boundary is the medial surface of the thresholded membrane,
not its intensity ridge: a different placement rule from `synth::segment`, whose watershed runs
on the intensity and gives, on these images, the same labels voxel for voxel as an intensity
watershed here) -> the exterior marker becomes label 0. The spacing (the TIFF's ImageJ metadata
or --spacing) scales the erosion and the distance; labels are written as a uint16 ImageJ TIFF
with the same spacing.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
import tifffile
from scipy import ndimage as ndi
from skimage.filters import gaussian, threshold_otsu
from skimage.segmentation import watershed


def read_spacing(tif: tifffile.TiffFile) -> list[float] | None:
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


def segment(image: np.ndarray, sigma: float, spacing: list[float]) -> np.ndarray:
    smooth = gaussian(image.astype(np.float32), sigma=sigma, preserve_range=True)
    membrane = smooth > threshold_otsu(smooth)
    aggregate = ndi.binary_fill_holes(membrane)
    interior = aggregate & ~membrane
    # Erode by about one lateral voxel (and proportionally fewer along a coarser z) so that cells
    # touching through a faint membrane do not share a marker.
    lateral = min(spacing[1:])
    reach = [max(0, round(lateral / s)) for s in spacing]
    structure = np.zeros([2 * r + 1 for r in reach], dtype=bool)
    c = tuple(reach)
    for axis, r in enumerate(reach):
        idx = list(c)
        for d in range(-r, r + 1):
            idx[axis] = c[axis] + d
            structure[tuple(idx)] = True
    interior = ndi.binary_erosion(interior, structure=structure)
    markers, count = ndi.label(interior)
    sizes = np.bincount(markers.ravel())
    keep = sizes >= 0.001 * aggregate.sum()
    keep[0] = False
    remap = np.zeros(count + 1, dtype=np.int32)
    remap[np.flatnonzero(keep)] = np.arange(1, keep.sum() + 1)
    markers = remap[markers]
    exterior = int(keep.sum()) + 1
    markers[ndi.binary_erosion(~aggregate, iterations=2)] = exterior
    elevation = ndi.distance_transform_edt(membrane, sampling=spacing)
    labels = watershed(elevation, markers)
    labels[labels == exterior] = 0
    return labels.astype(np.uint16)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("image")
    ap.add_argument("out")
    ap.add_argument("--sigma", type=float, default=1.0)
    ap.add_argument("--spacing", help="Z,Y,X (default: from the TIFF, else 1,1,1)")
    args = ap.parse_args(argv)
    with tifffile.TiffFile(args.image) as tif:
        image = tif.asarray()
        spacing = read_spacing(tif)
    if args.spacing:
        spacing = [float(v) for v in args.spacing.split(",")]
    spacing = spacing or [1.0, 1.0, 1.0]
    if image.ndim != 3:
        print(f"{args.image}: expected a 3D stack, got shape {image.shape}", file=sys.stderr)
        return 1
    labels = segment(image, args.sigma, spacing)
    tifffile.imwrite(
        args.out,
        labels,
        imagej=True,
        resolution=(1.0 / spacing[2], 1.0 / spacing[1]),
        metadata={"spacing": spacing[0], "axes": "ZYX"},
    )
    print(f"{args.out}: {labels.max()} cells, shape {labels.shape}, spacing {spacing}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

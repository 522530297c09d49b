#!/usr/bin/env python3
"""Write a deterministic label image: a ball split into Voronoi cells around fixed seeds, as `.npy`.

    python comparisons/peers/make_scene.py --shape 194,200,199 --cells 6 --out comparisons/out/ball6_194x200x199.npy

The ball is centred in the volume, radius `--radius` voxels (default 0.41 × the smallest side, 80 for
194×200×199). Voxel (i, j, k) belongs to the ball when its centre is within the radius of the
volume's centre; inside, it takes the label (1..n) of the nearest seed (ties to the lower label),
outside it is 0 (medium). The seeds are fixed directions (an irregular, hand-picked set, so that no
voxel sits on a symmetric multiple junction) at 0.55 × the radius from the centre. Labels are
uint16. Needs numpy only.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

# Unnormalised seed directions (z, y, x); the first n are used. Irregular on purpose.
SEED_DIRECTIONS = np.array(
    [
        [1.00, 0.10, 0.05],
        [-0.95, 0.20, -0.10],
        [0.05, 1.00, 0.15],
        [0.10, -1.00, -0.05],
        [-0.10, 0.05, 1.00],
        [0.15, -0.20, -0.95],
        [0.60, 0.60, 0.55],
        [-0.55, -0.60, 0.60],
    ]
)


def ball_voronoi(shape: tuple[int, int, int], n_cells: int, radius: float) -> np.ndarray:
    """Label image of a ball of `radius` voxels centred in `shape`, split among `n_cells` Voronoi cells."""
    if not 1 <= n_cells <= len(SEED_DIRECTIONS):
        raise ValueError(f"--cells must be between 1 and {len(SEED_DIRECTIONS)}")
    centre = (np.asarray(shape, dtype=np.float64) - 1.0) / 2.0
    directions = SEED_DIRECTIONS[:n_cells] / np.linalg.norm(SEED_DIRECTIONS[:n_cells], axis=1, keepdims=True)
    seeds = centre + 0.55 * radius * directions
    labels = np.zeros(shape, dtype=np.uint16)
    z = np.arange(shape[0], dtype=np.float64)[:, None, None]
    y = np.arange(shape[1], dtype=np.float64)[None, :, None]
    x = np.arange(shape[2], dtype=np.float64)[None, None, :]
    inside = (z - centre[0]) ** 2 + (y - centre[1]) ** 2 + (x - centre[2]) ** 2 <= radius**2
    best = np.full(shape, np.inf)
    for index, seed in enumerate(seeds):
        distance = (z - seed[0]) ** 2 + (y - seed[1]) ** 2 + (x - seed[2]) ** 2
        closer = distance < best
        best[closer] = distance[closer]
        labels[closer & inside] = index + 1
    return labels


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shape", default="194,200,199", help="nz,ny,nx (default 194,200,199)")
    parser.add_argument("--cells", type=int, default=6)
    parser.add_argument("--radius", type=float, help="ball radius in voxels (default 0.41 x smallest side)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    shape = tuple(int(v) for v in args.shape.split(","))
    if len(shape) != 3 or min(shape) < 4:
        raise SystemExit("--shape must be three integers >= 4")
    radius = args.radius if args.radius is not None else 0.41 * min(shape)
    labels = ball_voronoi(shape, args.cells, radius)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.save(args.out, labels)
    counts = np.bincount(labels.ravel(), minlength=args.cells + 1)
    print(f"{args.out}: shape {shape}, radius {radius:.1f}, voxels per label {counts.tolist()}")


if __name__ == "__main__":
    main()

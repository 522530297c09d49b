#!/usr/bin/env python3
"""Check CONVENTIONS.md by re-deriving foambryo's default numbers from the documented conventions alone.

    comparisons/.venv-peers/bin/python comparisons/peers/check_conventions.py MESH.rec FOAMBRYO.json

MESH.rec is a binary `.rec` file (without crop faces), FOAMBRYO.json what `run_foambryo.py` wrote for
it with the default methods. This script does not import foambryo or dw3d: it reads the file by the
layout in README.md and computes, with numpy only and written from CONVENTIONS.md,

* the Young-Dupré tensions: per-edge chord angles (arccos of the dot product of the two triangle
  normals, oriented into / out of the wedge's region), averaged plainly over the edges of each label
  triple, three rows per triple weighted by the triple's total length, the mean tension fixed at 1
  exactly (constrained least squares, by the KKT system);
* the variational pressures: the least-squares solution p of V^T p = D^T gamma over every vertex
  coordinate (D the interfaces' area gradients, V the cells' signed-volume gradients, exterior 0).

and prints the largest differences from foambryo's numbers. Agreement to ~1e-10 means the
conventions are complete for these two methods; it is the target a Rust implementation with the
same conventions can be checked against.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np


def read_binary_rec(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    raw = path.read_bytes()
    n = int(np.frombuffer(raw, dtype="<u8", count=1, offset=0)[0])
    points = np.frombuffer(raw, dtype="<f8", count=3 * n, offset=8).reshape(n, 3)
    m = int(np.frombuffer(raw, dtype="<u8", count=1, offset=8 + 24 * n)[0])
    record = np.dtype([("v", "<i8", (3,)), ("l", "<i4", (2,))])
    rows = np.frombuffer(raw, dtype=record, count=m, offset=16 + 24 * n)
    return points.copy(), rows["v"].astype(np.int64), rows["l"].astype(np.int64)


def normalise_pairs(triangles: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort every label pair, reversing the winding where it was swapped (normal stays first -> second)."""
    triangles, labels = triangles.copy(), labels.copy()
    swap = labels[:, 0] > labels[:, 1]
    labels[swap] = labels[swap][:, ::-1]
    triangles[swap] = triangles[swap][:, [0, 2, 1]]
    return triangles, labels


def young_dupre(points, triangles, labels):
    p = points[triangles]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    faces_of_edge = defaultdict(list)
    for t, (i, j, k) in enumerate(triangles):
        for u, v in ((i, j), (j, k), (k, i)):
            faces_of_edge[(min(u, v), max(u, v))].append(t)
    angles = defaultdict(lambda: defaultdict(list))  # triple -> region -> per-edge angles
    length = defaultdict(float)
    for (u, v), faces in faces_of_edge.items():
        if len(faces) != 3:
            continue  # a manifold edge (2) or a quadruple-or-higher edge (>= 4): not read
        regions = sorted({int(r) for f in faces for r in labels[f]})
        if len(regions) != 3:
            continue
        triple = tuple(regions)
        for region in regions:
            # The two faces bounding `region`; their normals oriented out of it.
            bounding = [f for f in faces if region in labels[f]]
            out = [normals[f] if labels[f][0] == region else -normals[f] for f in bounding]
            angles[triple][region].append(np.arccos(np.clip(-np.dot(out[0], out[1]), -1.0, 1.0)))
        length[triple] += np.linalg.norm(points[u] - points[v])
    interfaces = sorted({(int(a), int(b)) for a, b in labels})
    column = {key: i for i, key in enumerate(interfaces)}
    total = sum(length.values())
    rows = []
    for (a, b, c), per_region in sorted(angles.items()):
        theta = {r: float(np.mean(per_region[r])) for r in (a, b, c)}
        w = length[(a, b, c)] / total
        ab, bc, ac = column[(a, b)], column[(b, c)], column[(a, c)]
        for own, first, first_angle, second, second_angle in (
            (ab, bc, theta[b], ac, theta[a]),
            (bc, ab, theta[b], ac, theta[c]),
            (ac, ab, theta[a], bc, theta[c]),
        ):
            row = np.zeros(len(interfaces))
            row[own] += w
            row[first] += w * np.cos(first_angle)
            row[second] += w * np.cos(second_angle)
            rows.append(row)
    m = np.array(rows)
    n = len(interfaces)
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = 2 * m.T @ m
    kkt[:n, n] = 1.0
    kkt[n, :n] = 1.0
    rhs = np.zeros(n + 1)
    rhs[n] = n  # mean tension 1
    gamma = np.linalg.solve(kkt, rhs)[:n]
    return dict(zip(interfaces, gamma)), interfaces


def variational_pressures(points, triangles, labels, tensions, interfaces):
    n_points = len(points)
    cells = sorted({int(r) for r in labels.ravel()} - {0})
    d = np.zeros((len(interfaces), 3 * n_points))
    v = np.zeros((len(cells), 3 * n_points))
    row_of_interface = {key: i for i, key in enumerate(interfaces)}
    row_of_cell = {c: i for i, c in enumerate(cells)}
    for (i, j, k), (a, b) in zip(triangles, labels):
        x = points[[i, j, k]]
        normal = np.cross(x[1] - x[0], x[2] - x[0])
        unit = normal / np.linalg.norm(normal)
        r = row_of_interface[(int(a), int(b))]
        for slot, vertex in enumerate((i, j, k)):
            opposite = x[(slot + 2) % 3] - x[(slot + 1) % 3]
            d[r, 3 * vertex : 3 * vertex + 3] += 0.5 * np.cross(unit, opposite)
            grad_volume = np.cross(x[(slot + 1) % 3], x[(slot + 2) % 3]) / 6.0
            if a != 0:
                v[row_of_cell[int(a)], 3 * vertex : 3 * vertex + 3] += grad_volume
            if b != 0:
                v[row_of_cell[int(b)], 3 * vertex : 3 * vertex + 3] -= grad_volume
    gamma = np.array([tensions[key] for key in interfaces])
    pressures, *_ = np.linalg.lstsq(v.T, d.T @ gamma, rcond=None)
    return {0: 0.0, **dict(zip(cells, pressures))}


def main() -> int:
    mesh_path, json_path = Path(sys.argv[1]), Path(sys.argv[2])
    peer = json.loads(json_path.read_text())
    points, triangles, labels = read_binary_rec(mesh_path)
    triangles, labels = normalise_pairs(triangles, labels)
    tensions, interfaces = young_dupre(points, triangles, labels)
    pressures = variational_pressures(points, triangles, labels, tensions, interfaces)
    dt = max(abs(tensions[(a, b)] - peer["tensions"][f"{a}-{b}"]) for a, b in interfaces)
    dp = max(abs(p - peer["pressures"][str(k)]) for k, p in pressures.items())
    print(f"{len(interfaces)} interfaces: max |gamma - foambryo| = {dt:.3e}; "
          f"{len(pressures)} regions: max |p - foambryo| = {dp:.3e}")
    return 0 if dt < 1e-8 and dp < 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())

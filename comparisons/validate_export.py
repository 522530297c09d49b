#!/usr/bin/env python3
"""Independent check of mechatlas mesh exports against `mechatlas info --json`.

Usage:
    python comparisons/validate_export.py MESH.vtp MESH.ply INFO.json [--rtol 1e-9]

More mesh files (.vtp, .ply, .vtk) may be given before INFO.json; each is checked.

For every mesh file this script, without any mechatlas code:
  * reads it with pyvista (VTK's own readers);
  * takes the material pair of each triangle from the cell data `label_a`, `label_b`
    (convention: the normal (p1 - p0) x (p2 - p0) points from label_a into label_b;
    label 0 is the exterior medium);
  * recomputes per-triangle areas |(p1 - p0) x (p2 - p0)| / 2, per-interface areas (sum over the
    triangles of each unordered pair) and per-cell volumes by the divergence theorem:
    a triangle contributes V_t = p0 . (p1 x p2) / 6, which counts +V_t for label_a (the
    normal is outward for it) and -V_t for label_b;
  * crop faces (triangles flagged by the cell data `crop_face`, stored as (0, cell) with the
    normal into the cell) are the interface (cell, 4294967295) of the JSON, where 4294967295
    names the outside of the image (mechatlas's OUTSIDE_IMAGE, marked "crop": true); they
    close the cell's surface, so they count in its volume like any face;
  * compares them with the `cells[].volume` and `interfaces[].area` of INFO.json and fails
    (exit status 1) if any relative difference exceeds rtol, or if the sets of cells or
    interfaces differ.

PLY caveat: VTK's PLY reader stores points as float32 and ignores face properties. For .ply
files the script therefore parses the PLY body itself with numpy (doubles and the face
properties label_a/label_b), and checks that this parse agrees with pyvista's reading:
identical faces, and points equal within float32 rounding.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


# The label mechatlas's JSON gives the far side of a crop face (core::OUTSIDE_IMAGE = 2^32 - 1).
OUTSIDE_IMAGE = 4294967295


class CheckError(Exception):
    pass


def crop_flags(values, n: int, path: Path) -> np.ndarray:
    """The per-triangle crop-face flags (all False when the file has none)."""
    if values is None:
        return np.zeros(n, dtype=bool)
    flags = np.asarray(values).reshape(-1)
    if flags.size != n:
        raise CheckError(f"{path}: `crop_face` has {flags.size} values for {n} triangles")
    return flags != 0


def triangles_of(mesh: pv.PolyData, path: Path) -> np.ndarray:
    if mesh.n_cells and not mesh.is_all_triangles:
        raise CheckError(f"{path}: not every cell is a triangle")
    faces = np.asarray(mesh.faces)
    if faces.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    faces = faces.reshape(-1, 4)
    return faces[:, 1:].astype(np.int64)


def read_vtk_like(path: Path):
    mesh = pv.read(path)
    if not isinstance(mesh, pv.PolyData):
        mesh = mesh.extract_surface()
    points = np.asarray(mesh.points, dtype=np.float64)
    tris = triangles_of(mesh, path)
    for name in ("label_a", "label_b"):
        if name not in mesh.cell_data:
            raise CheckError(f"{path}: no cell data `{name}` (found {list(mesh.cell_data.keys())})")
    labels = np.stack([np.asarray(mesh.cell_data["label_a"]), np.asarray(mesh.cell_data["label_b"])], axis=1)
    crop = crop_flags(mesh.cell_data["crop_face"] if "crop_face" in mesh.cell_data else None, len(tris), path)
    return points, tris, labels.astype(np.int64), crop


def parse_ply(path: Path):
    """Vertices (x, y, z as float64) and face (indices, label_a, label_b) of a PLY file whose face
    lists all hold 3 indices, parsed with numpy."""
    data = path.read_bytes()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise CheckError(f"{path}: not a PLY file")
    body_start = data.index(b"\n", end) + 1
    header = data[:body_start].decode("ascii").splitlines()
    fmt = None
    elements = []  # (name, count, [(prop name, dtype) | (name, count dtype, item dtype)])
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            elements.append((w[1], int(w[2]), []))
        elif w[0] == "property" and w[1] == "list":
            elements[-1][2].append((w[4], PLY_TYPES[w[2]], PLY_TYPES[w[3]]))
        elif w[0] == "property":
            elements[-1][2].append((w[2], PLY_TYPES[w[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise CheckError(f"{path}: unknown PLY format {fmt}")
    out = {}
    if fmt == "ascii":
        tokens = data[body_start:].split()
        pos = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = {}
                for p in props:
                    if len(p) == 3:
                        n = int(tokens[pos]); pos += 1
                        row[p[0]] = [float(t) for t in tokens[pos:pos + n]]; pos += n
                    else:
                        row[p[0]] = float(tokens[pos]); pos += 1
                rows.append(row)
            out[name] = rows
        verts = np.array([[r["x"], r["y"], r["z"]] for r in out["vertex"]], dtype=np.float64).reshape(-1, 3)
        fl = out.get("face", [])
        faces = np.array([r["vertex_indices"] for r in fl], dtype=np.int64).reshape(-1, 3)
        labels = np.array([[r["label_a"], r["label_b"]] for r in fl], dtype=np.int64).reshape(-1, 2)
        crop = crop_flags([r["crop_face"] for r in fl] if fl and "crop_face" in fl[0] else None, len(faces), path)
        return verts, faces, labels, crop
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = body_start
    for name, count, props in elements:
        fields = []
        for p in props:
            if len(p) == 3:  # a list: assume 3 items (checked below)
                fields.append((p[0] + "__count", order + p[1]))
                fields.append((p[0], order + p[2], (3,)))
            else:
                fields.append((p[0], order + p[1]))
        dtype = np.dtype(fields)
        arr = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
        offset += dtype.itemsize * count
        for p in props:
            if len(p) == 3 and count and not np.all(arr[p[0] + "__count"] == 3):
                raise CheckError(f"{path}: element {name} has lists that are not of length 3")
        out[name] = arr
    v = out["vertex"]
    verts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    f = out["face"]
    key = "vertex_indices" if "vertex_indices" in f.dtype.names else "vertex_index"
    faces = np.asarray(f[key], dtype=np.int64).reshape(-1, 3)
    labels = np.stack([f["label_a"], f["label_b"]], axis=1).astype(np.int64)
    crop = crop_flags(f["crop_face"] if "crop_face" in f.dtype.names else None, len(faces), path)
    return verts, faces, labels, crop


def read_ply(path: Path):
    verts, faces, labels, crop = parse_ply(path)
    mesh = pv.read(path)
    pv_points = np.asarray(mesh.points, dtype=np.float64)
    pv_tris = triangles_of(mesh, path)
    if pv_points.shape != verts.shape or pv_tris.shape != faces.shape or not np.array_equal(pv_tris, faces):
        raise CheckError(f"{path}: pyvista's reading and the numpy parse disagree on the connectivity")
    if not np.allclose(pv_points, verts, rtol=1e-6, atol=1e-6 * max(1.0, float(np.abs(verts).max(initial=0.0)))):
        raise CheckError(f"{path}: pyvista's (float32) points and the numpy (float64) parse disagree")
    return verts, faces, labels, crop


def measures(points: np.ndarray, tris: np.ndarray, labels: np.ndarray, crop: np.ndarray):
    p0, p1, p2 = (points[tris[:, k]] for k in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    area = 0.5 * np.linalg.norm(n, axis=1)
    signed = np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0
    interfaces: dict[tuple[int, int], float] = {}
    volumes: dict[int, float] = {}
    for (a, b), s, v, c in zip(labels.tolist(), area.tolist(), signed.tolist(), crop.tolist()):
        if a == b:
            raise CheckError(f"a triangle has the same label {a} on both sides")
        if c and 0 not in (a, b):
            raise CheckError(f"a crop face has labels ({a}, {b}); crop faces are stored as (0, cell)")
        key = (max(a, b), OUTSIDE_IMAGE) if c else (min(a, b), max(a, b))
        interfaces[key] = interfaces.get(key, 0.0) + s
        # the normal points from a into b: outward for a, inward for b
        if a != 0:
            volumes[a] = volumes.get(a, 0.0) + v
        if b != 0:
            volumes[b] = volumes.get(b, 0.0) - v
    return area, interfaces, volumes


def rel(x: float, y: float) -> float:
    scale = max(abs(x), abs(y))
    return 0.0 if scale == 0.0 else abs(x - y) / scale


def compare(path: Path, interfaces, volumes, info, rtol: float) -> list[str]:
    problems = []
    want_cells = {int(c["label"]): float(c["volume"]) for c in info.get("cells", [])}
    want_ifaces = {tuple(sorted(int(l) for l in i["labels"])): float(i["area"]) for i in info.get("interfaces", [])}
    if set(want_cells) != set(volumes):
        problems.append(f"{path}: cells {sorted(volumes)} but the JSON lists {sorted(want_cells)}")
    if set(want_ifaces) != set(interfaces):
        problems.append(f"{path}: interfaces {sorted(interfaces)} but the JSON lists {sorted(want_ifaces)}")
    worst = 0.0
    for label, v in want_cells.items():
        if label in volumes:
            r = rel(volumes[label], v)
            worst = max(worst, r)
            if r > rtol:
                problems.append(f"{path}: cell {label} volume {volumes[label]!r} vs JSON {v!r} (relative difference {r:.3e} > {rtol:g})")
    for key, a in want_ifaces.items():
        if key in interfaces:
            r = rel(interfaces[key], a)
            worst = max(worst, r)
            if r > rtol:
                problems.append(f"{path}: interface {key} area {interfaces[key]!r} vs JSON {a!r} (relative difference {r:.3e} > {rtol:g})")
    print(f"{path}: {len(volumes)} cells, {len(interfaces)} interfaces, largest relative difference {worst:.3e}")
    return problems


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path, help="mesh files (.vtp, .ply, .vtk) followed by INFO.json")
    ap.add_argument("--rtol", type=float, default=1e-9, help="largest accepted relative difference (default 1e-9)")
    args = ap.parse_args(argv)
    if len(args.files) < 2 or args.files[-1].suffix.lower() != ".json":
        ap.error("give at least one mesh file, then the JSON of `mechatlas info --json`")
    *meshes, info_path = args.files
    info = json.loads(info_path.read_text())
    problems: list[str] = []
    areas = {}
    for path in meshes:
        try:
            suffix = path.suffix.lower()
            if suffix == ".ply":
                points, tris, labels, crop = read_ply(path)
            elif suffix in (".vtp", ".vtk"):
                points, tris, labels, crop = read_vtk_like(path)
            else:
                raise CheckError(f"{path}: unsupported extension (accepted: .vtp, .ply, .vtk)")
            area, interfaces, volumes = measures(points, tris, labels, crop)
            areas[path] = area
            problems += compare(path, interfaces, volumes, info, args.rtol)
        except CheckError as e:
            problems.append(str(e))
    # the files describe the same triangles: per-triangle areas agree
    paths = list(areas)
    for other in paths[1:]:
        a, b = areas[paths[0]], areas[other]
        if a.shape != b.shape:
            problems.append(f"{paths[0]} has {a.size} triangles, {other} has {b.size}")
        else:
            r = float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300), initial=0.0))
            if r > args.rtol:
                problems.append(f"per-triangle areas of {paths[0]} and {other} differ by up to {r:.3e} (relative)")
    if problems:
        print("validate_export: FAILED", file=sys.stderr)
        for p in problems:
            print("  " + p, file=sys.stderr)
        return 1
    print("validate_export: OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

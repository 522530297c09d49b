#!/usr/bin/env python3
"""Both meshers side by side on the same label files (issue 5's benchmark, issue 9's first rows).

Scene: the symmetric doublet — two balls of radius R = 0.3·N whose centres are 2d = 0.3·N apart,
cut by their bisector plane — rasterised in numpy at N³ (the label of each voxel centre). Its
truth is analytic: junction circle of radius sqrt(R² − d²) (length 2π·that), cell–cell contact
angle arccos(−d/R) for each cell, volumes of the two caps.

For each size, every mesher setting is run through the CLI (`mechatlas mesh … --json`, then
`mechatlas info … --json`) and the table reports: wall seconds of meshing (from the mesher's own
per-stage timings), triangles, junction length / analytic, mean |θ − θ_true| over the three
regions (degrees, plain per-edge means and second-order estimator as `infer` uses), worst cell
volume error against the voxel count.

Usage: comparisons/.venv/bin/python comparisons/bench_meshers.py [--sizes 64,128,192] [--out DIR]
"""
import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def binary():
    target = os.environ.get("CARGO_TARGET_DIR", str(Path.home() / ".cache/mechatlas-target"))
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    return str(Path(target) / "release" / "mechatlas")


def doublet(n):
    r, d = 0.3 * n, 0.15 * n
    c = (n - 1) / 2.0
    z, y, x = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    x = x - c
    in1 = (x + d) ** 2 + (y - c) ** 2 + (z - c) ** 2 < r * r
    in2 = (x - d) ** 2 + (y - c) ** 2 + (z - c) ** 2 < r * r
    labels = np.zeros((n, n, n), dtype=np.uint16)
    labels[(in1 | in2) & (x < 0)] = 1
    labels[(in1 | in2) & (x >= 0)] = 2
    rho = math.sqrt(r * r - d * d)
    theta_cell = math.acos(-d / r)
    truth = {"junction_length": 2 * math.pi * rho, "angles": {0: 2 * math.pi - 2 * theta_cell, 1: theta_cell, 2: theta_cell}}
    return labels, truth


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {p.stderr.strip()}")
    return p.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="64,128,192")
    ap.add_argument("--out", default=str(ROOT / "comparisons/out/meshers"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    exe = binary()
    settings = [("dw", ["--mesher", "dw", "--min-distance", str(d)] + extra, f"dw d={d}{' lattice' if extra else ''}")
                for d in (2, 3, 4) for extra in ([], ["--no-subvoxel"])]
    settings += [("cgal", ["--mesher", "cgal", "--facet-size", str(f)] + extra, f"cgal fs={f}{' no-features' if extra else ''}")
                 for f in (1, 2, 4) for extra in ([], ["--no-features"])]
    rows = []
    print("| N | mesher setting | mesh s | triangles | junction length / analytic | angle error ° | volume error % |")
    print("|---|---|---|---|---|---|---|")
    for n in [int(s) for s in a.sizes.split(",")]:
        labels, truth = doublet(n)
        npy = out / f"doublet_{n}.npy"
        np.save(npy, labels)
        counts = {k: int((labels == k).sum()) for k in (1, 2)}
        for mesher, args, name in settings:
            mesh = out / f"doublet_{n}_{name.replace(' ', '_').replace('=', '')}.vtp"
            tj = out / (mesh.stem + ".json")
            run([exe, "--quiet", "mesh", str(npy), "-o", str(mesh), "--json", str(tj)] + args)
            timing = json.loads(tj.read_text())
            info = json.loads(run([exe, "info", str(mesh), "--json"]))
            lines = [l for l in info["lines"] if l["materials"] == [0, 1, 2]]
            length = sum(l["length"] for l in lines)
            if lines:
                main_line = max(lines, key=lambda l: l["edges"])
                err = np.mean([abs(math.radians(t) - truth["angles"][m]) for m, t in zip(main_line["materials"], main_line["extrapolated_angles_deg"])])
                angle = math.degrees(err)
            else:
                angle = float("nan")
            vol = max(abs(c["volume"] - counts[c["label"]]) / counts[c["label"]] for c in info["cells"])
            row = {"n": n, "setting": name, "mesh_s": timing["timings_s"]["mesh"], "triangles": info["mesh"]["triangles"],
                   "junction_ratio": length / truth["junction_length"], "angle_error_deg": angle, "volume_error": vol}
            rows.append(row)
            print(f"| {n}³ | {name} | {row['mesh_s']:.3f} | {row['triangles']} | {row['junction_ratio']:.3f} | {angle:.2f} | {100 * vol:.2f} |", flush=True)
    (out / "results.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    sys.exit(main())

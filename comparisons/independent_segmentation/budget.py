#!/usr/bin/env python3
"""Budget of issue 19: the default `mechatlas infer` end to end on a ~194x200x199 6-cell mask,
best of N wall times, against baselines (`infer --angles first-ring`, `mesh` alone) run
alternately in the same loop.

Usage: python3 comparisons/independent_segmentation/budget.py MECHATLAS_BIN DIR [N]
DIR holds any of benchmark_exact.tif, benchmark_segmented.tif (`mechatlas synth
Benchmark_original_mesh.rec -o image.tif --labels benchmark_exact.tif --spacing H,H,H --margin 10H
--psf-sigma 2H,H,H` with H = 0.007628 gives 195x200x199; `mechatlas segment image.tif -o
benchmark_segmented.tif`) and ball6_194x200x199.npy (`comparisons/peers/make_scene.py`).
"""
import json, os, subprocess, sys, time
BIN = sys.argv[1]; D = sys.argv[2]; N = int(sys.argv[3]) if len(sys.argv) > 3 else 5
masks = [m for m in ("benchmark_exact.tif", "benchmark_segmented.tif", "ball6_194x200x199.npy") if os.path.exists(os.path.join(D, m))]
runs = {
    "infer (default: annulus angles, YD, variational pressures)": lambda m: [BIN, "--quiet", "infer", m, "--json", os.path.join(D, "out.json")],
    "infer --angles first-ring": lambda m: [BIN, "--quiet", "infer", m, "--angles", "first-ring", "--json", os.path.join(D, "out_fr.json")],
    "mesh only": lambda m: [BIN, "--quiet", "mesh", m, "-o", os.path.join(D, "out.vtp")],
}
best = {}
for i in range(N):
    for m in masks:
        for name, cmd in runs.items():
            t = time.perf_counter(); subprocess.run(cmd(os.path.join(D, m)), check=True, stdout=subprocess.DEVNULL); dt = time.perf_counter() - t
            best[(m, name)] = min(best.get((m, name), 1e9), dt)
print(f"load {os.getloadavg()}")
for m in masks:
    base = best[(m, "mesh only")]
    for name in runs:
        print(f"{m:28s} {name:60s} best of {N}: {best[(m, name)]:.3f} s  ({best[(m, name)] / base:.2f}x mesh only)")

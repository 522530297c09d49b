#!/usr/bin/env python3
"""First dw3d measurement: 6-cell ball scenes at 128³, 194×200×199 and 256³, each meshed in a fresh process.

    comparisons/.venv-peers/bin/python comparisons/peers/bench_dw3d.py [--repeats 3] [--out-dir comparisons/out]

Writes the scenes (`make_scene.py`) when missing, runs `run_dw3d.py` on each `--repeats` times (a new
process each time, so each peak RSS is that run's own), with junction relocation on (the 0.7.0
default) and, with `--also-without-relocation`, off; prints a Markdown table of the minimum wall
time, the minimum CPU time (user + system, less sensitive to other load on a shared machine), the
peak RSS, the mesh size and the median per-stage times, and writes it to `OUT_DIR/bench_dw3d.md`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENES = (("128", "128,128,128"), ("194x200x199", "194,200,199"), ("256", "256,256,256"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out-dir", type=Path, default=HERE.parent / "out")
    parser.add_argument("--also-without-relocation", action="store_true")
    parser.add_argument("--scenes", default=",".join(name for name, _ in SCENES))
    args = parser.parse_args()
    chosen = set(args.scenes.split(","))
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    python = sys.executable
    variants = [("on", [])] + ([("off", ["--no-junction-relocation"])] if args.also_without_relocation else [])

    rows = []
    for name, shape in SCENES:
        if name not in chosen:
            continue
        labels = out / f"ball6_{name}.npy"
        if not labels.exists():
            subprocess.run([python, str(HERE / "make_scene.py"), "--shape", shape, "--out", str(labels)], check=True)
        for variant, extra in variants:
            runs = []
            for repeat in range(args.repeats):
                stem = out / f"ball6_{name}_dw3d_reloc{variant}_{repeat}"
                subprocess.run(
                    [python, str(HERE / "run_dw3d.py"), str(labels), "--min-distance", "3",
                     "--out", f"{stem}.rec", "--json", f"{stem}.json", *extra],
                    check=True,
                )
                runs.append(json.loads(Path(f"{stem}.json").read_text()))
            stages = {k: statistics.median(r["timings_s"]["stages"].get(k, 0.0) for r in runs)
                      for k in runs[0]["timings_s"]["stages"]}
            rows.append({
                "scene": name,
                "voxels": runs[0]["voxels"],
                "relocation": variant,
                "wall_min": min(r["timings_s"]["mesh_total"] for r in runs),
                "cpu_min": min(r["timings_s"]["mesh_total_cpu"] for r in runs),
                "rss_max": max(r["peak_rss_mib"] for r in runs),
                "load": statistics.median(r["loadavg_1min_before_mesh"] for r in runs),
                "points": runs[0]["points"],
                "triangles": runs[0]["triangles"],
                "deterministic": len({(r["points"], r["triangles"]) for r in runs}) == 1,
                "stages": stages,
            })

    lines = [
        f"dw3d 0.7.0, min_distance 3, {args.repeats} runs each, {os.cpu_count()} cores; "
        "wall/CPU = min over runs of `construct_mesh_from_segmentation_mask`; RSS = max of the process peaks.",
        "",
        "| scene | voxels | relocation | wall s | CPU s | peak RSS MiB | load | points | triangles | same size every run |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['voxels']} | {r['relocation']} | {r['wall_min']:.2f} | {r['cpu_min']:.2f} | "
            f"{r['rss_max']:.0f} | {r['load']:.1f} | {r['points']} | {r['triangles']} | {r['deterministic']} |"
        )
    lines += ["", "Median stage wall times (s):", ""]
    stage_names = list(rows[0]["stages"]) if rows else []
    lines.append("| scene | relocation | " + " | ".join(stage_names) + " |")
    lines.append("|---|---|" + "---:|" * len(stage_names))
    for r in rows:
        lines.append(f"| {r['scene']} | {r['relocation']} | " + " | ".join(f"{r['stages'][s]:.2f}" for s in stage_names) + " |")
    text = "\n".join(lines) + "\n"
    (out / "bench_dw3d.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Score the peers (dw3d 0.7.0 mesh + foambryo 0.7.0 inference) on the images written by
`examples/segmented_accuracy.rs --save-labels DIR`, with the study's gauge-matched errors.

Usage:
    python3 comparisons/independent_segmentation/score_peers.py LABELS_DIR PEERS_DIR [--jsonl OUT]

PEERS_DIR/<tag>/foambryo.json is foambryo's result on dw3d's mesh of LABELS_DIR/<tag>_segmented.tif
(or, with `--input skimage`, of LABELS_DIR/<tag>_skimage_matched.tif)
(comparisons/peers/run_dw3d.py, then run_foambryo.py); the truth is LABELS_DIR/<scene>_*_truth.json.
Tension error: s = sum(truth) / sum(inferred) over the common interfaces, median of
|s g - g*| / g*. Pressures: on a mesh in voxel units (dw3d's default, cubic voxels) foambryo's are
per voxel, so p / h is compared (h the voxel side); on a mesh in physical units (`run_dw3d.py
--spacing` on anisotropic voxels, `"coordinates": "physical ..."` in dw3d.json) p itself; both
scaled by the same s; the exterior is not counted.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path


def score(truth: dict, spacing: list[float], result: dict, physical: bool = False) -> dict:
    t_true = truth["tensions"]
    common = [(k, v, t_true[k]) for k, v in result["methods"]["YoungDupre"]["tensions"].items() if k in t_true and v is not None]
    s = sum(c[2] for c in common) / sum(c[1] for c in common)
    t_err = [abs(s * g - t) / t for _, g, t in common]
    # The mesh's length unit: the (cubic) voxel side for a voxel-unit mesh, else the physical unit.
    h = 1.0 if physical else spacing[2]
    out = {"tension_median": statistics.median(t_err), "missing": sorted(set(t_true) - {c[0] for c in common})}
    for method, body in result.get("pressure_methods", {}).items():
        p_true = truth["pressures"]
        errs = [abs(s * p / h - p_true[k]) / abs(p_true[k]) for k, p in body["pressures"].items() if k != "0" and k in p_true and p is not None and p_true[k] != 0]
        out[f"pressure_{method}"] = statistics.median(errs) if errs else None
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("labels_dir", type=Path)
    ap.add_argument("peers_dir", type=Path)
    ap.add_argument("--jsonl", type=Path)
    ap.add_argument("--input", default="segmented", help="the label images the peers ran on, for the table: segmented (ours) or skimage")
    args = ap.parse_args(argv)
    rows = []
    for folder in sorted(p for p in args.peers_dir.iterdir() if (p / "foambryo.json").is_file()):
        tag = folder.name
        scene, box, z = tag.rsplit("_", 2)
        truths = sorted(args.labels_dir.glob(f"{scene}_*_truth.json"))
        if not truths:
            print(f"{tag}: no truth file, skipped", file=sys.stderr)
            continue
        truth_file = args.labels_dir / f"{tag}_truth.json"
        spacing_source = json.loads((truth_file if truth_file.is_file() else truths[0]).read_text())
        truth = spacing_source["truth"]
        # The spacing of this image: the truth file of this tag when present, else the scene's
        # extent over the box (the harness's grid rule: h = extent / (box - 1 - 2 * 10)).
        if truth_file.is_file():
            spacing = spacing_source["spacing"]
        else:
            ref_box = int(truths[0].name.rsplit("_", 3)[1])
            ratio = (ref_box - 21) / (int(box) - 21)
            spacing = [v * ratio for v in spacing_source["spacing"]]
        result = json.loads((folder / "foambryo.json").read_text())
        dw3d = json.loads((folder / "dw3d.json").read_text())
        row = {"scene": scene, "box": int(box), "input": args.input, "approach": "peers dw3d+foambryo", "zfactor": round(spacing[0] / spacing[2], 6),
               **score(truth, spacing, result, str(dw3d.get("coordinates", "voxel")).startswith("physical")),
               "mesh_s": dw3d["timings_s"]["mesh_total"],
               "infer_s": result["timings_s"]["tension:YoungDupre"] + result["timings_s"]["pressure:Variational"]}
        rows.append(row)
        print(f"{tag:28s} YD {100 * row['tension_median']:6.2f} %  P(var) {100 * (row.get('pressure_Variational') or float('nan')):6.2f} %")
    if args.jsonl:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

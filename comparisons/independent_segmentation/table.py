#!/usr/bin/env python3
"""Markdown table "segmented: ours vs peers" from the rows of `examples/segmented_accuracy.rs
--jsonl` and `score_peers.py --jsonl`: per resolution, input and approach, the median over the
scenes of each scene's median tension (and variational pressure) error, the worst scene, and the
median mesh + inference time.

Usage: python3 comparisons/independent_segmentation/table.py OURS.jsonl PEERS.jsonl
"""
import collections
import json
import statistics
import sys


def main(ours: str, peers: str) -> int:
    rows = [json.loads(l) for f in (ours, peers) for l in open(f) if l.strip()]
    groups = collections.defaultdict(list)
    for r in rows:
        if r.get("zfactor", 1) != 1:
            continue
        groups[(r["box"], r["input"], r["approach"])].append(r)
    print("| box | labels | approach | scenes | tension error, median (worst scene) | pressure error (variational) | mesh + inference, s |")
    print("|---|---|---|---|---|---|---|")
    order = {"exact": 0, "segmented": 1, "skimage": 2}
    for (box, inp, approach), v in sorted(groups.items(), key=lambda kv: (kv[0][0], order[kv[0][1]], kv[0][2])):
        t = [r["tension_median"] for r in v if r["tension_median"] is not None]
        p = [r.get("pressure_median", r.get("pressure_Variational")) for r in v]
        p = [x for x in p if x is not None]
        s = statistics.median(r["mesh_s"] + r["infer_s"] for r in v)
        name = {"exact": "exact", "segmented": "ours (synth::segment)", "skimage": "scikit-image (medial)"}[inp]
        pm = f"{100 * statistics.median(p):.2f} %" if p else "–"
        print(f"| {box}³ | {name} | {approach} | {len(v)} | {100 * statistics.median(t):.2f} % ({100 * max(t):.2f} %) | {pm} | {s:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))

#!/usr/bin/env python3
"""Median tension error against run time (mesh + inference) per approach and resolution, on
segmented images: the rows of `examples/segmented_accuracy.rs --jsonl` and of `score_peers.py`.

Usage: comparisons/.venv/bin/python comparisons/independent_segmentation/plot.py OURS.jsonl PEERS.jsonl OUT.png
Each point is the median over the scenes of one (approach, input, resolution); times are medians too
(wall seconds on a shared 2-core machine: compare them within this plot only).
"""
import collections
import json
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(ours: str, peers: str, out: str) -> int:
    rows = [json.loads(l) for f in (ours, peers) for l in open(f) if l.strip()]
    groups = collections.defaultdict(list)
    for r in rows:
        if r["input"] in ("segmented", "skimage") and r.get("zfactor", 1) == 1:
            groups[(r["approach"], r["input"], r["box"])].append(r)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    series = collections.defaultdict(list)
    for (approach, inp, box), v in sorted(groups.items()):
        t = statistics.median(r["mesh_s"] + r["infer_s"] for r in v)
        e = 100 * statistics.median(r["tension_median"] for r in v if r["tension_median"] is not None)
        series[(approach, inp)].append((box, t, e))
    for (approach, inp), pts in sorted(series.items()):
        pts.sort()
        label = f"{approach} ({'our segmentation' if inp == 'segmented' else 'scikit-image watershed'})"
        ax.plot([p[1] for p in pts], [p[2] for p in pts], "o-", label=label)
        for box, t, e in pts:
            ax.annotate(f"{box}³", (t, e), textcoords="offset points", xytext=(4, 3), fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("mesh + inference wall time, s (median over scenes)")
    ax.set_ylabel("median Young–Dupré tension error, %")
    ax.set_title("Segmented images: tension error against run time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))

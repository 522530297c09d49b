#!/usr/bin/env python3
"""Draw the comparison study's report from a sweep (issue 9, item 3).

Usage (the comparisons venv: numpy + matplotlib, installed by `scripts/setup.sh --python`):
    comparisons/.venv/bin/python comparisons/study/report.py SET_DIR --out comparisons/RESULTS.md \
        [--plots comparisons/study/plots] [--extreme EXTREME.md] [--command "..."]

Reads `SET_DIR/set.json`, `SET_DIR/cases.jsonl` (from `mechatlas study sweep`), optionally
`SET_DIR/pyvista.json` (from `validate_meshes.py`), `SET_DIR/PROVENANCE.md` (how and when the
cached set and cases were made, if written by hand) and the extreme-case suite's Markdown, and
writes the Markdown report with its plots (PNG). Every number in the report comes from those
files; nothing is typed in except the SN's published values, quoted as such.

Aggregation: an error of a method on a set of cases is the **median over all interfaces (cells
for pressures) of all those cases**, pooled — each interface's relative error after the gauge
is matched (see `src/study/metrics.rs`). A case whose mesher failed, or a method that refused,
contributes nothing; the counts are given.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

METHODS = [("yd", "Young–Dupré"), ("pyd", "proj. YD"), ("lami", "Lami"), ("ilami", "inv. Lami"), ("loglami", "Lami log")]
SN_WEIGHTED = {"yd": 10.1, "pyd": 10.4, "lami": 11.7, "ilami": 11.0, "loglami": 11.8}
SN_UNWEIGHTED = {"yd": 10.8, "pyd": 11.7, "lami": 12.7, "ilami": 11.9, "loglami": 12.4}
SN_PRESSURE = {"laplace-area": 12.5, "laplace": 12.6, "variational": 12.0}
PRESSURES = [("laplace-area", "Laplace, area-weighted"), ("laplace", "Laplace"), ("variational", "variational Laplace")]
PEER = "dw3d-0.7.0"
# (mesher, setting, input) → cases of the timing sweep (a subset run alone), when given.
TIMING: dict = {}


def load(set_dir: Path):
    cases = [json.loads(line) for line in (set_dir / "cases.jsonl").read_text().splitlines() if line.strip()]
    return json.loads((set_dir / "set.json").read_text()), cases


def errors_of(case, table: str, key: str) -> list[float]:
    m = case[table].get(key)
    if not m or not m.get("errors"):
        return []
    return list(m["errors"]["errors"].values())


def tension_key(case, method: str, weighted: bool, estimator: str) -> str:
    if method == "variational":
        return "variational"
    if case["mesher"] == "dw3d+foambryo":
        return f"{method}/weighted/foambryo" if weighted else ""
    return f"{method}/{'weighted' if weighted else 'unweighted'}/{estimator}"


def pressure_key(case, method: str, estimator: str) -> str:
    return f"{method}/foambryo" if case["mesher"] == "dw3d+foambryo" else f"{method}/{estimator}"


def pooled(cases, table, keyf) -> tuple[float | None, int, int]:
    """(median in %, number of values, number of cases contributing)."""
    values: list[float] = []
    used = 0
    for c in cases:
        if c.get("failure"):
            continue
        v = errors_of(c, table, keyf(c))
        if v:
            used += 1
        values += v
    return (100.0 * statistics.median(values) if values else None), len(values), used


def fmt(x, digits=1):
    return "–" if x is None else f"{x:.{digits}f}"


def median_of(cases, f):
    v = [f(c) for c in cases if not c.get("failure")]
    v = [x for x in v if x is not None]
    return statistics.median(v) if v else None


def mesh_seconds(c):
    return c["seconds"].get("mesh")


def inference_seconds(c, method, weighted, estimator):
    """Time of the inputs the method needs plus its solve, from the case's own timings."""
    s = c["seconds"]
    if c["mesher"] == "dw3d+foambryo":
        names = {"yd": "YoungDupre", "pyd": "ProjectionYoungDupre", "lami": "Lami", "ilami": "InvLami", "loglami": "LogLami", "variational": "Variational"}
        return s.get("foambryo:load", 0.0) + s.get(f"foambryo:tension:{names[method]}", 0.0)
    if method == "variational":
        return s.get("geometry:gram", 0.0) + c["tensions"]["variational"]["seconds"]
    key = tension_key(c, method, weighted, estimator)
    return s.get(f"geometry:junctions/{estimator}", 0.0) + c["tensions"].get(key, {}).get("seconds", 0.0)


def timed(key, cs):
    """The cases whose times to use for a group: the timing sweep's, if it has the group."""
    return TIMING.get(key) or cs


def groups(cases):
    """(mesher, setting, input) → cases."""
    g = defaultdict(list)
    for c in cases:
        g[(c["mesher"], c["setting"], c["input"])].append(c)
    return g


def setting_order(key):
    mesher, setting, inp = key
    rank = {"dw": 0, "cgal": 1, "dw3d+foambryo": 2}.get(mesher, 3)
    return (inp, rank, setting)


def plot_error_vs_time(by, inp, estimator, path: Path, title: str):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (method, label) in zip(axes, [("yd", "Young–Dupré (length-weighted)"), ("variational", "variational")]):
        for key in sorted(by, key=setting_order):
            mesher, setting, i = key
            if i != inp:
                continue
            cs = by[key]
            err, n, _ = pooled(cs, "tensions", lambda c: tension_key(c, method, True, estimator))
            t = median_of(timed(key, cs), lambda c: (mesh_seconds(c) or 0.0) + inference_seconds(c, method, True, estimator))
            if err is None or t is None:
                continue
            marker = {"dw": "o", "cgal": "s", "dw3d+foambryo": "^"}[mesher]
            color = {"dw": "tab:blue", "cgal": "tab:orange", "dw3d+foambryo": "tab:red"}[mesher]
            hollow = "lattice" in setting or "nofeatures" in setting
            ax.scatter([t], [err], marker=marker, facecolors="none" if hollow else color, edgecolors=color, s=60)
            ax.annotate(setting.replace("dw3d-0.7.0", "dw3d+foambryo"), (t, err), fontsize=7, xytext=(4, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("median run time per scene, mesh + inference (s)")
        ax.set_ylabel("median relative tension error (%)")
        ax.set_title(label, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_error_vs_resolution(cases, path: Path):
    ref = [c for c in cases if c["kind"] == "analytic" and not c.get("failure")]
    if not ref:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    series = defaultdict(dict)
    angle = defaultdict(dict)
    by_setting_box = defaultdict(list)
    for c in ref:
        by_setting_box[(c["mesher"], c["setting"], c["box_voxels"])].append(c)
    for (mesher, setting, box), cs in by_setting_box.items():
        e, _, _ = pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, "first-ring"))
        a = median_of(cs, lambda c: (c["quality"] or {}).get("contact_angle_error_deg", {}).get("first-ring"))
        series[(mesher, setting)][box] = e
        angle[(mesher, setting)][box] = a
    for (mesher, setting), pts in sorted(series.items()):
        xs = sorted(b for b in pts if pts[b] is not None)
        axes[0].plot(xs, [pts[b] for b in xs], marker="o", label=setting)
        ys = angle[(mesher, setting)]
        xa = sorted(b for b in ys if ys[b] is not None)
        axes[1].plot(xa, [ys[b] for b in xa], marker="o", label=setting)
    for ax, yl in zip(axes, ["median YD tension error (%)", "median contact-angle error (°)"]):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("box size (voxels along the longest axis)")
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Reference scenes (doublet, double bubble, triplet, 4-cell), exact labels", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("set_dir", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--plots", type=Path)
    ap.add_argument("--extreme", type=Path)
    ap.add_argument("--command", default="bash comparisons/study/run.sh")
    ap.add_argument("--timing", type=Path, help="a sweep of a subset run alone, whose times replace the main sweep's")
    args = ap.parse_args()
    set_record, cases = load(args.set_dir)
    global TIMING
    if args.timing and (args.timing / "cases.jsonl").exists():
        _, timing_cases = load(args.timing)
        TIMING = groups([c for c in timing_cases if c["kind"] == "simulated"])
    plots = args.plots or args.out.parent / "study" / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    rel = lambda p: os.path.relpath(p, args.out.parent)  # noqa: E731

    clusters = [c for c in cases if c["kind"] == "simulated"]
    by = groups(clusters)
    lines: list[str] = []
    w = lines.append
    w("# The comparison study: inference error against run time, both meshers and the Python peers")
    w("")
    w(f"Regenerated by `{args.command}` (see `comparisons/study/README.md`). Machine: "
      f"{os.cpu_count()} cores, {platform.platform()}, load average at report time {fmt(os.getloadavg()[0], 2)} "
      "(the machine is shared: times are medians, and ratios between methods measured in the same run are "
      "the meaningful comparison).")
    w("")
    spec = set_record["spec"]
    n_cells = defaultdict(int)
    for name in set_record["scenes"]:
        if name.startswith("cluster-"):
            n_cells[int(name.split("-")[1])] += 1
    w(f"**Set.** {sum(n_cells.values())} simulated clusters (cells: "
      + ", ".join(f"{k}: {v}" for k, v in sorted(n_cells.items()))
      + f"), random tensions (cell–cell log-uniform in [0.5, 0.9], cell–medium uniform in [0.9, 1.1]), "
      f"each imaged in a box of {spec['cluster_box']} voxels along its longest axis (isotropic voxels, "
      f"PSF σ = (2, 1, 1) voxels, Poisson + read noise), segmented (Otsu threshold + seeded watershed, masks "
      "expanded until they touch) and also taken as the exact rasterisation. "
      f"{len(set_record['failed_simulations'])} simulations that did not reach an equilibrium with the simulator "
      "version that ran them (reasons in `set.json`) were replaced by the next seed"
      + (f"; short: {set_record['short']}" if set_record["short"] else "") + ". "
      f"Reference scenes at boxes {spec['reference_boxes']}: {', '.join(spec.get('reference_sources', []))}.")
    w("")
    prov = args.set_dir / "PROVENANCE.md"
    if prov.exists():
        w("**Provenance.** " + prov.read_text().strip())
        w("")
    w("**Errors.** Inferred tensions are relative; each case's tensions are brought to the truth's mean over the "
      "interfaces both have (gauge factor s = Σγ/Σγ̂) and the error of an interface is |sγ̂ − γ|/γ. Pressures "
      "(exterior 0) are computed from the length-weighted Young–Dupré tensions of the same mesh and scaled by the "
      "same s: |s p̂ − p|/p per cell. A table entry is the median over all interfaces (cells) of all the cases in it.")
    w("")

    # Headline.
    seg_ours = {k: v for k, v in by.items() if k[2] == "segmented" and k[0] != "dw3d+foambryo"}
    peer_seg = by.get(("dw3d+foambryo", PEER, "segmented"), [])
    peer_exact = by.get(("dw3d+foambryo", PEER, "exact"), [])

    def best(inp):
        out = None
        for (mesher, setting, i), cs in by.items():
            if i != inp or mesher == "dw3d+foambryo":
                continue
            for est in ["annulus", "first-ring", "extrapolated"]:
                e, n, _ = pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, est))
                t = median_of(timed((mesher, setting, i), cs), mesh_seconds)
                if e is not None and (out is None or e < out[0]):
                    out = (e, t, setting, est)
        return out

    w("## Headline")
    w("")
    if TIMING:
        w("Times (here, in the per-setting table and on the time axes) are medians of a **timing sweep**: one cluster per "
          "cell count, every setting and the peers run one after the other on the otherwise quiet machine, so that all "
          "are measured under the same conditions. Errors are from the whole set.")
        w("")
    w("| input | ours: best YD error | setting | median mesh time | dw3d + foambryo YD error | dw3d median mesh time | time ratio |")
    w("|---|---|---|---|---|---|---|")
    for inp, peer in [("segmented", peer_seg), ("exact", peer_exact)]:
        pe, _, _ = pooled(peer, "tensions", lambda c: tension_key(c, "yd", True, "")) if peer else (None, 0, 0)
        pt = median_of(timed(("dw3d+foambryo", PEER, inp), peer), mesh_seconds) if peer else None
        # The command's default (DW d = 3, annulus angles) first, then the best setting of the sweep.
        default_cs = by.get(("dw", "dw-d3", inp), [])
        rows = []
        if default_cs:
            e, _, _ = pooled(default_cs, "tensions", lambda c: tension_key(c, "yd", True, "annulus"))
            rows.append((e, median_of(timed(("dw", "dw-d3", inp), default_cs), mesh_seconds), "default: dw-d3", "annulus"))
        b = best(inp)
        if b:
            rows.append(b)
        for e, t, setting, est in rows:
            if e is None:
                continue
            ratio = (pt / t) if (pt and t) else None
            w(f"| {inp} | {fmt(e)} % | {setting}, {est} angles | {fmt(t, 3)} s | {fmt(pe)} % | {fmt(pt, 2)} s | {fmt(ratio)}× |")
    w("")
    summary = Path(__file__).resolve().parent.parent / "independent_segmentation" / "SUMMARY.md"
    if summary.exists():
        # Measured by examples/segmented_accuracy.rs, not by this sweep: included as written.
        w(summary.read_text().strip())
        w("")

    # (a) SN tables.
    default_dw = "dw-d3"
    w("## (a) Tension and pressure errors next to the SN's")
    w("")
    w("Median relative error (%) pooled over the simulated clusters. SN: the published values (its own pipeline, "
      "segmented synthetic images). Rows: our default mesher setting and the CGAL baseline with the annulus fits (the "
      "command's default on label images) and both first-order angle estimators, "
      "and the peers on the same label images.")
    w("")
    header = "| row | input | " + " | ".join(l for _, l in METHODS) + " | " + " | ".join(l + " (unweighted)" for _, l in METHODS) + " | variational YD |"
    w(header)
    w("|" + "---|" * (3 + 2 * len(METHODS)))
    w("| SN | segmented | " + " | ".join(fmt(SN_WEIGHTED[m]) for m, _ in METHODS) + " | " + " | ".join(fmt(SN_UNWEIGHTED[m]) for m, _ in METHODS) + " | – |")
    rows = []
    for inp in ["segmented", "exact"]:
        for setting, est in [(default_dw, "annulus"), (default_dw, "first-ring"), (default_dw, "extrapolated"), ("cgal-fs2", "annulus"), ("cgal-fs2", "first-ring"), ("cgal-fs2", "extrapolated")]:
            mesher = "dw" if setting.startswith("dw") else "cgal"
            if (mesher, setting, inp) in by:
                rows.append((f"{setting}, {est}", inp, by[(mesher, setting, inp)], est))
        if ("dw3d+foambryo", PEER, inp) in by:
            rows.append(("dw3d + foambryo", inp, by[("dw3d+foambryo", PEER, inp)], "foambryo"))
    for label, inp, cs, est in rows:
        cells = []
        for weighted in [True, False]:
            for m, _ in METHODS:
                if cs[0]["mesher"] == "dw3d+foambryo" and not weighted:
                    cells.append("–")
                    continue
                e, _, _ = pooled(cs, "tensions", lambda c: tension_key(c, m, weighted, est))
                cells.append(fmt(e))
        v, _, _ = pooled(cs, "tensions", lambda c: tension_key(c, "variational", True, est))
        w(f"| {label} | {inp} | " + " | ".join(cells) + f" | {fmt(v)} |")
    w("")
    w("Foambryo weights its angle equations by junction length always, so its unweighted columns are empty.")
    w("")
    w("| row | input | " + " | ".join(l for _, l in PRESSURES) + " |")
    w("|---|---|---|---|---|")
    w("| SN | segmented | " + " | ".join(fmt(SN_PRESSURE[m]) for m, _ in PRESSURES) + " |")
    for label, inp, cs, est in rows:
        cells = [fmt(pooled(cs, "pressures", lambda c: pressure_key(c, m, est))[0]) for m, _ in PRESSURES]
        w(f"| {label} | {inp} | " + " | ".join(cells) + " |")
    w("")

    # Per-setting table.
    w("## Every mesher setting")
    w("")
    w("Per setting and input, over the simulated clusters: pooled median errors (%), medians over cases of the mesh "
      "time, size and quality. Quality lengths in voxels; angle errors against the equilibrium angles of the true "
      "tensions; Hausdorff = symmetric vertex-to-surface distance to the truth mesh.")
    w("")
    w("| input | setting | cases | YD annulus | YD first-ring | YD extrapolated | variational | p (variational, annulus) | mesh s | triangles | min angle ° | junction offset | angle error ° | Hausdorff |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for key in sorted(by, key=setting_order):
        mesher, setting, inp = key
        cs = by[key]
        ok = [c for c in cs if not c.get("failure")]
        peer = mesher == "dw3d+foambryo"
        yd0 = None if peer else pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, "annulus"))[0]
        yd1 = pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, "first-ring"))[0]
        yd2 = None if peer else pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, "extrapolated"))[0]
        var = pooled(cs, "tensions", lambda c: "variational")[0]
        pv = pooled(cs, "pressures", lambda c: pressure_key(c, "variational", "annulus"))[0]
        q = lambda f: median_of(ok, lambda c: f(c["quality"]) if c.get("quality") else None)  # noqa: E731
        w(f"| {inp} | {setting}{' (dw3d + foambryo)' if peer else ''} | {len(ok)}/{len(cs)} | {fmt(yd0)} | {fmt(yd1)} | {fmt(yd2)} | {fmt(var)} | {fmt(pv)} | "
          f"{fmt(median_of(timed(key, ok), mesh_seconds), 3)} | {fmt(median_of(ok, lambda c: c['mesh']['triangles']), 0)} | "
          f"{fmt(q(lambda x: x['min_angle_deg']))} | {fmt(q(lambda x: x['junction_position_mean']), 2)} | "
          f"{fmt(q(lambda x: x['contact_angle_error_deg'].get('first-ring')), 2)} | {fmt(q(lambda x: x['hausdorff']), 2)} |")
    w("")

    # (b) plots.
    w("## (b) Error against run time")
    w("")
    for inp in ["segmented", "exact"]:
        p = plots / f"error_vs_time_{inp}.png"
        plot_error_vs_time(by, inp, "annulus", p, f"Simulated clusters, {inp} labels (annulus angles; hollow: lattice DW / CGAL without features)")
        w(f"![error against time, {inp}]({rel(p)})")
        w("")
    # (c) resolution.
    w("## (c) Error against resolution")
    w("")
    p = plots / "error_vs_resolution.png"
    if plot_error_vs_resolution(cases, p):
        w(f"![error against resolution]({rel(p)})")
        w("")
        ref = [c for c in cases if c["kind"] == "analytic"]
        rb = defaultdict(list)
        for c in ref:
            rb[(c["setting"], c["box_voxels"])].append(c)
        boxes = sorted({c["box_voxels"] for c in ref})
        settings = sorted({c["setting"] for c in ref})
        w("| setting | " + " | ".join(f"YD (annulus) % / first-ring angle error ° / mesh s at {b}³" for b in boxes) + " |")
        w("|---|" + "---|" * len(boxes))
        for s in settings:
            cells = []
            for b in boxes:
                cs = rb.get((s, b), [])
                e = pooled(cs, "tensions", lambda c: tension_key(c, "yd", True, "annulus"))[0]
                a = median_of(cs, lambda c: (c["quality"] or {}).get("contact_angle_error_deg", {}).get("first-ring"))
                t = median_of(cs, mesh_seconds)
                cells.append(f"{fmt(e)} / {fmt(a)} / {fmt(t, 2)}")
            w(f"| {s} | " + " | ".join(cells) + " |")
        w("")

    pv = args.set_dir / "pyvista.json"
    if pv.exists():
        r = json.loads(pv.read_text())
        w("## Exported meshes read back by pyvista")
        w("")
        w(f"{r['checked']} meshes of this sweep read with pyvista; interface areas and cell volumes recomputed from the "
          f"files alone agree with ours to rtol {r['rtol']:g} in all but {r['failed']}.")
        w("")
    if args.extreme and args.extreme.exists():
        # One heading level down, so the suite's cases nest under its section.
        text = args.extreme.read_text()
        w("\n".join("#" + l if l.startswith("#") else l for l in text.splitlines()))
    failures = [c for c in cases if c.get("failure")]
    if failures:
        w("## Mesher failures")
        w("")
        for c in failures:
            w(f"- {c['scene']} {c['input']} {c['setting']}: {c['failure']}")
        w("")
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} ({len(cases)} cases)")


if __name__ == "__main__":
    main()

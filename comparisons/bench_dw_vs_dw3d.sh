#!/usr/bin/env bash
# mechatlas's native Delaunay-watershed mesher against the Python peer dw3d 0.7.0
# (min_distance = 3) on the same label files, in the same script: per-stage time, peak RSS and
# contact-angle error on analytic phantoms (2-cell symmetric doublet; 3-, 4-, 8-cell sectors).
# Each run is its own process, so peak RSS is per run. Times are wall clock of the meshing call
# (file reading excluded on both sides); speed-up = dw3d wall / ours wall (sub-voxel on).
# Angle error: mean over every phantom triple/quadruple line found in the mesh (materials matched)
# of |line-mean angle − analytic angle| (MeshGeometry::line_angles), degrees.
# Both sides run RUNS times (default 3; the peer PEER_RUNS times, default RUNS) and the fastest
# run of each is reported.
# Usage: [REUSE_PEER=1] [RUNS=3] [PEER_RUNS=3] bash comparisons/bench_dw_vs_dw3d.sh [SIZES] [SCENES]   (default "64 128 192 256" "2 3 4 8")
# Output: comparisons/out/dw_vs_dw3d/*.json and a Markdown table on stdout.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
sizes="${1:-64 128 192 256}"
scenes="${2:-2 3 4 8}"
out="$here/out/dw_vs_dw3d"
mkdir -p "$out"
bash "$here/peers/setup.sh" >/dev/null
py="$here/.venv-peers/bin/python"
target="${CARGO_TARGET_DIR:-$root/target}"
(cd "$root" && cargo build --release --quiet --example bench_dw3d)
bench="$target/release/examples/bench_dw3d"

for n in $sizes; do
    for c in $scenes; do
        f="$out/scene${c}_${n}.npy"
        [[ -f "$f" ]] || "$bench" --sizes "$n" --scenes "$c" --write-npy "$out" >/dev/null
        # Ours: the fastest of RUNS runs (default 3): on the shared machine one run is at the
        # mercy of its noise. dw3d likewise (PEER_RUNS, default RUNS), each run its own process.
        best=""
        for r in $(seq "${RUNS:-3}"); do
            "$bench" --input "$f" --json "$out/scene${c}_${n}_ours_run.json" >/dev/null
            if [[ -z "$best" ]] || "$py" -c 'import json,sys; a,b=(json.load(open(p))["total_s"] for p in sys.argv[1:]); sys.exit(0 if a < b else 1)' \
                "$out/scene${c}_${n}_ours_run.json" "$out/scene${c}_${n}_ours.json"; then
                mv "$out/scene${c}_${n}_ours_run.json" "$out/scene${c}_${n}_ours.json"
                best=1
            fi
        done
        rm -f "$out/scene${c}_${n}_ours_run.json"
        "$bench" --input "$f" --no-subvoxel --json "$out/scene${c}_${n}_ours_lattice.json" >/dev/null
        # REUSE_PEER=1 keeps existing dw3d results (the peer does not change between our runs).
        if [[ "${REUSE_PEER:-0}" != 1 || ! -f "$out/scene${c}_${n}_dw3d.json" ]]; then
            rm -f "$out/scene${c}_${n}_dw3d.json"
            for r in $(seq "${PEER_RUNS:-${RUNS:-3}}"); do
                "$py" "$here/peers/run_dw3d.py" "$f" --min-distance 3 --out "$out/scene${c}_${n}_dw3d_run.rec" \
                    --json "$out/scene${c}_${n}_dw3d_run.json" >/dev/null
                if [[ ! -f "$out/scene${c}_${n}_dw3d.json" ]] || "$py" -c 'import json,sys; a,b=(json.load(open(p))["timings_s"]["mesh_total"] for p in sys.argv[1:]); sys.exit(0 if a < b else 1)' \
                    "$out/scene${c}_${n}_dw3d_run.json" "$out/scene${c}_${n}_dw3d.json"; then
                    mv "$out/scene${c}_${n}_dw3d_run.json" "$out/scene${c}_${n}_dw3d.json"
                    mv "$out/scene${c}_${n}_dw3d_run.rec" "$out/scene${c}_${n}_dw3d.rec"
                fi
            done
            rm -f "$out/scene${c}_${n}_dw3d_run.json" "$out/scene${c}_${n}_dw3d_run.rec"
        fi
        "$bench" --input "$f" --peer-mesh "$out/scene${c}_${n}_dw3d.rec" \
            --json "$out/scene${c}_${n}_dw3d_angles.json" >/dev/null
    done
done

"$py" - "$out" "$sizes" "$scenes" <<'PY'
import json, sys
out, sizes, scenes = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
def load(p):
    with open(p) as f:
        return json.load(f)
def peer_time(d):
    return d["timings_s"]["mesh_total"]
def peer_rss(d):
    return d["peak_rss_mib"]
print("| scene | voxels | ours s (sub-voxel) | ours s (lattice) | dw3d s wall (CPU) | speed-up | ours MiB | dw3d MiB | ours B/voxel | angle err ours / lattice / dw3d (mean °) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for n in sizes:
    for c in scenes:
        b = f"{out}/scene{c}_{n}"
        o, l, p, pa = load(b + "_ours.json"), load(b + "_ours_lattice.json"), load(b + "_dw3d.json"), load(b + "_dw3d_angles.json")
        tp = peer_time(p)
        cpu = p["timings_s"]["mesh_total_cpu"]
        print(f"| {c} cells | {n}³ | {o['total_s']:.3f} | {l['total_s']:.3f} | {tp:.2f} ({cpu:.2f}) | {tp / o['total_s']:.0f}× | "
              f"{o['peak_rss_mib']:.0f} | {peer_rss(p):.0f} | {o['peak_rss_mib'] * 2**20 / o['voxels']:.1f} | "
              f"{o['angle_err_mean_deg']:.2f} / {l['angle_err_mean_deg']:.2f} / {pa['angle_err_mean_deg']:.2f} |")
PY

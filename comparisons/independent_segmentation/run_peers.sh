#!/usr/bin/env bash
# dw3d 0.7.0 (defaults) + foambryo 0.7.0 (Young-Dupré; variational and Laplace pressures) on every
# segmented label image LABELS_DIR/<tag>_segmented.tif written by
# `examples/segmented_accuracy.rs --save-labels LABELS_DIR`, sequentially, results in
# PEERS_DIR/<tag>/{mesh.rec,dw3d.json,foambryo.json}; a folder with foambryo.json is skipped.
# With SUFFIX (default `segmented`), the label images LABELS_DIR/<tag>_SUFFIX.tif instead, e.g.
# `skimage_matched` for the scikit-image segmentation relabelled to the truth's labels.
# The spacing is read from each TIFF (`run_dw3d.py --spacing tiff`): cubic voxels are meshed on their
# own grid in voxel units as before; z-anisotropic ones by dw3d's construct_mesh_in_physical_units
# (resampled to cubic voxels of the shortest side, points in physical units).
# Usage: bash comparisons/independent_segmentation/run_peers.sh LABELS_DIR PEERS_DIR [SUFFIX]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
py="$here/../.venv-peers/bin/python"
labels="$1"; peers="$2"; suffix="${3:-segmented}"
for f in "$labels"/*_"$suffix".tif; do
    tag=$(basename "$f" _"$suffix".tif)
    out="$peers/$tag"
    [[ -f "$out/foambryo.json" ]] && continue
    mkdir -p "$out"
    start=$(date +%s)
    "$py" "$here/../peers/run_dw3d.py" "$f" --spacing tiff --out "$out/mesh.rec" --json "$out/dw3d.json" > "$out/dw3d.log" 2>&1
    "$py" "$here/../peers/run_foambryo.py" "$out/mesh.rec" --json "$out/foambryo.json" \
        --method YoungDupre,ProjectionYoungDupre,InvLami --pressure Variational,Laplace > "$out/foambryo.log" 2>&1
    echo "$tag: $(( $(date +%s) - start )) s"
done

#!/usr/bin/env bash
# Byte-for-byte behaviour check for refactors: runs the CLI on the bench scenes (DW meshes in
# three formats and at anisotropic spacing, infer with every method, info, CGAL at 64³, simulate →
# synth → segment → infer, convert, demo) and compares every output with a recorded baseline.
# Timing fields are stripped from JSON and paths normalised, so only behaviour is compared.
#   bash scripts/compare-outputs.sh record  BASELINE_DIR   # with the binary of the commit before the change
#   bash scripts/compare-outputs.sh compare BASELINE_DIR   # after the change: IDENTICAL, or the files that differ
# MECHATLAS_BIN overrides the binary (default: $CARGO_TARGET_DIR/release/mechatlas, built first).
set -euo pipefail
mode=${1:?record|compare}; base=${2:?baseline folder}
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
if [[ -z "${MECHATLAS_BIN:-}" ]]; then
  (cd "$root" && cargo build --release --quiet --bin mechatlas --example bench_dw3d)
fi
bin="${MECHATLAS_BIN:-$target/release/mechatlas}"
mkdir -p "$(dirname "$base")"
scenes="$(cd "$(dirname "$base")" && pwd)/$(basename "$base")-scenes"
if [[ ! -d $scenes ]]; then
  mkdir -p "$scenes"
  "$target/release/examples/bench_dw3d" --sizes 64,128,192 --scenes 2,3,4,8 --write-npy "$scenes" >/dev/null
fi
if [[ $mode == record ]]; then out=$base; rm -rf "$out"; else out=$(mktemp -d); fi
mkdir -p "$out"
export RAYON_NUM_THREADS=2
for s in "$scenes"/*.npy; do
  n=$(basename "$s" .npy)
  "$bin" mesh "$s" -o "$out/$n.dw.ply" --json "$out/$n.dw.mesh.json" >/dev/null 2>"$out/$n.mesh.stderr"
  "$bin" mesh "$s" -o "$out/$n.dw.vtp" >/dev/null 2>&1
  "$bin" mesh "$s" --spacing 2,1,1 --min-distance 4 -o "$out/$n.dw_aniso.ply" >/dev/null 2>&1
  "$bin" infer "$s" --tension all --stress --json "$out/$n.infer.json" --csv "$out/$n.csv" -o "$out/$n.atlas.vtp" >/dev/null 2>"$out/$n.infer.stderr"
  "$bin" infer "$out/$n.dw.ply" --tension yd --pressure laplace --angles extrapolated --json "$out/$n.infer_mesh.json" >/dev/null 2>&1
  "$bin" info "$out/$n.dw.ply" --json > "$out/$n.info.json" 2>/dev/null || true
  case $n in *_64)
    "$bin" mesh "$s" --mesher cgal -o "$out/$n.cgal.vtp" >/dev/null 2>&1
    "$bin" infer "$out/$n.cgal.vtp" --tension all --json "$out/$n.infer_cgal.json" >/dev/null 2>&1 ;;
  esac
done
"$bin" simulate --cells 3 --seed 2 --triangles 1500 -o "$out/foam.vtp" --truth "$out/truth.json" >/dev/null 2>&1
"$bin" synth "$out/foam.vtp" -o "$out/img.tif" --labels "$out/lab.tif" --spacing 0.05,0.05,0.05 --margin 0.3 --psf-sigma 0.1,0.05,0.05 --seed 1 --quiet >/dev/null 2>&1
"$bin" segment "$out/img.tif" -o "$out/seg.tif" >/dev/null 2>&1
"$bin" infer "$out/seg.tif" --tension all --json "$out/seg.infer.json" -o "$out/seg.atlas.vtp" >/dev/null 2>&1
"$bin" infer "$out/lab.tif" --tension yd --json "$out/lab.infer.json" >/dev/null 2>&1
"$bin" convert "$out/foam.vtp" "$out/foam.rec" >/dev/null 2>&1
"$bin" convert "$out/foam.vtp" "$out/foam.vtk" >/dev/null 2>&1
"$bin" demo --out "$out/demo" >"$out/demo.stdout" 2>&1
python3 - "$out" <<'PY'
import json, pathlib, re, sys
def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if not re.search(r'(^|_)(s|seconds|timings?|time|wall|elapsed|ms)$|timings|seconds', k)}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o
for p in pathlib.Path(sys.argv[1]).rglob('*.json'):
    try:
        d = json.loads(p.read_text())
    except Exception:
        continue
    p.write_text(json.dumps(strip(d), indent=1, sort_keys=True))
PY
sed -i -E 's/[0-9]+\.[0-9]+ ?s\b/T s/g' "$out/demo.stdout"
grep -rlI --null -F "$scenes" "$out" | xargs -0 -r sed -i "s|$scenes|SCENES|g"
grep -rlI --null -F "$out" "$out" | xargs -0 -r sed -i "s|$out|OUT|g"
if [[ $mode == record ]]; then echo "recorded $(find "$out" -type f | wc -l) files in $out"; exit 0; fi
diffs=$(diff -rq "$base" "$out" 2>&1 || true)
if [[ -z $diffs ]]; then echo "IDENTICAL ($(find "$out" -type f | wc -l) files)"; else echo "DIFFERENT:"; echo "$diffs" | head -40; echo "outputs in $out"; exit 1; fi

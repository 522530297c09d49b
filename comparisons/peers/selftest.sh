#!/usr/bin/env bash
# Check the peers' setup end to end (minutes, not hours): install the venv if needed, reproduce
# foambryo's reference numbers on the shared fixture, re-derive them from CONVENTIONS.md, and mesh a
# small scene with dw3d and infer on it with foambryo.
# Skips the fixture part (with a message) when the fixture folder is absent.
# Usage: bash comparisons/peers/selftest.sh   (FIXTURES=/path/to/fixtures/foambryo to override)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
out="$repo/comparisons/out/peers-selftest"
fixtures="${FIXTURES:-$repo/../shared/fixtures/foambryo}"
bash "$here/setup.sh"
py="$repo/comparisons/.venv-peers/bin/python"
mkdir -p "$out"

if [[ -f "$fixtures/Benchmark_original_mesh.rec" ]]; then
    # The references were made by an older foambryo (soft gauge row): 5e-9 on tensions, 3e-6 on pressures.
    "$py" "$here/run_foambryo.py" "$fixtures/Benchmark_original_mesh.rec" --json "$out/fixture.json" \
        --reference-tensions "$fixtures/reference_tensions.txt" \
        --reference-pressures "$fixtures/reference_pressures.txt" \
        --max-tension-diff 1e-7 --max-pressure-diff 1e-5
    "$py" "$here/check_conventions.py" "$fixtures/Benchmark_original_mesh.rec" "$out/fixture.json"
else
    echo "selftest: no fixture folder at $fixtures; skipping the reference reproduction"
fi

"$py" "$here/make_scene.py" --shape 64,64,64 --radius 26 --out "$out/ball6_64.npy"
"$py" "$here/run_dw3d.py" "$out/ball6_64.npy" --out "$out/ball6_64.rec" --json "$out/ball6_64_dw3d.json"
"$py" "$here/run_foambryo.py" "$out/ball6_64.rec" --json "$out/ball6_64_foambryo.json" --method all --pressure all
"$py" "$here/check_conventions.py" "$out/ball6_64.rec" "$out/ball6_64_foambryo.json"
echo "selftest: peers OK"

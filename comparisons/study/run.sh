#!/usr/bin/env bash
# The whole comparison study (issue 9) in one command, from the repository root or anywhere:
#   bash comparisons/study/run.sh [SET_DIR]        (default SET_DIR: comparisons/out/study)
# Installs what is missing (system packages, the comparisons venv, the peers' venv), builds the
# release binary, then: generate the set → run the peers → sweep → extreme suite → pyvista
# read-back → comparisons/RESULTS.md and comparisons/study/plots/. Every stage caches its
# results in SET_DIR, so a rerun only does what is missing (delete SET_DIR/cases to re-sweep).
# Environment: STUDY_SKIP_PEERS=1 leaves the peers out; STUDY_GENERATE_ARGS / STUDY_SWEEP_ARGS
# pass extra options (e.g. STUDY_GENERATE_ARGS="--clusters 10").
set -euo pipefail
cd "$(dirname "$0")/../.."
SET=${1:-comparisons/out/study}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$HOME/.cache/mechatlas-target}
export CARGO_INCREMENTAL=0

bash scripts/setup.sh --python
[ "${STUDY_SKIP_PEERS:-0}" = 1 ] || bash comparisons/peers/setup.sh
cargo build --release --locked --quiet
BIN=$CARGO_TARGET_DIR/release/mechatlas
start=$(date +%s)

"$BIN" study generate --out "$SET" ${STUDY_GENERATE_ARGS:-}
if [ "${STUDY_SKIP_PEERS:-0}" != 1 ]; then
  comparisons/.venv-peers/bin/python comparisons/study/run_peers.py "$SET" || echo "run.sh: some peer runs failed (see $SET/peers/*/*.log); the sweep scores the others" >&2
fi
"$BIN" study sweep "$SET" ${STUDY_SWEEP_ARGS:-}
# The timing sweep: one cluster per cell count, every setting and the peers one after the other,
# so that all times are taken under the same conditions (the main sweep may run in pieces).
TIMING=$SET/timing
mkdir -p "$TIMING"
ln -sfn ../truth "$TIMING/truth"
ln -sfn ../scenes "$TIMING/scenes"
python3 - "$SET" "$TIMING" <<'PY'
import json, sys
set_dir, timing = sys.argv[1], sys.argv[2]
record = json.load(open(f"{set_dir}/set.json"))
first = {}
for name in record["scenes"]:
    if name.startswith("cluster-"):
        first.setdefault(name.split("-")[1], name)
record["scenes"] = sorted(first.values())
json.dump(record, open(f"{timing}/set.json", "w"), indent=1)
PY
"$BIN" study sweep "$TIMING" --no-export ${STUDY_SWEEP_ARGS:-}
if [ "${STUDY_SKIP_PEERS:-0}" != 1 ]; then
  comparisons/.venv-peers/bin/python comparisons/study/run_peers.py "$TIMING" || true
  "$BIN" study sweep "$TIMING" --no-export ${STUDY_SWEEP_ARGS:-}   # scores the peers' timing runs
fi
"$BIN" study extreme --out "$SET/extreme"
comparisons/.venv/bin/python comparisons/study/validate_meshes.py "$SET"
comparisons/.venv/bin/python comparisons/study/report.py "$SET" --out comparisons/RESULTS.md \
  --plots comparisons/study/plots --timing "$TIMING" --extreme "$SET/extreme/extreme.md" --command "bash comparisons/study/run.sh"
echo "run.sh: done in $(( $(date +%s) - start )) s after the build → comparisons/RESULTS.md"

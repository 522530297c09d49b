#!/usr/bin/env bash
# Create comparisons/.venv-peers (idempotent) and install the Python peers pinned in
# requirements-peers.txt: delaunay-watershed-3d 0.7.0 (dw3d) and foambryo 0.7.0.
# Rerunning is cheap: when the venv exists and was built from the same requirements file
# (a stamp holds its sha256), nothing is installed.
# Usage: bash comparisons/peers/setup.sh [--force]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$(cd "$here/.." && pwd)/.venv-peers"
req="$here/requirements-peers.txt"
stamp="$venv/.requirements-peers.sha256"
python="${PYTHON:-python3}"

if ! "$python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)'; then
    echo "setup.sh: the peers need Python >= 3.11; $python is $("$python" --version 2>&1)." >&2
    echo "          Set PYTHON=/path/to/python3.11 and rerun." >&2
    exit 1
fi

want="$(sha256sum "$req" | cut -d' ' -f1)"
if [[ "${1:-}" != "--force" && -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
    echo "setup.sh: $venv is up to date."
    exit 0
fi

start=$(date +%s)
if [[ ! -x "$venv/bin/python" ]]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r "$req"
# Fail here, not in the first benchmark, if an import is broken.
"$venv/bin/python" -c 'import dw3d, foambryo; from importlib.metadata import version as v; print("dw3d", v("delaunay-watershed-3d"), "foambryo", v("foambryo"))'
echo "$want" > "$stamp"
echo "setup.sh: installed in $(( $(date +%s) - start )) s; venv size $(du -sh "$venv" | cut -f1)."

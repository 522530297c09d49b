#!/usr/bin/env bash
# Installs what mechatlas needs on a fresh Debian 12 machine and is a no-op when all is there.
#   scripts/setup.sh            system packages (CGAL, GMP, MPFR, Boost) and CGAL ≥ 5.6 headers
#   scripts/setup.sh --python   the same, plus the Python venv of comparisons/ (pyvista, numpy)
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
for pkg in libcgal-dev libgmp-dev libmpfr-dev libboost-dev; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing Debian packages ${missing[*]}; run as root or: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
  echo "setup: installing ${missing[*]}" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found; mechatlas needs Rust ≥ 1.95 (rustup, https://rustup.rs)" >&2
  exit 1
fi

# CGAL ≥ 5.6 headers (junction-line protection); build.rs falls back to the system's 5.5 with a warning.
if [ -x scripts/fetch-cgal.sh ] || [ -f scripts/fetch-cgal.sh ]; then
  bash scripts/fetch-cgal.sh || echo "setup: CGAL 6 headers unavailable; the CGAL baseline builds against the system CGAL without junction protection" >&2
fi

if [ "${1:-}" = "--python" ]; then
  venv=comparisons/.venv
  stamp=$venv/.requirements.sha
  want=$(sha256sum comparisons/requirements.txt | cut -d' ' -f1)
  if [ ! -x $venv/bin/python ] || [ "$(cat $stamp 2>/dev/null)" != "$want" ]; then
    echo "setup: creating $venv (pyvista, numpy)" >&2
    python3 -m venv $venv 2>/dev/null || {
      [ "$(id -u)" -eq 0 ] && apt-get install -y -qq python3-venv >/dev/null && python3 -m venv $venv
    }
    $venv/bin/pip install -q --disable-pip-version-check -r comparisons/requirements.txt
    echo "$want" > $stamp
  fi
fi

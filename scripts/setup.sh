#!/usr/bin/env bash
# Installs what mechatlas needs on a fresh Debian 12 machine and is a no-op when all is there.
#   scripts/setup.sh            system packages (CGAL, GMP, MPFR, Boost) and CGAL ≥ 5.6 headers
#   scripts/setup.sh --python   the same, plus the Python venv of comparisons/ (pyvista, numpy,
#                               pandas, maturin, pytest) and the mechatlas Python package (python/)
#                               built and installed into it, rebuilt only when its sources changed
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
    if [ ! -x $venv/bin/python ]; then
      echo "setup: creating $venv" >&2
      python3 -m venv $venv 2>/dev/null || {
        [ "$(id -u)" -eq 0 ] && apt-get install -y -qq python3-venv >/dev/null && python3 -m venv $venv
      }
    fi
    echo "setup: installing comparisons/requirements.txt into $venv (pyvista, numpy, pandas, maturin, pytest)" >&2
    $venv/bin/pip install -q --disable-pip-version-check -r comparisons/requirements.txt
    echo "$want" > $stamp
  fi

  # The Python package: a wheel built by maturin (under $CARGO_TARGET_DIR, so the compiled library
  # is shared with `cargo build --release`), installed without its dependencies (in the venv
  # already) and kept in $venv/.mechatlas-wheels (`make test-napari` installs it too); skipped
  # while the stamp matches the sources.
  stamp=$venv/.mechatlas-package.sha
  want=$( (find python src cpp -type f ! -path '*/__pycache__/*' ! -path 'python/target/*' ! -path '*/.pytest_cache/*' -print0; printf '%s\0' build.rs Cargo.toml Cargo.lock) \
    | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
  if [ "$(cat $stamp 2>/dev/null)" != "$want" ] || ! $venv/bin/python -c "import mechatlas._native" 2>/dev/null; then
    echo "setup: building the mechatlas Python package (python/, maturin)" >&2
    wheels=$venv/.mechatlas-wheels
    rm -rf "$wheels"
    # A wheel for this machine: linked against the system's GMP and MPFR (CGAL's), which
    # setup.sh installs, so no manylinux repair (which would need patchelf) is attempted.
    (cd python && "../$venv/bin/maturin" build --release --locked --strip --compatibility linux --auditwheel skip \
      --interpreter "../$venv/bin/python" -o "../$wheels") >&2
    $venv/bin/pip install -q --disable-pip-version-check --no-deps --force-reinstall "$wheels"/mechatlas-*.whl
    echo "$want" > $stamp
  fi
fi

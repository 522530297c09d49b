#!/bin/sh
# Fetch Debian trixie's header-only libcgal-dev 6.0.1 into .deps/cgal-6.0.1/ (git-ignored).
#
# Why: Debian 12 ships CGAL 5.5.1, which cannot protect interior triple lines
# (CGAL::Mesh_3::Detect_features_in_image exists from 5.6). trixie's 6.0.1 package is
# header-only with unversioned dependencies and compiles against bookworm's Boost and g++.
#
# How: a private apt configuration (own sources list, lists and cache directories, signed by
# the system's Debian archive keyring) so that the system's apt setup is never modified; the
# mirror URI is read from the system's own apt sources (override with CGAL_DEBIAN_MIRROR).
# Then `apt-get download` and `dpkg-deb -x`. Idempotent: does nothing when the headers are
# already unpacked. On failure it says why and exits non-zero; build.rs then falls back to the
# system CGAL (5.5.1) with a warning.
set -eu

VERSION=6.0.1
PKG_VERSION=6.0.1-1
SUITE=trixie
KEYRING=/usr/share/keyrings/debian-archive-keyring.gpg

ROOT=$(CDPATH= cd -- "$(dirname -- "$0")/.." && pwd)
DEST="$ROOT/.deps/cgal-$VERSION"
WORK="$ROOT/.deps/aptx"

fail() {
    echo "fetch-cgal: $*" >&2
    echo "fetch-cgal: the build will fall back to the system CGAL (no triple-line protection before 5.6)" >&2
    exit 1
}

if grep -q "CGAL_VERSION_STR CGAL_STR($VERSION)" "$DEST/usr/include/CGAL/version.h" 2>/dev/null \
    || grep -q "define CGAL_VERSION $VERSION\$" "$DEST/usr/include/CGAL/version.h" 2>/dev/null; then
    echo "fetch-cgal: CGAL $VERSION already in $DEST/usr/include"
    exit 0
fi

command -v apt-get >/dev/null 2>&1 || fail "apt-get not found (a Debian-based system is required)"
command -v dpkg-deb >/dev/null 2>&1 || fail "dpkg-deb not found"
[ -r "$KEYRING" ] || fail "Debian archive keyring $KEYRING not found (install debian-archive-keyring)"

# The Debian main-archive mirror used by the system: the first URI of a non-security Debian
# source, from deb822 (*.sources) or one-line (sources.list, *.list) files.
find_mirror() {
    for f in /etc/apt/sources.list.d/*.sources; do
        [ -r "$f" ] || continue
        awk '
            /^[[:space:]]*$/ { if (uri != "" && !sec && deb) { print uri; exit } uri=""; sec=0; deb=0; next }
            /^[[:space:]]*#/ { next }
            tolower($1) == "types:" { for (i = 2; i <= NF; i++) if ($i == "deb") deb = 1 }
            tolower($1) == "uris:" { uri = $2 }
            tolower($1) == "suites:" { for (i = 2; i <= NF; i++) if ($i ~ /-security$/) sec = 1 }
            END { if (uri != "" && !sec && deb) print uri }
        ' "$f"
    done
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
        [ -r "$f" ] || continue
        # deb [opts] URI suite components...
        sed -e 's/\[[^]]*\]//' "$f" | awk '$1 == "deb" && $3 !~ /-security$/ { print $2 }'
    done
}

MIRROR=${CGAL_DEBIAN_MIRROR:-}
if [ -z "$MIRROR" ]; then
    # Prefer a source whose path ends in /debian (the main archive); otherwise the first one.
    MIRROR=$(find_mirror | grep -E '/debian/?$' | head -n 1 || true)
fi
[ -n "$MIRROR" ] || fail "no Debian mirror found in /etc/apt/sources.list{,.d/*}; set CGAL_DEBIAN_MIRROR=<URI>"
MIRROR=${MIRROR%/}

ARCH=$(dpkg --print-architecture 2>/dev/null || echo amd64)
mkdir -p "$WORK/lists/partial" "$WORK/cache/archives/partial" "$WORK/deb" "$WORK/parts" "$WORK/prefs"
echo "deb [signed-by=$KEYRING] $MIRROR $SUITE main" > "$WORK/sources.list"

set -- -o "Dir::Etc::SourceList=$WORK/sources.list" \
       -o "Dir::Etc::SourceParts=$WORK/parts" \
       -o "Dir::Etc::Preferences=$WORK/prefs/none" \
       -o "Dir::Etc::PreferencesParts=$WORK/prefs" \
       -o "Dir::State::Lists=$WORK/lists" \
       -o "Dir::Cache=$WORK/cache" \
       -o "APT::Architecture=$ARCH" \
       -o "Debug::NoLocking=1" \
       -o "APT::Sandbox::User=root"

echo "fetch-cgal: apt index of $SUITE from $MIRROR (private configuration in $WORK)"
# --error-on=any: without it apt-get update exits 0 even when the mirror is unreachable.
apt-get "$@" -q --error-on=any update >"$WORK/update.log" 2>&1 \
    || { tail -n 5 "$WORK/update.log" >&2; fail "apt-get update of $SUITE from $MIRROR failed (network? see $WORK/update.log)"; }
ls "$WORK/lists/"*_dists_"$SUITE"_main_binary-"$ARCH"_Packages* >/dev/null 2>&1 \
    || fail "no $SUITE package index was downloaded from $MIRROR (see $WORK/update.log)"

echo "fetch-cgal: downloading libcgal-dev=$PKG_VERSION"
( cd "$WORK/deb" && apt-get "$@" -q download "libcgal-dev=$PKG_VERSION" ) >"$WORK/download.log" 2>&1 \
    || { tail -n 5 "$WORK/download.log" >&2; fail "apt-get download libcgal-dev=$PKG_VERSION failed (see $WORK/download.log)"; }

DEB=$(ls "$WORK/deb"/libcgal-dev_*.deb 2>/dev/null | head -n 1)
[ -n "$DEB" ] || fail "downloaded .deb not found in $WORK/deb"

TMP="$DEST.partial"
rm -rf "$TMP"
dpkg-deb -x "$DEB" "$TMP" || fail "dpkg-deb -x $DEB failed"
[ -r "$TMP/usr/include/CGAL/version.h" ] || fail "$DEB has no usr/include/CGAL/version.h"
rm -rf "$DEST"
mv "$TMP" "$DEST"
# The private index and cache are only needed for the download.
rm -rf "$WORK"
echo "fetch-cgal: CGAL $VERSION headers in $DEST/usr/include"

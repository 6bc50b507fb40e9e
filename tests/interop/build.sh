#!/bin/sh
# Build tests/interop/build/fastdds_peer: fastddsgen on skyflock.idl, then g++.
# Idempotent: does nothing when the binary is newer than its sources.
# Needs Debian's fastddsgen and libfastrtps-dev (make interop-deps installs them).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build="$here/build"
gen="$build/gen"
exe="$build/fastdds_peer"
idl="$here/skyflock.idl"
src="$here/fastdds_peer.cpp"

newer() {  # newer TARGET SOURCE...: true when TARGET is missing or older than a SOURCE
    t=$1; shift
    [ -e "$t" ] || return 0
    for s in "$@"; do [ "$s" -nt "$t" ] && return 0; done
    return 1
}

mkdir -p "$gen"
# generated code never gets committed, whatever the top-level .gitignore says
[ -f "$build/.gitignore" ] || printf '*\n' > "$build/.gitignore"

if newer "$gen/skyflockPubSubTypes.cxx" "$idl" "$0"; then
    command -v fastddsgen >/dev/null 2>&1 || { echo "build.sh: fastddsgen not found" >&2; exit 127; }
    rm -f "$gen"/skyflock*
    fastddsgen -replace -d "$gen" "$idl" >"$build/fastddsgen.log" 2>&1 \
        || { cat "$build/fastddsgen.log" >&2; exit 1; }
fi

if newer "$exe" "$src" "$gen/skyflock.cxx" "$gen/skyflockPubSubTypes.cxx" "$0"; then
    if pkg-config --exists fastrtps 2>/dev/null; then
        flags=$(pkg-config --cflags --libs fastrtps fastcdr)
    else  # Debian installs no .pc files: headers in /usr/include, libs in the multiarch dir
        flags="-lfastrtps -lfastcdr"
    fi
    ${CXX:-g++} -std=c++14 -O1 -pthread -I"$gen" \
        -DSKYFLOCK_FASTDDS_PROFILE="\"$here/fastdds_loopback.xml\"" \
        "$src" "$gen/skyflock.cxx" "$gen/skyflockPubSubTypes.cxx" \
        -o "$exe.tmp" $flags
    mv "$exe.tmp" "$exe"
fi
echo "$exe"

#!/bin/sh
# DDS Security set-up (`make secure-setup`; see docs/security.md).
#
#   sh scripts/secure-setup.sh PYTHON VENV
#
# The cyclonedds wheel on PyPI (11.x) is built without DDS Security. This script
#  1. installs Debian's Cyclone DDS 0.10.2, whose libddsc ships the authentication,
#     access-control and crypto plugins (apt-get: needs root),
#  2. makes VENV/cyclonedds-home, the layout the binding's build expects: include/ and
#     bin/ links to the system's, lib/ with links to libddsc.so and libcycloneddsidl.so,
#  3. builds the cyclonedds Python binding $BINDING from its PyPI source against that
#     library into the virtual environment VENV (CYCLONEDDS_HOME set for the build only;
#     the binding remembers the lib/ link, so VENV/cyclonedds-home must stay),
#  4. installs skyflock (editable) and its test extras there.
# Exit status 3, with one line on stderr, when the packages are missing and cannot be
# installed here (not root, or no apt-get): callers treat that as "skip", not failure.
set -eu

PYTHON=${1:?usage: secure-setup.sh PYTHON VENV}
VENV=${2:?usage: secure-setup.sh PYTHON VENV}
BINDING=${BINDING:-0.10.5}
PKGS="cyclonedds-dev libddsc0debian"
STAMP="$VENV/.installed"

if [ -f "$STAMP" ] && [ "$STAMP" -nt pyproject.toml ] && [ "$STAMP" -nt "$0" ]; then
    exit 0  # already set up
fi

libs() { dpkg -L $PKGS 2>/dev/null | grep -E '/(libddsc|libcycloneddsidl)\.so$' || true; }

if [ "$(libs | wc -l)" -lt 2 ]; then
    if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
        echo "secure-setup: skipped: installing $PKGS needs root and apt-get (DDS Security tests skip)" >&2
        exit 3
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq $PKGS >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq $PKGS >/dev/null; }
fi

HOME_DIR="$VENV/cyclonedds-home"
"$PYTHON" -m venv "$VENV"
mkdir -p "$HOME_DIR/lib"
ln -sfn /usr/include "$HOME_DIR/include"
ln -sfn /usr/bin "$HOME_DIR/bin"
for lib in $(libs); do ln -sf "$lib" "$HOME_DIR/lib/$(basename "$lib")"; done

CYCLONEDDS_HOME="$(cd "$HOME_DIR" && pwd)" "$VENV/bin/python" -m pip install --quiet \
    --no-binary cyclonedds "cyclonedds==$BINDING"
"$VENV/bin/python" -m pip install --quiet -e '.[test]'
"$VENV/bin/python" -c 'from skyflock.comms.compat import has_security
assert has_security(), "the built binding loads a Cyclone DDS without DDS Security"'
touch "$STAMP"
echo "secure-setup: $VENV has cyclonedds $BINDING on Debian's Cyclone DDS 0.10 with DDS Security"

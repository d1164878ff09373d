#!/usr/bin/env bash
# Set up the project's Python environment: Debian packages the tests need, a venv at
# <repo>/.venv, and the pinned packages of <repo>/requirements.txt.
# Idempotent: re-running it when everything is in place does (almost) nothing.
# Usage: scripts/setup-python.sh   (from any directory; needs root for apt-get)
set -euo pipefail

REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO_ROOT/.venv"
REQ="$REPO_ROOT/requirements.txt"
STAMP="$VENV/.requirements.sha256"
PYTHON="${PYTHON:-python3}"

# --- Debian packages -------------------------------------------------------------------
# libtbb12: the shared TBB runtime that ecospy's native library links against.
DEB_PACKAGES=(libtbb12)
missing=()
for pkg in "${DEB_PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
if ((${#missing[@]})); then
    echo "setup-python: installing Debian packages: ${missing[*]}"
    SUDO=""
    if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
    $SUDO apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
fi

# --- virtual environment -----------------------------------------------------------------
if [[ -e "$VENV" ]] && ! "$VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
    echo "setup-python: $VENV is broken (interpreter gone?), recreating it"
    rm -rf "$VENV"
fi
if [[ ! -x "$VENV/bin/python" ]]; then
    echo "setup-python: creating $VENV"
    "$PYTHON" -m venv "$VENV"
fi

# --- Python packages ---------------------------------------------------------------------
# The stamp covers the requirements file and the venv's interpreter version.
want="$({ cat "$REQ"; "$VENV/bin/python" -VV; } | sha256sum | cut -d' ' -f1)"
have="$(cat "$STAMP" 2>/dev/null || true)"
if [[ "$want" != "$have" ]]; then
    echo "setup-python: installing $REQ into $VENV"
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQ"
    echo "$want" > "$STAMP"
else
    echo "setup-python: requirements already installed (stamp matches)"
fi

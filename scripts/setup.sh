#!/usr/bin/env bash
# The set-up shared by ./report.sh and ./test.sh: the Python venv at <repo>/.venv with the fjrobot
# package and its pinned dependencies, then the FMUs in target/fmu. Never calls sudo; needs no root.
#
#   scripts/setup.sh report   the main job: the package and its direct dependencies
#   scripts/setup.sh test     also the test extra, and the system packages the tests use, installed
#                             only where that is possible (as root); otherwise the tests that need
#                             them skip with the reason
#
# Idempotent: re-running it when everything is in place does (almost) nothing.
# To add something to install, extend the lists below (one place).
set -euo pipefail

MODE="${1:-report}"
case "$MODE" in report | test) ;; *) echo "usage: scripts/setup.sh [report|test]" >&2; exit 2 ;; esac

REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO_ROOT/.venv"
CONSTRAINTS="$REPO_ROOT/scripts/constraints.txt"
PYTHON="${PYTHON:-python3}"

# --- what to install ----------------------------------------------------------------------
# Debian packages per mode: libtbb12 is the TBB runtime that ecospy's native library (the ecos
# master, tests only) links against.
DEB_PACKAGES_report=()
DEB_PACKAGES_test=(libtbb12)
# pip extras of pyproject.toml per mode.
PIP_EXTRAS_report=""
PIP_EXTRAS_test="[test]"

say() { echo "setup: $*"; }

install_debian_packages() {
    local -n wanted="DEB_PACKAGES_$MODE"
    local missing=() pkg
    for pkg in "${wanted[@]}"; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
    done
    ((${#missing[@]})) || return 0
    if [[ $(id -u) -ne 0 ]] || ! command -v apt-get >/dev/null; then
        say "not installing the Debian package(s) ${missing[*]} (needs root and apt-get); the tests that need them skip"
        return 0
    fi
    say "installing Debian packages: ${missing[*]}"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

python_venv() {
    if [[ -e "$VENV" ]] && ! "$VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
        say "$VENV is broken (interpreter gone?), recreating it"
        rm -rf "$VENV"
    fi
    if [[ ! -x "$VENV/bin/python" ]]; then
        say "creating $VENV"
        "$PYTHON" -m venv "$VENV"
    fi
    local extras="PIP_EXTRAS_$MODE"
    local spec="$REPO_ROOT${!extras}"
    local stamp="$VENV/.setup-$MODE.sha256"
    # the stamp covers what is installed from and the venv's interpreter version
    local want have
    want="$({ cat "$REPO_ROOT/pyproject.toml" "$CONSTRAINTS"; echo "$spec"; "$VENV/bin/python" -VV; } | sha256sum | cut -d' ' -f1)"
    have="$(cat "$stamp" 2>/dev/null || true)"
    if [[ "$want" == "$have" ]]; then
        say "Python packages already installed ($MODE, stamp matches)"
        return 0
    fi
    say "installing fjrobot$spec (editable) into $VENV, pinned by $CONSTRAINTS"
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
        -c "$CONSTRAINTS" -e "$spec"
    echo "$want" >"$stamp"
}

# build-fmu platforms per mode: the main job builds only this machine's binary (no cross
# toolchain, no root); the tests build and check every platform (scripts/setup-cross.sh).
BUILD_PLATFORMS_report="native"
BUILD_PLATFORMS_test="linux64,win64,darwin64,aarch64-darwin"

build_fmus() {
    local platforms="BUILD_PLATFORMS_$MODE"
    say "building the FMUs (cargo run --release -p build-fmu -- --out target/fmu --platforms ${!platforms})"
    (cd "$REPO_ROOT" && cargo run --release --quiet -p build-fmu -- --out target/fmu --platforms "${!platforms}")
}

install_debian_packages
python_venv
if [[ "$MODE" == test ]]; then
    "$REPO_ROOT/scripts/setup-cross.sh"
fi
build_fmus

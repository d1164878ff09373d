#!/usr/bin/env bash
# Runs every test of the project: Rust (unit, integration, doc) and Python (FMUs through fmpy,
# libcosimpy, ecospy, Pinocchio; the Windows binaries under wine). Sets up what it needs first
# (scripts/setup.sh test: venv with the test extra, libtbb12, the cross toolchains of
# scripts/setup-cross.sh — Debian packages need root —, the FMUs for every platform). Missing FMUs
# or a missing platform fail the tests (FJR_REQUIRE_FMUS, FJR_EXPECT_PLATFORMS) instead of skipping.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"

scripts/setup.sh test
echo "== Rust tests"
cargo test --workspace --release
echo "== Python tests"
# The valgrind leak check (tests/python/test_fmi_valgrind.py) must run here, not be skipped.
FJR_REQUIRE_VALGRIND=1 FJR_REQUIRE_FMUS=1 FJR_EXPECT_PLATFORMS=linux64,win64,darwin64,aarch64-darwin \
    FJR_FMU_DIR="${FJR_FMU_DIR:-$root/target/fmu}" .venv/bin/python -m pytest -q "$@"
# After the Python tests: cargo test for Windows rebuilds the win64 libraries without build-fmu's
# strip flags, and the Python tests check the packaged ones byte for byte against target/.
echo "== Rust tests for Windows, under wine"
tests/wine/cargo-test-windows.sh

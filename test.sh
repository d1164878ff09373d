#!/usr/bin/env bash
# Runs every test of the project: Rust (unit, integration, doc) and Python (FMUs through fmpy,
# libcosimpy, ecospy, Pinocchio). Sets up what it needs first (scripts/setup.sh test: venv with the
# test extra, libtbb12 where it can be installed, the FMUs). Missing FMUs fail the Python tests
# (FJR_REQUIRE_FMUS=1) instead of skipping them.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"

scripts/setup.sh test
echo "== Rust tests"
cargo test --workspace --release
echo "== Python tests"
# The valgrind leak check (tests/python/test_fmi_valgrind.py) must run here, not be skipped.
FJR_REQUIRE_VALGRIND=1 FJR_REQUIRE_FMUS=1 FJR_FMU_DIR="${FJR_FMU_DIR:-$root/target/fmu}" .venv/bin/python -m pytest -q "$@"

#!/usr/bin/env bash
# Runs every test of the project: Rust (unit, integration, doc) and Python (FMUs through fmpy,
# libcosimpy, Pinocchio). Sets up what it needs first (Python venv, FMUs).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"

scripts/setup-python.sh
echo "== building the FMUs (build-fmu)"
cargo run --release --quiet -p build-fmu -- --out target/fmu
echo "== Rust tests"
cargo test --workspace --release
echo "== Python tests"
# The valgrind leak check (tests/python/test_fmi_valgrind.py) must run here, not be skipped.
FJR_REQUIRE_VALGRIND=1 FJR_FMU_DIR="$root/target/fmu" .venv/bin/python -m pytest -q "$@"

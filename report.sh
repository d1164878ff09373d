#!/usr/bin/env bash
# The main job: sets up the Python environment, builds the FMUs, and runs the paper's scenarios
# (S1 as written, S1 with a stable design, S2 with the MFPIC) through fmpy, writing the report,
# figures and CSV results to out/report (or the folder given with --out).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"

scripts/setup-python.sh
echo "== building the FMUs (build-fmu)"
cargo run --release --quiet -p build-fmu -- --out target/fmu
echo "== running the paper's scenarios"
PYTHONPATH="$root/python" .venv/bin/python -m fjrobot.report --fmu-dir target/fmu "$@"

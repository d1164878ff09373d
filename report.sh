#!/usr/bin/env bash
# The main job: sets up (scripts/setup.sh: venv, FMUs) and runs `fjrobot report`: the paper's
# scenarios (S1 as written, S1 with a stable design, S2 with the MFPIC) through fmpy, writing the
# report, figures and CSV results to out/report (or the folder given with --out). Needs no root.
# `./report.sh --help` answers at once, without the set-up.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"

for arg in "$@"; do
    if [[ "$arg" == "-h" || "$arg" == "--help" ]]; then
        exec env PYTHONPATH="$root/python" python3 -m fjrobot.cli report --help
    fi
done
scripts/setup.sh report
echo "== running the paper's scenarios"
.venv/bin/fjrobot report --fmu-dir target/fmu "$@"

#!/usr/bin/env bash
# Mutation testing: how many deliberate bugs the tests catch (README.md, "Mutation testing").
# Not part of ./test.sh: a full run takes hours on a 2-core machine.
#
#   scripts/mutants.sh rust [CRATE ...] [--shard K/N] [-- CARGO-MUTANTS-ARGS]
#       cargo-mutants over controllers, flexible-robot and fmi-export (in that order), or the crates
#       named; each mutant is tested with its own crate's tests, one job at a time. --shard K/N runs
#       the deterministic round-robin sample K of N (mutant i runs in shard i mod N). Results in
#       target/mutants/<crate>/mutants.out/ (outcomes.json, caught.txt, missed.txt, timeout.txt,
#       unviable.txt). The configuration and its exclusions are in .cargo/mutants.toml.
#   scripts/mutants.sh rust CRATE --retest FILE
#       test again exactly the mutants listed in FILE (a missed.txt of an earlier run, e.g. after
#       adding tests for them).
#   scripts/mutants.sh python [ARGS]
#       scripts/mutants.py: the mutant list tests/mutation/python_mutants.toml over python/fjrobot,
#       each applied to a temporary copy of the tree; needs the FMUs in $FJR_FMU_DIR (default
#       target/fmu; build them with `cargo run --release -p build-fmu -- --out target/fmu`).
#   scripts/mutants.sh all      both, Rust first.
#
# cargo-mutants is installed, pinned, into .tools/ of this checkout (never into ~/.cargo).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

CARGO_MUTANTS_VERSION=27.1.0
CRATES=(controllers flexible-robot fmi-export)

usage() { sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; }

install_cargo_mutants() {
    local bin="$root/.tools/bin/cargo-mutants"
    if [[ ! -x "$bin" ]] || [[ "$("$bin" mutants --version 2>/dev/null)" != "cargo-mutants $CARGO_MUTANTS_VERSION" ]]; then
        echo "== installing cargo-mutants $CARGO_MUTANTS_VERSION into .tools/"
        cargo install --locked cargo-mutants --version "$CARGO_MUTANTS_VERSION" --root "$root/.tools"
    fi
    export PATH="$root/.tools/bin:$PATH"
}

run_rust() {
    local crates=() shard=() extra=()
    while (($#)); do
        case "$1" in
            --shard) shard=(--sharding round-robin --shard "$2"); shift 2 ;;
            --retest)
                # One anchored, escaped -F regex per listed mutant name.
                mapfile -t retest < <(python3 -c '
import sys
meta = set("\\.+*?()|[]{}^$#&-~")
for line in open(sys.argv[1]):
    name = line.rstrip("\n")
    if name:
        print("-F"); print("^" + "".join("\\" + c if c in meta else c for c in name) + "$")
' "$2")
                shard=("${retest[@]}"); shift 2 ;;
            --) shift; extra=("$@"); break ;;
            -*) echo "scripts/mutants.sh rust: unknown option $1" >&2; exit 2 ;;
            *) crates+=("$1"); shift ;;
        esac
    done
    ((${#crates[@]})) || crates=("${CRATES[@]}")
    install_cargo_mutants
    # One target directory for every run, so the dependencies are built once.
    export CARGO_TARGET_DIR="$root/target/mutants/build"
    local status=0
    for c in "${crates[@]}"; do
        echo "== cargo mutants -p $c ${shard[*]}"
        mkdir -p "target/mutants/$c"
        # cargo-mutants exits 2 when mutants survive, 3 on timeouts: report, do not stop.
        cargo mutants -p "$c" -j 1 --no-shuffle "${shard[@]}" -o "target/mutants/$c" "${extra[@]}" || {
            rc=$?
            if ((rc != 2 && rc != 3)); then status=$rc; fi
        }
        python3 - "target/mutants/$c/mutants.out/outcomes.json" "$c" <<'PY' || true
import json, sys
d = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]}: {d.get('caught', 0)} caught, {d.get('missed', 0)} missed, "
      f"{d.get('timeout', 0)} timeout, {d.get('unviable', 0)} unviable of {d.get('total_mutants', 0)}")
PY
    done
    return $status
}

run_python() {
    local py="${PYTHON:-$root/.venv/bin/python}"
    FJR_FMU_DIR="${FJR_FMU_DIR:-$root/target/fmu}" "$py" scripts/mutants.py "$@"
}

case "${1:-}" in
    rust) shift; run_rust "$@" ;;
    python) shift; run_python "$@" ;;
    all) shift; run_rust; run_python ;;
    -h|--help|"") usage; [[ -n "${1:-}" ]] ;;
    *) echo "scripts/mutants.sh: unknown mode ${1} (rust, python or all)" >&2; usage >&2; exit 2 ;;
esac

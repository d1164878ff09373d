#!/usr/bin/env bash
# The Rust test suite built for Windows (x86_64-pc-windows-gnu) and run under wine64:
# unit and integration tests of every crate whose results must not depend on the platform
# (doc tests and benches are host-only). Needs scripts/setup-cross.sh (mingw-w64, wine64, the
# rustup target). The ProcessPrng stand-in (tests/wine/bcryptprimitives.c, test only, never
# shipped) is built into target/wine-test/ and put on WINEPATH, as wine 8 lacks that DLL.
# Extra arguments go to `cargo test` (e.g. -p fmu-plant).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
wine="$(command -v wine64 || echo /usr/lib/wine/wine64)"
[[ -x "$wine" ]] || { echo "cargo-test-windows: wine64 not found (scripts/setup-cross.sh)" >&2; exit 1; }
command -v x86_64-w64-mingw32-gcc >/dev/null \
    || { echo "cargo-test-windows: x86_64-w64-mingw32-gcc not found (scripts/setup-cross.sh)" >&2; exit 1; }

mkdir -p "$target_dir/wine-test"
x86_64-w64-mingw32-gcc -O2 -Wall -Werror -shared -o "$target_dir/wine-test/bcryptprimitives.dll" \
    tests/wine/bcryptprimitives.c -ladvapi32
export WINEPREFIX="$target_dir/wine-prefix" WINEDEBUG=-all
export WINEPATH="Z:${target_dir//\//\\}\\wine-test"
export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER="$wine"
cargo test --release --target x86_64-pc-windows-gnu --workspace --lib --bins --tests "$@"

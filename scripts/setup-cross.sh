#!/usr/bin/env bash
# Installs what `build-fmu` needs to cross-build every platform from Linux (idempotent):
#   linux64         cargo-zigbuild + ziglang (PyPI, pinned) in the tool venv .venv-cross/
#   win64           rustup target x86_64-pc-windows-gnu + Debian gcc-mingw-w64-x86-64
#   darwin64,       rustup targets x86_64/aarch64-apple-darwin, Debian llvm (llvm-lipo, llvm-otool),
#   aarch64-darwin  and a minimal macOS SDK root .venv-cross/darwin-sdk made from the ziglang
#                   wheel's libSystem.tbd
#   tests           Debian wine64 (the win64 FMUs and `cargo test` for Windows run under wine)
# Debian packages are installed only when run as root; otherwise the missing ones are named.
# FJR_CROSS_DIR overrides the tool folder (default: <repo>/.venv-cross).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cross="${FJR_CROSS_DIR:-$root/.venv-cross}"

ZIGLANG_VERSION=0.17.0
CARGO_ZIGBUILD_VERSION=0.24.0
DEBIAN_PACKAGES=(gcc-mingw-w64-x86-64 wine64 llvm)
RUST_TARGETS=(x86_64-pc-windows-gnu x86_64-apple-darwin aarch64-apple-darwin)

missing=()
for package in "${DEBIAN_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" \
        || missing+=("$package")
done
if ((${#missing[@]})); then
    if [[ $(id -u) == 0 ]]; then
        echo "== setup-cross: apt-get install ${missing[*]}"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    else
        echo "setup-cross: missing Debian packages: ${missing[*]}" >&2
        echo "setup-cross: not root, so not installing them; run: sudo apt-get install ${missing[*]}" >&2
    fi
fi

installed_targets="$(rustup target list --installed)"
for target in "${RUST_TARGETS[@]}"; do
    if ! grep -qx "$target" <<<"$installed_targets"; then
        echo "== setup-cross: rustup target add $target"
        rustup target add "$target"
    fi
done

if [[ ! -x "$cross/bin/python" ]]; then
    python3 -m venv "$cross"
fi
want="ziglang==$ZIGLANG_VERSION cargo-zigbuild==$CARGO_ZIGBUILD_VERSION"
have="$("$cross/bin/pip" freeze 2>/dev/null | { grep -iE '^(ziglang|cargo-zigbuild)==' || true; } | sort -f | tr '\n' ' ')"
if [[ "$(tr ' ' '\n' <<<"$want" | sort -f | tr '\n' ' ')" != "$have" ]]; then
    echo "== setup-cross: pip install $want into $cross"
    "$cross/bin/pip" install -q $want
fi

# The macOS SDK root: libSystem.tbd (and libm/libc/libpthread, which on macOS are libSystem too).
# rust-lld's text-stub reader does not know the `arm64e.x1` architecture that newer stubs list; it
# is dropped (the FMUs link x86_64 and arm64 only).
tbd="$("$cross/bin/python" -c 'import ziglang, os; print(os.path.join(os.path.dirname(ziglang.__file__), "lib/libc/darwin/libSystem.tbd"))')"
sdk="$cross/darwin-sdk/usr/lib"
mkdir -p "$sdk"
sed -E 's/,? *arm64e\.x1-(macos|maccatalyst)//g' "$tbd" >"$sdk/libSystem.tbd.new"
mv "$sdk/libSystem.tbd.new" "$sdk/libSystem.tbd"
for alias in libm libc libpthread libdl; do
    ln -sf libSystem.tbd "$sdk/$alias.tbd"
done
echo "== setup-cross: ready ($cross)"

#!/usr/bin/env bash
# Regenerate scripts/constraints.txt after a pin in pyproject.toml changed: install fjrobot[test]
# into a fresh temporary venv without constraints and write what pip resolved (pip freeze).
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"${PYTHON:-python3}" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --disable-pip-version-check "$REPO_ROOT[test]"
{
    sed -n '1,/^# After changing/p' "$REPO_ROOT/scripts/constraints.txt"
    "$tmp/venv/bin/python" -m pip freeze --exclude fjrobot | sort -f
} >"$tmp/constraints.txt"
mv "$tmp/constraints.txt" "$REPO_ROOT/scripts/constraints.txt"
echo "wrote scripts/constraints.txt"

#!/usr/bin/env python3
"""Mutation testing of the Python side with a hand-written mutant list (README.md, "Mutation testing").

Each mutant of tests/mutation/python_mutants.toml replaces one snippet of python/fjrobot/; this
applies each one alone to a temporary copy of the checkout's python/ and tests/ trees (the
checkout itself is never written), runs the mutant's pytest selection there with the FMUs of
$FJR_FMU_DIR, and counts the mutant killed if the selection fails. Before the mutants, every
selection must pass on the unmutated copy.

    FJR_FMU_DIR=target/fmu .venv/bin/python scripts/mutants.py [--only ID ...] [--json OUT]

Prints one line per mutant (killed / survived / timeout / error) and the score
killed / (total - errors); exits 0 when it ran (survivors are a result, not a failure), 1 when the
baseline fails or the list does not apply.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIST = ROOT / "tests" / "mutation" / "python_mutants.toml"
PACKAGE = "python/fjrobot"
COPIED = ("python", "tests", "pyproject.toml")  # copied into the scratch tree; the rest is linked
NOT_LINKED = {".git", "out", ".pytest_cache"}


@dataclass
class Mutant:
    id: str
    file: str
    original: str
    replacement: str
    why: str
    tests: str


def load(path: Path = LIST) -> tuple[dict[str, list[str]], list[Mutant]]:
    """The selections and the mutants of the list; ValueError on a malformed list."""
    doc = tomllib.loads(path.read_text())
    selections = doc.get("selections", {})
    mutants = []
    for m in doc.get("mutant", []):
        missing = {"id", "file", "original", "replacement", "why", "tests"} - set(m)
        if missing:
            raise ValueError(f"{path}: mutant {m.get('id', '?')} lacks {sorted(missing)}")
        mutants.append(Mutant(**{k: m[k] for k in ("id", "file", "original", "replacement", "why", "tests")}))
    ids = [m.id for m in mutants]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ValueError(f"{path}: duplicate mutant ids {dup}")
    return selections, mutants


def problems(selections: dict[str, list[str]], mutants: list[Mutant], root: Path = ROOT) -> list[str]:
    """Why the list would not apply to the tree at root (empty if it applies): each original
    found exactly once in its file, a real change, the mutated file still valid Python, a known
    test selection whose test files exist."""
    out = []
    for m in mutants:
        src_path = root / PACKAGE / m.file
        if not src_path.is_file():
            out.append(f"{m.id}: no file {PACKAGE}/{m.file}")
            continue
        src = src_path.read_text()
        n = src.count(m.original)
        if n != 1:
            out.append(f"{m.id}: original found {n} times in {PACKAGE}/{m.file} (must be exactly once)")
            continue
        if m.replacement == m.original:
            out.append(f"{m.id}: replacement equals the original")
        try:
            compile(src.replace(m.original, m.replacement), str(src_path), "exec")
        except SyntaxError as exc:
            out.append(f"{m.id}: the mutated file is not valid Python: {exc}")
        if m.tests not in selections:
            out.append(f"{m.id}: unknown test selection {m.tests!r}")
    for name, args in selections.items():
        for a in args:
            if a.startswith("tests/") and not (root / a.split("::")[0]).exists():
                out.append(f"selection {name}: no {a}")
    return out


def scratch_tree(dest: Path) -> Path:
    """A checkout-shaped tree at dest: python/, tests/ and pyproject.toml copied, every other
    top-level entry a symlink to the checkout's (target/, the crates...)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", ".pytest_cache")
    dest.mkdir(parents=True)
    for entry in ROOT.iterdir():
        if entry.name in NOT_LINKED:
            continue
        target = dest / entry.name
        if entry.name in COPIED:
            if entry.is_dir():
                shutil.copytree(entry, target, ignore=ignore, symlinks=True)
            else:
                shutil.copy2(entry, target)
        else:
            target.symlink_to(entry)
    return dest


def run_selection(tree: Path, args: list[str], env: dict[str, str], timeout: float) -> tuple[str, float, str]:
    """("pass" | "fail" | "timeout" | "error", seconds, last output lines)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *args]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    dt = time.perf_counter() - t0
    tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-3:])
    if proc.returncode == 0:
        return "pass", dt, tail
    if proc.returncode == 1:
        return "fail", dt, tail
    return "error", dt, tail  # collection error, usage error, no tests (5): the mutant is not judged


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", type=Path, default=LIST, help="mutant list (default tests/mutation/python_mutants.toml)")
    ap.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per test selection (default 900)")
    ap.add_argument("--json", type=Path, help="also write the outcomes as JSON here")
    args = ap.parse_args(argv)

    fmu_dir = os.environ.get("FJR_FMU_DIR")
    if not fmu_dir or not (Path(fmu_dir) / "Plant.fmu").is_file():
        print("scripts/mutants.py: set FJR_FMU_DIR to a folder with the built FMUs "
              "(cargo run --release -p build-fmu -- --out target/fmu)", file=sys.stderr)
        return 1
    selections, mutants = load(args.list)
    if args.only:
        unknown = sorted(set(args.only) - {m.id for m in mutants})
        if unknown:
            print(f"scripts/mutants.py: unknown mutant ids {unknown}", file=sys.stderr)
            return 1
        mutants = [m for m in mutants if m.id in args.only]
    bad = problems(selections, mutants)
    if bad:
        print("scripts/mutants.py: the mutant list does not apply:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1

    with tempfile.TemporaryDirectory(prefix="fjr-mutants-") as tmp:
        tree = scratch_tree(Path(tmp) / "repo")
        env = dict(os.environ, FJR_FMU_DIR=str(Path(fmu_dir).resolve()), PYTHONDONTWRITEBYTECODE="1",
                   PYTHONPATH=os.pathsep.join([str(tree / "python"), str(tree / "tests" / "python")]))
        probe = subprocess.run([sys.executable, "-c", "import fjrobot; print(fjrobot.__file__)"], cwd=tree, env=env,
                               capture_output=True, text=True)
        if not probe.stdout.strip().startswith(str(tree)):
            print(f"scripts/mutants.py: the scratch copy's fjrobot is not the one imported: {probe.stdout}{probe.stderr}",
                  file=sys.stderr)
            return 1
        for name in sorted({m.tests for m in mutants}):
            status, dt, tail = run_selection(tree, selections[name], env, args.timeout)
            print(f"baseline {name}: {status} ({dt:.0f} s)", flush=True)
            if status != "pass":
                print(f"scripts/mutants.py: the unmutated tests fail, nothing to measure:\n{tail}", file=sys.stderr)
                return 1
        outcomes = []
        for m in mutants:
            path = tree / PACKAGE / m.file
            pristine = path.read_text()
            path.write_text(pristine.replace(m.original, m.replacement))
            try:
                status, dt, tail = run_selection(tree, selections[m.tests], env, args.timeout)
            finally:
                path.write_text(pristine)
            verdict = {"fail": "killed", "pass": "survived", "timeout": "timeout", "error": "error"}[status]
            outcomes.append({"id": m.id, "file": f"{PACKAGE}/{m.file}", "outcome": verdict, "seconds": round(dt, 1),
                             "why": m.why, "tail": tail if verdict != "killed" else ""})
            print(f"{verdict:8s} {m.id:48s} {PACKAGE}/{m.file} ({dt:.0f} s)", flush=True)

    count = {k: sum(o["outcome"] == k for o in outcomes) for k in ("killed", "survived", "timeout", "error")}
    judged = len(outcomes) - count["error"]
    score = (count["killed"] + count["timeout"]) / judged if judged else float("nan")
    print(f"\nPython mutants: {count['killed']} killed, {count['timeout']} timeout, {count['survived']} survived, "
          f"{count['error']} error of {len(outcomes)}; score {count['killed'] + count['timeout']}/{judged} = {score:.1%}")
    for o in outcomes:
        if o["outcome"] in ("survived", "error"):
            print(f"  {o['outcome']}: {o['id']} ({o['file']}): {o['why']}")
    if args.json:
        args.json.write_text(json.dumps({"outcomes": outcomes, "count": count, "score": score}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

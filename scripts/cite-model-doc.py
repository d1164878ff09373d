#!/usr/bin/env python3
"""Point the old citations of the project's brief ("SPEC §N", "SPEC.md section N", "(SPEC)",
"the SPEC", links to ../shared/SPEC.md) at the model documentation in the repository,
docs/MODEL.md, which keeps the brief's section numbers §1..§7.

    scripts/cite-model-doc.py            # rewrite the tracked files, print every change
    scripts/cite-model-doc.py --check    # change nothing; exit 1 if anything would change

Only the citation forms below are rewritten; nothing else in a file changes. The script is
idempotent: its replacements contain no "SPEC", so a second run finds nothing to do. Where a
citation stands in an FMI variable description (a Rust string literal), it moves to the end of
the description in brackets ("... [docs/MODEL.md §4]"), the form the model descriptions use for
equation numbers. Afterwards run `cargo fmt --all` (a longer string can move a call's line breaks).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = "docs/MODEL.md"

# Files that must keep the old forms: the documentation itself, this script and its test.
EXCLUDED = {DOC, "scripts/cite-model-doc.py", "tests/python/test_docs.py", "Cargo.lock"}

# (pattern, replacement), applied in order to the whole text of each file. Specific forms first
# (variable descriptions, known phrases), the general citation forms last.
RULES: list[tuple[re.Pattern[str], str]] = [
    # --- README link to the brief -----------------------------------------------------------
    (re.compile(r"\[`SPEC\.md`\]\((?:\.\./)?shared/SPEC\.md\)"), f"[`{DOC}`]({DOC})"),
    (re.compile(r"\[SPEC(?:\.md)?\]\((?:\.\./)?shared/SPEC\.md\)"), f"[{DOC}]({DOC})"),
    (re.compile(r"(?:\.\./)*shared/SPEC\.md"), DOC),
    # --- FMI variable descriptions: the citation moves to the end, in brackets ---------------
    # "... (SPEC 4 interpretation); positive"  ->  "...; positive [docs/MODEL.md §4, interpretation]"
    (re.compile(r" \(SPEC §?(\d+) interpretation\)((?:;[^\"\n]*)?)\""), rf'\2 [{DOC} §\1, interpretation]"'),
    # "u_0 = tau_d(0) (SPEC 4: 0)"  ->  "u_0 = tau_d(0), default 0 [docs/MODEL.md §4]"
    (re.compile(r" \(SPEC §?(\d+): ([^()\"\n]*)\)\""), rf', default \2 [{DOC} §\1]"'),
    # "... dq (SPEC 2)"  ->  "... dq [docs/MODEL.md §2]"
    (re.compile(r" \(SPEC §?(\d+)\)\""), rf' [{DOC} §\1]"'),
    # The plant's equilibrium-start switch and v_hold (strings continued over lines with '\').
    (re.compile(r"(Start at the static equilibrium at q0|Voltage that holds the static equilibrium at q0)"
                r" \(SPEC §?1\)(:[^\"]*)\""),
     rf'\1\2 [{DOC} §1.3]"'),
    (re.compile(r"in the project's interpretation of SPEC §?(\d+)\)"), rf"in the project's interpretation, {DOC} §\1)"),
    # --- phrases that read better rewritten than substituted ---------------------------------
    (re.compile(r"u_0 = τ_d0 \(SPEC: 0\)"), f"u_0 = τ_d0 (default 0, {DOC} §4)"),
    (re.compile(r"direct transcriptions of the SPEC\b"), f"direct transcriptions of {DOC}"),
    (re.compile(r"\bSPEC transcriptions\b"), f"transcriptions of {DOC}"),
    (re.compile(r"\bthe SPEC default state\b"), f"the default state of {DOC} §1"),
    (re.compile(r"\bthe SPEC value\b"), f"the value in {DOC}"),
    (re.compile(r"\bthe SPEC model\b"), f"the model of {DOC}"),
    (re.compile(r"\border the SPEC states them\b"), f"order {DOC} states them"),
    (re.compile(r"\(SPEC leaves it open\)"), f"(the paper leaves it open; {DOC} §3)"),
    # "the project's SPEC.md section 2", possibly broken over two lines (the line break stays)
    (re.compile(r"(?:\bthe project's )?\bSPEC(?:\.md)?,?(\s+)section(\s+)(\d+)"), rf"{DOC}\1§\3"),
    (re.compile(r"\bthe project's SPEC\.md\b"), DOC),
    # --- the general citation forms ----------------------------------------------------------
    (re.compile(r"\bSPEC(?:\.md)? §"), f"{DOC} §"),
    (re.compile(r"\bSPEC(?:\.md)? (\d+)\b"), rf"{DOC} §\1"),
    (re.compile(r"\(SPEC(?:\.md)?\)"), f"({DOC})"),
    (re.compile(r"\bthe SPEC(?:\.md)?\b"), DOC),
    (re.compile(r"\bSPEC\.md\b"), DOC),
    # Any other mention. Not matched: the identifier `SPEC_DEFAULTS`, and the quoted word "SPEC"
    # alone, which is a test's check that a description does not cite it, not a citation.
    (re.compile(r"(?<![\"'])\bSPEC\b(?![\"'])"), DOC),
]


def tracked_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, check=True, capture_output=True).stdout
    return [p for p in out.decode().split("\0") if p]


def read_text(path: Path) -> str | None:
    """The file's text, or None for binary or non-UTF-8 files (left alone)."""
    data = path.read_bytes()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def rewrite(text: str) -> str:
    for pattern, replacement in RULES:
        text = pattern.sub(replacement, text)
    return text


def changed_lines(old: str, new: str) -> list[tuple[int, str, str]]:
    """(line number, old line, new line) of the lines that differ; line counts never change,
    because no rule adds or removes a newline."""
    a, b = old.splitlines(), new.splitlines()
    assert len(a) == len(b), "a rule changed the number of lines"
    return [(i + 1, x, y) for i, (x, y) in enumerate(zip(a, b)) if x != y]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file would change")
    parser.add_argument("--root", type=Path, default=ROOT, help="repository root (default: this script's)")
    args = parser.parse_args(argv)
    root = args.root.resolve()
    files_changed = 0
    lines_changed = 0
    rust_changed = False
    for rel in tracked_files(root):
        if rel in EXCLUDED:
            continue
        path = root / rel
        if not path.is_file():
            continue
        text = read_text(path)
        if text is None:
            continue
        new = rewrite(text)
        if new == text:
            continue
        files_changed += 1
        rust_changed |= rel.endswith(".rs")
        for line, old_line, new_line in changed_lines(text, new):
            lines_changed += 1
            print(f"{rel}:{line}:\n  - {old_line.strip()}\n  + {new_line.strip()}")
        if not args.check:
            path.write_text(new, encoding="utf-8")
    verb = "would change" if args.check else "changed"
    print(f"cite-model-doc: {verb} {lines_changed} line(s) in {files_changed} file(s)")
    if rust_changed and not args.check:
        print("cite-model-doc: Rust files changed: run `cargo fmt --all` (a longer string can move line breaks)")
    return 1 if args.check and files_changed else 0


if __name__ == "__main__":
    sys.exit(main())

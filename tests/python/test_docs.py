"""The model documentation docs/MODEL.md and the citations of it (no FMUs needed).

(a) Every "docs/MODEL.md §N" or "§N.M" cited anywhere in the repository's tracked text files, and
    every "§N.M" that docs/MODEL.md cites of itself, names a section that exists in docs/MODEL.md.
(b) Citation hygiene: no tracked file other than docs/MODEL.md cites the project's brief ("SPEC",
    as a word) or links into `shared/` (a directory outside the repository).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "MODEL.md"
THIS = Path(__file__).resolve()

# The file that states the forbidden citation forms on purpose: this test.
SELF_REFERENCES = {THIS.relative_to(ROOT).as_posix()}

# A section heading of docs/MODEL.md: "## 1. The plant ...", "### 1.3 Initial state ...".
HEADING = re.compile(r"^(#{2,6})\s+(\d+(?:\.\d+)*)\.?\s+\S", re.MULTILINE)
# A citation: "docs/MODEL.md" then one or more "§N[.M]" joined by ",", "/", "-", "–", "and", "or"
# (whitespace, including a line break or a comment marker, may stand between the parts).
CITATION = re.compile(
    r"docs/MODEL\.md(?:\s|//!|///|//|#)*((?:§\d+(?:\.\d+)*(?:\s*(?:,|/|-|–|and|or)\s*)?)+)")
SECTION_REF = re.compile(r"§(\d+(?:\.\d+)*)")
# "SPEC" as a word; the quoted word alone ('"SPEC"') is a check that something does not cite it.
SPEC_WORD = re.compile(r"(?<![\"'])\bSPEC\b(?![\"'])")
SHARED_LINK = re.compile(r"(?<![\w-])shared/")


def tracked_text_files() -> dict[str, str]:
    """Path (relative, POSIX) -> text of every tracked UTF-8 text file of the repository."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.skip(f"not a git checkout ({e}): the tracked files are unknown")
    files = {}
    for rel in (p for p in out.decode().split("\0") if p):
        path = ROOT / rel
        if not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data:
            continue
        try:
            files[rel] = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
    return files


def doc_sections() -> dict[str, str]:
    """Section number -> heading line of docs/MODEL.md."""
    text = DOC.read_text(encoding="utf-8")
    return {m.group(2): text[m.start():text.index("\n", m.start())] for m in HEADING.finditer(text)}


def line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def test_model_doc_keeps_the_seven_top_level_sections_in_order():
    text = DOC.read_text(encoding="utf-8")
    top = [m.group(2) for m in HEADING.finditer(text) if len(m.group(1)) == 2 and "." not in m.group(2)]
    assert top == [str(n) for n in range(1, 8)], top
    titles = {m.group(2): text[m.start():text.index("\n", m.start())].lower() for m in HEADING.finditer(text)}
    for number, word in {"1": "plant", "2": "dafc", "3": "trajectory", "4": "mfpic", "5": "scenarios",
                         "6": "stability", "7": "fmi"}.items():
        assert word in titles[number], (number, titles[number])


def test_model_doc_subsections_are_numbered_within_their_section():
    """§N.M exists only under ## N, and the M run 1, 2, 3, ... in order."""
    numbers = [m.group(2) for m in HEADING.finditer(DOC.read_text(encoding="utf-8"))]
    current, expected = None, 1
    for number in numbers:
        parts = number.split(".")
        if len(parts) == 1:
            current, expected = parts[0], 1
            continue
        assert parts[0] == current and parts[1:] == [str(expected)], (number, current, expected)
        expected += 1


def test_every_cited_section_exists():
    """(a) Every "docs/MODEL.md §N[.M]" in a tracked file, and every "§N[.M]" inside docs/MODEL.md,
    names a section of docs/MODEL.md."""
    sections = doc_sections()
    files = tracked_text_files()
    bad, count = [], 0
    for rel, text in files.items():
        if rel == "docs/MODEL.md":
            refs = ((m.start(), m.group(1)) for m in SECTION_REF.finditer(text))
        else:
            refs = ((c.start(), s.group(1)) for c in CITATION.finditer(text) for s in SECTION_REF.finditer(c.group(1)))
        for pos, number in refs:
            count += 1
            if number not in sections:
                bad.append(f"{rel}:{line_of(text, pos)}: §{number}")
    assert not bad, "citations of sections docs/MODEL.md does not have:\n" + "\n".join(bad)
    assert count > 0, "no citation of docs/MODEL.md found at all"


def test_citation_pattern_reads_lists_and_line_breaks():
    found = [s for c in CITATION.finditer("see docs/MODEL.md §2, §7 and docs/MODEL.md\n//! §1.3/§4.")
             for s in SECTION_REF.findall(c.group(1))]
    assert found == ["2", "7", "1.3", "4"]


def test_no_file_cites_the_brief_outside_the_repository():
    """(b) Citation hygiene: "SPEC" as a word (the brief's name; the identifier SPEC_DEFAULTS is not
    a citation) and links into shared/ appear in no tracked file but docs/MODEL.md."""
    bad = []
    for rel, text in tracked_text_files().items():
        if rel == "docs/MODEL.md" or rel in SELF_REFERENCES:
            continue
        for pattern, what in ((SPEC_WORD, "cites SPEC"), (SHARED_LINK, "links shared/")):
            for m in pattern.finditer(text):
                bad.append(f"{rel}:{line_of(text, m.start())}: {what}")
    assert not bad, "cite docs/MODEL.md §N instead:\n" + "\n".join(bad)


def test_model_doc_itself_links_nothing_outside_the_repository():
    text = DOC.read_text(encoding="utf-8")
    assert not SHARED_LINK.search(text)
    assert not re.search(r"\]\((?:\.\./)+", text), "a link that leaves the repository"

"""The Python mutant list (tests/mutation/python_mutants.toml) still applies to the current source:
each original snippet is found exactly once in its file, the mutated file is valid Python, and
each mutant names a test selection whose files exist. Without this the list would rot silently:
a snippet edited away would make its mutant fail to apply and the score lose it.
The long run itself is `scripts/mutants.sh python` (README.md, "Mutation testing")."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _runner():
    spec = importlib.util.spec_from_file_location("fjr_mutants", ROOT / "scripts" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_every_python_mutant_still_applies_exactly_once():
    runner = _runner()
    selections, mutants = runner.load()
    assert len(mutants) >= 20
    assert runner.problems(selections, mutants) == []


def test_the_check_notices_a_snippet_that_is_gone_or_repeated(tmp_path):
    runner = _runner()
    selections, mutants = runner.load()
    m = mutants[0]
    fake = tmp_path / runner.PACKAGE / m.file
    fake.parent.mkdir(parents=True)
    fake.write_text("x = 1\n")
    assert any("found 0 times" in p for p in runner.problems(selections, [m], root=tmp_path))
    fake.write_text(m.original + "\n" + m.original + "\n")
    assert any("found 2 times" in p for p in runner.problems(selections, [m], root=tmp_path))

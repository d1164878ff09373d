"""The short run of the FMI call-sequence fuzzer (tests/python/fmi_fuzz.py): about 60 s over the
four FMUs, in forked children with a timeout. It must find nothing: no crash, no hang, no
non-finite value with fmi2OK, no call over 2 s, no panic, nothing on stderr, no foreign component
accepted. The figures go to `target/fuzz-short.json` (and into the failure message).

`FJR_FUZZ_SECONDS` changes the duration, `FJR_FUZZ_SEED` the seed (default: fixed, so that a run
is reproducible; a finding names the seed of its sequence: `fmi_fuzz.py --replay SEED`).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import fmi_fuzz  # noqa: E402
import fmu_harness as fh  # noqa: E402

NAMES = ["Dafc", "Mfpic", "Plant", "Trajectory"]


def test_a_short_fuzzing_run_finds_nothing(tmp_path):
    fmu_dir = fh.fmu_dir_from_env()
    present = {p.stem for p in fmu_dir.glob("*.fmu")} if fmu_dir.is_dir() else set()
    if missing := [n for n in NAMES if n not in present]:
        pytest.fail(f"FMUs {missing} missing in {fmu_dir}")
    dirs = [fh.extract(fmu_dir / f"{n}.fmu", tmp_path / n) for n in NAMES]
    seconds = float(os.environ.get("FJR_FUZZ_SECONDS", "60"))
    seed = int(os.environ.get("FJR_FUZZ_SEED", "9"))
    stats = fmi_fuzz.fuzz(dirs, seconds, seed=seed)
    out = HERE.parents[1] / "target" / "fuzz-short.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(stats, indent=1))
    summary = {k: stats[k] for k in ("sequences", "calls", "crashes", "hangs", "nonfinite_ok", "slow", "panic",
                                     "stderr", "foreign_accepted", "fuzzer_errors", "max_call_s")}
    assert stats["sequences"] > 0 and stats["calls"] > 0, summary
    assert fmi_fuzz.problems(stats) == 0, f"{summary}\nfirst findings: {json.dumps(stats['findings'][:5], indent=1)[:4000]}"
    # the run reached deep states, not only refusals
    assert stats["statuses"][fh.OK] > stats["calls"] // 10, stats["statuses"]

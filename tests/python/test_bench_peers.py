"""The side-by-side benchmark (tests/python/bench_peers.py) without running it: it fails at once,
naming the build command, when the FMUs are missing; its error measure is the one it states; and
its peer (Pinocchio ABA + RK4 + numpy DAFC) runs the same closed loop as the FMUs over a short
window, so its timing row compares like with like (docs/MODEL.md §5 for the DAFC)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import bench_peers
from fjrobot.cosim import fmu_paths, run_scenario

SCRIPT = Path(bench_peers.__file__)
FMU_DIR = fmu_paths()["plant"].parent
HAVE_LOOP = all((FMU_DIR / f).is_file() for f in bench_peers.LOOP_FILES)


def test_missing_fmus_fail_at_once_naming_the_build_command(tmp_path):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(SCRIPT), "--fmu-dir", str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "cargo run --release -p build-fmu" in proc.stderr
    assert str(tmp_path / "Plant.fmu") in proc.stderr
    assert time.perf_counter() - t0 < 30  # no reference run, no cargo


def test_rel_error_is_the_largest_signal_error_over_its_range():
    ref = np.zeros((3, 12))
    ref[:, 0] = [0.0, 2.0, -4.0]  # q[1]: range 4
    ref[:, 9] = [1.0, 1.0, 1.0]  # v[2]: range 1
    s = ref.copy()
    s[1, 0] += 0.4  # 0.1 relative
    s[2, 9] += 0.3  # 0.3 relative
    err, where = bench_peers.rel_error(s, ref)
    assert where == "v[2]"
    assert err == pytest.approx(0.3)


@pytest.mark.skipif(not HAVE_LOOP, reason=f"FMUs missing in {FMU_DIR}")
def test_the_peer_runs_the_same_loop_as_the_fmus():
    stop = 0.3
    res = run_scenario("dafc", FMU_DIR, stop_time=stop, preset=bench_peers.PRESET, order="sample-hold")
    fmus = bench_peers._signals(res)
    peer = bench_peers.PeerLoop(1e-4, bench_peers.preset_values(str(FMU_DIR))).run(stop)
    assert peer.shape == fmus.shape
    err, where = bench_peers.rel_error(peer, fmus)
    # measured 5e-8 of each signal's range (the two integrators' difference); alpha[4] 1 % off
    # gives 9e-3, so a wrong equation, gain or exchange order fails
    assert err < 1e-6, where
    assert np.abs(fmus[:, 8:]).max() > 0.1  # the controller acts within the window

"""CosimResult.to_csv (python/fjrobot/cosim.py): the bytes np.savetxt(fmt="%.17g") writes, and
every number reads back to the same float64 bits (signed zero, subnormals, nan, ±inf, the
extremes), also across the blocks it formats at once and with a quoted name holding a comma."""

from __future__ import annotations

import csv

import numpy as np

from fjrobot.cosim import CosimResult


def test_csv_is_savetxt_and_exact(tmp_path):
    rng = np.random.default_rng(7)
    n = 9000  # more than two blocks of rows
    t = np.arange(n) * 1e-3
    special = np.array([0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, np.inf, -np.inf,
                        np.nan, 0.1, 1 / 3, -1e-17, 123456789012345678.0])
    values = {
        "plant.q[1]": rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n),
        "controller.P[1,2]": np.resize(special, n),
        "plant.v[1]": rng.uniform(-24, 24, n),
    }
    res = CosimResult(t, values, "sample-hold", 1e-3)
    path = res.to_csv(tmp_path / "r.csv")
    data = np.column_stack([t] + list(values.values()))
    ref = tmp_path / "ref.csv"
    np.savetxt(ref, data, delimiter=",", header='time,plant.q[1],"controller.P[1,2]",plant.v[1]', comments="", fmt="%.17g")
    assert path.read_bytes() == ref.read_bytes()
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "plant.q[1]", "controller.P[1,2]", "plant.v[1]"]
    back = np.array([[float(x) for x in r] for r in rows[1:]])
    assert back.shape == data.shape
    assert np.array_equal(back.view(np.uint64), data.view(np.uint64))  # the same bits, nan and -0.0 too


def test_csv_of_chosen_names(tmp_path):
    t = np.array([0.0, 0.5])
    res = CosimResult(t, {"a": np.array([1.0, 2.0]), "b": np.array([3.0, 4.0])}, "sample-hold", 0.5)
    assert res.to_csv(tmp_path / "b.csv", names=["b"]).read_text() == "time,b\n0,3\n0.5,4\n"

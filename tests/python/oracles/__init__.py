"""Test oracles, independent of the FMUs and of the product code: direct transcriptions of the
model's equations (transcriptions.py) and rigid-body dynamics built on Pinocchio (refdyn.py).
Only the tests import them."""

"""DAPCF's rigid body against RotorPy, an independent simulator (issue 2): same vehicle, same
open-loop doublets beyond 30° tilt, terms the two do not share switched off in both."""
import pytest

pytest.importorskip("rotorpy")

from dapcf.bench.sim import compare_with_rotorpy  # noqa: E402


def test_agrees_with_rotorpy_over_two_seconds():
    r = compare_with_rotorpy(2.0)
    assert r["max_tilt_deg"] > 30.0
    assert r["max_position_error_m"] <= 1e-6
    assert r["max_attitude_error_rad"] <= 1e-6

"""DAPCF's rigid body against RotorPy, an independent simulator: same vehicle, same
open-loop doublets beyond 30° tilt, terms the two do not share switched off in both."""
import pytest

pytest.importorskip("rotorpy")

from dapcf.bench.sim import compare_with_rotorpy  # noqa: E402


def test_agrees_with_rotorpy_over_two_seconds():
    r = compare_with_rotorpy(2.0)
    assert r["max_tilt_deg"] > 30.0
    assert r["max_position_error_m"] <= 1e-6
    assert r["max_attitude_error_rad"] <= 1e-6


def test_parasitic_drag_agrees_with_rotorpy():
    # The one aerodynamic term both simulators have, at 5× this airframe's coefficients so that
    # it moves the vehicle by centimetres over the 2 s (it must: see the last assertion). RotorPy
    # evaluates it inside its ODE; our simulator evaluates external forces once per physics step
    # and holds them through the RK4 stages, so the two agree to first order in the step: the
    # error falls 4× from 1 kHz to 4 kHz.
    c = (0.09, 0.09, 0.12)
    r1 = compare_with_rotorpy(2.0, parasitic_drag_kg_m=c)
    r4 = compare_with_rotorpy(2.0, parasitic_drag_kg_m=c, physics_rate_hz=4000.0)
    assert r1["max_position_error_m"] <= 2e-4
    assert 0.2 <= r4["max_position_error_m"] / r1["max_position_error_m"] <= 0.3
    assert r1["max_attitude_error_rad"] <= 1e-6       # at the centre of mass: no torque
    from dapcf.bench.sim import doublet_sequence, reference_vehicle, run_dapcf
    v = reference_vehicle()
    u = doublet_sequence(2.0, v)
    _, with_drag, _ = run_dapcf(u, v, parasitic_drag_kg_m=c)
    _, without, _ = run_dapcf(u, v)
    assert abs(with_drag[-1, 0:3] - without[-1, 0:3]).max() > 1e-2

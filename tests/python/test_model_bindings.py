"""Bindings of the model and simulator core round-trip values and keep the conventions."""
import numpy as np
import pytest

import dapcf
from dapcf import _core
from dapcf.simulation import open_loop


def test_vehicle_params_round_trip():
    v = _core.VehicleParams()
    v.inertia_kg_m2 = np.array([1e-2, 2e-2, 2.5e-2])
    assert np.allclose(v.inertia_kg_m2, [1e-2, 2e-2, 2.5e-2])
    v.motor_model = _core.MotorModel.speed_lag
    assert v.motor_model == _core.MotorModel.speed_lag
    v.validate()


def test_validate_raises_config_error_naming_field():
    v = _core.VehicleParams()
    v.mass_kg = -2.0
    with pytest.raises(dapcf.ConfigError, match="mass_kg"):
        v.validate()
    assert issubclass(dapcf.ConfigError, ValueError)


def test_state_vector_layout_and_quaternion_order():
    s = _core.VehicleState.hover(np.array([1.0, 2.0, 3.0]), 2.5)
    x = s.to_vector()
    assert x.shape == (17,)
    assert np.allclose(x[0:3], [1, 2, 3])
    assert np.allclose(x[3:7], [1, 0, 0, 0])  # [w, x, y, z]
    assert np.allclose(x[13:17], 2.5)
    back = _core.VehicleState.from_vector(x)
    assert np.allclose(back.p_W, [1, 2, 3])


def test_allocation_matches_paper():
    a = _core.Allocation(_core.VehicleParams())
    s = np.sqrt(2) / 4 * 0.25
    expected = np.array([[1, 1, 1, 1], [-s, s, s, -s], [-s, s, -s, s], [-0.015, -0.015, 0.015, 0.015]])
    assert np.allclose(a.matrix, expected)
    assert np.allclose(a.rpm_from_thrust(np.full(4, 1.05 * 9.81 / 4)), 13060, atol=30)


def test_open_loop_hover_stays_put_and_push_moves():
    v = _core.VehicleParams()
    hover = np.full((100, 4), v.hover_thrust_per_rotor_N())
    p = _core.SimulatorParams()
    p.sensors_enabled = False
    run = open_loop(hover, steps_per_command=10, params=p)
    assert run.t.shape == (101,)
    assert np.allclose(run.p_W, 0.0, atol=1e-9)
    push = _core.ConstantWrenchEffect(np.array([0.0, 1.0, 0.0]))
    run = open_loop(hover, steps_per_command=10, params=p, effects=[push])
    assert run.p_W[-1, 1] > 0.4  # ≈ ½ (1/1.05) 1² less drag
    assert np.allclose(run.force_W[-1], [0, 1, 0])


def test_open_loop_rejects_bad_commands():
    with pytest.raises(dapcf.ConfigError, match="commands"):
        open_loop(np.zeros((3, 3)))
    with pytest.raises(dapcf.ConfigError, match="commands"):
        open_loop(np.full((3, 4), np.nan))


def test_flatness_binding_returns_none_on_free_fall():
    f = _core.FlatOutput()
    f.t_s = 0.0
    f.p = np.zeros(3)
    f.v = np.zeros(3)
    f.a = np.array([0.0, 0.0, -9.81])
    f.j = np.zeros(3)
    f.s = np.zeros(3)
    f.yaw = f.yaw_rate = f.yaw_acc = 0.0
    flat = _core.DifferentialFlatness(_core.VehicleParams())
    assert flat.compute(f) is None
    f.a = np.zeros(3)
    r = flat.compute(f)
    assert np.allclose(r.thrust_N, 1.05 * 9.81 / 4)

"""Python side of the observers: observer/INDI bindings, config building and the observer bench."""
from __future__ import annotations

import json

import numpy as np
import pytest

from dapcf import _core, config


def test_observer_params_build_from_mapping_and_reject_bad_values():
    p = config.build(_core.ObserverParams, {"force": {"cutoff_hz": 8.0}, "intensity": {"window_s": 0.5}}, "observer")
    assert p.force.cutoff_hz == 8.0 and p.intensity.window_s == 0.5 and p.torque.cutoff_hz == 30.0
    with pytest.raises(_core.ConfigError, match="torque.cutoff_hz"):
        bad = _core.ObserverParams()
        bad.torque.cutoff_hz = 400.0
        bad.validate()
    with pytest.raises(_core.ConfigError, match="rate_gain_1_s"):
        q = _core.IndiParams()
        q.rate_gain_1_s = np.array([1.0, -1.0, 1.0])
        q.validate()


def test_observer_sees_a_constant_force_and_indi_returns_hover():
    vp = _core.VehicleParams()
    params = _core.ObserverParams()
    params.propagate_attitude = False
    obs = _core.DualLoopObserver(vp, params)
    f_ext = np.array([0.0, 0.7, 0.0])
    hover = vp.hover_thrust_per_rotor_N()
    rpm = np.sqrt(hover / vp.thrust_coeff_N_per_rpm2)
    status, out = None, None
    for k in range(300):
        t = 0.002 * (k + 1)
        imu = _core.ImuSample()
        imu.t_s = t
        imu.specific_force_B = (np.array([0, 0, 4 * hover]) + f_ext) / vp.mass_kg
        imu.gyro_B = np.zeros(3)
        obs.add_imu(imu)
        r = _core.RotorSpeedSample()
        r.t_s = t
        r.rpm = np.full(4, rpm)
        obs.add_rotor_speed(r)
        o = _core.OdometrySample()
        o.t_s, o.p_W, o.q_WB, o.v_W, o.w_B = t, np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
        obs.add_odometry(o)
        status, out = obs.step(t)
    assert status == _core.Status.ok
    np.testing.assert_allclose(out.estimate.f_ext_W, f_ext, atol=1e-9)
    assert out.estimate.intensity == pytest.approx(0.7)

    loop = _core.IndiRateLoop(vp, _core.IndiParams())
    cmd = _core.RateCommand()
    cmd.t_s, cmd.collective_thrust_N = 0.0, 4 * hover
    cmd.w_des_B, cmd.w_dot_des_B, cmd.thrust_ff_N = np.zeros(3), np.zeros(3), np.full(4, hover)
    s, rc = loop.step(0.0, cmd, out.filtered)
    assert s == _core.Status.ok
    np.testing.assert_allclose(rc.thrust_N, np.full(4, hover), atol=1e-9)


def test_observer_bench_json_keys(capsys):
    from dapcf.bench import observer

    rc = observer.main(["--json", "--no-tunnel", "--repeats", "2"])
    res = json.loads(capsys.readouterr().out)
    for key in ("step_ns", "force_rms_error_N", "torque_rms_error_Nm", "force_delay_s"):
        assert isinstance(res[key], float) and res[key] >= 0.0
    assert rc in (0, 1)  # 1 only if the machine misses the 1 µs target
    # The force estimate lags the truth by about the Butterworth group delay at 10 Hz (≈ 22 ms).
    assert 0.005 <= res["force_delay_s"] <= 0.05
    assert res["force_rms_error_delay_comp_N"] < 0.1

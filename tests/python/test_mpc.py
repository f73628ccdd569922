"""MDNMPC bindings: params from mappings with field-named errors, the controller's step and
safe outputs, the closed-loop runner, and the `bench mpc` CLI contract (--json, bad input)."""
import json

import numpy as np
import pytest

import dapcf
from dapcf import _core, config
from dapcf.bench import mpc as bench_mpc


def test_params_build_from_a_mapping_with_nested_ocp():
    p = config.build(_core.MdnmpcParams, {"solver": "ipopt", "mpc": {"horizon_steps": 15, "q_position": [1, 2, 3]}},
                     "controller")
    assert p.solver == "ipopt"
    assert p.mpc.horizon_steps == 15
    assert np.allclose(p.mpc.q_position, [1, 2, 3])
    assert p.mpc.dt_s == 0.05  # missing keys keep the Table II / §IV defaults


@pytest.mark.parametrize("data, field", [
    ({"solver": "acados"}, "solver"),
    ({"mpc": {"horizon_steps": 0}}, "horizon_steps"),
    ({"mpc": {"q_input": [1, 0, 1, 1]}}, "q_input"),
    ({"mpc": {"horizonsteps": 20}}, "horizonsteps"),
])
def test_bad_params_name_the_field(data, field):
    with pytest.raises(dapcf.ConfigError, match=field):
        config.build(_core.MdnmpcParams, data, "controller")


def test_step_hover_and_invalid_state():
    v = _core.VehicleParams()
    c = _core.Mdnmpc(v, _core.MdnmpcParams())
    traj, _, _ = _core.mpc_scenario("recovery", v)
    hover = _core.VehicleState.hover(np.array([0.0, 0.0, 1.0]), v.hover_thrust_per_rotor_N())
    status, out = c.step(0.0, hover, traj)
    assert status == _core.Status.ok
    assert np.allclose(out.thrust_N, v.hover_thrust_per_rotor_N(), atol=1e-5)
    assert c.predicted_states.shape == (21, 17)
    assert c.predicted_inputs.shape == (20, 4)
    bad = _core.VehicleState.hover(np.array([np.nan, 0.0, 1.0]), v.hover_thrust_per_rotor_N())
    status, out = c.step(0.01, bad, traj)
    assert status == _core.Status.invalid_input
    assert np.all(np.isfinite(out.thrust_N))
    xs, us = c.build_reference(0.0, traj)
    assert xs.shape == (21, 17) and us.shape == (20, 4)
    assert c.stage_cost(xs[0], xs[0], us[0], us[0]) == pytest.approx(0.0, abs=1e-12)


def test_closed_loop_circle_tracks_within_3_cm():
    d = _core.run_mpc_closed_loop("circle", _core.MdnmpcParams(), _core.VehicleParams())
    assert d["fails"] == 0 and d["bounds_ok"]
    assert d["rmse_m"] <= 0.03
    assert d["p_W"].shape == (len(d["t_s"]), 3)


def test_unknown_scenario_is_a_config_error():
    with pytest.raises(dapcf.ConfigError, match="scenario"):
        _core.mpc_scenario("loop", _core.VehicleParams())


def test_bench_json_contract(capsys):
    assert bench_mpc.main(["--solvers", "rti", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    r = d["solvers"]["rti"]
    for key in ("median_ms", "p99_ms", "max_ms", "closed_loop_cost", "fails"):
        assert key in r
    assert r["fails"] == 0 and r["median_ms"] > 0.0
    assert set(r["problems"]) == {"step", "recovery", "circle"}


def test_bench_rejects_an_unknown_solver(capsys):
    assert bench_mpc.main(["--solvers", "osqp", "--json"]) == 2
    assert "unknown solver" in capsys.readouterr().err

"""MDNMPC bindings: params from mappings with field-named errors, the controller's step and
safe outputs, the closed-loop runner, and the `bench mpc` CLI contract (--json, bad input)."""
import importlib.util
import json
import os
import shutil
import subprocess
import sys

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


_REDIRECT_PROBE = """
import ctypes, os, sys
from dapcf.bench import mpc
with mpc.stdout_to_stderr():
    print("from python")
    os.write(1, b"from fd 1\\n")
    ctypes.CDLL(None).printf(b"from printf\\n")
print("result")
"""


def _env_importing_this_dapcf():
    """The environment of a subprocess that imports the same dapcf as this test."""
    env = dict(os.environ)
    src = os.path.dirname(os.path.dirname(dapcf.__file__))
    env["PYTHONPATH"] = os.pathsep.join([src] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def test_stdout_to_stderr_moves_c_level_writes_too():
    # Without PYTHONUNBUFFERED, C stdio buffers printf output written to a pipe; it must be
    # flushed while descriptor 1 still points at stderr, or it lands on stdout at exit.
    env = _env_importing_this_dapcf()
    env.pop("PYTHONUNBUFFERED", None)
    out = subprocess.run([sys.executable, "-c", _REDIRECT_PROBE], capture_output=True, text=True, env=env,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "result\n"
    for text in ("from python", "from fd 1", "from printf"):
        assert text in out.stderr


def test_acados_tuned_takes_our_rti_limits():
    p = _core.MpcParams()
    p.qp_max_iterations = 25
    p.qp_tolerance = 1e-5
    v = bench_mpc.acados_variants(p)
    assert v["acados"] == {}
    t = v["acados_tuned"]
    assert t["nlp_solver_type"] == "SQP_RTI" and t["hpipm_mode"] == "SPEED"
    assert t["qp_solver_iter_max"] == 25
    assert t["qp_solver_tol_stat"] == t["qp_solver_tol_comp"] == 1e-5
    assert t["qp_solver_warm_start"] == 2 and t["warm_start_first_qp"] == 1
    assert "-O3" in t["ext_fun_compile_flags"] and "-march=native" in t["ext_fun_compile_flags"]
    p.rti_iterations_per_sample = 2
    with pytest.raises(ValueError, match="rti_iterations_per_sample"):
        bench_mpc.acados_variants(p)


def _acados_can_build() -> str | None:
    """Why acados cannot generate and compile a solver here, or None if it can."""
    for module in ("acados", "casadi"):
        if importlib.util.find_spec(module) is None:
            return f"{module} is not installed"
    for tool in ("make", "cc"):
        if shutil.which(tool) is None:
            return f"no '{tool}' on PATH"
    return None


def test_bench_vs_acados_prints_one_json_object_with_both_acados_runs():
    why = _acados_can_build()
    if why:
        pytest.skip(f"acados cannot build here: {why}")
    env = _env_importing_this_dapcf()
    out = subprocess.run([sys.executable, "-m", "dapcf.bench", "mpc", "--solvers", "rti", "--vs", "acados",
                          "--problems", "step", "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout)  # fails on anything printed before or after the object
    assert "acados" in out.stderr  # acados' own messages went to stderr, not away
    for key in ("acados", "acados_tuned"):
        r = d[key]
        assert r["median_ms"] > 0.0 and r["fails"] == 0 and r["samples"] == 400
        assert set(r["problems"]) == {"step"}
    for key in ("ratio_rti_over_acados", "ratio_rti_over_acados_tuned", "cost_ratio_rti_over_acados_tuned"):
        assert d[key] > 0.0
    # The tuning is really in effect: compiled with the flags, and the hot-started QP needs fewer
    # iterations than the cold one (without warm_start_first_qp, SQP_RTI would ignore the warm start).
    assert "-O3 -march=native" in d["acados_tuned"]["cflags"]
    assert "-march" not in d["acados"]["cflags"]
    assert d["acados_tuned"]["qp_iter_mean"] < 0.7 * d["acados"]["qp_iter_mean"]
    # ... and it did not change the problem: the same closed-loop cost.
    assert d["tuned_cost_ok"] and d["tuned_cost_rel_diff"] < bench_mpc.TUNED_COST_RTOL
    assert d["acados_tuned"]["closed_loop_cost"] == pytest.approx(d["acados"]["closed_loop_cost"], rel=1e-4)
    assert d["blasfeo_target"]

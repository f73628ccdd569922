"""The ablation's baseline controllers fly (`fly --controller`): hover and a short trajectory in
the open scene through the whole flight system, on the state estimate (not the truth)."""
from __future__ import annotations

import numpy as np
import pytest

from dapcf import config
from dapcf._core import ConfigError, ControllerKind, PolynomialTrajectory
from dapcf.experiments.trajectories import hold_piece, rest_to_rest_piece
from dapcf.fly import CONTROLLERS, FlightConfig, controller_gains, merge_params, run_flight
from dapcf.tunnels import make_world

BASELINES = ("mdnmpc-integral", "se3-tuned", "se3-integral", "pid-cascade")
GROUND = np.array([0.0, 0.0, 0.10])
TOP = np.array([0.0, 0.0, 1.0])
GOAL = np.array([1.0, 0.5, 1.2])


def _trajectory() -> PolynomialTrajectory:
    pieces = [rest_to_rest_piece(GROUND, TOP, 2.0), hold_piece(TOP, 1.5), rest_to_rest_piece(TOP, GOAL, 2.0),
              hold_piece(GOAL, 1.5)]
    return PolynomialTrajectory(pieces, 0.0, 0.0)


def _fly(controller: str, params=None):
    p = {"mission": {"initial_free_half_width_m": 0.0}, "sim": {"lidar_enabled": False}}
    cfg = FlightConfig(tunnel=None, controller=controller, seed=3, params=merge_params(p, params or {}))
    return run_flight(cfg, world=make_world(scene="open"), trajectory=_trajectory(), write_log=False)


@pytest.mark.parametrize("controller", BASELINES)
def test_each_baseline_holds_hover_and_tracks_a_short_trajectory(controller):
    res = _fly(controller)
    s, tel = res.summary, res.telemetry
    assert s["success"], s["reason"]
    assert s["tracking_rmse_m"] < 0.05
    # The hover before the move, and the end at the goal (true position against the reference).
    t = tel["t_s"]
    e = np.linalg.norm(tel["p_true"] - tel["p_ref"], axis=1)
    hover = (t > 2.8) & (t < 3.5)
    assert e[hover].max() < 0.05
    end = t > t[-1] - 0.3
    assert np.linalg.norm(tel["p_true"][end].mean(axis=0) - GOAL) < 0.05


def test_negative_gains_are_refused_with_the_field_name():
    # A flipped feedback sign cannot be configured: gains must be positive (the closed-loop sign
    # checks are in tests/cpp/runtime/baseline_closed_loop_test.cpp and tests/cpp/control/).
    with pytest.raises(ConfigError, match="position_p_1_s"):
        _fly("pid-cascade", {"pid": {"position_p_1_s": [-0.95, -0.95, -1.0]}})
    with pytest.raises(ConfigError, match="gain_1_s3"):
        _fly("se3-integral", {"integrator": {"gain_1_s3": [-1.0, -1.0, -1.0]}})


def test_every_controller_choice_maps_to_its_kind_and_tuned_gains_load():
    assert CONTROLLERS["se3-tuned"] == ControllerKind.se3
    assert CONTROLLERS["pid-cascade"] == ControllerKind.pid_cascade
    def leaves(tree, path=()):
        for k, v in tree.items():
            yield from leaves(v, path + (k,)) if isinstance(v, dict) else [(path + (k,), v)]

    for c in ("mdnmpc-indi", "se3-tuned", "se3-integral", "pid-cascade", "mdnmpc-integral"):
        gains = controller_gains(c)
        assert gains, f"configs/controllers/{c}.yaml is missing"
        flown = config.to_dict(FlightConfig(tunnel="straight", controller=c).flight_params())
        for path, v in leaves(gains):
            node = flown
            for k in path:
                node = node[k]
            assert np.allclose(node, v), (c, path)
    # The flight's own params win over the tuned file.
    fp = FlightConfig(tunnel="straight", controller="pid-cascade", params={"pid": {"rate_p": [0.1, 0.1, 0.3]}}).flight_params()
    assert list(fp.pid.rate_p) == [0.1, 0.1, 0.3]
    # The MDNMPC baselines fly DAPCF's tuned MDNMPC weights and nothing else of a tuned file.
    assert controller_gains("mdnmpc") == controller_gains("mdnmpc-indi") == {"mpc": {"mpc": {"q_cross_track": 2700.0}}}

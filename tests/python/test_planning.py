"""Planning bindings: params from YAML, the planner through Python, the benchmark CLI."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dapcf import _core as core
from dapcf import config


def test_planner_params_from_mapping_with_nested_fields():
    p = config.build(core.PlannerParams, {"front_end": "ompl", "minco": {"weight_time": 50.0},
                                          "astar": {"clearance_weight": 2.0}}, "planner")
    assert p.front_end == core.FrontEndKind.ompl
    assert p.minco.weight_time == 50.0
    assert p.astar.clearance_weight == 2.0
    assert p.certifier.collision_radius_m == pytest.approx(0.195)


def test_bad_planner_params_name_the_field():
    with pytest.raises(core.ConfigError, match="safety_margin_m"):
        config.build(core.PlannerParams, {"minco": {"safety_margin_m": 0.1}}, "planner")
    with pytest.raises(core.ConfigError, match="nonexistent"):
        config.build(core.SpeedSchedulerParams, {"nonexistent": 1.0}, "speed")


def test_speed_scheduler_defaults_match_the_calibration():
    s = core.SpeedScheduler()
    p = core.SpeedSchedulerParams()
    assert s.limit(0.0) == pytest.approx(1.05)
    assert s.limit(1.5) == pytest.approx(1.05 - p.alpha_v * 1.5)
    # window peaks of the paper tunnels in our simulator (speed_scheduler.hpp): ≈ 4.3 and ≈ 3.2
    assert 0.3 < s.limit(4.3) < 0.6 < s.limit(3.2)
    assert s.limit(10.0) == pytest.approx(0.3)


def _tube_grid():
    gp = core.VoxelGridParams()
    gp.origin_W = np.array([-0.8, -0.5, -0.2])
    gp.size_m = np.array([5.2, 1.0, 1.0])
    grid = core.VoxelGrid(gp)
    c = grid.cell_centres().reshape(*grid.shape, 3)
    free = (np.abs(c[..., 1]) < 0.3) & (c[..., 2] > 0.0) & (c[..., 2] < 0.6) & (c[..., 0] > -0.6) & (c[..., 0] < 4.2)
    grid.set_free_mask(free)
    grid.update_distance_field()
    return grid


def test_plan_through_a_voxel_tunnel_and_certify():
    grid = _tube_grid()
    assert grid.distance(np.array([1.0, 0.0, 0.3])) == pytest.approx(0.3, abs=0.03)
    planner = core.DisturbanceAwarePlanner()
    out = planner.plan(0.0, core.BoundaryState(np.array([-0.2, 0.0, 0.3])), np.array([3.8, 0.0, 0.3]), 0.6, grid)
    assert out.status == core.Status.ok and out.event == core.PlannerEvent.planned
    assert out.certificate.certified
    traj = planner.trajectory
    ys = [traj.sample(t).p[1] for t in np.linspace(traj.start_time, traj.end_time, 200)]
    assert max(abs(y) for y in ys) < 0.09
    # A deliberately unsafe trajectory (straight along the wall) fails the certificate.
    piece = core.TrajectoryPiece()
    piece.duration_s = 8.0
    coeffs = np.zeros((3, 6))
    coeffs[:, 0] = [0.0, 0.15, 0.3]
    d = np.array([3.6, 0.0, 0.0])
    coeffs[:, 3], coeffs[:, 4], coeffs[:, 5] = 10 * d / 8**3, -15 * d / 8**4, 6 * d / 8**5
    piece.coeffs = coeffs
    unsafe = core.PolynomialTrajectory([piece], 0.0)
    lim = core.KinematicLimits()
    lim.v_max = core.SpeedLimitProfile(1.0)
    st, rep = core.TrajectoryCertifier().certify(unsafe, grid, lim)
    assert st == core.Status.infeasible and rep.failure == core.CertificateFailure.clearance


def test_bench_planner_json_has_the_issue_keys():
    res = subprocess.run([sys.executable, "-m", "dapcf.bench", "planner", "--json", "--repeats", "1"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["map_update_ms"] > 0.0
    for name in ("straight", "sloped", "curved"):
        for key in ("front_end_ms", "back_end_ms", "pieces", "replan_ms"):
            assert key in data[name], (name, key)
        assert data[name]["certified"]
        # A full-rate Mid-360 frame's range noise: the beam vote maps the 0.6 m tunnel's width
        # within a voxel a side; "any return marks occupied" grows the walls further inward.
        m = data[name]["mid360"]
        assert m["beam_vote"]["mapped_width_min_m"] >= 0.45, (name, m)
        assert m["beam_vote"]["mapped_width_mean_m"] > m["any_hit"]["mapped_width_mean_m"] + 0.03, (name, m)
    assert data["mid360_frame_update_ms"] > 0.0 and data["mid360_vote_over_any_hit"] > 0.0

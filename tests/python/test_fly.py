"""The flying system end to end: the paper tunnels fly in lockstep, runs are
reproducible, injected faults end in a hover or a watchdog trip rather than a crash, bad
missions give one-line errors, and the log holds every topic."""
import json
import subprocess
import sys

import numpy as np
import pytest

from dapcf.flightlog import TOPICS, read_topics
from dapcf.fly import FlightConfig, main, run_flight


def cfg(**kw):
    return FlightConfig(**kw)


@pytest.mark.parametrize("tunnel", ["straight", "sloped", "curved"])
def test_paper_tunnels_fly_to_the_end(tunnel, tmp_path):
    r = run_flight(cfg(tunnel=tunnel, seed=1, log=str(tmp_path / "f.mcap")))
    s = r.summary
    assert s["success"], s["reason"]
    assert not s["collided"] and s["reached_goal"]
    # Exact clearance inside the tunnel (0.105 m a side when centred): a vehicle that drifts
    # 8.5 cm toward a wall fails this; take-off and landing are reported apart.
    assert s["min_clearance_m"] > 0.02
    assert s["min_clearance_outside_m"] is not None
    assert 0.2 < s["avg_speed_m_s"] < 1.2
    assert s["duration_s"] > 3.0
    assert s["avg_disturbance"] > 0.5  # the tunnel disturbs the vehicle


def test_without_no_return_beams_only_the_declared_goal_area_lets_the_vehicle_leave_the_tunnel(tmp_path):
    """A LiDAR that drops its beams without a return (a real Livox Mid-360 sends them as
    (0, 0, 0), without a direction) never shows the open air beyond the exit free: unknown is an
    obstacle, so the passage at the exit stays too narrow and the flight is refused there. The
    goal area the mission declares clear (goal_free_half_width_m 0.4 m, exit_free_length_m
    0.5 m; off by default) is free from the start, and the same flight completes.

    Flown with Table II's MDNMPC weights: with the cross-track weight this seed's refused flight
    touches the wall 0.6 m before the exit instead (the planner's kept plans creep 9 cm sideways
    there before the imminent-collision stop; docs/planning.md, "The goal area"), an open fault
    this test is not about."""
    no_return_dropped = {"sim": {"lidar": {"report_no_return": False}}, "mpc": {"mpc": {"q_cross_track": 0.0}}}
    refused = run_flight(cfg(tunnel="straight", seed=0, log=str(tmp_path / "a.mcap"), params=no_return_dropped)).summary
    assert refused["refused"] and not refused["success"], refused["reason"]
    assert "no passage" in refused["reason"]
    declared = {**no_return_dropped, "mission": {"goal_free_half_width_m": 0.4, "exit_free_length_m": 0.5}}
    flown = run_flight(cfg(tunnel="straight", seed=0, log=str(tmp_path / "b.mcap"), params=declared)).summary
    assert flown["success"] and flown["reached_goal"] and not flown["collided"], flown["reason"]
    assert flown["min_clearance_m"] > 0.0


def test_same_seed_gives_identical_flight(tmp_path):
    a = run_flight(cfg(tunnel="straight", seed=7, log=str(tmp_path / "a.mcap"),
                       params={"mission": {"max_duration_s": 6.0}}))
    b = run_flight(cfg(tunnel="straight", seed=7, log=str(tmp_path / "b.mcap"),
                       params={"mission": {"max_duration_s": 6.0}}))
    for key in ("p_true", "f_hat_W", "thrust_cmd_N", "v_max_m_s"):
        assert np.array_equal(a.telemetry[key], b.telemetry[key], equal_nan=True), key
    assert a.events == b.events
    c = run_flight(cfg(tunnel="straight", seed=8, log=str(tmp_path / "c.mcap"),
                       params={"mission": {"max_duration_s": 6.0}}))
    assert not np.array_equal(a.telemetry["p_true"], c.telemetry["p_true"], equal_nan=True)


def test_planner_failure_mid_flight_makes_the_vehicle_hover(tmp_path):
    r = run_flight(cfg(tunnel="straight", seed=2, log=str(tmp_path / "f.mcap"),
                       params={"faults": {"planner_failure_after_s": 2.5},
                               "mission": {"hold_timeout_s": 2.0}}))
    s = r.summary
    assert not s["collided"]
    assert s["reason"] == "landed without reaching the goal"
    texts = [e[2] for e in r.events]
    assert any("hold: planner: stop and hover" in t for t in texts)
    assert any("-> land" in t for t in texts)  # held, then landed after the hold timeout
    assert any("-> landed" in t for t in texts)
    tel = r.telemetry
    hold = tel["phase"] == 7
    assert hold.any()
    v = np.linalg.norm(tel["v_true"][hold], axis=1)
    assert v[-1] < 0.2  # it came to rest


def test_floor_contact_in_a_landing_is_a_touchdown_only_when_slow(tmp_path):
    # A tunnel whose floor climbs 0.2 m after the entry: a landing there (the planner fails on
    # the upper level) descends towards the entry's floor height and meets the raised floor on
    # the way, at the landing's speed.
    climb = tmp_path / "climb.yaml"
    climb.write_text("name: climb\nwidth_m: 0.6\nheight_m: 0.6\npieces:\n  - {kind: straight, length_m: 0.4}\n"
                     "  - {kind: sloped, length_m: 0.8, rise_m: 0.2}\n  - {kind: straight, length_m: 2.4}\n")
    params = {"faults": {"planner_failure_after_s": 4.5}, "mission": {"hold_timeout_s": 2.0}}
    slow = run_flight(cfg(tunnel_file=str(climb), seed=2, params=params), write_log=False)
    params["mission"]["touchdown_speed_m_s"] = 0.01
    strict = run_flight(cfg(tunnel_file=str(climb), seed=2, params=params), write_log=False).summary
    assert any("touchdown (floor contact)" in e[2] for e in slow.events)
    assert not slow.summary["collided"] and strict["collided"]
    assert strict["reason"].startswith("collision")


def test_nan_odometry_trips_the_watchdog(tmp_path):
    r = run_flight(cfg(tunnel="straight", seed=3, log=str(tmp_path / "f.mcap"),
                       params={"faults": {"odometry_nan_after_s": 2.0}}))
    assert not r.summary["success"]
    events = [e for e in r.events if e[1] == "watchdog"]
    assert events and "odometry non-finite" in events[0][2]
    assert 2.0 <= events[0][0] <= 2.1  # tripped within 100 ms of the fault
    # The emergency brakes on the IMU from the last valid estimate: the true horizontal speed
    # falls by a third within 0.6 s (it no longer coasts on), the tilt inside the brake's limit.
    tel = r.telemetry
    after = (tel["t_s"] > events[0][0]) & (tel["t_s"] < events[0][0] + 0.6) & np.isfinite(tel["q_true"][:, 0])
    q = tel["q_true"][after]
    tilt = 2.0 * np.arcsin(np.clip(np.linalg.norm(q[:, 1:3], axis=1), 0.0, 1.0))
    assert after.any() and tilt.max() < 0.35 + 0.1
    v = np.linalg.norm(tel["v_true"][after][:, :2], axis=1)
    assert v[-1] < 0.67 * v[0]


def test_log_has_every_topic(tmp_path):
    path = tmp_path / "f.mcap"
    run_flight(cfg(tunnel="straight", seed=4, log=str(path)))
    counts = read_topics(path)
    for topic in TOPICS:
        assert counts.get(topic, 0) > 0, topic


def test_bad_mission_file_gives_one_line_error(tmp_path, capsys):
    m = tmp_path / "m.yaml"
    m.write_text("tunnel: straight\nparams:\n  mission:\n    hover_tim_s: 1.0\n")
    assert main(["--mission", str(m), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "params.mission.hover_tim_s: unknown field" in err
    m.write_text("tunel: straight\n")
    assert main(["--mission", str(m)]) == 2
    assert "tunel: unknown field" in capsys.readouterr().err
    m.write_text("tunnel: straight\nparams: {speed: {v_min_m_s: -1}}\n")
    assert main(["--mission", str(m)]) == 2
    assert "params.speed.v_min_m_s" in capsys.readouterr().err


def test_cli_json_summary_has_the_design_keys(tmp_path):
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--seed", "5", "--json",
                          "--log", str(tmp_path / "f.mcap"), "--plot", str(tmp_path / "f.png")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    for k in ("success", "collided", "reached_goal", "duration_s", "avg_speed_m_s", "max_speed_m_s",
              "avg_disturbance", "min_clearance_m", "tracking_rmse_m", "deadline_misses", "realtime_factor"):
        assert k in s
    assert s["realisation"]["profile"] == "typical" and s["realisation"]["drawn"]["mass_kg"] > 0.0
    assert (tmp_path / "f.png").stat().st_size > 10000


def test_bench_loop_reports_each_flight_and_rejects_bad_input(capsys):
    from dapcf.bench import loop as bench_loop

    assert bench_loop.main(["--tunnels", "straight", "--seeds", "2", "--cpu", "-1", "--no-log", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    # By default both perception settings fly, side by side, each with its own factors.
    f, g = res["flights"]
    assert (f["perception"], g["perception"]) == ("ideal", "realistic")
    assert f["tunnel"] == g["tunnel"] == "straight" and f["seed"] == g["seed"] == 2 and f["success"]
    assert f["realtime_factor"] > 0.0 and res["perception"]["ideal"]["min_realtime_factor"] == f["realtime_factor"]
    assert res["perception"]["realistic"]["median_realtime_factor"] == g["realtime_factor"]
    assert res["min_realtime_factor"] == min(f["realtime_factor"], g["realtime_factor"])
    # The realistic-over-ideal wall time is the ratio of the two flights' real-time factors.
    q = res["realistic_over_ideal_wall_time"]
    assert q["median"] == pytest.approx(f["realtime_factor"] / g["realtime_factor"])
    assert {"lidar", "mapping"} <= set(g["loop_cpu_ms"])  # reported, not bounded (a benchmark's number)
    # Reported, not bounded: deadline misses depend on the machine's load (a benchmark's number,
    # not a unit test's).
    assert res["deadline_misses"] == f["deadline_misses"] and isinstance(f["deadline_misses"], int)
    assert f["deadline_misses"] >= 0
    assert {"mapping", "mpc", "planner", "vehicle"} <= set(f["loop_cpu_ms"])
    assert all(v >= 0.0 for v in f["loop_cpu_ms"].values()) and f["loop_cpu_ms"]["mpc"] > 0.0
    assert bench_loop.main(["--tunnels", "spiral"]) == 2
    assert "--tunnels" in capsys.readouterr().err
    assert bench_loop.main(["--seeds", "x"]) == 2
    assert bench_loop.main(["--perception", "perfect"]) == 2
    assert "--perception" in capsys.readouterr().err


def test_print_config_flies_the_same_flight(tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text("tunnel: straight\nseed: 4\nparams:\n  speed: {alpha_v: 0.2}\n  mission: {max_duration_s: 8.0}\n")
    printed = subprocess.run([sys.executable, "-m", "dapcf.fly", "--mission", str(mission), "--print-config"],
                             capture_output=True, text=True, check=True).stdout
    effective = tmp_path / "effective.yaml"
    effective.write_text(printed)
    assert "alpha_v: 0.2" in printed and "no_passage_timeout_s" in printed  # merged, every field
    again = subprocess.run([sys.executable, "-m", "dapcf.fly", "--mission", str(effective), "--print-config"],
                           capture_output=True, text=True, check=True).stdout
    assert again == printed  # a fixed point
    runs = []
    for m in (mission, effective):
        out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--mission", str(m), "--json",
                              "--log", str(tmp_path / "f.mcap")], capture_output=True, text=True)
        s = json.loads(out.stdout)
        s.pop("realtime_factor"), s.pop("log")
        runs.append(s)
    assert runs[0] == runs[1]


def test_a_simulator_that_cannot_step_ends_the_flight(tmp_path, monkeypatch):
    # Non-finite physics (a drag so large that the step is rejected) used to hang the vehicle loop
    # at full CPU: the step's status now reaches the supervisor, which ends the flight. A file can
    # no longer ask for such a drag (configs/parameter_bounds.yaml: at most 10 kg/s), so the
    # vehicle is set through the binding, past the bounds, to keep the C++ path covered.
    import numpy as np

    from dapcf import fly
    from dapcf.vehicles import load_vehicle

    def heavy_drag(name):
        v = load_vehicle(name)
        v.rotor_drag_kg_s = np.full(3, 1.0e9)
        return v
    monkeypatch.setattr(fly, "load_vehicle", heavy_drag)
    res = run_flight(cfg(tunnel="straight", log=str(tmp_path / "f.mcap")))
    s = res.summary
    assert s["reason"].startswith("vehicle cannot step") and not s["collided"] and not s["success"]
    assert (tmp_path / "f.mcap").stat().st_size > 0  # the failed flight still wrote its log
    # and the file route refuses the value with a one-line error naming the file and the field
    import yaml

    vehicle = yaml.safe_load((fly.config.CONFIG_DIR / "vehicles" / "dapcf-250.yaml").read_text())
    vehicle["rotor_drag_kg_s"] = [1.0e9, 1.0e9, 1.0e9]
    f = tmp_path / "heavy-drag.yaml"
    f.write_text(yaml.safe_dump(vehicle))
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--vehicle", str(f), "--json",
                          "--log", str(tmp_path / "g.mcap")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert f"{f}: vehicle.rotor_drag_kg_s[0]: must be in [0, 10]" in out.stderr


def test_the_log_records_how_the_flight_was_made(tmp_path):
    import yaml
    from mcap.reader import make_reader

    log = tmp_path / "f.mcap"
    out = subprocess.run([sys.executable, "-m", "dapcf.fly", "--tunnel", "straight", "--seed", "3", "--json",
                          "--log", str(log)], capture_output=True, text=True)
    summary = json.loads(out.stdout)
    assert summary["seed"] == 3 and summary["git_commit"]
    with open(log, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    prov = meta["dapcf.provenance"]
    assert prov["seed"] == "3" and prov["tunnel"] == "straight" and prov["git_commit"] == summary["git_commit"]
    assert "march" in prov["build"] or "generic" in prov["build"]
    mission = yaml.safe_load(prov["mission_yaml"])  # the merged parameters, as a mission file
    assert mission["seed"] == 3 and mission["params"]["mission"]["no_passage_action"] == "land"


def test_perception_selects_the_estimator_unless_the_mission_sets_it():
    from dapcf._core import ConfigError, EstimatorKind

    assert cfg().flight_params().estimator == EstimatorKind.observer_prediction  # default for now
    assert cfg(perception="realistic").flight_params().estimator == EstimatorKind.eskf
    p = cfg(perception="realistic", params={"estimator": "observer_prediction"}).flight_params()
    assert p.estimator == EstimatorKind.observer_prediction
    with pytest.raises(ConfigError, match="perception"):
        cfg(perception="perfect").flight_params()


@pytest.mark.parametrize("estimator", ["observer_prediction", "eskf"])
def test_flights_report_their_odometry_error(estimator, tmp_path):
    """Both estimators on truth-plus-noise odometry: the summary's odometry figures are the
    estimate-vs-truth position error of the flight's own telemetry (summarize_flight gives the
    same); only the eskf reports a position uncertainty."""
    from dapcf._core import summarize_flight

    r = run_flight(cfg(tunnel="straight", seed=2, log=str(tmp_path / "f.mcap"),
                       params={"estimator": estimator, "mission": {"max_duration_s": 5.0}}))
    s, tel = r.summary, r.telemetry
    assert 0.0 < s["odometry_error_rms_m"] <= s["odometry_error_max_m"] < 0.02
    assert s["degenerate_time_fraction"] == 0.0  # truth-plus-noise odometry has no degenerate direction
    m = summarize_flight(tel, tunnel=True, tunnel_length_m=100.0)  # the length does not enter these figures
    assert m["odometry_error_rms_m"] == pytest.approx(s["odometry_error_rms_m"], rel=1e-12)
    # the speed limit's figures too (from the flight's own telemetry); the length does enter these
    m = summarize_flight(tel, tunnel=True, tunnel_length_m=3.6)
    assert s["v_max_min_m_s"] is not None and m["v_max_min_m_s"] == pytest.approx(s["v_max_min_m_s"], rel=1e-12)
    assert m["v_max_mean_m_s"] == pytest.approx(s["v_max_mean_m_s"], rel=1e-12)
    if estimator == "eskf":
        assert np.isfinite(tel["position_std_max_m"][-1]) and tel["position_std_max_m"][-1] < 0.01
    else:
        assert np.isnan(tel["position_std_max_m"]).all()


def test_realistic_perception_selects_the_sensor_models_and_the_filter():
    """--perception realistic is the Mid-360, the LIO odometry model and the eskf (with the LIO's
    watchdog), ideal today's stack; a mission's own params still win over the layer."""
    from dapcf._core import EstimatorKind, LidarModel, OdometrySource
    real = cfg(tunnel="straight", perception="realistic").flight_params()
    assert real.estimator == EstimatorKind.eskf
    assert real.sim.lidar.model == LidarModel.mid360 and real.sim.odometry_source == OdometrySource.lio
    assert real.mission.odometry_timeout_s == pytest.approx(0.3)
    ideal = cfg(tunnel="straight", perception="ideal").flight_params()
    assert ideal.estimator == EstimatorKind.observer_prediction
    assert ideal.sim.lidar.model == LidarModel.spinning16 and ideal.sim.odometry_source == OdometrySource.truth_noise
    mixed = cfg(tunnel="straight", perception="realistic", params={"sim": {"odometry_source": "truth_noise"}})
    assert mixed.flight_params().sim.odometry_source == OdometrySource.truth_noise

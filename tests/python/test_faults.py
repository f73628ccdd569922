"""Injected faults and the failsafes that answer them (lockstep flights, fixed seeds), and the
fault campaign's bookkeeping (python -m dapcf.experiments faults)."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from dapcf.experiments import cli, faults
from dapcf.fly import FlightConfig, run_flight


def fly(seed: int, tunnel: str = "straight", **fault) -> tuple:
    r = run_flight(FlightConfig(tunnel=tunnel, seed=seed, params={"faults": fault}), write_log=False)
    return r.summary, r.events, r.telemetry


def texts(events, source=None):
    return [e[2] for e in events if source is None or e[1] == source]


def test_odometry_nan_for_half_a_second_brakes_then_leaves_the_emergency():
    s, ev, tel = fly(3, odometry_nan_after_s=3.0, odometry_nan_duration_s=0.5)
    assert not s["collided"], s["reason"]
    wd = [e for e in ev if e[1] == "watchdog"]
    assert wd and wd[0][2] == "odometry non-finite" and 3.0 <= wd[0][0] <= 3.05
    left = [e[0] for e in ev if "leaving the emergency" in e[2]]
    assert left and 3.5 + 0.2 <= left[0] <= 3.5 + 0.3  # healthy again for emergency_recovery_s
    assert not s["reason"].startswith("emergency")  # the flight went on after it
    # The brake: the true speed falls during the emergency instead of coasting on.
    t, v = tel["t_s"], np.linalg.norm(tel["v_true"], axis=1)
    during = (t > 3.05) & (t < 3.5)
    assert v[during][-1] < 0.75 * v[during][0]


def test_a_lasting_odometry_jump_is_refused_and_ends_in_a_safe_descent():
    s, ev, _ = fly(4, odometry_jump_after_s=3.0, odometry_jump_m=[0.0, 0.2, 0.0])
    assert not s["collided"], s["reason"]
    assert "odometry jump" in texts(ev, "watchdog")
    assert not s["success"]
    assert s["reason"] in ("emergency descent: landed", "emergency descent: streams lost")


def test_a_lidar_blackout_holds_and_the_flight_resumes_when_scans_return():
    s, ev, _ = fly(5, lidar_blackout_after_s=3.0, lidar_blackout_duration_s=1.0)
    assert not s["collided"]
    w = texts(ev, "watchdog")
    assert any(t.startswith("LiDAR silent") for t in w) and "LiDAR back" in w
    assert s["success"], s["reason"]


def test_imu_saturation_is_detected_dropped_and_left_when_the_imu_recovers():
    s, ev, tel = fly(6, imu_saturation_after_s=3.0, imu_saturation_duration_s=0.3)
    w = [e for e in ev if e[1] == "watchdog"]
    assert w and w[0][2] == "IMU saturated" and 3.0 <= w[0][0] <= 3.02
    left = [e[0] for e in w if "leaving the emergency" in e[2]]
    assert left and left[0] >= 3.3 + 0.2
    cmd = tel["thrust_cmd_N"]
    assert np.isfinite(cmd[np.isfinite(cmd).all(axis=1).argmax():]).all()


def test_mpc_failure_hands_over_to_the_fallback_controller():
    s, ev, tel = fly(7, mpc_failure_after_s=3.0, mpc_failure_duration_s=1.0)
    hit = [e for e in ev if "MDNMPC failing" in e[2]]
    assert hit and 3.0 <= hit[0][0] <= 3.1
    assert not s["collided"], s["reason"]


def test_a_weak_rotor_is_the_plant_s_and_the_controller_gives_it_more_thrust():
    base = fly(7)[2]
    _, _, tel = fly(7, rotor_loss_after_s=3.0, rotor_loss_thrust_ratio=0.7)

    def share(x):
        win = (x["t_s"] > 3.5) & (x["t_s"] < 5.0)
        return float(np.mean(x["thrust_cmd_N"][win][:, 0] / x["thrust_cmd_N"][win].sum(axis=1)))
    # Rotor 0 now gives 70 % of what it is asked for: the loop asks it for more than its
    # nominal quarter (a ΔT of the wrong sign would ask for less).
    assert share(tel) > share(base) + 0.03


def test_campaign_specs_inject_inside_the_tunnel_window_and_are_seeded():
    a = faults.specs(2, 11, ["odometry_nan", "link_stall_200ms"])
    b = faults.specs(2, 11, ["odometry_nan", "link_stall_200ms"])
    assert a == b
    lock = [x for x in a if x["kind"] == "fault"]
    assert [x["tunnel"] for x in lock] == ["straight", "sloped"]
    for x in lock:
        t0, t1 = faults.in_tunnel_window(x["tunnel"], x["seed"])
        assert t0 <= x["inject_s"] <= t1 and x["faults"]["odometry_nan_after_s"] == x["inject_s"]
    link = [x for x in a if x["kind"] == "link_fault"]
    assert len(link) == 2 and all(x["tunnel"] == "straight" and x["link"] == "stall" and x["ms"] == 200.0
                                  for x in link)


def test_summary_counts_outcomes_and_the_markdown_has_every_class():
    def r(cls, collided, completed, safe, det, nans=0):
        return {"spec": {"fault": cls, "tunnel": "straight"},
                "metrics": {"collided": collided, "completed": completed, "safe_stop": safe, "nan_commands": nans,
                            "detect_ms": det, "reason": "x"}}
    res = [r("odometry_nan", False, True, False, 20.0), r("odometry_nan", True, False, False, 40.0),
           r("odometry_nan", False, False, True, None, 3), r("link_loss", False, False, True, 60.0)]
    s = faults.summarize(res)
    o = s["odometry_nan"]
    assert (o["flights"], o["collisions"], o["completed"], o["safe_stops"], o["nan_commands"]) == (3, 1, 1, 1, 3)
    assert o["detect_ms_median"] == 30.0 and o["detected"] == 2
    assert o["collision_ci95"][0] < 1 / 3 < o["collision_ci95"][1]
    md = faults.faults_markdown(s, "cmd")
    assert "| odometry_nan |" in md and "| link_loss |" in md and "`cmd`" in md


def test_outcome_counts_nan_commands_after_the_first_command_and_times_the_reaction():
    tel = {"thrust_cmd_N": np.array([[np.nan] * 4, [1.0] * 4, [np.nan, 1, 1, 1], [1.0] * 4])}
    ev = [(1.0, "planner", "planned"), (2.5, "supervisor", "early"), (3.01, "supervisor", "traverse -> exit: left the tunnel"),
          (3.02, "watchdog", "odometry silent")]
    m = faults._outcome({"success": False, "reason": "emergency descent: landed"}, tel, ev, 3.0, False)
    assert m["nan_commands"] == 1
    assert m["detect_ms"] == pytest.approx(20.0)
    assert m["safe_stop"] and not m["completed"]
    m = faults._outcome({"success": False, "reason": "mission time limit 60 s"}, tel, ev, 3.0, False)
    assert not m["safe_stop"]


def test_bad_fault_class_is_a_one_line_error(capsys):
    assert cli.main(["faults", "--classes", "odometry_nan,bogus"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--classes" in err and "bogus" in err
    assert cli.main(["hover", "--classes", "odometry_nan"]) == 2


def test_faults_cli_writes_json_and_markdown(tmp_path, capsys):
    assert cli.main(["faults", "--trials", "1", "--classes", "planner_failure", "--workers", "1", "--json",
                     "--no-progress", "--out", str(tmp_path)]) == 0
    js = json.loads(capsys.readouterr().out)
    p = js["planner_failure"]
    assert p["flights"] == 1 and p["collisions"] == 0 and p["nan_commands"] == 0
    assert set(p) >= {"flights", "collisions", "safe_stops", "completed", "nan_commands", "detect_ms_median"}
    assert "| planner_failure |" in (tmp_path / "faults.md").read_text()


def _realtime_permitted() -> bool:
    try:
        from test_link import _realtime_scheduling_permitted
        return _realtime_scheduling_permitted()
    except Exception:
        return False


_LINK_FLIGHT = pytest.mark.skipif(os.environ.get("DAPCF_LINK_E2E") != "1" and not _realtime_permitted(),
                                  reason="real-time link flight (needs SCHED_FIFO on a loaded machine; force with "
                                         "DAPCF_LINK_E2E=1)")


@pytest.fixture(scope="module")
def stall_200ms_flight():
    return faults.run_link_fault({"kind": "link_fault", "link": "stall", "fault": "link_stall_200ms", "tunnel": "straight",
                                  "seed": 1, "inject_s": 5.0, "ms": 200.0})["metrics"]


@_LINK_FLIGHT
def test_a_200ms_stall_of_the_vehicle_process_is_flown_by_the_vehicles_failsafe(stall_200ms_flight):
    """The stall is longer than the command timeout: the flight controller's core ran its
    failsafe in it (timed by the stalled ticks, not by the commands that arrive after it), the
    companion saw the telemetry stop, and a command after the stall handed control back."""
    import re

    m = stall_200ms_flight
    vehicle = " | ".join(text for _, text in m["vehicle_events"])
    assert "commands back" in vehicle, vehicle
    # The timeout fired inside the stall, at the command timeout (50 ms), not at the first tick
    # after it with the whole stall's silence (≈ 200 ms), as when the catch-up ran on wall time.
    silences = [float(x) for x in re.findall(r"command timeout \((\d+) ms", vehicle)]
    assert silences and silences[0] < 100.0, vehicle
    assert m["vehicle_fc_stalls"] >= 1
    assert m["detect_ms"] is not None
    assert m["nan_commands"] == 0


@pytest.mark.xfail(reason="not met yet: a 200 ms stall still collided in 2 of the fault campaign's 10 flights "
                          "(docs/faults.md, the 200 ms stall flight by flight)")
@_LINK_FLIGHT
def test_a_200ms_stall_of_the_vehicle_process_ends_without_a_collision(stall_200ms_flight):
    m = stall_200ms_flight
    assert not m["collided"] and not m["vehicle_collided"], m
